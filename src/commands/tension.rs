//! The `tension` command: tensile strength of the states of a consolidation run (docs/MODEL.md sections
//! 7.5, 7.6 and 8; the paper's Fig. 5); and `tension-figure`, the figure of several of its outputs
//! together ([`tension_figure`]), or of ensembles of them, each drawn as its mean and standard error
//! at each `P_c*` ([`mean_tension`], the averages of [`crate::analysis::ensemble`]).
//!
//! For each chosen state (consolidated at `P_c*`):
//! 1. unload it to a small pressure `P_u*` (default: the run's assembly pressure) with the run's
//!    steps per decade ([`crate::protocol::tensile_test::unload`]; the static equilibrator by default);
//! 2. on the unloaded state: the Rumpf estimate ([`rumpf_estimate`]), the limit load of the frozen
//!    network ([`limit_load`] with [`LimitLoad::IsotropicTension`]), the stepwise test with the dynamic
//!    equilibrator ([`GuardedDynamic`]) and with the static one (stability required), and the smooth
//!    stretch ([`crate::protocol::tensile_test`]);
//! 3. write `DIR/tension.csv` ([`TENSION_COLUMNS`]; tensions as positive `P_T*`, an empty cell where a
//!    method was switched off or failed), per state `DIR/state-NNN-unloaded.json`,
//!    `DIR/state-NNN-stepwise.csv` (every tension step of both equilibrators) and
//!    `DIR/state-NNN-smooth.csv` (the stress-strain curve), and the figure `DIR/tension.svg/.png`
//!    (strengths against `P_c*`, log x). The CSV is rewritten after every state.
//!
//! `solid_fraction` and `z` are those of the unloaded state (the state tested); `z` counts the closed
//! contacts over all disks, rattlers included, as the Rumpf estimate does.

use crate::analysis::ensemble::{average_at_equal_pressure, AveragedPoint, CurvePoint};
use crate::commands::{ArgHelp, Labels, Output, Quiet, RunDirs};
use crate::dynamics::{DynamicEquilibrator, DynamicsParams};
use crate::equilibrium::{Equilibrator, Silent};
use crate::io::config::{Config, ConfigError, Solver};
use crate::io::rundir::{load_state, RunError, RunRecord, StateRow};
use crate::io::snapshot;
use crate::io::table::write_csv;
use crate::model::{LawParams, Packing};
use crate::protocol::tensile_test::{
    smooth_tension, stepwise_tension, unload, GuardedDynamic, SmoothParams, SmoothResult,
    StabilityCheckFn, StepwiseParams, StepwiseResult, TensionStep,
};
use crate::statics::equilibrator::{summary, StabilityCheck, StaticEquilibrator};
use crate::statics::limit::{limit_load, rumpf_estimate, LimitLoad};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Tensile strength of the states of consolidation runs: unload each chosen state to a small P*,
/// then the stepwise tension test (dynamic and static equilibrators), the smooth stretch, the limit
/// load of the frozen network (LP) and the Rumpf estimate; writes DIR/tension.csv (one run; with
/// several, DIR/<run>/tension.csv each) and the figure DIR/tension.svg/.png.
#[derive(clap::Args)]
pub struct TensionArgs {
    #[command(flatten)]
    pub runs: RunDirs,
    #[command(flatten)]
    pub output: Output,
    /// State indices, comma-separated (default: the assembly state and one per decade).
    #[arg(long, value_delimiter = ',')]
    pub states: Option<Vec<usize>>,
    /// Unload each state to this P* first (default: the run's assembly pressure).
    #[arg(long)]
    pub unload_to: Option<f64>,
    /// Equilibrator of the unloading ramp: static or dynamic.
    #[arg(long, default_value = "static")]
    pub unload_solver: String,
    /// Skip the stepwise test with the dynamic equilibrator (the slowest).
    #[arg(long)]
    pub no_stepwise_dynamic: bool,
    /// Skip the stepwise test with the static equilibrator.
    #[arg(long)]
    pub no_stepwise_static: bool,
    /// Skip the smooth stretch.
    #[arg(long)]
    pub no_smooth: bool,
    /// Skip the limit-load LP.
    #[arg(long)]
    pub no_lp: bool,
    /// Simulated time (T0) the dynamic equilibrator spends at most on one tension step.
    #[arg(long, default_value_t = 200.0)]
    pub dynamic_budget: f64,
    /// Relaxation time (T0) the static equilibrator spends at most on one tension step.
    #[arg(long, default_value_t = 100.0)]
    pub static_budget: f64,
    /// First tension of the stepwise sequence, as a fraction of the Rumpf estimate.
    #[arg(long, default_value_t = 0.005)]
    pub first_fraction: f64,
    /// Ratio of two successive tensions of the stepwise sequence.
    #[arg(long, default_value_t = 1.778_279_410_038_922_8)]
    pub growth: f64,
    /// Relative precision of the bisection (t_lost - t_sustained <= precision t_lost).
    #[arg(long, default_value_t = 0.01)]
    pub precision: f64,
    /// Runaway threshold: linear cell strain from the unloaded state.
    #[arg(long, default_value_t = 0.05)]
    pub max_strain: f64,
    /// Strain rate of the smooth stretch (1/T0).
    #[arg(long, default_value_t = 1e-4)]
    pub rate: f64,
    #[command(flatten)]
    pub quiet: Quiet,
}

