//! The run directory: what `cohpack run` writes and every other command reads.
//!
//! Layout:
//! - `config.toml`: the resolved configuration;
//! - `states.csv`: one row per equilibrium state (columns in [`STATE_COLUMNS`], [`StateRow`]);
//! - `states/state-NNN.json` (restartable snapshot) and `states/state-NNN.xyz` (extended XYZ) per state;
//! - `aggregated.json` / `aggregated.xyz`: the single cluster at the end of aggregation;
//! - `aggregation.csv`: one row per aggregation chunk (columns in [`AGGREGATION_COLUMNS`],
//!   [`ClusterRecord`]): the clusters and their mass-radius `d_F` as the gas aggregates;
//! - `checkpoint.json`: what `--resume` continues from ([`Checkpoint`], rewritten atomically after every
//!   aggregation chunk and every state). Every file is written atomically.
//!
//! An ensemble directory holds `sample-K/` subdirectories, each a run directory ([`sample_dirs`]).

use crate::analysis::aggregates::MassRadiusFit;
use crate::equilibrium::{SolverCounts, SolverError, StabilitySummary, Verdict};
use crate::io::config::{Config, ConfigError};
use crate::io::snapshot::{self, SnapshotData, SnapshotError};
use crate::io::table::write_csv;
use crate::model::Packing;
use crate::protocol::{gas, PlannedState};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Columns of `states.csv`.
pub const STATE_COLUMNS: [&str; 29] = [
    "index",
    "stage",
    "p_star",
    "pressure",
    "solid_fraction",
    "z",
    "contacts",
    "max_force_residual",
    "max_moment_residual",
    "max_stress_residual",
    "force_scale",
    "equilibrium",
    "steps",
    "sim_time",
    "wall_s",
    "cell_aspect",
    "lowest_eigenvalue",
    "floppy_modes",
    "negative_modes",
    "stability",
    "stable",
    "newton_iterations",
    "factorisations",
    "symbolic_analyses",
    "relaxations",
    "max_strain_rate",
    "mean_strain_rate",
    "sliding_fraction",
    "rolling_fraction",
];

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Snapshot(#[from] SnapshotError),
    #[error(transparent)]
    Solver(#[from] SolverError),
    /// A solver failure in a run: the run stops, the stage in progress is not written, and the last
    /// good state is what the checkpoint holds.
    #[error("{error}; the run stopped and wrote nothing of this stage: {kept}")]
    Stopped { error: SolverError, kept: String },
    #[error(transparent)]
    Gas(#[from] gas::GasError),
    #[error("cannot create directory {path}: {source}")]
    Directory {
        path: String,
        source: std::io::Error,
    },
    #[error(
        "{dir} already holds a run (checkpoint.json): pass --resume to continue it, or choose another --out"
    )]
    Exists { dir: String },
    #[error(
        "{dir} is in use by another cohpack process (it holds {dir}/.lock): wait for that run to end, or choose another --out"
    )]
    Busy { dir: String },
    #[error(
        "the config differs from the one {dir} was started with (key `{key}`{hint}); on resume only protocol.final_pressure and protocol.unload_to may change, and while aggregating aggregation.max_time and aggregation.largest_cluster_fraction"
    )]
    ConfigMismatch {
        dir: String,
        key: String,
        /// What the stored and the given config say and the override that continues the run as it
        /// was started; for a changed end of the loading, why the states done do not fit the new plan.
        hint: String,
    },
    #[error(
        "aggregation did not end: {clusters} clusters after {time:.0} T0 (aggregation.max_time); \
         the last state is kept in {checkpoint}: resume with a larger aggregation.max_time, or a lower \
         aggregation.largest_cluster_fraction"
    )]
    Aggregation {
        clusters: usize,
        time: f64,
        checkpoint: String,
    },
    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: String, message: String },
    #[error("{path}: {message}")]
    Input { path: String, message: String },
    #[error(transparent)]
    Plot(#[from] crate::io::plot::PlotError),
}

/// One row of `states.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateRow {
    pub index: usize,
    pub stage: String,
    pub p_star: f64,
    pub pressure: f64,
    pub solid_fraction: f64,
    pub z: f64,
    pub contacts: usize,
    pub max_force_residual: f64,
    pub max_moment_residual: f64,
    pub max_stress_residual: f64,
    pub force_scale: f64,
    pub equilibrium: bool,
    pub steps: u64,
    pub sim_time: f64,
    pub wall_s: f64,
    pub cell_aspect: f64,
    /// The stability check (absent when it was not made).
    #[serde(default)]
    pub stability: Option<StabilitySummary>,
    /// The static solver's counts.
    #[serde(default)]
    pub counts: SolverCounts,
    /// The cell's strain rate during the stage: its largest and its time-averaged `max_k |eps_k|`
    /// (1/T0; the static solver's from its relaxations, zero when it had none).
    #[serde(default)]
    pub max_strain_rate: f64,
    #[serde(default)]
    pub mean_strain_rate: f64,
    /// Fractions of the closed contacts at their Coulomb and rolling caps
    /// ([`crate::analysis::structure::mobilisation`]; `rolling_fraction` absent without rolling
    /// resistance).
    #[serde(default)]
    pub sliding_fraction: f64,
    #[serde(default)]
    pub rolling_fraction: Option<f64>,
}

