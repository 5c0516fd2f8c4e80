//! The `analyze` command: the analysis of a finished run or ensemble (docs/MODEL.md section 8): per state the
//! structure ([`crate::analysis::structure`]) and the scattering intensity with its fractal dimension and
//! blob size ([`crate::analysis::scattering`]), the fits of the consolidation curve by Eqs. 1 and 3
//! ([`crate::analysis::fit`]), and the figures ([`crate::io::figures`]). Everything is written into
//! `RUN_DIR/analysis/`:
//! - `structure.csv`: per state `index, stage, p_star, solid_fraction, z, z_nonrattler, rattlers,
//!   rattler_fraction, mean_normal_force, tensile_fraction, vanishing_fraction, d_f, d_f_err, xi, xi_err,
//!   d_f_k_lo, d_f_k_hi, d_f_shells` (`z` counts every contact and disk, `z_nonrattler` the force-bearing
//!   contacts of the backbone, see [`crate::analysis::structure`]);
//! - `scattering.csv`: `index, p_star, k, intensity, intensity_err, modes` per shell and state;
//! - `consolidation.csv`: the curve that is fitted (`p_star, solid_fraction, solid_fraction_err,
//!   solid_fraction_std, samples`);
//! - `fits.json`: objects `eq1` and `eq3` with `p0, phi_0, lambda` (and for Eq. 3 `phi_max, alpha, p1`),
//!   an `_err` beside each, the points and window used; a fit that cannot be made has every value `null`
//!   and an `error` saying why;
//! - `consolidation.{svg,png}`, `scattering.{svg,png}`, `forces-<P*>.{svg,png}` (P* with 4 decimals).
//!
//! # The d_F fit range
//! From each state's spectrum (shells of `|k|` up to `k_max = 4 pi / a`): the upper end is
//! `k_hi = 2 pi / (3 a)` (`FractalRange::smallest_scale = 3`): above it the spectrum shows the disks
//! themselves (form factor, contact peak near `2 pi / a`). The lower end `k_lo` is the shell where
//! `I(k)` is largest among those below `k_hi`: the end of the low-`k` plateau (or peak) at `2 pi / xi`,
//! below which `I` is flat. The power law is fitted to the shells strictly above `k_lo` up to `k_hi`
//! ([`crate::analysis::scattering::fit_fractal_dimension`], error from the residuals) and `xi` from the
//! plateau made of the shells at or below `k_lo`
//! ([`crate::analysis::scattering::blob_size`]). There is **no fractal range**, and `d_F`, its error and
//! `xi` are reported as NaN, when the fitting range holds fewer than `min_shells = 4` shells or spans less
//! than a factor `min_span = 2` in `k`, or when the fitted `d_F` is not in `(0, 2)`: the dense states,
//! whose intensity rises with `k` up to the grain scale, and small cells, whose lattice has too few
//! shells below `2 pi / (3 a)`.
//!
//! # Ensembles
//! For an ensemble directory (`sample-K/` subdirectories), every sample is analysed into its own
//! `sample-K/analysis/`; the ensemble's `analysis/structure.csv` holds the averages at equal `(stage, P*)`
//! of the per-sample quantities ([`crate::analysis::ensemble::average_at_equal_pressure`]) with an `_err` column
//! (standard error) beside each and the number of samples; `scattering.csv` gathers the samples' spectra
//! with a `sample` column first; the consolidation curve fitted is the average one (mean `Phi`), and the
//! force and scattering figures are those of the first sample.
//!
//! # The fits
//! The curve is that of the loading states (assembly and consolidation, not unloading). `Phi_0` is the
//! assembled state's solid fraction (first state; its uncertainty the standard error over samples, zero
//! for one sample); Eq. 1 is fitted on `eq1_window` (regime II, by default `0.02 <= P* <= 0.2`), Eq. 3
//! on every loading state at or above Eq. 1's `P0*` ([`crate::analysis::fit::fit_consolidation`]).