impl TensionArgs {
    /// The options of [`tension_command`], refused with the flag named where a value is out of range.
    pub fn options(&self) -> anyhow::Result<TensionOptions> {
        let unload_solver = match self.unload_solver.as_str() {
            "static" => Solver::Static,
            "dynamic" => Solver::Dynamic,
            other => {
                anyhow::bail!("--unload-solver: expected static or dynamic, got `{other}`")
            }
        };
        let positive = [
            ("--dynamic-budget", self.dynamic_budget),
            ("--static-budget", self.static_budget),
            ("--first-fraction", self.first_fraction),
            ("--precision", self.precision),
            ("--max-strain", self.max_strain),
            ("--rate", self.rate),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                anyhow::bail!("{name}: expected a finite number > 0, got {value}");
            }
        }
        let growth = self.growth;
        if !(growth.is_finite() && growth > 1.0) {
            anyhow::bail!("--growth: expected a finite number > 1, got {growth}");
        }
        let defaults = TensionOptions::default();
        Ok(TensionOptions {
            states: self.states.clone(),
            unload_to: self.unload_to,
            unload_solver,
            stepwise_dynamic: !self.no_stepwise_dynamic,
            stepwise_static: !self.no_stepwise_static,
            smooth: !self.no_smooth,
            lp: !self.no_lp,
            first_fraction: self.first_fraction,
            stepwise: StepwiseParams {
                growth,
                precision: self.precision,
                max_strain: self.max_strain,
                ..defaults.stepwise
            },
            dynamic_budget: self.dynamic_budget,
            static_budget: self.static_budget,
            smooth_params: SmoothParams {
                rate: self.rate,
                ..defaults.smooth_params
            },
            progress: !self.quiet.quiet,
        })
    }
}

/// `cohpack tension`: run the tests and print a line per state tested.
pub fn execute(args: TensionArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let out = &args.output.out;
    for (csv, rows) in tension_command(&args.runs.runs, out, &options)
        .with_context(|| format!("tension tests into {}", out.display()))?
    {
        println!("{}: {} states", csv.display(), rows.len());
        for r in rows {
            let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.5}"));
            println!(
                "  state {:>3} P_c* = {:.4}: Phi = {:.4}, z = {:.3}, P_T* stepwise dynamic {}, static {}, smooth {} (strain {}), LP {}, Rumpf {:.4}",
                r.index,
                r.p_c,
                r.solid_fraction,
                r.z,
                f(r.pt_stepwise_dynamic),
                f(r.pt_stepwise_static),
                f(r.pt_smooth),
                r.peak_strain.map_or("-".to_string(), |x| format!("{x:.2e}")),
                f(r.pt_lp),
                r.rumpf
            );
        }
    }
    Ok(())
}

/// Draw the tension figure of several finished `tension` outputs together (e.g. with and without
/// rolling resistance): reads DIR/tension.csv of each, writes OUT.svg and OUT.png. With --ensemble each
/// DIR is an ensemble, the `tension` outputs of its samples in DIR/*/tension.csv: the figure shows their
/// mean and standard error at each P_c*, OUT.csv holds them, and a table of them is printed.
#[derive(clap::Args)]
#[command(
    arg_help("out", "The figure's path without extension"),
    arg_help(
        "labels",
        "A label per directory, in order (default: the directory names)"
    )
)]
pub struct TensionFigureArgs {
    /// Output directories of `cohpack tension` (each with its tension.csv), or with --ensemble
    /// directories of them (one subdirectory per sample).
    pub dirs: Vec<PathBuf>,
    /// Each DIR is an ensemble (DIR/*/tension.csv): draw and tabulate the mean ± standard error over
    /// its samples at each P_c*, and write OUT.csv.
    #[arg(long)]
    pub ensemble: bool,
    #[command(flatten)]
    pub output: Output,
    #[command(flatten)]
    pub labels: Labels,
}

/// `cohpack tension-figure`: read the tables, draw the figure and say where.
pub fn execute_figure(args: TensionFigureArgs) -> anyhow::Result<()> {
    let out = &args.output.out;
    let mut groups = Vec::new();
    for (k, dir) in args.dirs.iter().enumerate() {
        let samples = if args.ensemble {
            read_ensemble_tension(dir)?
        } else {
            vec![read_tension_csv(&dir.join("tension.csv"))?]
        };
        groups.push((args.labels.of(k, dir), samples));
    }
    let means: Vec<(String, Vec<AveragedPoint>)> = groups
        .iter()
        .map(|(label, samples)| (label.clone(), mean_tension(samples)))
        .collect();
    strength_figure(out, &means)?;
    if args.ensemble {
        let csv = out.with_extension("csv");
        write_mean_tension(&csv, &means)?;
        print!("{}", mean_tension_table(&means));
        println!("{}: the means and standard errors", csv.display());
    }
    println!(
        "{} and .png: {} {}",
        out.with_extension("svg").display(),
        groups.len(),
        if args.ensemble { "ensembles" } else { "runs" }
    );
    Ok(())
}

