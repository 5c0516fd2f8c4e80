//! Snapshots: the restartable state of a packing (JSON, exact round trip of every float) and the
//! OVITO-readable extended XYZ (one frame, with a `Radius` column), both written atomically.

use crate::model::cell::wrap_unit;
use crate::model::law::ContactHistory;
use crate::model::{Cell, Contact, Grains, Packing};
use serde::{Deserialize, Serialize};
use std::path::Path;

const FORMAT: &str = "cohpack-snapshot";
const VERSION: u32 = 1;

/// A snapshot error names the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    #[error("cannot read snapshot {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("snapshot {path} is not a cohpack snapshot: {message}")]
    Malformed { path: String, message: String },
    #[error("snapshot {path} is inconsistent: {message}")]
    Invalid { path: String, message: String },
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

/// The on-disk form of a packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnapshotData {
    pub format: String,
    pub version: u32,
    pub time: f64,
    pub cell_lengths: [f64; 2],
    pub strain_rate: [f64; 2],
    pub radius: Vec<f64>,
    pub position: Vec<[f64; 2]>,
    pub rotation: Vec<f64>,
    pub velocity: Vec<[f64; 2]>,
    pub angular_velocity: Vec<f64>,
    /// Closed contacts `[i, j]` with their tangential force and rolling moment.
    pub contacts: Vec<(u32, u32, f64, f64)>,
}

impl SnapshotData {
    pub fn from_packing(p: &Packing) -> Self {
        SnapshotData {
            format: FORMAT.to_string(),
            version: VERSION,
            time: p.time,
            cell_lengths: p.cell.lengths,
            strain_rate: p.strain_rate,
            radius: p.grains.radius.clone(),
            position: p.position.clone(),
            rotation: p.rotation.clone(),
            velocity: p.velocity.clone(),
            angular_velocity: p.angular_velocity.clone(),
            contacts: p
                .contacts
                .iter()
                .map(|c| {
                    (
                        c.i,
                        c.j,
                        c.history.tangential_force,
                        c.history.rolling_moment,
                    )
                })
                .collect(),
        }
    }

    /// Check the data and build the packing; `origin` names the file in errors.
    pub fn into_packing(self, origin: &str) -> Result<Packing, SnapshotError> {
        let bad = |message: String| SnapshotError::Invalid {
            path: origin.to_string(),
            message,
        };
        if self.format != FORMAT || self.version != VERSION {
            return Err(SnapshotError::Malformed {
                path: origin.to_string(),
                message: format!(
                    "format `{}` version {} (expected `{FORMAT}` version {VERSION})",
                    self.format, self.version
                ),
            });
        }
        let n = self.radius.len();
        if n == 0 {
            return Err(bad("it holds no disks".into()));
        }
        for (name, len) in [
            ("position", self.position.len()),
            ("rotation", self.rotation.len()),
            ("velocity", self.velocity.len()),
            ("angular_velocity", self.angular_velocity.len()),
        ] {
            if len != n {
                return Err(bad(format!("`{name}` has {len} entries for {n} disks")));
            }
        }
        if !self.cell_lengths.iter().all(|l| l.is_finite() && *l > 0.0) {
            return Err(bad(format!(
                "cell lengths {:?} must be finite and positive",
                self.cell_lengths
            )));
        }
        if let Some(k) = self
            .radius
            .iter()
            .position(|r| !(r.is_finite() && *r > 0.0))
        {
            return Err(bad(format!(
                "radius of disk {k} is {} (expected > 0)",
                self.radius[k]
            )));
        }
        // The minimum image is unambiguous only when every contact reach (at most one diameter) is
        // below half the shortest edge: a larger disk would touch two images of a neighbour.
        let half_edge = 0.5 * self.cell_lengths[0].min(self.cell_lengths[1]);
        if let Some(k) = self.radius.iter().position(|r| 2.0 * r >= half_edge) {
            return Err(bad(format!(
                "disk {k} has diameter {} but the cell edges are {:?}: a disk must be smaller than \
                 half the cell (it would touch two images of a neighbour)",
                2.0 * self.radius[k],
                self.cell_lengths
            )));
        }
        let finite =
            |name: &str, values: &mut dyn Iterator<Item = f64>| -> Result<(), SnapshotError> {
                match values
                    .enumerate()
                    .find(|(_, x)| !x.is_finite())
                    .map(|(k, _)| k)
                {
                    Some(k) => Err(bad(format!("`{name}` has a non-finite value at entry {k}"))),
                    None => Ok(()),
                }
            };
        finite("time", &mut std::iter::once(self.time))?;
        finite("strain_rate", &mut self.strain_rate.iter().cloned())?;
        finite("position", &mut self.position.iter().flatten().cloned())?;
        finite("rotation", &mut self.rotation.iter().cloned())?;
        finite("velocity", &mut self.velocity.iter().flatten().cloned())?;
        finite(
            "angular_velocity",
            &mut self.angular_velocity.iter().cloned(),
        )?;
        let mut previous: Option<(u32, u32)> = None;
        for (k, &(i, j, ft, g)) in self.contacts.iter().enumerate() {
            if i >= j || j as usize >= n {
                return Err(bad(format!(
                    "contact {k} joins disks {i} and {j} (expected i < j < {n})"
                )));
            }
            if previous.is_some_and(|p| p >= (i, j)) {
                return Err(bad(format!(
                    "contact {k} ({i}, {j}) is out of order or repeated"
                )));
            }
            if !(ft.is_finite() && g.is_finite()) {
                return Err(bad(format!("contact {k} has a non-finite history")));
            }
            previous = Some((i, j));
        }
        let contacts = self
            .contacts
            .iter()
            .map(|&(i, j, ft, g)| Contact {
                i,
                j,
                history: ContactHistory {
                    tangential_force: ft,
                    rolling_moment: g,
                },
            })
            .collect();
        Ok(Packing {
            cell: Cell {
                lengths: self.cell_lengths,
            },
            grains: Grains::from_radii(self.radius),
            position: self.position,
            rotation: self.rotation,
            velocity: self.velocity,
            angular_velocity: self.angular_velocity,
            strain_rate: self.strain_rate,
            contacts,
            time: self.time,
        })
    }
}