use crate::analysis::ensemble::{average_at_equal_pressure, CurvePoint};
use crate::analysis::fit::{
    fit_eq1, fit_eq3, AssembledState, ConsolidationCurve, Eq1Fit, Eq3Fit, PressureWindow,
};
use crate::analysis::scattering::{
    blob_size, fit_fractal_dimension, scattering_spectrum, BlobSize, PowerLawFit, Scatterers,
    ScatteringError, ScatteringParams, Spectrum,
};
use crate::analysis::structure::{
    analyse_structure, interacting_pairs, vanishing_threshold, StructureError, StructureParams,
};
use crate::commands::{ArgHelp, Eq1Window, RunDir};
use crate::io::figures::{Curve, ForceNetwork, Plot, Style};
use crate::io::rundir::{is_ensemble, sample_dirs};
use crate::io::rundir::{load_state, RunError, RunRecord, StateRow};
use crate::io::snapshot::{write_atomic, SnapshotError};
use crate::io::table::write_csv;
use anyhow::Context;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::{json, Value};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Analyse a finished run or ensemble: structure, scattering, fits and figures into RUN_DIR/analysis/.
#[derive(clap::Args)]
#[command(
    arg_help(
        "run",
        "A run directory, or an ensemble directory (sample-K/ subdirectories)"
    ),
    arg_help("eq1_window", "Pressure window of the regime-II fit (Eq. 1): MIN,MAX")
)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    pub run: RunDir,
    #[command(flatten)]
    pub eq1_window: Eq1Window,
    /// Tables only, no figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// `cohpack analyze`: analyse the directory and print its summary line.
pub fn execute(args: AnalyzeArgs) -> anyhow::Result<()> {
    let options = args.eq1_window.analyze_options(!args.no_figures)?;
    let run = &args.run.run;
    let a = analyze(run, &options).with_context(|| format!("analyze {}", run.display()))?;
    print_analysis(&a);
    Ok(())
}

/// The line `cohpack analyze` prints for an analysis: samples, states, `Phi` after the first, the
/// Eq. 3 fit, where the tables are.
pub fn print_analysis(a: &Analysis) {
    // The same fits, with the same names, as the consolidation figure's legend.
    let eq1 = match &a.fits.eq1 {
        Ok(f) => format!("Eq. 1: lambda = {:.3} ± {:.3}", f.lambda, f.lambda_err),
        Err(e) => format!("Eq. 1 not fitted: {e}"),
    };
    let eq3 = match &a.fits.eq3 {
        Ok(f) => format!(
            "Eq. 3: lambda = {:.3} ± {:.3}, Phi_max = {:.4} ± {:.4}, alpha = {:.2} ± {:.2}, P1* = {:.3} ± {:.3}",
            f.lambda, f.lambda_err, f.phi_max, f.phi_max_err, f.alpha, f.alpha_err, f.p1, f.p1_err
        ),
        Err(e) => format!("Eq. 3 not fitted: {e}"),
    };
    let fit = format!("{eq1}; {eq3}");
    println!(
        "{}: {} sample(s), {} loading states, Phi after P* = {:.4}: {:.4}; {fit}; tables and figures in {}",
        a.dir.display(),
        a.samples,
        a.curve.p_star.len(),
        a.curve.p_star.first().copied().unwrap_or(f64::NAN),
        a.curve.solid_fraction.first().copied().unwrap_or(f64::NAN),
        a.dir.join("analysis").display()
    );
}

#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Snapshot(#[from] SnapshotError),
    #[error(transparent)]
    Plot(#[from] crate::io::plot::PlotError),
    #[error("state {index} of {dir}: {source}")]
    Structure {
        dir: String,
        index: usize,
        source: StructureError,
    },
    #[error("state {index} of {dir}: {source}")]
    Scattering {
        dir: String,
        index: usize,
        source: ScatteringError,
    },
    #[error("{path}: {message}")]
    Input { path: String, message: String },
}

/// How the fractal range of a spectrum is chosen (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FractalRange {
    /// `k_hi = 2 pi / (smallest_scale a)`.
    pub smallest_scale: f64,
    pub min_shells: usize,
    /// Smallest `k_hi / k_lo`.
    pub min_span: f64,
    /// `d_F` must exceed this many times its standard error (a significant decrease of `I`).
    pub significance: f64,
}

impl Default for FractalRange {
    fn default() -> Self {
        FractalRange {
            smallest_scale: 2.0,
            min_shells: 5,
            min_span: 2.0,
            significance: 2.0,
        }
    }
}

/// Options of the analysis.
#[derive(Clone, Debug)]
pub struct AnalyzeOptions {
    pub structure: StructureParams,
    pub scattering: ScatteringParams,
    pub fractal: FractalRange,
    /// Regime II, where Eq. 1 is fitted.
    pub eq1_window: PressureWindow,
    /// Draw the figures.
    pub figures: bool,
    /// How many states to draw in `scattering.png` (spread evenly over the loading states).
    pub scattering_curves: usize,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        AnalyzeOptions {
            structure: StructureParams::default(),
            scattering: ScatteringParams {
                bins_per_decade: 20.0,
                ..ScatteringParams::default()
            },
            fractal: FractalRange::default(),
            eq1_window: PressureWindow::new(0.02, 0.2),
            figures: true,
            scattering_curves: 5,
        }
    }
}

