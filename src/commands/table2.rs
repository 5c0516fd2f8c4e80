//! The `table2` command: the validation report. Each run or ensemble is analysed
//! ([`crate::commands::analyze`]) and its `Phi` after the first state and Eq. 3 fit parameters are set
//! beside the reference values for the same `mu_R/a` (read from a file such as
//! `validation/paper.toml`, the paper's Table 2; never from the code), with the Eq. 1 fits below.

use crate::commands::analyze::{analyze, print_analysis, sizes_text, Analysis};
use crate::commands::summary::Reference;
use crate::commands::{ArgHelp, Eq1Window, Labels, Report, RunDirs};
use anyhow::Context;
use std::fmt::Write;
use std::path::PathBuf;

/// Validation report: analyse runs or ensembles and set Phi after assembly and the Eq. 3 fit
/// parameters beside the reference values (e.g. validation/paper.toml, Table 2).
#[derive(clap::Args)]
#[command(
    arg_help(
        "runs",
        "Run or ensemble directories (each analysed into its analysis/)"
    ),
    arg_help("out", "The Markdown report to write (e.g. validation/table2.md)"),
    arg_help("labels", "Label of each run (default: the directory name)")
)]
pub struct Table2Args {
    #[command(flatten)]
    pub runs: RunDirs,
    #[command(flatten)]
    pub report: Report,
    #[arg(long)]
    pub reference: PathBuf,
    #[command(flatten)]
    pub labels: Labels,
    #[command(flatten)]
    pub eq1_window: Eq1Window,
}

/// `cohpack table2`: analyse every run (a line each), write the report and print it.
pub fn execute(args: Table2Args) -> anyhow::Result<()> {
    let options = args.eq1_window.analyze_options(true)?;
    let reference = Reference::from_file(&args.reference)?;
    let mut analyses = Vec::new();
    for (k, dir) in args.runs.runs.iter().enumerate() {
        let label = args.labels.of(k, dir);
        let a = analyze(dir, &options).with_context(|| format!("analyze {}", dir.display()))?;
        print_analysis(&a);
        analyses.push((label, a));
    }
    let md = validation_report(&analyses, &reference);
    crate::io::snapshot::write_atomic(&args.report.out, md.as_bytes())?;
    print!("{md}");
    Ok(())
}

fn with_err(v: f64, e: f64, digits: usize) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if e.is_finite() {
        format!("{v:.digits$} ± {e:.digits$}")
    } else {
        format!("{v:.digits$}")
    }
}

fn reference_cell(v: f64, e: Option<f64>, digits: usize) -> String {
    with_err(v, e.unwrap_or(f64::NAN), digits)
}

/// The validation report (`cohpack table2`): for each analysed run or ensemble, `Phi` after the first
/// state (`P* = 0.01` in the paper's protocol) and the Eq. 3 parameters with their uncertainties, beside
/// the reference values for the same `mu_R/a` (from the reference file, never from the code).
pub fn validation_report(analyses: &[(String, Analysis)], reference: &Reference) -> String {
    let mut md = String::new();
    write_header(&mut md, reference);
    for (label, a) in analyses {
        write_fit_rows(&mut md, label, a, reference);
    }
    write_runs(&mut md, analyses);
    write_eq1_table(&mut md, analyses);
    md
}