/// Write a file atomically: into a temporary file beside it, flushed, then renamed over the target, so
/// the target is either the old or the new content, never half written. Every failure (a full disk, a
/// file-size limit, a missing directory) is returned with the target's name; the temporary file is
/// removed then. A process killed mid-write may leave a hidden `.NAME.tmp-PID` beside the target, never
/// a half-written target ([`remove_stale_temporaries`] clears them on resume).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SnapshotError> {
    use std::io::Write;
    let err = |source| SnapshotError::Write {
        path: path.display().to_string(),
        source,
    };
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // Make the rename itself durable (a crash right after must not bring the old file back).
        std::fs::File::open(dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(err)
}

/// Remove the temporary files that [`write_atomic`] leaves behind when a process is killed mid-write
/// (`.NAME.tmp-PID` in `dir`); other files are left alone.
pub fn remove_stale_temporaries(dir: &Path) -> Result<(), SnapshotError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(SnapshotError::Read {
                path: dir.display().to_string(),
                source,
            })
        }
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().to_string();
        if name.starts_with('.') && name.contains(".tmp-") {
            std::fs::remove_file(entry.path()).map_err(|source| SnapshotError::Write {
                path: entry.path().display().to_string(),
                source,
            })?;
        }
    }
    Ok(())
}

/// Save a packing as a JSON snapshot.
pub fn save(path: &Path, packing: &Packing) -> Result<(), SnapshotError> {
    let json =
        serde_json::to_vec(&SnapshotData::from_packing(packing)).expect("snapshot serialises");
    write_atomic(path, &json)
}

/// Load a JSON snapshot, checking it.
pub fn load(path: &Path) -> Result<Packing, SnapshotError> {
    let origin = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| SnapshotError::Read {
        path: origin.clone(),
        source,
    })?;
    let data: SnapshotData =
        serde_json::from_slice(&bytes).map_err(|e| SnapshotError::Malformed {
            path: origin.clone(),
            message: e.to_string(),
        })?;
    data.into_packing(&origin)
}

/// The packing as one extended-XYZ frame (OVITO reads the `Lattice`, `Properties` and `pbc` keys).
pub fn extended_xyz(packing: &Packing, comment: &[(&str, String)]) -> String {
    use std::fmt::Write;
    let [l0, l1] = packing.cell.lengths;
    let mut out = String::with_capacity(80 * packing.len());
    let _ = writeln!(out, "{}", packing.len());
    let _ = write!(
        out,
        "Lattice=\"{l0} 0 0 0 {l1} 0 0 0 1\" Origin=\"0 0 -0.5\" \
         Properties=species:S:1:pos:R:3:Radius:R:1:velo:R:3:rotation:R:1:omega:R:1 pbc=\"T T F\" Time={}",
        packing.time
    );
    for (key, value) in comment {
        let _ = write!(out, " {key}={value}");
    }
    out.push('\n');
    for i in 0..packing.len() {
        let s = packing.position[i];
        let r = packing.cell.to_real([wrap_unit(s[0]), wrap_unit(s[1])]);
        let v = packing.velocity[i];
        let _ = writeln!(
            out,
            "D {} {} 0 {} {} {} 0 {} {}",
            r[0],
            r[1],
            packing.grains.radius[i],
            v[0],
            v[1],
            packing.rotation[i],
            packing.angular_velocity[i]
        );
    }
    out
}

/// Write the extended XYZ frame atomically.
pub fn save_xyz(
    path: &Path,
    packing: &Packing,
    comment: &[(&str, String)],
) -> Result<(), SnapshotError> {
    write_atomic(path, extended_xyz(packing, comment).as_bytes())
}