/// The fractal dimension and blob size of a spectrum, when it has a fractal range (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FractalFit {
    pub power_law: PowerLawFit,
    pub blob: Option<BlobSize>,
}

/// Fit `d_F` and `xi` over the range chosen from the spectrum; `None` where there is no fractal range.
pub fn fractal_fit(spectrum: &Spectrum, range: &FractalRange) -> Option<FractalFit> {
    let k_hi = 2.0 * PI / range.smallest_scale;
    let below: Vec<_> = spectrum
        .shells
        .iter()
        .filter(|s| s.k <= k_hi && s.intensity > 0.0)
        .collect();
    let peak = below
        .iter()
        .max_by(|a, b| a.intensity.total_cmp(&b.intensity))?;
    let k_lo = peak.k;
    let inside = below.iter().filter(|s| s.k > k_lo).count();
    if inside < range.min_shells || k_hi / k_lo < range.min_span {
        return None;
    }
    // Strictly above the peak: the lower bound sits just above its mean k.
    let power_law = fit_fractal_dimension(&spectrum.shells, k_lo * (1.0 + 1e-12), k_hi).ok()?;
    let d = power_law.fractal_dimension;
    // A connected aggregate in the plane has 1 <= d_F <= 2 (a line, the plane).
    if !(d > range.significance * power_law.fractal_dimension_err && d > 1.0 && d < 2.0) {
        return None;
    }
    let blob = blob_size(&spectrum.shells, k_lo, &power_law).ok();
    Some(FractalFit { power_law, blob })
}

/// The analysis of one state.
#[derive(Clone, Debug, Serialize)]
pub struct StateAnalysis {
    pub index: usize,
    pub stage: String,
    pub p_star: f64,
    pub solid_fraction: f64,
    pub z: f64,
    pub z_nonrattler: f64,
    pub rattlers: usize,
    pub rattler_fraction: f64,
    pub mean_normal_force: f64,
    pub tensile_fraction: f64,
    pub vanishing_fraction: f64,
    pub fractal: Option<FractalFit>,
    pub spectrum: Spectrum,
}

impl StateAnalysis {
    /// `(d_F, d_F err, xi, xi err, k_lo, k_hi, shells)`, NaN without a fractal range.
    fn fractal_columns(&self) -> [f64; 7] {
        match &self.fractal {
            Some(f) => {
                let (xi, xi_err) = f.blob.map_or((f64::NAN, f64::NAN), |b| (b.xi, b.xi_err));
                [
                    f.power_law.fractal_dimension,
                    f.power_law.fractal_dimension_err,
                    xi,
                    xi_err,
                    f.power_law.k_lo,
                    f.power_law.k_hi,
                    f.power_law.shells as f64,
                ]
            }
            None => [f64::NAN; 7],
        }
    }

    /// The averaged quantities of an ensemble, in the order of [`AVERAGED`].
    fn values(&self) -> Vec<f64> {
        let f = self.fractal_columns();
        vec![
            self.solid_fraction,
            self.z,
            self.z_nonrattler,
            self.rattlers as f64,
            self.rattler_fraction,
            self.mean_normal_force,
            self.tensile_fraction,
            self.vanishing_fraction,
            f[0],
            f[2],
        ]
    }
}

/// The quantities averaged over an ensemble's samples (ensemble `structure.csv`).
const AVERAGED: [&str; 10] = [
    "solid_fraction",
    "z",
    "z_nonrattler",
    "rattlers",
    "rattler_fraction",
    "mean_normal_force",
    "tensile_fraction",
    "vanishing_fraction",
    "d_f",
    "xi",
];

/// Columns of a run's `structure.csv`.
pub const STRUCTURE_COLUMNS: [&str; 18] = [
    "index",
    "stage",
    "p_star",
    "solid_fraction",
    "z",
    "z_nonrattler",
    "rattlers",
    "rattler_fraction",
    "mean_normal_force",
    "tensile_fraction",
    "vanishing_fraction",
    "d_f",
    "d_f_err",
    "xi",
    "xi_err",
    "d_f_k_lo",
    "d_f_k_hi",
    "d_f_shells",
];

/// Columns of `scattering.csv` (an ensemble's has `sample` first).
pub const SCATTERING_COLUMNS: [&str; 6] = [
    "index",
    "p_star",
    "k",
    "intensity",
    "intensity_err",
    "modes",
];

