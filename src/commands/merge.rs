//! The `merge` command: join sample directories run apart (e.g. one job of a cluster's job array per
//! `cohpack run --sample K`) into one ensemble directory of `sample-K/` run directories
//! ([`crate::io::rundir`]), with `merge.json` saying where each sample came from.

use crate::commands::{ArgHelp, Output};
use crate::io::config::Config;
use crate::io::rundir::{sample_dir, sample_dirs, RunError, RunRecord};
use crate::io::snapshot;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Join sample directories (ensembles run apart, e.g. with --sample K) into one ensemble directory.
#[derive(clap::Args)]
#[command(arg_help("out", "The ensemble directory to write"))]
pub struct MergeArgs {
    /// Ensemble or run directories to join.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    #[command(flatten)]
    pub output: Output,
    /// A config key (`section.key`) that may differ between the samples besides sample.n, samples and
    /// seed (repeatable); each sample's value is printed and kept in merge.json.
    #[arg(long, value_name = "KEY")]
    pub allow: Vec<String>,
}

/// `cohpack merge`: join the samples and print where each came from.
pub fn execute(args: MergeArgs) -> anyhow::Result<()> {
    let out = &args.output.out;
    let merged = merge(&args.dirs, out, &args.allow)
        .with_context(|| format!("merge into {}", out.display()))?;
    for m in &merged {
        let differs = if m.differs.is_empty() {
            String::new()
        } else {
            format!(", with {}", m.differs.join(", "))
        };
        println!(
            "{}: sample-{} (N = {}, seed {}, stream {}{differs}) from {}",
            out.display(),
            m.sample,
            m.n,
            m.seed,
            m.index,
            m.source
        );
    }
    Ok(())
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