/// The title, where the numbers come from, and the head of the Eq. 3 table.
fn write_header(md: &mut String, reference: &Reference) {
    let _ = writeln!(md, "# Table 2: consolidation fits beside the paper\n");
    let _ = writeln!(
        md,
        "Made by `cohpack table2` from the runs below (each analysed by `cohpack analyze`). Reference: {}.\n",
        reference.source
    );
    let _ = writeln!(
        md,
        "Program: Phi after the first state is the mean over the samples ± its standard error (no error for \
         one sample); the fit parameters are Eq. 3 fitted to the mean curve, ± the standard errors of the \
         least-squares fit (`analysis/fits.json`). `P0*` and `Phi_0` follow the definitions of \
         `src/analysis/fit.rs` (the end of the assembled plateau).\n"
    );
    let _ = writeln!(
        md,
        "| run | samples | N | mu_R/a | source | Phi after P* | P0* | Phi_0 | lambda | Phi_max | alpha | P1* | points |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
}

/// The rows of one run in the Eq. 3 table: the program's, then the paper's for the same `mu_R/a`.
fn write_fit_rows(md: &mut String, label: &str, a: &Analysis, reference: &Reference) {
    let mu_r = a.config.law.mu_r;
    let p_first = a.curve.p_star.first().copied().unwrap_or(f64::NAN);
    let phi = with_err(
        a.curve.solid_fraction.first().copied().unwrap_or(f64::NAN),
        a.curve
            .solid_fraction_err
            .first()
            .copied()
            .unwrap_or(f64::NAN),
        4,
    );
    let fit = match &a.fits.eq3 {
        Ok(f) => format!(
            "{} | {} | {} | {} | {} | {} | {}",
            with_err(f.p0, f.p0_err, 4),
            // Phi_0 is the assembled state: no error from one sample.
            with_err(
                f.phi_0,
                if a.samples > 1 { f.phi_0_err } else { f64::NAN },
                4
            ),
            with_err(f.lambda, f.lambda_err, 3),
            with_err(f.phi_max, f.phi_max_err, 4),
            with_err(f.alpha, f.alpha_err, 2),
            with_err(f.p1, f.p1_err, 3),
            f.points
        ),
        Err(e) => format!("Eq. 3 not fitted: {} | | | | | | ", e.replace('|', "/")),
    };
    let _ = writeln!(
        md,
        "| {label} | {} | {} | {mu_r} | program | {phi} (P* = {p_first:.4}) | {fit} |",
        a.samples,
        sizes_text(&a.sizes)
    );
    let phi_ref = reference
        .phi_for(mu_r)
        .map_or("—".into(), |r| with_err(r.phi, r.error, 3));
    match reference.fit_for(mu_r) {
        Some(r) => {
            let _ = writeln!(
                md,
                "| | | | {mu_r} | paper | {phi_ref} | {} | {} | {} | {} | {} | {} | |",
                reference_cell(r.p0, r.p0_err, 4),
                reference_cell(r.phi_0, r.phi_0_err, 3),
                reference_cell(r.lambda, r.lambda_err, 3),
                reference_cell(r.phi_max, r.phi_max_err, 4),
                reference_cell(r.alpha, r.alpha_err, 2),
                reference_cell(r.p1, r.p1_err, 3),
            );
        }
        None => {
            let _ = writeln!(
                md,
                "| | | | {mu_r} | paper | {phi_ref} | no reference fit for this mu_R/a | | | | | | |"
            );
        }
    }
}

/// The list of the runs: directory, samples, sizes, seed.
fn write_runs(md: &mut String, analyses: &[(String, Analysis)]) {
    let _ = writeln!(md, "\nRuns:\n");
    for (label, a) in analyses {
        let _ = writeln!(
            md,
            "- {label}: `{}` ({} sample(s), N = {}, seed {})",
            a.dir.display(),
            a.samples,
            sizes_text(&a.sizes),
            a.config.sample.seed
        );
    }
}

/// The Eq. 1 (regime II) fits of the same curves.
fn write_eq1_table(md: &mut String, analyses: &[(String, Analysis)]) {
    let _ = writeln!(md, "\nEq. 1 (regime II) on the same curves:\n");
    let _ = writeln!(md, "| run | window | P0* | lambda | points |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for (label, a) in analyses {
        match &a.fits.eq1 {
            Ok(f) => {
                let _ = writeln!(
                    md,
                    "| {label} | {:.4} - {:.4} | {} | {} | {} |",
                    f.pressure_range[0],
                    f.pressure_range[1],
                    with_err(f.p0, f.p0_err, 4),
                    with_err(f.lambda, f.lambda_err, 3),
                    f.points
                );
            }
            Err(e) => {
                let _ = writeln!(
                    md,
                    "| {label} | not fitted: {} | | | |",
                    e.replace('|', "/")
                );
            }
        }
    }
}
