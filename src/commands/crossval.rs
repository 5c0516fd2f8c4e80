//! The `crossval` command: cross-validation of the two equilibrators. The same consolidation ramp
//! (docs/MODEL.md section 7.4) from the same assembled state, once with the dynamic ramp and once with the
//! static solver, each dynamic state re-checked with the static residual and the stability test.
//!
//! Layout of `DIR` (each a run directory of its own, resumable):
//! - `assembly/`: gas, aggregation and assembly at `protocol.assembly_pressure` (dynamics);
//! - `dynamic/`, `static/`: the consolidation ramp from that assembled state with each solver;
//! - `crossval.csv` (columns [`CROSSVAL_COLUMNS`]) and `crossval.svg` / `crossval.png`, Phi(P*) from both.
//!
//! With `--against RUN` the dynamic side is a run made already (`cohpack run`): the static solver runs the
//! same consolidation states (the run's own `P*`) from the run's assembled state into `DIR/static`, and
//! `DIR/crossval.csv` compares them. An ensemble directory is compared sample by sample
//! (`DIR/sample-K/`, each laid out as above), and `DIR/crossval-ensemble.csv` (columns
//! [`ENSEMBLE_COLUMNS`]) with its figure gives the mean of each quantity over the samples at each `P*`,
//! with its standard error ([`crate::analysis::ensemble`]): a difference between the solvers that the
//! samples share is a bias, one that changes sign between them is the path's scatter.

use crate::analysis::ensemble::{
    average_at_equal_pressure, spread, AveragedPoint, CurvePoint, Spread,
};
use crate::commands::run::{run_plan, run_sample, RunOptions, SampleSummary};
use crate::commands::{run_options, ArgHelp, ConfigSource, Output, Quiet, Resume};
use crate::io::config::{Config, Solver};
use crate::io::plot::{Chart, Series};
use crate::io::rundir::{is_ensemble, load_state, sample_dirs, RunError, RunRecord, StateRow};
use crate::io::table::write_csv;
use crate::model::{Load, Packing};
use crate::protocol::{ramp, PlannedState, Stage};
use crate::statics::assemble::StaticProblem;
use crate::statics::newton::relative_residual;
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Cross-validate the equilibrators: assemble one sample (dynamics), run the consolidation ramp from
/// it with the dynamic and the static solver, re-check every dynamic state statically; writes
/// DIR/crossval.csv and DIR/crossval.svg/.png (and the three runs under DIR).
#[derive(clap::Args)]
#[command(
    arg_help("config", "A TOML config (none: the built-in quick scenario)"),
    arg_help("resume", "Continue an interrupted cross-validation in --out")
)]
pub struct CrossvalArgs {
    #[command(flatten)]
    pub output: Output,
    #[command(flatten)]
    pub config: ConfigSource,
    #[command(flatten)]
    pub resume: Resume,
    #[command(flatten)]
    pub quiet: Quiet,
    /// Compare with a dynamic run made already (a `cohpack run` directory, or an ensemble directory
    /// of sample-K/ runs): the static solver runs the run's consolidation states from its assembled
    /// state. The config is the run's own (--set overrides apply to it; no CONFIG then).
    #[arg(long, value_name = "RUN")]
    pub against: Option<PathBuf>,
}

/// `cohpack crossval`: run the comparison and print its largest difference and the wall times.
pub fn execute(args: CrossvalArgs) -> anyhow::Result<()> {
    let out = &args.output.out;
    let options = run_options(&args.resume, &args.quiet);
    let context = || format!("cross-validation into {}", out.display());
    let Some(run) = &args.against else {
        let config = args.config.load()?;
        let rows = crossval(&config, out, &options).with_context(context)?;
        print_comparison(&out.join("crossval.csv"), &rows);
        return Ok(());
    };
    if let Some(config) = &args.config.config {
        anyhow::bail!(
            "{}: with --against the config is the run's own ({}); give --set overrides only",
            config.display(),
            run.join("config.toml").display()
        );
    }
    let compared = crossval_against(run, out, &args.config.set, &options).with_context(context)?;
    for (dir, rows) in &compared.samples {
        print_comparison(&dir.join("crossval.csv"), rows);
    }
    for p in &compared.ensemble {
        println!(
            "P* = {:.4}: {} samples, Phi dynamic {:.4}, static {:.4}, static - dynamic {:+.4} ± {:.4}",
            p.p_star, p.count[0], p.mean[0], p.mean[1], p.mean[2], p.err[2]
        );
    }
    if !compared.ensemble.is_empty() {
        let deltas: Vec<f64> = compared
            .ensemble
            .iter()
            .filter(|p| p.stage == Stage::Consolidation.name())
            .map(|p| p.mean[2])
            .collect();
        println!("mean curves: {}", DeltaOverRamp::of(&deltas).sentence());
    }
    Ok(())
}

