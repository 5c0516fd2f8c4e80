//! The `fractal` command: the scattering intensity `I(k)` and the fractal dimension `d_F` of saved
//! packings (docs/MODEL.md section 8, "Scattering"), most usefully of the aggregates themselves
//! (`aggregated.json`, before any pressure) of several samples, as the regimes of the aggregation are
//! compared on them. Each file's spectrum and fit are those of `cohpack analyze` (the same
//! [`AnalyzeOptions`] and [`fractal_fit`]); the mean of `d_F` over the files that have a fractal range
//! comes with its standard error over the files (the scatter between samples), beside each file's own
//! fit error.
//!
//! Writes `OUT.csv` (columns [`FRACTAL_COLUMNS`], one row per file), `OUT-spectra.csv` (`file, k,
//! intensity, intensity_err, modes` per shell) and `OUT.svg/.png` (`I(k)` of every file in log-log, the
//! fitted power laws dashed).

use crate::analysis::ensemble::spread;
use crate::analysis::scattering::{scattering_spectrum, Scatterers, Spectrum};
use crate::commands::analyze::{fractal_fit, spectrum_curves, AnalyzeOptions, FractalFit};
use crate::commands::ArgHelp;
use crate::io::figures::Plot;
use crate::io::snapshot;
use crate::io::table::write_csv;
use anyhow::Context;
use std::path::{Path, PathBuf};

/// The fractal dimension of saved packings (aggregated.json or states/state-NNN.json), each and on
/// average: writes OUT.csv, OUT-spectra.csv and OUT.svg/.png.
#[derive(clap::Args)]
#[command(arg_help("out", "Output stem: OUT.csv, OUT-spectra.csv, OUT.svg and OUT.png"))]
pub struct FractalArgs {
    /// Snapshots (`.json`, as `cohpack run` writes them), or run directories (their
    /// `aggregated.json`).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub output: crate::commands::Output,
}

/// Columns of `OUT.csv`.
pub const FRACTAL_COLUMNS: [&str; 10] = [
    "file",
    "n",
    "solid_fraction",
    "d_f",
    "d_f_err",
    "d_f_k_lo",
    "d_f_k_hi",
    "d_f_shells",
    "xi",
    "xi_err",
];

/// One file's spectrum and fit.
#[derive(Clone, Debug)]
pub struct FileFractal {
    pub file: PathBuf,
    pub n: usize,
    pub solid_fraction: f64,
    pub spectrum: Spectrum,
    /// `None` where the spectrum has no fractal range (module docs of `analyze`).
    pub fit: Option<FractalFit>,
}

/// The mean of `d_F` over the files with a fractal range, its standard error over them (NaN for
/// fewer than two) and their number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanFractal {
    pub d_f: f64,
    pub d_f_err: f64,
    pub files: usize,
}

/// `cohpack fractal`: each file's `d_F`, then the mean.
pub fn execute(args: FractalArgs) -> anyhow::Result<()> {
    let out = &args.output.out;
    let (files, mean) = fractal(&args.files, out)
        .with_context(|| format!("fractal dimensions into {}", out.display()))?;
    for f in &files {
        match &f.fit {
            Some(fit) => println!(
                "{}: N = {}, Phi = {:.4}, d_F = {:.3} ± {:.3} (k a in {:.3} - {:.3}, {} shells)",
                f.file.display(),
                f.n,
                f.solid_fraction,
                fit.power_law.fractal_dimension,
                fit.power_law.fractal_dimension_err,
                fit.power_law.k_lo,
                fit.power_law.k_hi,
                fit.power_law.shells
            ),
            None => println!(
                "{}: N = {}, Phi = {:.4}, no fractal range",
                f.file.display(),
                f.n,
                f.solid_fraction
            ),
        }
    }
    println!(
        "mean d_F over {} of {} files: {:.3} ± {:.3} (standard error over the files); {}.csv",
        mean.files,
        files.len(),
        mean.d_f,
        mean.d_f_err,
        out.display()
    );
    Ok(())
}

/// The snapshot a path names: the file itself, or a run directory's `aggregated.json`.
fn snapshot_path(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join("aggregated.json")
    } else {
        path.to_path_buf()
    }
}

