//! The `summary` command: summaries of finished runs, a Markdown report with the solid fraction after assembly set beside a
//! reference (read from a file in `validation/`, never from the code), the consolidation curves as a table,
//! the wall times, the keys in which each run differs from the defaults, and the curves as a figure.

use crate::commands::{ArgHelp, Labels, Report, RunDirs};
use crate::io::config::Config;
use crate::io::plot::{Chart, Series};
use crate::io::rundir::{RunError, RunRecord};
use anyhow::Context;
use serde::Deserialize;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Summarise finished runs: Markdown report (with reference values from a file) and the curves figure.
#[derive(clap::Args)]
#[command(
    arg_help("out", "The Markdown report to write"),
    arg_help(
        "labels",
        "Label of each run (default: the directory name), in the order of the runs"
    )
)]
pub struct SummaryArgs {
    #[command(flatten)]
    pub runs: RunDirs,
    #[command(flatten)]
    pub report: Report,
    /// Reference values (e.g. validation/paper.toml).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    #[command(flatten)]
    pub labels: Labels,
}

/// `cohpack summary`: write the report (`OUT`) and its figure (`OUT-curves.svg/.png` beside it), and
/// print the report.
pub fn execute(args: SummaryArgs) -> anyhow::Result<()> {
    let out = &args.report.out;
    let mut records = Vec::new();
    for (k, dir) in args.runs.runs.iter().enumerate() {
        records.push((args.labels.of(k, dir), RunRecord::load(dir)?));
    }
    let reference = args
        .reference
        .map(|p| Reference::from_file(&p))
        .transpose()?;
    let figure = out.with_extension("").with_file_name(format!(
        "{}-curves",
        out.file_stem()
            .map_or("report".into(), |s| s.to_string_lossy().to_string())
    ));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("create {}", parent.display()))?;
    }
    let md = summarize(&records, reference.as_ref(), out, &figure)?;
    print!("{md}");
    Ok(())
}

/// A published solid fraction after assembly, for one rolling-resistance setting.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferencePhi {
    pub mu_r: f64,
    pub phi: f64,
    pub error: f64,
}

/// Reference values (`validation/paper.toml`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    pub source: String,
    #[serde(default)]
    pub assembly_solid_fraction: Vec<ReferencePhi>,
    /// Fits of Eq. 3 to the consolidation curve (the paper's Table 2).
    #[serde(default)]
    pub consolidation_fit: Vec<ReferenceFit>,
}

/// A published fit of Eq. 3 (Table 2 of the paper) for one rolling-resistance setting; an `_err` is
/// given where the source gives one.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceFit {
    pub mu_r: f64,
    pub p0: f64,
    #[serde(default)]
    pub p0_err: Option<f64>,
    pub phi_0: f64,
    #[serde(default)]
    pub phi_0_err: Option<f64>,
    pub lambda: f64,
    #[serde(default)]
    pub lambda_err: Option<f64>,
    pub phi_max: f64,
    #[serde(default)]
    pub phi_max_err: Option<f64>,
    pub alpha: f64,
    #[serde(default)]
    pub alpha_err: Option<f64>,
    pub p1: f64,
    #[serde(default)]
    pub p1_err: Option<f64>,
}