/// Columns of `consolidation.csv`.
pub const CONSOLIDATION_COLUMNS: [&str; 5] = [
    "p_star",
    "solid_fraction",
    "solid_fraction_err",
    "solid_fraction_std",
    "samples",
];

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.6e}")
    } else {
        "NaN".into()
    }
}

/// Analyse one state of a run.
pub fn analyse_state(
    dir: &Path,
    row: &StateRow,
    law: &crate::model::law::LawParams,
    options: &AnalyzeOptions,
) -> Result<StateAnalysis, AnalyzeError> {
    let packing = load_state(dir, row.index)?;
    let structure = analyse_structure(law, &packing, &options.structure).map_err(|source| {
        AnalyzeError::Structure {
            dir: dir.display().to_string(),
            index: row.index,
            source,
        }
    })?;
    let scatter_err = |source| AnalyzeError::Scattering {
        dir: dir.display().to_string(),
        index: row.index,
        source,
    };
    let sample = Scatterers::from_packing(&packing).map_err(scatter_err)?;
    let spectrum = scattering_spectrum(&sample, &options.scattering).map_err(scatter_err)?;
    let c = &structure.coordination;
    Ok(StateAnalysis {
        index: row.index,
        stage: row.stage.clone(),
        p_star: row.p_star,
        solid_fraction: structure.solid_fraction,
        z: c.coordination,
        z_nonrattler: c.coordination_without_rattlers,
        rattlers: c.rattlers,
        rattler_fraction: c.rattler_fraction,
        mean_normal_force: structure.forces.mean_normal_force,
        tensile_fraction: structure.forces.tensile_fraction,
        vanishing_fraction: structure.forces.vanishing_fraction,
        fractal: fractal_fit(&spectrum, &options.fractal),
        spectrum,
    })
}

/// The consolidation curve fitted: mean `Phi` (with its standard error and spread) per loading `P*`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FittedCurve {
    pub p_star: Vec<f64>,
    pub solid_fraction: Vec<f64>,
    pub solid_fraction_err: Vec<f64>,
    pub solid_fraction_std: Vec<f64>,
    pub samples: Vec<usize>,
}

impl FittedCurve {
    /// The average over the samples' loading states (stage other than `unloading`).
    pub fn from_rows(samples: &[Vec<StateRow>]) -> Self {
        let curves: Vec<Vec<CurvePoint>> = samples
            .iter()
            .map(|rows| {
                rows.iter()
                    .filter(|r| r.stage != "unloading")
                    .map(|r| CurvePoint {
                        stage: r.stage.clone(),
                        p_star: r.p_star,
                        values: vec![r.solid_fraction],
                    })
                    .collect()
            })
            .collect();
        let avg = average_at_equal_pressure(&curves);
        FittedCurve {
            p_star: avg.iter().map(|a| a.p_star).collect(),
            solid_fraction: avg.iter().map(|a| a.mean[0]).collect(),
            solid_fraction_err: avg.iter().map(|a| a.err[0]).collect(),
            solid_fraction_std: avg.iter().map(|a| a.std[0]).collect(),
            samples: avg.iter().map(|a| a.count[0]).collect(),
        }
    }

    fn write(&self, path: &Path) -> Result<(), SnapshotError> {
        let rows: Vec<Vec<String>> = (0..self.p_star.len())
            .map(|i| {
                vec![
                    format!("{:.6}", self.p_star[i]),
                    num(self.solid_fraction[i]),
                    num(self.solid_fraction_err[i]),
                    num(self.solid_fraction_std[i]),
                    self.samples[i].to_string(),
                ]
            })
            .collect();
        write_csv(path, &CONSOLIDATION_COLUMNS, &rows)
    }
}

/// The fits of a curve, each `Ok` or the reason it could not be made.
#[derive(Clone, Debug)]
pub struct Fits {
    pub assembled: AssembledState,
    pub eq1: Result<Eq1Fit, String>,
    pub eq3: Result<Eq3Fit, String>,
}