/// `Phi_static - Phi_dynamic` over the consolidation states of one ramp: its mean with the standard
/// error over the states (which are not independent: each state starts from the last), its standard
/// deviation, how many are positive and the largest in size. A bias of one solver is a mean beyond its
/// error; the path's scatter shows in the standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeltaOverRamp {
    pub spread: Spread,
    pub positive: usize,
    pub largest: f64,
}

impl DeltaOverRamp {
    pub fn of(deltas: &[f64]) -> Self {
        DeltaOverRamp {
            spread: spread(deltas),
            positive: deltas.iter().filter(|d| **d > 0.0).count(),
            largest: deltas.iter().fold(0.0, |m: f64, d| m.max(d.abs())),
        }
    }

    fn sentence(&self) -> String {
        let s = &self.spread;
        format!(
            "over the {} consolidation states Phi_static - Phi_dynamic = {:+.4} ± {:.4} (standard deviation {:.4}, {} positive, largest |.| {:.4})",
            s.count, s.mean, s.err, s.std, self.positive, self.largest
        )
    }
}

fn print_comparison(csv: &Path, rows: &[CrossRow]) {
    let consolidation = || {
        rows.iter()
            .filter(|r| r.dynamic.stage == Stage::Consolidation.name())
    };
    let deltas: Vec<f64> = consolidation().map(CrossRow::delta_phi).collect();
    let wall = |f: fn(&CrossRow) -> f64| consolidation().map(f).sum::<f64>();
    let (wd, ws) = (wall(|r| r.dynamic.wall_s), wall(|r| r.stat.wall_s));
    println!(
        "{}: {} states, {}; consolidation wall time dynamic {wd:.1} s, static {ws:.1} s (x{:.2})",
        csv.display(),
        rows.len(),
        DeltaOverRamp::of(&deltas).sentence(),
        wd / ws
    );
}

/// Columns of `crossval.csv`.
pub const CROSSVAL_COLUMNS: [&str; 13] = [
    "p_star",
    "phi_dynamic",
    "phi_static",
    "delta_phi",
    "z_dynamic",
    "z_static",
    "wall_s_dynamic",
    "wall_s_static",
    "static_residual_of_dynamic",
    "stability_dynamic",
    "stability_static",
    "lowest_eigenvalue_dynamic",
    "lowest_eigenvalue_static",
];

/// One pressure of the comparison.
#[derive(Clone, Debug)]
pub struct CrossRow {
    pub p_star: f64,
    pub dynamic: StateRow,
    pub stat: StateRow,
    /// Largest residual of the dynamic state, measured by the static problem, relative to `F1`.
    pub static_residual_of_dynamic: f64,
}

impl CrossRow {
    pub fn delta_phi(&self) -> f64 {
        self.stat.solid_fraction - self.dynamic.solid_fraction
    }

    fn cells(&self) -> Vec<String> {
        let verdict = |r: &StateRow| {
            r.stability
                .map(|s| s.verdict.name().to_string())
                .unwrap_or_default()
        };
        let lowest = |r: &StateRow| {
            r.stability
                .map(|s| format!("{:.6e}", s.lowest_eigenvalue))
                .unwrap_or_default()
        };
        vec![
            format!("{:.6}", self.p_star),
            format!("{:.6}", self.dynamic.solid_fraction),
            format!("{:.6}", self.stat.solid_fraction),
            format!("{:.6}", self.delta_phi()),
            format!("{:.4}", self.dynamic.z),
            format!("{:.4}", self.stat.z),
            format!("{:.3}", self.dynamic.wall_s),
            format!("{:.3}", self.stat.wall_s),
            format!("{:.3e}", self.static_residual_of_dynamic),
            verdict(&self.dynamic),
            verdict(&self.stat),
            lowest(&self.dynamic),
            lowest(&self.stat),
        ]
    }
}

/// The assembled state that both ramps start from: gas, aggregation and assembly at
/// `protocol.assembly_pressure` with the dynamics, run (or resumed) into `dir`. Returns the run's
/// summary and the assembled packing.
pub fn assembled_start(
    config: &Config,
    dir: &Path,
    options: &RunOptions,
) -> Result<(SampleSummary, Packing), RunError> {
    let mut assembly = config.clone();
    assembly.protocol.final_pressure = config.protocol.assembly_pressure;
    assembly.protocol.unload_to = None;
    assembly.equilibrium.solver = Solver::Dynamic;
    assembly.sample.samples = 1;
    let assembled = run_sample(&assembly, 0, dir, options)?;
    let start = load_state(dir, 0)?;
    Ok((assembled, start))
}