impl StateRow {
    pub(crate) fn cells(&self) -> Vec<String> {
        let mut cells = vec![
            self.index.to_string(),
            self.stage.clone(),
            format!("{:.6}", self.p_star),
            format!("{:.6e}", self.pressure),
            format!("{:.6}", self.solid_fraction),
            format!("{:.4}", self.z),
            self.contacts.to_string(),
            format!("{:.3e}", self.max_force_residual),
            format!("{:.3e}", self.max_moment_residual),
            format!("{:.3e}", self.max_stress_residual),
            format!("{:.4}", self.force_scale),
            self.equilibrium.to_string(),
            self.steps.to_string(),
            format!("{:.3}", self.sim_time),
            format!("{:.3}", self.wall_s),
            format!("{:.5}", self.cell_aspect),
        ];
        match &self.stability {
            Some(st) => cells.extend([
                // An eigenvalue that could not be computed is an empty cell, never `NaN`.
                if st.lowest_eigenvalue.is_finite() {
                    format!("{:.6e}", st.lowest_eigenvalue)
                } else {
                    String::new()
                },
                format!("{}{}", st.floppy_modes, if st.saturated { "+" } else { "" }),
                st.negative_modes.to_string(),
                st.verdict.name().to_string(),
                (st.verdict != Verdict::Unstable).to_string(),
            ]),
            None => cells.extend(std::iter::repeat_n(String::new(), 5)),
        }
        let c = &self.counts;
        cells.extend([
            c.newton_iterations.to_string(),
            c.factorisations.to_string(),
            c.symbolic_analyses.to_string(),
            c.relaxations.to_string(),
            format!("{:.4e}", self.max_strain_rate),
            format!("{:.4e}", self.mean_strain_rate),
            format!("{:.5}", self.sliding_fraction),
            self.rolling_fraction
                .map(|f| format!("{f:.5}"))
                .unwrap_or_default(),
        ]);
        cells
    }
}

/// Where a sample stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "phase")]
pub enum Phase {
    /// Aggregating; the packing is the gas at the end of the last chunk.
    Aggregation,
    /// `done` states of the plan are finished; the packing is the last of them (or the aggregate).
    States { done: usize },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    pub(crate) format: String,
    pub(crate) phase: Phase,
    pub(crate) aggregation_steps: u64,
    pub(crate) aggregation_wall_s: f64,
    pub(crate) rows: Vec<StateRow>,
    pub(crate) packing: SnapshotData,
    /// The states to reach, when they are not the config's plan (an unloading run from a saved state).
    #[serde(default)]
    pub(crate) plan: Option<Vec<PlannedState>>,
    /// The clusters after each aggregation chunk (`aggregation.csv`).
    #[serde(default)]
    pub(crate) aggregation: Vec<ClusterRecord>,
}

impl Checkpoint {
    /// A run that starts at its first equilibrium state from `packing` (no aggregation of its own),
    /// with the config's plan or `plan`.
    pub(crate) fn before_the_states(
        packing: &Packing,
        plan: Option<Vec<PlannedState>>,
    ) -> Checkpoint {
        Checkpoint {
            format: "cohpack-checkpoint".into(),
            phase: Phase::States { done: 0 },
            aggregation_steps: 0,
            aggregation_wall_s: 0.0,
            rows: Vec::new(),
            packing: SnapshotData::from_packing(packing),
            plan,
            aggregation: Vec::new(),
        }
    }
}

/// The directory of sample `k` in an ensemble directory: `out/sample-K`.
pub fn sample_dir(out: &Path, k: usize) -> PathBuf {
    out.join(format!("sample-{k}"))
}

/// Hold the run directory `dir` for this process: an exclusive advisory lock on `dir/.lock`, released
/// when the returned file is dropped or the process ends, however it ends. A second run into the same
/// directory (which would write the same checkpoint and tables under the first one) is refused with
/// [`RunError::Busy`]. On a file system without locks the run goes on unguarded.
pub(crate) fn lock_run_dir(dir: &Path) -> Result<std::fs::File, RunError> {
    let path = dir.join(".lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| RunError::Input {
            path: path.display().to_string(),
            message: format!("cannot open the run directory's lock: {e}"),
        })?;
    match file.try_lock() {
        Err(std::fs::TryLockError::WouldBlock) => Err(RunError::Busy {
            dir: dir.display().to_string(),
        }),
        Ok(()) | Err(std::fs::TryLockError::Error(_)) => Ok(file),
    }
}

pub(crate) fn create_dir(path: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(path).map_err(|source| RunError::Directory {
        path: path.display().to_string(),
        source,
    })
}