/// Each file's spectrum and `d_F`, and their mean; writes the tables and the figure of `out` (module
/// docs).
pub fn fractal(paths: &[PathBuf], out: &Path) -> anyhow::Result<(Vec<FileFractal>, MeanFractal)> {
    let options = AnalyzeOptions::default();
    let mut files = Vec::new();
    for path in paths {
        let file = snapshot_path(path);
        let packing = snapshot::load(&file).with_context(|| format!("read {}", file.display()))?;
        let scatterers = Scatterers::from_packing(&packing)
            .with_context(|| format!("{}: the disks", file.display()))?;
        let spectrum = scattering_spectrum(&scatterers, &options.scattering)
            .with_context(|| format!("{}: the scattering intensity", file.display()))?;
        let fit = fractal_fit(&spectrum, &options.fractal);
        files.push(FileFractal {
            file,
            n: packing.len(),
            solid_fraction: packing.solid_fraction(),
            spectrum,
            fit,
        });
    }
    let mean = mean_fractal(&files);
    write_tables(&files, out)?;
    figure(&files, out)?;
    Ok((files, mean))
}

/// The mean `d_F` of the files with a fit and its standard error over them.
pub fn mean_fractal(files: &[FileFractal]) -> MeanFractal {
    let d: Vec<f64> = files
        .iter()
        .filter_map(|f| f.fit.map(|fit| fit.power_law.fractal_dimension))
        .collect();
    let s = spread(&d);
    MeanFractal {
        d_f: s.mean,
        d_f_err: s.err,
        files: s.count,
    }
}

fn write_tables(files: &[FileFractal], out: &Path) -> anyhow::Result<()> {
    let stem = out.display().to_string();
    let rows: Vec<Vec<String>> = files
        .iter()
        .map(|f| {
            let mut row = vec![
                f.file.display().to_string(),
                f.n.to_string(),
                format!("{:.6}", f.solid_fraction),
            ];
            match &f.fit {
                Some(fit) => {
                    let pl = &fit.power_law;
                    row.extend([
                        format!("{:.5}", pl.fractal_dimension),
                        format!("{:.5}", pl.fractal_dimension_err),
                        format!("{:.5}", pl.k_lo),
                        format!("{:.5}", pl.k_hi),
                        pl.shells.to_string(),
                    ]);
                    match &fit.blob {
                        Some(b) => row.extend([format!("{:.4}", b.xi), format!("{:.4}", b.xi_err)]),
                        None => row.extend(["NaN".to_string(), "NaN".to_string()]),
                    }
                }
                None => row.extend(std::iter::repeat_n("NaN".to_string(), 7)),
            }
            row
        })
        .collect();
    write_csv(
        &PathBuf::from(format!("{stem}.csv")),
        &FRACTAL_COLUMNS,
        &rows,
    )?;
    let shells: Vec<Vec<String>> = files
        .iter()
        .flat_map(|f| {
            f.spectrum.shells.iter().map(move |s| {
                vec![
                    f.file.display().to_string(),
                    format!("{:.6}", s.k),
                    format!("{:.6e}", s.intensity),
                    format!("{:.6e}", s.intensity_err),
                    s.modes.to_string(),
                ]
            })
        })
        .collect();
    write_csv(
        &PathBuf::from(format!("{stem}-spectra.csv")),
        &["file", "k", "intensity", "intensity_err", "modes"],
        &shells,
    )?;
    Ok(())
}

fn figure(files: &[FileFractal], out: &Path) -> anyhow::Result<()> {
    let mut curves = Vec::new();
    for (c, f) in files.iter().enumerate() {
        let name = f
            .file
            .parent()
            .and_then(|p| p.file_name())
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| f.file.display().to_string());
        curves.extend(spectrum_curves(
            &format!("{name}: Phi = {:.3}", f.solid_fraction),
            &f.spectrum,
            f.fit.as_ref(),
            c % 7,
        ));
    }
    Plot {
        title: "Scattering intensity of the saved packings",
        x_label: "k a (log scale)",
        y_label: "I(k) / a^2 (log scale)",
        log_x: true,
        log_y: true,
        curves: &curves,
    }
    .save(out)?;
    Ok(())
}