/// The tables of an ensemble's samples: `dir/*/tension.csv`, in the order of the subdirectories' names.
pub fn read_ensemble_tension(dir: &Path) -> Result<Vec<Vec<TensionRow>>, RunError> {
    let input = |message: String| RunError::Input {
        path: dir.display().to_string(),
        message,
    };
    let entries = std::fs::read_dir(dir).map_err(|e| input(e.to_string()))?;
    let mut tables: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path().join("tension.csv")))
        .filter(|p| p.is_file())
        .collect();
    tables.sort();
    if tables.is_empty() {
        return Err(input(
            "no */tension.csv: an ensemble directory holds one `cohpack tension` output per sample"
                .to_string(),
        ));
    }
    tables.iter().map(|p| read_tension_csv(p)).collect()
}

/// The quantities of `tension.csv` after `p_c`, in its order: the values averaged by [`mean_tension`].
pub const TENSION_QUANTITIES: &[&str] = TENSION_COLUMNS.split_at(1).1;

/// The position of the column `name` in [`TENSION_QUANTITIES`].
fn quantity(name: &str) -> usize {
    TENSION_QUANTITIES
        .iter()
        .position(|q| *q == name)
        .expect("a tension.csv column")
}

/// The strengths of an ensemble at each consolidation pressure: per quantity of
/// [`TENSION_QUANTITIES`], the mean, spread and count over the samples that have it at that `P_c*` (a
/// method not run or failed counts in no mean). One sample gives its own values, with NaN errors.
pub fn mean_tension(samples: &[Vec<TensionRow>]) -> Vec<AveragedPoint> {
    let curves: Vec<Vec<CurvePoint>> = samples
        .iter()
        .map(|rows| {
            rows.iter()
                .map(|r| CurvePoint {
                    stage: "tension".to_string(),
                    p_star: r.p_c,
                    values: r.quantities().to_vec(),
                })
                .collect()
        })
        .collect();
    let mut points = average_at_equal_pressure(&curves);
    points.sort_by(|a, b| a.p_star.total_cmp(&b.p_star));
    points
}

/// `path`: per ensemble and `P_c*`, the number of samples and each quantity's mean and standard
/// error (`<quantity>`, `<quantity>_err`; empty where no sample has it).
fn write_mean_tension(path: &Path, means: &[(String, Vec<AveragedPoint>)]) -> Result<(), RunError> {
    let mut header = vec![
        "ensemble".to_string(),
        "p_c".to_string(),
        "samples".to_string(),
    ];
    for q in TENSION_QUANTITIES {
        header.push(q.to_string());
        header.push(format!("{q}_err"));
    }
    let mut cells = Vec::new();
    for (label, points) in means {
        for p in points {
            let mut row = vec![
                label.clone(),
                format!("{:.6}", p.p_star),
                p.count.iter().max().copied().unwrap_or(0).to_string(),
            ];
            for q in 0..TENSION_QUANTITIES.len() {
                row.push(cell(Some(p.mean[q])));
                row.push(cell(Some(p.err[q])));
            }
            cells.push(row);
        }
    }
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(path, &header, &cells)?;
    Ok(())
}

/// A Markdown table of the ensembles' means ± standard errors, with the columns some sample has.
pub fn mean_tension_table(means: &[(String, Vec<AveragedPoint>)]) -> String {
    let shown: Vec<usize> = (0..TENSION_QUANTITIES.len())
        .filter(|&q| {
            means
                .iter()
                .any(|(_, points)| points.iter().any(|p| p.mean[q].is_finite()))
        })
        .collect();
    let mut text = String::from("| ensemble | P_c* | samples |");
    for &q in &shown {
        text += &format!(" {} |", TENSION_QUANTITIES[q]);
    }
    text += "\n|---|---|---|";
    text += &"---|".repeat(shown.len());
    text += "\n";
    for (label, points) in means {
        for p in points {
            text += &format!(
                "| {label} | {} | {} |",
                p.p_star,
                p.count.iter().max().copied().unwrap_or(0)
            );
            for &q in &shown {
                let (m, e) = (p.mean[q], p.err[q]);
                text += &match (m.is_finite(), e.is_finite()) {
                    (false, _) => " |".to_string(),
                    (true, false) => format!(" {m:.4} |"),
                    (true, true) => format!(" {m:.4} ± {e:.4} |"),
                };
            }
            text += "\n";
        }
    }
    text
}

/// Columns of `tension.csv`.
pub const TENSION_COLUMNS: [&str; 9] = [
    "p_c",
    "solid_fraction",
    "z",
    "pt_stepwise_dynamic",
    "pt_stepwise_static",
    "pt_smooth",
    "pt_lp",
    "rumpf",
    "peak_strain",
];