/// Fit Eqs. 1 and 3 to the curve (module docs).
pub fn fit_curve(curve: &FittedCurve, eq1_window: PressureWindow) -> Result<Fits, AnalyzeError> {
    let bad = |message: String| AnalyzeError::Input {
        path: "consolidation curve".into(),
        message,
    };
    if curve.p_star.is_empty() {
        return Err(bad("no loading state to fit".into()));
    }
    let err0 = curve.solid_fraction_err[0];
    let assembled = AssembledState {
        solid_fraction: curve.solid_fraction[0],
        solid_fraction_err: if err0.is_finite() { err0 } else { 0.0 },
    };
    let c = ConsolidationCurve::new(curve.p_star.clone(), curve.solid_fraction.clone())
        .map_err(|e| bad(e.to_string()))?;
    let eq1 = fit_eq1(&c, eq1_window, &assembled).map_err(|e| e.to_string());
    let eq3 = match &eq1 {
        Ok(f) => fit_eq3(&c, PressureWindow::above(f.p0), &assembled).map_err(|e| e.to_string()),
        Err(e) => Err(format!("needs Eq. 1's P0*, and Eq. 1 failed: {e}")),
    };
    Ok(Fits {
        assembled,
        eq1,
        eq3,
    })
}

const EQ1_KEYS: [&str; 3] = ["p0", "phi_0", "lambda"];
const EQ3_KEYS: [&str; 6] = ["p0", "phi_0", "lambda", "phi_max", "alpha", "p1"];

fn fit_object<T: Serialize>(fit: &Result<T, String>, keys: &[&str]) -> Value {
    match fit {
        Ok(f) => serde_json::to_value(f).expect("fit serialises"),
        Err(e) => {
            let mut m = serde_json::Map::new();
            for k in keys {
                m.insert(k.to_string(), Value::Null);
                m.insert(format!("{k}_err"), Value::Null);
            }
            m.insert("error".into(), Value::String(e.clone()));
            Value::Object(m)
        }
    }
}

impl Fits {
    /// The content of `fits.json`.
    pub fn to_json(&self, curve: &FittedCurve, eq1_window: PressureWindow) -> Value {
        json!({
            "eq1": fit_object(&self.eq1, &EQ1_KEYS),
            "eq3": fit_object(&self.eq3, &EQ3_KEYS),
            "assembled": self.assembled,
            "eq1_window": [eq1_window.min, if eq1_window.max.is_finite() { json!(eq1_window.max) } else { Value::Null }],
            "curve": curve,
        })
    }
}

/// What `analyze` found for a run or ensemble.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub dir: PathBuf,
    pub config: crate::io::config::Config,
    /// Number of samples.
    pub samples: usize,
    /// How many samples there are of each size, smallest `N` first: `(N, samples)`.
    pub sizes: Vec<(usize, usize)>,
    pub curve: FittedCurve,
    pub fits: Fits,
    /// The states of the first sample.
    pub states: Vec<StateAnalysis>,
}

/// Analyse a finished run or ensemble directory into `dir/analysis/` (module docs).
pub fn analyze(dir: &Path, options: &AnalyzeOptions) -> Result<Analysis, AnalyzeError> {
    if is_ensemble(dir) {
        analyze_ensemble(dir, options)
    } else {
        analyze_run(dir, options)
    }
}

fn out_dir(dir: &Path) -> Result<PathBuf, AnalyzeError> {
    let out = dir.join("analysis");
    std::fs::create_dir_all(&out).map_err(|source| RunError::Directory {
        path: out.display().to_string(),
        source,
    })?;
    Ok(out)
}

fn analyse_states(
    dir: &Path,
    record: &RunRecord,
    options: &AnalyzeOptions,
) -> Result<Vec<StateAnalysis>, AnalyzeError> {
    if record.rows.is_empty() {
        return Err(AnalyzeError::Input {
            path: dir.join("states.csv").display().to_string(),
            message: "the run has no equilibrium state yet".into(),
        });
    }
    let law = record.config.law.params();
    record
        .rows
        .par_iter()
        .map(|row| analyse_state(dir, row, &law, options))
        .collect()
}

fn scattering_rows(states: &[StateAnalysis], sample: Option<usize>) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    for s in states {
        for sh in &s.spectrum.shells {
            let mut row = Vec::with_capacity(7);
            if let Some(k) = sample {
                row.push(k.to_string());
            }
            row.extend([
                s.index.to_string(),
                format!("{:.6}", s.p_star),
                num(sh.k),
                num(sh.intensity),
                num(sh.intensity_err),
                sh.modes.to_string(),
            ]);
            rows.push(row);
        }
    }
    rows
}

fn write_fits(
    out: &Path,
    fits: &Fits,
    curve: &FittedCurve,
    options: &AnalyzeOptions,
) -> Result<(), SnapshotError> {
    let json = serde_json::to_vec_pretty(&fits.to_json(curve, options.eq1_window))
        .expect("fits serialise");
    write_atomic(&out.join("fits.json"), &json)
}