impl Reference {
    pub fn from_file(path: &Path) -> Result<Self, RunError> {
        let bad = |message: String| RunError::Input {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        toml::from_str(&text).map_err(|e: toml::de::Error| bad(e.to_string()))
    }

    /// The published Eq. 3 fit for `mu_r`.
    pub fn fit_for(&self, mu_r: f64) -> Option<&ReferenceFit> {
        self.consolidation_fit
            .iter()
            .find(|r| (r.mu_r - mu_r).abs() <= 1e-12 * (1.0 + mu_r))
    }

    /// The published solid fraction after assembly for `mu_r`.
    pub fn phi_for(&self, mu_r: f64) -> Option<&ReferencePhi> {
        self.assembly_solid_fraction
            .iter()
            .find(|r| (r.mu_r - mu_r).abs() <= 1e-12 * (1.0 + mu_r))
    }
}

/// Keys (as `section.key = value`) in which a config differs from the defaults.
pub fn differences_from_defaults(config: &Config) -> Vec<String> {
    let (a, b): (toml::Table, toml::Table) = (
        toml::Table::try_from(config).expect("config serialises"),
        toml::Table::try_from(Config::default()).expect("config serialises"),
    );
    let mut out = Vec::new();
    for (section, value) in &a {
        if let (toml::Value::Table(sa), Some(toml::Value::Table(sb))) = (value, b.get(section)) {
            for (key, x) in sa {
                if sb.get(key) != Some(x) {
                    out.push(format!("{section}.{key} = {x}"));
                }
            }
        }
    }
    out
}

/// Write `report.md` and the figure `stem.svg`/`stem.png` for the runs; returns the Markdown.
pub fn summarize(
    runs: &[(String, RunRecord)],
    reference: Option<&Reference>,
    markdown: &Path,
    figure: &Path,
) -> Result<String, RunError> {
    let mut md = String::new();
    let _ = writeln!(md, "# Consolidation runs\n");
    let _ = writeln!(
        md,
        "Made by `cohpack summary` from the run directories below. Units: `a`, `F0`, `T0`; wall times on the \
         machine that ran them.\n"
    );
    if let Some(r) = reference {
        let _ = writeln!(md, "Reference: {}.\n", r.source);
    }
    let _ = writeln!(
        md,
        "| run | N | mu_R/a | Phi after P* = {} | reference | difference | Phi at last state | states in equilibrium | aggregation wall s | states wall s | total wall s |",
        runs.first().and_then(|(_, r)| r.rows.first()).map_or("first".to_string(), |row| format!("{}", row.p_star))
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (label, run) in runs {
        let c = &run.config;
        let first = run.rows.first();
        let last = run.rows.last();
        let phi = first.map_or(f64::NAN, |r| r.solid_fraction);
        let (reference_text, diff_text) = match reference.and_then(|r| r.phi_for(c.law.mu_r)) {
            Some(r) => (
                format!("{:.3} ± {:.3}", r.phi, r.error),
                format!("{:+.4} ({:+.1} σ)", phi - r.phi, (phi - r.phi) / r.error),
            ),
            None => ("—".into(), "—".into()),
        };
        let states_wall: f64 = run.rows.iter().map(|r| r.wall_s).sum();
        let in_eq = run.rows.iter().filter(|r| r.equilibrium).count();
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {:.4} | {reference_text} | {diff_text} | {:.4} (P* = {:.3}) | {in_eq} / {} | {:.0} | {:.0} | {:.0} |",
            c.sample.n,
            c.law.mu_r,
            phi,
            last.map_or(f64::NAN, |r| r.solid_fraction),
            last.map_or(f64::NAN, |r| r.p_star),
            run.rows.len(),
            run.aggregation_wall_s,
            states_wall,
            run.aggregation_wall_s + states_wall
        );
    }
    let _ = writeln!(md, "\nKeys that differ from the defaults:\n");
    for (label, run) in runs {
        let d = differences_from_defaults(&run.config);
        let _ = writeln!(
            md,
            "- {label}: {}",
            if d.is_empty() {
                "none".into()
            } else {
                d.join(", ")
            }
        );
    }
    // The curves, one row per state index.
    let _ = writeln!(md, "\n## Consolidation curves\n");
    let mut header = String::from("| state | stage | P* |");
    let mut rule = String::from("|---|---|---|");
    for (label, _) in runs {
        let _ = write!(header, " Phi {label} | z {label} | residual/F1 {label} |");
        rule.push_str("---|---|---|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    let longest = runs.iter().map(|(_, r)| r.rows.len()).max().unwrap_or(0);
    for k in 0..longest {
        let lead = runs
            .iter()
            .find_map(|(_, r)| r.rows.get(k))
            .expect("some run has row k");
        let mut line = format!("| {k} | {} | {:.4} |", lead.stage, lead.p_star);
        for (_, run) in runs {
            match run.rows.get(k) {
                Some(r) => {
                    let res = r
                        .max_force_residual
                        .max(r.max_moment_residual)
                        .max(r.max_stress_residual)
                        / r.force_scale;
                    let flag = if r.equilibrium { "" } else { " (not in eq.)" };
                    let _ = write!(
                        line,
                        " {:.4} | {:.3} | {:.2e}{flag} |",
                        r.solid_fraction, r.z, res
                    );
                }
                None => line.push_str(" | | |"),
            }
        }
        let _ = writeln!(md, "{line}");
    }
    let series: Vec<Series> = runs
        .iter()
        .map(|(label, run)| Series {
            label: format!("{label} (mu_R/a = {})", run.config.law.mu_r),
            points: run
                .rows
                .iter()
                .map(|r| (r.p_star, 1.0 / r.solid_fraction))
                .collect(),
        })
        .collect();
    Chart {
        title: "Consolidation: 1/Phi against P*",
        x_label: "P* = a P / F0 (log scale)",
        y_label: "1 / Phi",
        series: &series,
    }
    .save(figure)?;
    let figure_name = figure
        .file_name()
        .map(|f| f.to_string_lossy().to_string())
        .unwrap_or_default();
    let _ = writeln!(md, "\n![consolidation curves]({figure_name}.svg)");
    crate::io::snapshot::write_atomic(markdown, md.as_bytes())?;
    Ok(md)
}