/// What the command runs, and with which keys.
#[derive(Clone, Debug)]
pub struct TensionOptions {
    /// State indices of the run; `None`: the assembly state and one consolidation state per decade.
    pub states: Option<Vec<usize>>,
    /// Unload to this `P*` (`None`: the run's `protocol.assembly_pressure`).
    pub unload_to: Option<f64>,
    /// The equilibrator of the unloading ramp.
    pub unload_solver: Solver,
    pub stepwise_dynamic: bool,
    pub stepwise_static: bool,
    pub smooth: bool,
    pub lp: bool,
    /// First tension of the stepwise sequence as a fraction of the state's Rumpf estimate.
    pub first_fraction: f64,
    /// Stepwise keys (`first` is replaced by `first_fraction` times the Rumpf estimate and
    /// `require_stable` is set for the static route only).
    pub stepwise: StepwiseParams,
    /// Simulated time (T0) the dynamic equilibrator spends at most on one tension step.
    pub dynamic_budget: f64,
    /// Relaxation time (T0) the static equilibrator spends at most on one tension step.
    pub static_budget: f64,
    pub smooth_params: SmoothParams,
    /// Progress lines on stderr.
    pub progress: bool,
}

impl Default for TensionOptions {
    fn default() -> Self {
        TensionOptions {
            states: None,
            unload_to: None,
            unload_solver: Solver::Static,
            stepwise_dynamic: true,
            stepwise_static: true,
            smooth: true,
            lp: true,
            first_fraction: 0.005,
            stepwise: StepwiseParams::default(),
            dynamic_budget: 200.0,
            static_budget: 100.0,
            smooth_params: SmoothParams::default(),
            progress: true,
        }
    }
}

/// One row of `tension.csv` (`None`: not computed).
#[derive(Clone, Debug, PartialEq)]
pub struct TensionRow {
    pub index: usize,
    pub p_c: f64,
    pub solid_fraction: f64,
    pub z: f64,
    pub pt_stepwise_dynamic: Option<f64>,
    pub pt_stepwise_static: Option<f64>,
    pub pt_smooth: Option<f64>,
    pub pt_lp: Option<f64>,
    pub rumpf: f64,
    pub peak_strain: Option<f64>,
}

fn cell(x: Option<f64>) -> String {
    match x {
        Some(x) if x.is_finite() => format!("{x:.6e}"),
        _ => String::new(),
    }
}

impl TensionRow {
    /// The values of [`TENSION_QUANTITIES`], in their order (NaN: not computed).
    pub fn quantities(&self) -> [f64; TENSION_QUANTITIES.len()] {
        let missing = |x: Option<f64>| x.unwrap_or(f64::NAN);
        [
            self.solid_fraction,
            self.z,
            missing(self.pt_stepwise_dynamic),
            missing(self.pt_stepwise_static),
            missing(self.pt_smooth),
            missing(self.pt_lp),
            self.rumpf,
            missing(self.peak_strain),
        ]
    }

    fn cells(&self) -> Vec<String> {
        vec![
            format!("{:.6}", self.p_c),
            format!("{:.6}", self.solid_fraction),
            format!("{:.4}", self.z),
            cell(self.pt_stepwise_dynamic),
            cell(self.pt_stepwise_static),
            cell(self.pt_smooth),
            cell(self.pt_lp),
            cell(Some(self.rumpf)),
            cell(self.peak_strain),
        ]
    }
}

/// The default states: the assembly state and every `steps_per_decade`-th consolidation state.
pub fn default_states(record: &RunRecord) -> Vec<usize> {
    let every = record.config.protocol.steps_per_decade.round().max(1.0) as usize;
    record
        .rows
        .iter()
        .filter(|r| r.stage != "unloading" && r.index % every == 0)
        .map(|r| r.index)
        .collect()
}

fn static_equilibrator(config: &Config, max_time: f64) -> StaticEquilibrator {
    StaticEquilibrator {
        max_time,
        ..crate::commands::run::static_equilibrator(config)
    }
}

fn dynamic_equilibrator(config: &Config, max_time: f64) -> DynamicEquilibrator {
    DynamicEquilibrator {
        max_time,
        ..crate::commands::run::dynamic_equilibrator(config)
    }
}

fn log(enabled: bool, start: &Instant, text: &str) {
    if enabled {
        eprintln!("[{:>7.1} s] {text}", start.elapsed().as_secs_f64());
    }
}

fn step_cells(method: &str, s: &TensionStep) -> Vec<String> {
    vec![
        method.to_string(),
        format!("{:.6e}", s.tension),
        s.bisection.to_string(),
        s.loss.is_none().to_string(),
        s.loss
            .as_ref()
            .map_or(String::new(), |l| format!("\"{l}\"")),
        format!("{:.4e}", s.strain),
        format!("{:.6}", s.solid_fraction),
        format!("{:.3}", s.simulated_time),
    ]
}