/// Columns of `aggregation.csv`.
pub const AGGREGATION_COLUMNS: [&str; 9] = [
    "time",
    "clusters",
    "largest_fraction",
    "fitted_clusters",
    "d_f_mass_radius",
    "d_f_mass_radius_err",
    "radius_of_gyration_lo",
    "radius_of_gyration_hi",
    "steps",
];

/// One row of `aggregation.csv`: the clusters at the end of an aggregation chunk.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClusterRecord {
    pub time: f64,
    pub clusters: usize,
    pub largest_fraction: f64,
    /// The mass-radius fit over the clusters of at least
    /// [`crate::protocol::aggregation::MASS_RADIUS_MIN_DISKS`] disks, if they span a range.
    pub mass_radius: Option<MassRadiusFit>,
    /// Aggregation steps so far.
    pub steps: u64,
}

impl ClusterRecord {
    fn cells(&self) -> Vec<String> {
        let fit =
            |f: fn(&MassRadiusFit) -> String| self.mass_radius.as_ref().map(f).unwrap_or_default();
        vec![
            format!("{:.3}", self.time),
            self.clusters.to_string(),
            format!("{:.5}", self.largest_fraction),
            self.mass_radius
                .map(|m| m.clusters)
                .unwrap_or(0)
                .to_string(),
            fit(|m| format!("{:.4}", m.fractal_dimension)),
            fit(|m| format!("{:.4}", m.fractal_dimension_err)),
            fit(|m| format!("{:.4}", m.radius_lo)),
            fit(|m| format!("{:.4}", m.radius_hi)),
            self.steps.to_string(),
        ]
    }
}

pub(crate) fn write_aggregation(dir: &Path, rows: &[ClusterRecord]) -> Result<(), RunError> {
    let cells: Vec<Vec<String>> = rows.iter().map(ClusterRecord::cells).collect();
    Ok(write_csv(
        &dir.join("aggregation.csv"),
        &AGGREGATION_COLUMNS,
        &cells,
    )?)
}

pub(crate) fn write_states(dir: &Path, rows: &[StateRow]) -> Result<(), RunError> {
    let cells: Vec<Vec<String>> = rows.iter().map(StateRow::cells).collect();
    Ok(write_csv(&dir.join("states.csv"), &STATE_COLUMNS, &cells)?)
}

pub(crate) fn write_checkpoint(path: &Path, cp: &Checkpoint) -> Result<(), RunError> {
    let json = serde_json::to_vec(cp).expect("checkpoint serialises");
    Ok(snapshot::write_atomic(path, &json)?)
}

pub(crate) fn read_checkpoint(path: &Path) -> Result<Checkpoint, RunError> {
    let bad = |message: String| RunError::Checkpoint {
        path: path.display().to_string(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    let cp: Checkpoint = serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
    if cp.format != "cohpack-checkpoint" {
        return Err(bad(format!(
            "format `{}` (expected `cohpack-checkpoint`)",
            cp.format
        )));
    }
    Ok(cp)
}

/// What a run directory holds: its config, its states so far and the aggregation's wall time.
#[derive(Clone, Debug)]
pub struct RunRecord {
    pub config: Config,
    pub rows: Vec<StateRow>,
    pub aggregation_wall_s: f64,
}

impl RunRecord {
    pub fn load(dir: &Path) -> Result<Self, RunError> {
        if !dir.join("config.toml").exists() && !dir.join("checkpoint.json").exists() {
            return Err(RunError::Input {
                path: dir.display().to_string(),
                message: "not a run directory (it has neither config.toml nor checkpoint.json: \
                          give the --out directory of `cohpack run`, or an ensemble directory \
                          with sample-K/ inside)"
                    .into(),
            });
        }
        let config = Config::from_file(&dir.join("config.toml"), &[])?;
        let cp = read_checkpoint(&dir.join("checkpoint.json"))?;
        Ok(RunRecord {
            config,
            rows: cp.rows,
            aggregation_wall_s: cp.aggregation_wall_s,
        })
    }
}

/// Load the packing of a run directory's state `index`.
pub fn load_state(dir: &Path, index: usize) -> Result<Packing, SnapshotError> {
    snapshot::load(&dir.join(format!("states/state-{index:03}.json")))
}
/// Does `dir` hold an ensemble (`sample-K` subdirectories and no run of its own)?
pub fn is_ensemble(dir: &Path) -> bool {
    !dir.join("checkpoint.json").exists() && sample_dirs(dir).is_ok_and(|s| !s.is_empty())
}

/// The `sample-K` subdirectories of `dir` that hold a run, sorted by `K`.
pub fn sample_dirs(dir: &Path) -> Result<Vec<(usize, PathBuf)>, RunError> {
    let entries = std::fs::read_dir(dir).map_err(|e| RunError::Input {
        path: dir.display().to_string(),
        message: format!("cannot list the directory: {e}"),
    })?;
    let mut out = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().to_string();
        if let Some(k) = name
            .strip_prefix("sample-")
            .and_then(|k| k.parse::<usize>().ok())
        {
            if entry.path().join("checkpoint.json").exists() {
                out.push((k, entry.path()));
            }
        }
    }
    out.sort();
    Ok(out)
}