/// Analyse one run directory.
pub fn analyze_run(dir: &Path, options: &AnalyzeOptions) -> Result<Analysis, AnalyzeError> {
    let record = RunRecord::load(dir)?;
    let states = analyse_states(dir, &record, options)?;
    let out = out_dir(dir)?;
    let rows: Vec<Vec<String>> = states
        .iter()
        .map(|s| {
            let f = s.fractal_columns();
            let mut row = vec![
                s.index.to_string(),
                s.stage.clone(),
                format!("{:.6}", s.p_star),
                format!("{:.6}", s.solid_fraction),
                format!("{:.4}", s.z),
                format!("{:.4}", s.z_nonrattler),
                s.rattlers.to_string(),
                format!("{:.4}", s.rattler_fraction),
                num(s.mean_normal_force),
                format!("{:.4}", s.tensile_fraction),
                format!("{:.4}", s.vanishing_fraction),
            ];
            row.extend(f[..6].iter().map(|x| num(*x)));
            row.push(if f[6].is_finite() {
                (f[6] as usize).to_string()
            } else {
                "0".into()
            });
            row
        })
        .collect();
    write_csv(&out.join("structure.csv"), &STRUCTURE_COLUMNS, &rows)?;
    write_csv(
        &out.join("scattering.csv"),
        &SCATTERING_COLUMNS,
        &scattering_rows(&states, None),
    )?;
    let curve = FittedCurve::from_rows(std::slice::from_ref(&record.rows));
    curve.write(&out.join("consolidation.csv"))?;
    let fits = fit_curve(&curve, options.eq1_window)?;
    write_fits(&out, &fits, &curve, options)?;
    if options.figures {
        let label = format!(
            "N = {}, mu_R/a = {}",
            record.config.sample.n, record.config.law.mu_r
        );
        consolidation_figure(&out, &curve, &[], &fits, &label)?;
        scattering_figure(&out, &states, options, &label)?;
        force_figures(dir, &out, &record, options, &label)?;
    }
    Ok(Analysis {
        dir: dir.to_path_buf(),
        samples: 1,
        sizes: vec![(record.config.sample.n, 1)],
        config: record.config,
        curve,
        fits,
        states,
    })
}

/// Analyse an ensemble directory: each sample, then the averages.
pub fn analyze_ensemble(dir: &Path, options: &AnalyzeOptions) -> Result<Analysis, AnalyzeError> {
    let samples = sample_dirs(dir)?;
    let mut per_sample = Vec::new();
    for (k, sdir) in &samples {
        let a = analyze_run(sdir, options)?;
        let record = RunRecord::load(sdir)?;
        per_sample.push((*k, a, record));
    }
    let out = out_dir(dir)?;
    // Averages of the per-state quantities at equal (stage, P*).
    let curves: Vec<Vec<CurvePoint>> = per_sample
        .iter()
        .map(|(_, a, _)| {
            a.states
                .iter()
                .map(|s| CurvePoint {
                    stage: s.stage.clone(),
                    p_star: s.p_star,
                    values: s.values(),
                })
                .collect()
        })
        .collect();
    let averaged = average_at_equal_pressure(&curves);
    let mut header: Vec<String> = vec!["stage".into(), "p_star".into()];
    for q in AVERAGED {
        header.push(q.into());
        header.push(format!("{q}_err"));
    }
    header.push("samples".into());
    let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
    let rows: Vec<Vec<String>> = averaged
        .iter()
        .map(|a| {
            let mut row = vec![a.stage.clone(), format!("{:.6}", a.p_star)];
            for q in 0..AVERAGED.len() {
                row.push(num(a.mean[q]));
                row.push(num(a.err[q]));
            }
            row.push(a.count[0].to_string());
            row
        })
        .collect();
    write_csv(&out.join("structure.csv"), &header_refs, &rows)?;
    let mut scattering = Vec::new();
    for (k, a, _) in &per_sample {
        scattering.extend(scattering_rows(&a.states, Some(*k)));
    }
    let mut sc_header = vec!["sample"];
    sc_header.extend(SCATTERING_COLUMNS);
    write_csv(&out.join("scattering.csv"), &sc_header, &scattering)?;
    let rows: Vec<Vec<StateRow>> = per_sample.iter().map(|(_, _, r)| r.rows.clone()).collect();
    let curve = FittedCurve::from_rows(&rows);
    curve.write(&out.join("consolidation.csv"))?;
    let fits = fit_curve(&curve, options.eq1_window)?;
    write_fits(&out, &fits, &curve, options)?;
    let sizes = sample_sizes(per_sample.iter().map(|(_, _, r)| r.config.sample.n));
    let (_, first, first_record) = per_sample.swap_remove(0);
    if options.figures {
        let label = format!(
            "{} samples, N = {}, mu_R/a = {}",
            samples.len(),
            sizes_text(&sizes),
            first.config.law.mu_r
        );
        let singles: Vec<FittedCurve> = rows
            .iter()
            .map(|r| FittedCurve::from_rows(std::slice::from_ref(r)))
            .collect();
        consolidation_figure(&out, &curve, &singles, &fits, &label)?;
        let first_label = format!("sample {}: {label}", samples[0].0);
        scattering_figure(&out, &first.states, options, &first_label)?;
        force_figures(&samples[0].1, &out, &first_record, options, &first_label)?;
    }
    Ok(Analysis {
        dir: dir.to_path_buf(),
        samples: samples.len(),
        sizes,
        config: first.config,
        curve,
        fits,
        states: first.states,
    })
}