/// Run the tension tests over the states of the run in `run_dir`, writing into `out` (module docs).
pub fn tension_run(
    run_dir: &Path,
    out: &Path,
    options: &TensionOptions,
) -> Result<Vec<TensionRow>, RunError> {
    let start = Instant::now();
    let record = RunRecord::load(run_dir)?;
    let config = &record.config;
    let unload_to = options
        .unload_to
        .unwrap_or(config.protocol.assembly_pressure);
    if !(unload_to.is_finite() && unload_to > 0.0) {
        return Err(RunError::Config(ConfigError::Value {
            key: "--unload-to".into(),
            expected: "a finite pressure > 0".into(),
            got: unload_to.to_string(),
        }));
    }
    if options.stepwise_dynamic {
        if let Some(warning) = drag_warning(&config.dynamics, options.dynamic_budget) {
            eprintln!("warning: {}: {warning}", run_dir.display());
        }
    }
    let states = chosen_states(&record, run_dir, options)?;
    std::fs::create_dir_all(out).map_err(|source| RunError::Directory {
        path: out.display().to_string(),
        source,
    })?;
    let tests = StateTests {
        config,
        law: config.law.params(),
        options,
        out,
        start,
    };
    let mut rows = Vec::new();
    for &k in &states {
        let row = record.rows.iter().find(|r| r.index == k).expect("checked");
        let packing = load_state(run_dir, k)?;
        rows.push(tests.test(row, packing, unload_to)?);
        write_table(&out.join("tension.csv"), &rows)?;
    }
    write_table(&out.join("tension.csv"), &rows)?;
    Ok(rows)
}

/// Why the dynamic stepwise test of a run with these dynamics cannot work within `budget` (T0 a
/// tension step), if it cannot: without a settle window the drag waits the whole `drag_delay`, and a
/// budget no longer than that ends every step before the drag quenches the ringing of the tangential
/// and rolling springs, so with rolling resistance no step reaches equilibrium (e.g. a run whose
/// config.toml has `settle_window = 0` and `drag_delay = 200` under the default budget of 200 T0).
pub fn drag_warning(dynamics: &DynamicsParams, budget: f64) -> Option<String> {
    (dynamics.drag > 0.0 && !dynamics.drag_can_start_within(budget)).then(|| {
        format!(
            "the run's dynamics.drag_delay = {} T0 with dynamics.settle_window = 0 keeps the drag off for \
             the whole --dynamic-budget of {budget} T0 of every tension step, so the dynamic stepwise \
             test may find no equilibrium and report a strength near 0; set dynamics.settle_window = 10 \
             (the default) in the run's config.toml, or use --no-stepwise-dynamic",
            dynamics.drag_delay
        )
    })
}

/// The states to test (`options.states`, else [`default_states`]), refused where the run has no such
/// state.
fn chosen_states(
    record: &RunRecord,
    run_dir: &Path,
    options: &TensionOptions,
) -> Result<Vec<usize>, RunError> {
    let states = options
        .states
        .clone()
        .unwrap_or_else(|| default_states(record));
    for &k in &states {
        if !record.rows.iter().any(|r| r.index == k) {
            return Err(RunError::Input {
                path: run_dir.join("states.csv").display().to_string(),
                message: format!(
                    "there is no state {k} (the run has {} states)",
                    record.rows.len()
                ),
            });
        }
    }
    Ok(states)
}

/// What the tests of every state of one run share: the run's config, the options, the output
/// directory and the clock of the progress lines.
struct StateTests<'a> {
    config: &'a Config,
    law: LawParams,
    options: &'a TensionOptions,
    out: &'a Path,
    start: Instant,
}