/// The consolidation ramp after the assembly state, up to `until` (`protocol.final_pressure` when
/// `None`).
pub fn consolidation_plan(config: &Config, until: Option<f64>) -> Vec<PlannedState> {
    let p = &config.protocol;
    ramp(
        p.assembly_pressure,
        until.unwrap_or(p.final_pressure),
        p.steps_per_decade,
    )
    .into_iter()
    .skip(1)
    .map(|pressure| PlannedState {
        stage: Stage::Consolidation,
        pressure,
    })
    .collect()
}

/// Run the cross-validation of `config` into `out` (see the module docs).
pub fn crossval(
    config: &Config,
    out: &Path,
    options: &RunOptions,
) -> Result<Vec<CrossRow>, RunError> {
    let (assembled, start) = assembled_start(config, &out.join("assembly"), options)?;
    let plan = consolidation_plan(config, None);
    let mut ramps = Vec::new();
    for solver in [Solver::Dynamic, Solver::Static] {
        let mut c = config.clone();
        c.equilibrium.solver = solver;
        c.sample.samples = 1;
        let name = match solver {
            Solver::Dynamic => "dynamic",
            _ => "static",
        };
        ramps.push(run_plan(
            &c,
            &start,
            plan.clone(),
            &out.join(name),
            options,
        )?);
    }
    compare(
        config,
        &Ramp {
            dir: &out.join("dynamic"),
            start: &start,
            assembled: &assembled.rows[0],
            rows: &ramps[0].rows,
        },
        &ramps[1].rows,
        out,
    )
}

/// The dynamic side of a comparison: its run directory, its assembled state (packing and row) and
/// its consolidation rows, in the order of the plan.
struct Ramp<'a> {
    dir: &'a Path,
    start: &'a Packing,
    assembled: &'a StateRow,
    rows: &'a [StateRow],
}

/// Pair the dynamic ramp with the static one state by state (the assembled state first, the same for
/// both), re-check every dynamic state with the static residual, and write `out/crossval.csv` and the
/// figure.
fn compare(
    config: &Config,
    dynamic: &Ramp,
    stat: &[StateRow],
    out: &Path,
) -> Result<Vec<CrossRow>, RunError> {
    let law = config.law.params();
    let mut rows = Vec::new();
    for (k, (d, s)) in std::iter::once((dynamic.assembled, dynamic.assembled))
        .chain(dynamic.rows.iter().zip(stat))
        .enumerate()
    {
        let packing = if k == 0 {
            dynamic.start.clone()
        } else {
            load_state(dynamic.dir, d.index)?
        };
        let problem =
            StaticProblem::new(law, Load::Isotropic { pressure: d.p_star }, &packing, 0.0);
        rows.push(CrossRow {
            p_star: d.p_star,
            dynamic: d.clone(),
            stat: s.clone(),
            static_residual_of_dynamic: relative_residual(&problem, &vec![0.0; problem.dofs()]),
        });
    }
    let cells: Vec<Vec<String>> = rows.iter().map(CrossRow::cells).collect();
    write_csv(&out.join("crossval.csv"), &CROSSVAL_COLUMNS, &cells)?;
    let series = [
        Series {
            label: "dynamic ramp".into(),
            points: rows
                .iter()
                .map(|r| (r.p_star, r.dynamic.solid_fraction))
                .collect(),
        },
        Series {
            label: "static solver".into(),
            points: rows
                .iter()
                .map(|r| (r.p_star, r.stat.solid_fraction))
                .collect(),
        },
    ];
    Chart {
        title: "Consolidation from one assembled state: dynamic against static",
        x_label: "P* = a P / F0 (log scale)",
        y_label: "solid fraction Phi",
        series: &series,
    }
    .save(&out.join("crossval"))?;
    Ok(rows)
}

/// Columns of `crossval-ensemble.csv`: at each `P*`, the number of samples, then the mean over them
/// and its standard error of Phi (dynamic, static), of their difference and of z (dynamic, static).
pub const ENSEMBLE_COLUMNS: [&str; 12] = [
    "p_star",
    "samples",
    "phi_dynamic",
    "phi_dynamic_error",
    "phi_static",
    "phi_static_error",
    "delta_phi",
    "delta_phi_error",
    "z_dynamic",
    "z_dynamic_error",
    "z_static",
    "z_static_error",
];