/// How many samples there are of each size, smallest `N` first.
fn sample_sizes(n: impl Iterator<Item = usize>) -> Vec<(usize, usize)> {
    let mut sizes: Vec<(usize, usize)> = Vec::new();
    for n in n {
        match sizes.iter_mut().find(|(m, _)| *m == n) {
            Some((_, count)) => *count += 1,
            None => sizes.push((n, 1)),
        }
    }
    sizes.sort();
    sizes
}

/// The sizes of an ensemble as text: `1400` for one size, `5 x 1400 + 4 x 5600` for several.
pub fn sizes_text(sizes: &[(usize, usize)]) -> String {
    match sizes {
        [(n, _)] => n.to_string(),
        _ => sizes
            .iter()
            .map(|(n, k)| format!("{k} x {n}"))
            .collect::<Vec<_>>()
            .join(" + "),
    }
}

/// `n` points from `lo` to `hi`, evenly spaced on a log scale.
fn log_range(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| (lo.ln() + (hi.ln() - lo.ln()) * i as f64 / (n - 1) as f64).exp())
        .collect()
}

/// `consolidation.{svg,png}`: `1/Phi` against `P*` (log scale), the samples, the mean with its standard
/// error, and the fitted Eqs. 1 and 3.
fn consolidation_figure(
    out: &Path,
    curve: &FittedCurve,
    singles: &[FittedCurve],
    fits: &Fits,
    label: &str,
) -> Result<(), AnalyzeError> {
    let mut curves = Vec::new();
    for (k, s) in singles.iter().enumerate() {
        curves.push(Curve {
            label: if k == 0 {
                "samples".into()
            } else {
                String::new()
            },
            points: s
                .p_star
                .iter()
                .zip(&s.solid_fraction)
                .map(|(p, f)| (*p, 1.0 / f))
                .collect(),
            errors: None,
            style: Style::Line,
            color: 8,
        });
    }
    // Error of 1/Phi: err(Phi) / Phi^2.
    curves.push(Curve {
        label: if singles.is_empty() {
            "simulation".into()
        } else {
            "mean (± standard error)".into()
        },
        points: curve
            .p_star
            .iter()
            .zip(&curve.solid_fraction)
            .map(|(p, f)| (*p, 1.0 / f))
            .collect(),
        errors: Some(
            curve
                .solid_fraction
                .iter()
                .zip(&curve.solid_fraction_err)
                .map(|(f, e)| e / (f * f))
                .collect(),
        ),
        style: Style::Markers,
        color: 0,
    });
    let (lo, hi) = (
        curve.p_star.iter().cloned().fold(f64::INFINITY, f64::min),
        curve.p_star.iter().cloned().fold(0.0, f64::max),
    );
    if let Ok(f) = &fits.eq1 {
        let [a, b] = f.pressure_range;
        curves.push(Curve {
            label: format!("Eq. 1: lambda = {:.3} ± {:.3}", f.lambda, f.lambda_err),
            points: log_range(a, b, 40)
                .into_iter()
                .map(|p| (p, f.intercept - f.lambda * p.ln()))
                .collect(),
            errors: None,
            style: Style::Dashed,
            color: 2,
        });
    }
    if let Ok(f) = &fits.eq3 {
        curves.push(Curve {
            label: format!(
                "Eq. 3: lambda = {:.3}, Phi_max = {:.4}, alpha = {:.2} ± {:.2}, P1* = {:.3} ± {:.3}",
                f.lambda, f.phi_max, f.alpha, f.alpha_err, f.p1, f.p1_err
            ),
            points: log_range(f.pressure_range[0].max(lo), hi, 80)
                .into_iter()
                .map(|p| (p, f.inverse_solid_fraction(p)))
                .collect(),
            errors: None,
            style: Style::Line,
            color: 1,
        });
    }
    let title = format!("Consolidation: {label}");
    Plot {
        title: &title,
        x_label: "P* = a P / F0 (log scale)",
        y_label: "1 / Phi",
        log_x: true,
        log_y: false,
        curves: &curves,
    }
    .save(&out.join("consolidation"))?;
    Ok(())
}