impl StateTests<'_> {
    fn log(&self, text: &str) {
        log(self.options.progress, &self.start, text);
    }

    /// Every test of the state `row` (its `packing`): unload it to `unload_to`, then the estimates,
    /// the stepwise tests and the smooth stretch on the unloaded state.
    fn test(
        &self,
        row: &StateRow,
        mut packing: Packing,
        unload_to: f64,
    ) -> Result<TensionRow, RunError> {
        let (k, p_c) = (row.index, row.p_star);
        // 1. Unload.
        if unload_to < p_c {
            self.unload(row, &mut packing, unload_to)?;
        }
        packing.strain_rate = [0.0; 2];
        snapshot::save(
            &self.out.join(format!("state-{k:03}-unloaded.json")),
            &packing,
        )?;
        // 2. Estimates.
        let rumpf = rumpf_estimate(&packing);
        let pt_lp = self.limit_tension(k, &packing);
        self.log(&format!(
            "state {k} (P_c* = {p_c:.4}): Rumpf {rumpf:.4}, LP {}",
            pt_lp.map_or("-".into(), |x| format!("{x:.5}"))
        ));
        let (pt_stepwise_dynamic, pt_stepwise_static) = self.stepwise(k, &packing, rumpf)?;
        let smooth = if self.options.smooth {
            Some(self.smooth(k, &packing)?)
        } else {
            None
        };
        Ok(TensionRow {
            index: k,
            p_c,
            solid_fraction: packing.solid_fraction(),
            z: packing.coordination(),
            pt_stepwise_dynamic,
            pt_stepwise_static,
            pt_smooth: smooth.as_ref().map(|r| r.peak_tension),
            pt_lp,
            rumpf,
            peak_strain: smooth.as_ref().map(|r| r.peak_strain),
        })
    }

    /// Unload the state `row` (`packing`) from its `P_c*` to `unload_to` with the run's steps per
    /// decade.
    fn unload(
        &self,
        row: &StateRow,
        packing: &mut Packing,
        unload_to: f64,
    ) -> Result<(), RunError> {
        let (config, k, p_c) = (self.config, row.index, row.p_star);
        let mut eq: Box<dyn Equilibrator> = match self.options.unload_solver {
            // The unloaded state is what is tested (and the static stepwise test checks the
            // stability of each of its own states): no stability check along the way.
            Solver::Static => Box::new(StaticEquilibrator {
                stability: None,
                ..static_equilibrator(config, config.equilibrium.max_time)
            }),
            _ => Box::new(dynamic_equilibrator(config, config.equilibrium.max_time)),
        };
        let reports = unload(
            eq.as_mut(),
            packing,
            p_c,
            unload_to,
            config.protocol.steps_per_decade,
            &mut Silent,
        )?;
        let failed = reports.iter().filter(|r| !r.equilibrium).count();
        self.log(&format!(
            "state {k} (P_c* = {p_c:.4}): unloaded to P* = {unload_to:.4} in {} steps ({failed} not in equilibrium), Phi {:.4} -> {:.4}",
            reports.len(),
            row.solid_fraction,
            packing.solid_fraction()
        ));
        Ok(())
    }

    /// The limit load of the frozen network in isotropic tension (`None` when switched off or
    /// failed, with a progress line saying why).
    fn limit_tension(&self, k: usize, packing: &Packing) -> Option<f64> {
        if !self.options.lp {
            return None;
        }
        match limit_load(packing, &self.law, LimitLoad::IsotropicTension) {
            Ok(r) => r.load_factor,
            Err(e) => {
                self.log(&format!("state {k}: limit load: {e}"));
                None
            }
        }
    }

    /// The stepwise tests of state `k` (unloaded: `packing`) with the dynamic and the static
    /// equilibrator, those switched on, starting at `first_fraction` of the Rumpf estimate; every
    /// step into `state-NNN-stepwise.csv`. Returns the two strengths.
    fn stepwise(
        &self,
        k: usize,
        packing: &Packing,
        rumpf: f64,
    ) -> Result<(Option<f64>, Option<f64>), RunError> {
        let (config, options) = (self.config, self.options);
        let mut step_rows = Vec::new();
        let stepwise = StepwiseParams {
            first: options.first_fraction * rumpf,
            ..options.stepwise
        };
        let pt_stepwise_dynamic = options.stepwise_dynamic.then(|| {
            let mut eq = GuardedDynamic {
                inner: dynamic_equilibrator(config, options.dynamic_budget),
                max_strain: stepwise.max_strain,
            };
            let params = StepwiseParams {
                require_stable: false,
                ..stepwise
            };
            self.stepwise_with(k, "dynamic", &mut eq, &params, packing, &mut step_rows)
                .strength
        });
        let pt_stepwise_static = options.stepwise_static.then(|| {
            // A tension beyond the strength ends at the runaway strain, not on the budget.
            let mut eq = StaticEquilibrator {
                strain_guard: Some(stepwise.max_strain),
                ..static_equilibrator(config, options.static_budget)
            };
            let params = StepwiseParams {
                require_stable: true,
                ..stepwise
            };
            self.stepwise_with(k, "static", &mut eq, &params, packing, &mut step_rows)
                .strength
        });
        if !step_rows.is_empty() {
            write_csv(
                &self.out.join(format!("state-{k:03}-stepwise.csv")),
                &[
                    "method",
                    "tension",
                    "bisection",
                    "sustained",
                    "loss",
                    "strain",
                    "solid_fraction",
                    "sim_time",
                ],
                &step_rows,
            )?;
        }
        Ok((pt_stepwise_dynamic, pt_stepwise_static))
    }

    /// One stepwise test of state `k` (unloaded: `packing`) with `eq` (named `name` in the table and
    /// the progress lines), its steps added to `step_rows`.
    fn stepwise_with(
        &self,
        k: usize,
        name: &str,
        eq: &mut dyn Equilibrator,
        params: &StepwiseParams,
        packing: &Packing,
        step_rows: &mut Vec<Vec<String>>,
    ) -> StepwiseResult {
        let t0 = Instant::now();
        let mut on_step = |s: &TensionStep| {
            self.log(&format!(
                "state {k} stepwise {name}: t = {:.5} {}: {} (strain {:.2e}, {:.1} T0)",
                s.tension,
                if s.bisection { "(bisection)" } else { "" },
                s.loss
                    .as_ref()
                    .map_or("sustained".into(), |l| l.to_string()),
                s.strain,
                s.simulated_time
            ))
        };
        let law = self.law;
        let stability_check = StabilityCheck {
            tolerance: self.config.equilibrium.stability_tolerance,
            modes: self.config.equilibrium.stability_modes,
        };
        let check = move |p: &Packing, load: crate::model::Load| {
            summary(&stability_check.run(&law, p, load))
        };
        let check: Option<&StabilityCheckFn> = if params.require_stable {
            Some(&check)
        } else {
            None
        };
        let r = stepwise_tension(eq, check, packing, params, &mut Silent, &mut on_step);
        step_rows.extend(r.steps.iter().map(|s| step_cells(name, s)));
        self.log(&format!(
            "state {k} stepwise {name}: P_T* = {:.5} (lost at {}), {:.1} s",
            r.strength,
            r.lost_at.map_or("-".into(), |x| format!("{x:.5}")),
            t0.elapsed().as_secs_f64()
        ));
        r
    }

    /// The smooth stretch of state `k` (unloaded: `packing`), its curve into `state-NNN-smooth.csv`.
    fn smooth(&self, k: usize, packing: &Packing) -> Result<SmoothResult, RunError> {
        let options = self.options;
        let t0 = Instant::now();
        let r = smooth_tension(
            self.law,
            self.config.dynamics,
            packing,
            &options.smooth_params,
            &mut Silent,
        )?;
        let curve: Vec<Vec<String>> = r
            .curve
            .iter()
            .map(|p| {
                vec![
                    format!("{:.6e}", p.strain),
                    format!("{:.4}", p.time),
                    format!("{:.6e}", p.pressure),
                ]
            })
            .collect();
        write_csv(
            &self.out.join(format!("state-{k:03}-smooth.csv")),
            &["strain", "time", "pressure"],
            &curve,
        )?;
        self.log(&format!(
            "state {k} smooth (rate {:.1e}/T0): peak {:.5} at strain {:.3e}{}, {:.1} s",
            options.smooth_params.rate,
            r.peak_tension,
            r.peak_strain,
            if r.fell {
                ""
            } else {
                " (stopped at max strain before the stress fell)"
            },
            t0.elapsed().as_secs_f64()
        ));
        Ok(r)
    }
}

