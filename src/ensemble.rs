//! Ensembles of independent samples (MODEL.md section 8: the consolidation curve of the paper is an
//! average over samples): the sample directories of an ensemble run, the average of per-sample curves at
//! equal `P*` with their spread, and `merge`, which joins sample directories run apart (e.g. one job of a
//! cluster's job array per `cohpack run --sample K`) into one ensemble directory.
//!
//! # Layout
//! An ensemble directory holds `sample-K/` subdirectories, each a run directory of the layout of
//! [`crate::run`]; `cohpack run` with `sample.samples > 1` writes that. `merge` adds `merge.json`, which
//! says where each sample came from.
//!
//! # Averages at equal `P*`
//! The states of every sample follow the same plan, so the `k`-th loading state of every sample has the
//! same `P*`. Points are grouped by `(stage, P*)` (equal to a relative `1e-9`), in the order in which they
//! first appear; a group's mean is over the samples that have the point with a finite value (each sample
//! counts once, whatever its `N`), its spread is the sample standard deviation (`n - 1` in the
//! denominator) and its uncertainty the standard error `std / sqrt(n)`; both are NaN for one sample.

use crate::io::config::Config;
use crate::io::snapshot;
use crate::run::{sample_dir, RunError, RunRecord};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One point of a per-sample curve: a state's stage, `P*` and the quantities to average.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvePoint {
    pub stage: String,
    pub p_star: f64,
    pub values: Vec<f64>,
}

/// The average of the points of several samples at one `(stage, P*)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AveragedPoint {
    pub stage: String,
    pub p_star: f64,
    /// Per quantity: the mean over the samples with a finite value.
    pub mean: Vec<f64>,
    /// Per quantity: the sample standard deviation (NaN for fewer than two values).
    pub std: Vec<f64>,
    /// Per quantity: the standard error of the mean, `std / sqrt(n)` (NaN for fewer than two values).
    pub err: Vec<f64>,
    /// Per quantity: the number `n` of samples with a finite value.
    pub count: Vec<usize>,
}

fn same_pressure(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// Average per-sample curves at equal `(stage, P*)` (module docs). Every point of a curve must have as
/// many values as the first point of the first curve.
pub fn average_at_equal_pressure(curves: &[Vec<CurvePoint>]) -> Vec<AveragedPoint> {
    let width = curves
        .iter()
        .flat_map(|c| c.first())
        .map(|p| p.values.len())
        .next()
        .unwrap_or(0);
    // Groups: (stage, P*, values of each sample).
    let mut groups: Vec<(String, f64, Vec<Vec<f64>>)> = Vec::new();
    for curve in curves {
        for point in curve {
            assert_eq!(
                point.values.len(),
                width,
                "every curve point has the same quantities"
            );
            let g = match groups
                .iter()
                .position(|(s, p, _)| *s == point.stage && same_pressure(*p, point.p_star))
            {
                Some(g) => g,
                None => {
                    groups.push((point.stage.clone(), point.p_star, vec![Vec::new(); width]));
                    groups.len() - 1
                }
            };
            for (q, v) in point.values.iter().enumerate() {
                if v.is_finite() {
                    groups[g].2[q].push(*v);
                }
            }
        }
    }
    groups
        .into_iter()
        .map(|(stage, p_star, values)| {
            let mut out = AveragedPoint {
                stage,
                p_star,
                mean: Vec::with_capacity(width),
                std: Vec::with_capacity(width),
                err: Vec::with_capacity(width),
                count: Vec::with_capacity(width),
            };
            for v in values {
                let n = v.len();
                let mean = if n > 0 {
                    v.iter().sum::<f64>() / n as f64
                } else {
                    f64::NAN
                };
                let std = if n > 1 {
                    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
                } else {
                    f64::NAN
                };
                out.mean.push(mean);
                out.std.push(std);
                out.err.push(std / (n as f64).sqrt());
                out.count.push(n);
            }
            out
        })
        .collect()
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

/// Where a merged sample came from (`merge.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MergedSample {
    /// Its index in the merged ensemble (`sample-K`).
    pub sample: usize,
    pub source: String,
    /// Its index in the run that made it (its RNG stream).
    pub index: usize,
    pub n: usize,
    pub seed: u64,
    /// The keys allowed to differ (`merge`'s `allow`) in which this sample differs from the first, as
    /// `section.key = value`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub differs: Vec<String>,
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), &target)?;
        }
    }
    Ok(())
}