/// Up to `n` indices spread evenly over `0..len`.
fn spread(len: usize, n: usize) -> Vec<usize> {
    if len <= n {
        return (0..len).collect();
    }
    let mut v: Vec<usize> = (0..n)
        .map(|i| ((len - 1) as f64 * i as f64 / (n - 1).max(1) as f64).round() as usize)
        .collect();
    v.dedup();
    v
}

/// The curves of one `I(k)` in a scattering figure: the spectrum, labelled `label` and its `d_F` if
/// fitted, in colour `color`, and the fitted power law over its range, dashed.
pub(crate) fn spectrum_curves(
    label: &str,
    spectrum: &Spectrum,
    fit: Option<&FractalFit>,
    color: usize,
) -> Vec<Curve> {
    let d_f = match fit {
        Some(f) => format!(
            ", d_F = {:.2} ± {:.2}",
            f.power_law.fractal_dimension, f.power_law.fractal_dimension_err
        ),
        None => String::new(),
    };
    let mut curves = vec![Curve {
        label: format!("{label}{d_f}"),
        points: spectrum
            .shells
            .iter()
            .map(|sh| (sh.k, sh.intensity))
            .collect(),
        errors: None,
        style: Style::LineMarkers,
        color,
    }];
    if let Some(f) = fit {
        let pl = f.power_law;
        curves.push(Curve {
            label: String::new(),
            points: log_range(pl.k_lo, pl.k_hi, 10)
                .into_iter()
                .map(|k| (k, pl.intensity(k)))
                .collect(),
            errors: None,
            style: Style::Dashed,
            color: 7,
        });
    }
    curves
}

/// `scattering.{svg,png}`: `I(k)` in log-log for some loading states, with the fitted power laws.
fn scattering_figure(
    out: &Path,
    states: &[StateAnalysis],
    options: &AnalyzeOptions,
    label: &str,
) -> Result<(), AnalyzeError> {
    let loading: Vec<&StateAnalysis> = states.iter().filter(|s| s.stage != "unloading").collect();
    let mut curves = Vec::new();
    for (c, &i) in spread(loading.len(), options.scattering_curves)
        .iter()
        .enumerate()
    {
        let s = loading[i];
        curves.extend(spectrum_curves(
            &format!("P* = {:.4}, Phi = {:.3}", s.p_star, s.solid_fraction),
            &s.spectrum,
            s.fractal.as_ref(),
            c,
        ));
    }
    let title = format!("Scattering intensity: {label}");
    Plot {
        title: &title,
        x_label: "k a (log scale)",
        y_label: "I(k) / a^2 (log scale)",
        log_x: true,
        log_y: true,
        curves: &curves,
    }
    .save(&out.join("scattering"))?;
    Ok(())
}

/// `forces-<P*>.{svg,png}` for the first and the last loading state (and the middle one).
fn force_figures(
    dir: &Path,
    out: &Path,
    record: &RunRecord,
    options: &AnalyzeOptions,
    label: &str,
) -> Result<(), AnalyzeError> {
    let law = record.config.law.params();
    let loading: Vec<&StateRow> = record
        .rows
        .iter()
        .filter(|r| r.stage != "unloading")
        .collect();
    for i in spread(loading.len(), 3) {
        let row = loading[i];
        let packing = load_state(dir, row.index)?;
        let pairs = interacting_pairs(&law, &packing);
        let (pressure, _) = crate::analysis::structure::pair_pressure(&packing, &pairs);
        let title = format!(
            "Contact forces at P* = {:.4}, Phi = {:.3} ({label})",
            row.p_star,
            packing.solid_fraction()
        );
        ForceNetwork {
            title: &title,
            packing: &packing,
            pairs: &pairs,
            vanishing_threshold: vanishing_threshold(&options.structure, pressure),
        }
        .save(&out.join(format!("forces-{:.4}", row.p_star)))?;
    }
    Ok(())
}