/// What `crossval --against` compared: each run's rows (with the directory they were written to) and,
/// for an ensemble, the averages at each `P*` (quantities: Phi dynamic, Phi static, their difference,
/// z dynamic, z static; empty for a single run).
#[derive(Clone, Debug)]
pub struct Compared {
    pub samples: Vec<(PathBuf, Vec<CrossRow>)>,
    pub ensemble: Vec<AveragedPoint>,
}

/// Cross-validate the dynamic run (or ensemble) `run` with the static solver into `out` (module docs);
/// `set` overrides keys of the run's config for the static side.
pub fn crossval_against(
    run: &Path,
    out: &Path,
    set: &[String],
    options: &RunOptions,
) -> Result<Compared, RunError> {
    if !is_ensemble(run) {
        let rows = against_one(run, out, set, options)?;
        return Ok(Compared {
            samples: vec![(out.to_path_buf(), rows)],
            ensemble: Vec::new(),
        });
    }
    let mut samples = Vec::new();
    for (k, dir) in sample_dirs(run)? {
        let sample_out = out.join(format!("sample-{k}"));
        let rows = against_one(&dir, &sample_out, set, options)?;
        samples.push((sample_out, rows));
    }
    let curves: Vec<Vec<CurvePoint>> = samples
        .iter()
        .map(|(_, rows)| {
            rows.iter()
                .map(|r| CurvePoint {
                    stage: r.dynamic.stage.clone(),
                    p_star: r.p_star,
                    values: vec![
                        r.dynamic.solid_fraction,
                        r.stat.solid_fraction,
                        r.delta_phi(),
                        r.dynamic.z,
                        r.stat.z,
                    ],
                })
                .collect()
        })
        .collect();
    let ensemble = average_at_equal_pressure(&curves);
    let cells: Vec<Vec<String>> = ensemble
        .iter()
        .map(|p| {
            let mut cells = vec![format!("{:.6}", p.p_star), p.count[0].to_string()];
            for q in 0..5 {
                cells.push(format!("{:.6}", p.mean[q]));
                cells.push(format!("{:.6}", p.err[q]));
            }
            cells
        })
        .collect();
    write_csv(
        &out.join("crossval-ensemble.csv"),
        &ENSEMBLE_COLUMNS,
        &cells,
    )?;
    let mean_curve = |q: usize, label: &str| Series {
        label: label.into(),
        points: ensemble.iter().map(|p| (p.p_star, p.mean[q])).collect(),
    };
    Chart {
        title: "Consolidation, mean over the samples: dynamic against static",
        x_label: "P* = a P / F0 (log scale)",
        y_label: "mean solid fraction Phi",
        series: &[
            mean_curve(0, "dynamic ramp"),
            mean_curve(1, "static solver"),
        ],
    }
    .save(&out.join("crossval-ensemble"))?;
    Ok(Compared { samples, ensemble })
}

/// One run against the static solver: its assembled state and its consolidation states.
fn against_one(
    run: &Path,
    out: &Path,
    set: &[String],
    options: &RunOptions,
) -> Result<Vec<CrossRow>, RunError> {
    let record = RunRecord::load(run)?;
    let bad = |message: String| RunError::Input {
        path: run.display().to_string(),
        message,
    };
    if record.config.equilibrium.solver != Solver::Dynamic {
        return Err(bad(format!(
            "the run's equilibrium.solver is `{}`: --against compares a dynamic run with the static solver",
            format!("{:?}", record.config.equilibrium.solver).to_lowercase()
        )));
    }
    let assembled = match record.rows.first() {
        Some(row) if row.stage == Stage::Assembly.name() => row.clone(),
        _ => {
            return Err(bad(
                "the run has no assembled state yet (its first state is the assembly)".into(),
            ))
        }
    };
    let consolidation: Vec<StateRow> = record
        .rows
        .iter()
        .filter(|r| r.stage == Stage::Consolidation.name())
        .cloned()
        .collect();
    let plan = consolidation
        .iter()
        .map(|r| PlannedState {
            stage: Stage::Consolidation,
            pressure: r.p_star,
        })
        .collect();
    let mut config = if set.is_empty() {
        record.config.clone()
    } else {
        Config::from_file(&run.join("config.toml"), set)?
    };
    config.equilibrium.solver = Solver::Static;
    config.sample.samples = 1;
    let start = load_state(run, assembled.index)?;
    let stat = run_plan(&config, &start, plan, &out.join("static"), options)?;
    compare(
        &config,
        &Ramp {
            dir: run,
            start: &start,
            assembled: &assembled,
            rows: &consolidation,
        },
        &stat.rows,
        out,
    )
}