fn write_table(path: &Path, rows: &[TensionRow]) -> Result<(), RunError> {
    let cells: Vec<Vec<String>> = rows.iter().map(TensionRow::cells).collect();
    write_csv(path, &TENSION_COLUMNS, &cells)?;
    Ok(())
}

/// Read a `tension.csv` written by [`tension_run`] (empty cells: not computed).
pub fn read_tension_csv(path: &Path) -> Result<Vec<TensionRow>, RunError> {
    let bad = |message: String| RunError::Input {
        path: path.display().to_string(),
        message,
    };
    let (header, table) = crate::io::table::read_csv(path).map_err(|e| bad(e.to_string()))?;
    if header != TENSION_COLUMNS {
        return Err(bad(format!(
            "expected the columns {}, found {}",
            TENSION_COLUMNS.join(","),
            header.join(",")
        )));
    }
    let mut rows = Vec::new();
    for (line, cells) in table.iter().enumerate() {
        let number = |k: usize| -> Result<Option<f64>, RunError> {
            let cell = cells.get(k).map(String::as_str).unwrap_or("");
            if cell.is_empty() {
                return Ok(None);
            }
            cell.parse::<f64>().map(Some).map_err(|_| {
                bad(format!(
                    "row {}: column {} is {cell:?}, not a number",
                    line + 2,
                    TENSION_COLUMNS[k]
                ))
            })
        };
        let required = |k: usize| {
            number(k)?.ok_or_else(|| {
                bad(format!(
                    "row {}: column {} is empty",
                    line + 2,
                    TENSION_COLUMNS[k]
                ))
            })
        };
        rows.push(TensionRow {
            index: line,
            p_c: required(0)?,
            solid_fraction: required(1)?,
            z: required(2)?,
            pt_stepwise_dynamic: number(3)?,
            pt_stepwise_static: number(4)?,
            pt_smooth: number(5)?,
            pt_lp: number(6)?,
            rumpf: required(7)?,
            peak_strain: number(8)?,
        });
    }
    Ok(rows)
}

/// The figure `stem.svg/.png`: each run's strengths against `P_c*` (log x), labelled with the run's
/// label (e.g. its `mu_R/a`).
pub fn tension_figure(stem: &Path, runs: &[(String, Vec<TensionRow>)]) -> Result<(), RunError> {
    let means: Vec<(String, Vec<AveragedPoint>)> = runs
        .iter()
        .map(|(label, rows)| (label.clone(), mean_tension(std::slice::from_ref(rows))))
        .collect();
    strength_figure(stem, &means)
}