/// Join the samples of `inputs` into the ensemble directory `out` (copies; the inputs are left as they
/// are). Each input is an ensemble directory (its `sample-K` subdirectories are taken) or a run
/// directory of one sample. When every sample has the same config (the jobs of one ensemble run with
/// `--sample K`), each keeps its name `sample-K`, and two samples with the same `K` are refused. When the
/// configs differ (an ensemble of several sizes, as in the paper) they may differ only in
/// `sample.n`, `sample.samples` and `sample.seed`, and in the keys of `allow` (`section.key`; e.g. a sample
/// whose aggregation was ended early with `aggregation.largest_cluster_fraction`), and the samples are
/// numbered `sample-0, 1, ...` in the order of the inputs. `merge.json` records the origin of each and its
/// values of the allowed keys that differ from the first sample's. A `sample-K` already in `out` is refused.
pub fn merge(
    inputs: &[PathBuf],
    out: &Path,
    allow: &[String],
) -> Result<Vec<MergedSample>, RunError> {
    let mut found: Vec<(usize, PathBuf, Config)> = Vec::new();
    for input in inputs {
        let samples = if input.join("checkpoint.json").exists() {
            let k = input
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix("sample-"))
                .and_then(|k| k.parse().ok())
                .unwrap_or(0);
            vec![(k, input.clone())]
        } else {
            let s = sample_dirs(input)?;
            if s.is_empty() {
                return Err(RunError::Input {
                    path: input.display().to_string(),
                    message:
                        "neither a run directory (checkpoint.json) nor an ensemble (sample-K/)"
                            .into(),
                });
            }
            s
        };
        for (k, dir) in samples {
            let config = RunRecord::load(&dir)?.config;
            found.push((k, dir, config));
        }
    }
    let Some((_, first_dir, first)) = found.first().cloned() else {
        return Err(RunError::Input {
            path: out.display().to_string(),
            message: "nothing to merge".into(),
        });
    };
    let mut ignore = vec!["sample.n", "sample.samples", "sample.seed"];
    ignore.extend(allow.iter().map(String::as_str));
    let mut identical = true;
    for (_, dir, config) in &found {
        let keys = first.differing_keys(config, &ignore);
        if let Some(key) = keys.first() {
            return Err(RunError::Input {
                path: dir.join("config.toml").display().to_string(),
                message: format!(
                    "config key `{key}` differs from {}: only sample.n, sample.samples and sample.seed may differ between merged samples, and the keys named with --allow",
                    first_dir.join("config.toml").display()
                ),
            });
        }
        identical &= first.differing_keys(config, &[]).is_empty();
    }
    let mut merged = Vec::new();
    for (j, (k, dir, config)) in found.iter().enumerate() {
        let sample = if identical { *k } else { j };
        if merged.iter().any(|m: &MergedSample| m.sample == sample) {
            return Err(RunError::Input {
                path: dir.display().to_string(),
                message: format!("sample {k} is given twice"),
            });
        }
        merged.push(MergedSample {
            sample,
            source: dir.display().to_string(),
            index: *k,
            n: config.sample.n,
            seed: config.sample.seed,
            differs: first
                .differing_keys(config, &[])
                .into_iter()
                .filter(|key| allow.contains(key))
                .map(|key| format!("{key} = {}", config.value_of(&key)))
                .collect(),
        });
    }
    let io_err = |path: &Path, e: std::io::Error| RunError::Directory {
        path: path.display().to_string(),
        source: e,
    };
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    for m in &merged {
        let target = sample_dir(out, m.sample);
        if target.exists() {
            return Err(RunError::Input {
                path: target.display().to_string(),
                message: "already exists: merge into an empty directory".into(),
            });
        }
    }
    for m in &merged {
        // Copy into a hidden directory, then rename: a sample appears whole or not at all.
        let target = sample_dir(out, m.sample);
        let partial = out.join(format!(".sample-{}.partial", m.sample));
        let _ = std::fs::remove_dir_all(&partial);
        copy_dir(Path::new(&m.source), &partial).map_err(|e| io_err(&partial, e))?;
        std::fs::rename(&partial, &target).map_err(|e| io_err(&target, e))?;
    }
    let json = serde_json::to_vec_pretty(&merged).expect("merge record serialises");
    snapshot::write_atomic(&out.join("merge.json"), &json)?;
    Ok(merged)
}