/// The figure `stem.svg/.png` of [`mean_tension`]'s points: each ensemble's strengths against `P_c*`
/// (log x), with their standard errors where there are several samples.
pub fn strength_figure(
    stem: &Path,
    groups: &[(String, Vec<AveragedPoint>)],
) -> Result<(), RunError> {
    use crate::io::figures::{Curve, Plot, Style};
    let methods = [
        ("stepwise dynamic", quantity("pt_stepwise_dynamic")),
        ("stepwise static", quantity("pt_stepwise_static")),
        ("smooth", quantity("pt_smooth")),
        ("limit LP", quantity("pt_lp")),
        ("Rumpf", quantity("rumpf")),
    ];
    // One colour per method, one line style per run.
    let styles = [
        Style::LineMarkers,
        Style::Dashed,
        Style::Markers,
        Style::Line,
    ];
    let mut curves = Vec::new();
    for (k, (label, rows)) in groups.iter().enumerate() {
        for (color, &(name, q)) in methods.iter().enumerate() {
            let shown: Vec<&AveragedPoint> =
                rows.iter().filter(|p| p.mean[q].is_finite()).collect();
            let points: Vec<(f64, f64)> = shown.iter().map(|p| (p.p_star, p.mean[q])).collect();
            let errors: Vec<f64> = shown
                .iter()
                .map(|p| if p.err[q].is_finite() { p.err[q] } else { 0.0 })
                .collect();
            let errors = shown.iter().any(|p| p.err[q].is_finite()).then_some(errors);
            if !points.is_empty() {
                curves.push(Curve {
                    label: if label.is_empty() {
                        name.to_string()
                    } else {
                        format!("{name}, {label}")
                    },
                    points,
                    errors,
                    style: styles[k % styles.len()],
                    color,
                });
            }
        }
    }
    Plot {
        title: "Isotropic tensile strength against consolidation pressure",
        x_label: "consolidation pressure P_c* (log scale)",
        y_label: "tensile strength P_T*",
        log_x: true,
        log_y: false,
        curves: &curves,
    }
    .save(stem)?;
    Ok(())
}

/// The command over several runs: one run writes `out/tension.csv`; several write
/// `out/<run directory name>/tension.csv` each. The figure `out/tension.svg/.png` shows them all,
/// labelled with `mu_R/a`.
pub fn tension_command(
    runs: &[PathBuf],
    out: &Path,
    options: &TensionOptions,
) -> Result<Vec<(PathBuf, Vec<TensionRow>)>, RunError> {
    let mut results = Vec::new();
    let mut labelled = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        let dir = if runs.len() == 1 {
            out.to_path_buf()
        } else {
            let name = run
                .file_name()
                .map_or(format!("run-{k}"), |n| n.to_string_lossy().to_string());
            out.join(name)
        };
        let rows = tension_run(run, &dir, options)?;
        let mu_r = RunRecord::load(run)?.config.law.mu_r;
        labelled.push((format!("mu_R/a = {mu_r}"), rows.clone()));
        results.push((dir.join("tension.csv"), rows));
    }
    if labelled.iter().any(|(_, rows)| !rows.is_empty()) {
        tension_figure(&out.join("tension"), &labelled)?;
    }
    Ok(results)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dynamic stepwise test is warned about exactly when the drag cannot start within a step's
    /// budget: no settle window and a delay at least the budget, with a drag at all.
    #[test]
    fn the_tension_test_warns_when_the_drag_cannot_start_within_a_step() {
        let defaults = DynamicsParams::default();
        assert!(
            drag_warning(&defaults, 200.0).is_none(),
            "the window starts it"
        );
        let fixed = DynamicsParams {
            settle_window: 0.0,
            drag_delay: 200.0,
            ..defaults
        };
        let warning = drag_warning(&fixed, 200.0).expect("the delay fills the budget");
        assert!(warning.contains("dynamics.settle_window") && warning.contains("--dynamic-budget"));
        assert!(
            drag_warning(&fixed, 400.0).is_none(),
            "200 T0 of the budget are left"
        );
        let no_drag = DynamicsParams { drag: 0.0, ..fixed };
        assert!(
            drag_warning(&no_drag, 200.0).is_none(),
            "no drag to wait for"
        );
    }

    /// `quantities` and the columns of `tension.csv` name the same values in the same order.
    #[test]
    fn the_quantities_are_the_columns_after_p_c() {
        let row = TensionRow {
            index: 3,
            p_c: 0.1,
            solid_fraction: 0.6,
            z: 3.1,
            pt_stepwise_dynamic: None,
            pt_stepwise_static: Some(0.07),
            pt_smooth: Some(0.05),
            pt_lp: Some(0.08),
            rumpf: 0.8,
            peak_strain: Some(0.002),
        };
        let cells = row.cells();
        assert_eq!(cells.len(), TENSION_COLUMNS.len());
        for (q, (cell, value)) in cells[1..].iter().zip(row.quantities()).enumerate() {
            if value.is_nan() {
                assert!(cell.is_empty(), "{}", TENSION_QUANTITIES[q]);
            } else {
                let written: f64 = cell.parse().unwrap();
                assert!((written - value).abs() < 1e-6, "{}", TENSION_QUANTITIES[q]);
            }
        }
        assert_eq!(row.quantities()[quantity("rumpf")], 0.8);
        assert_eq!(row.quantities()[quantity("pt_lp")], 0.08);
    }
}
