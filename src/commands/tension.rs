//! The `tension` command: tensile strength of the states of a consolidation run (MODEL.md sections
//! 7.5, 7.6 and 8; the paper's Fig. 5).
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

use crate::dynamics::DynamicEquilibrator;
use crate::equilibrium::{Equilibrator, Silent};
use crate::io::config::{Config, ConfigError, Solver};
use crate::io::rundir::{load_state, RunError, RunRecord};
use crate::io::snapshot;
use crate::io::table::write_csv;
use crate::model::Packing;
use crate::protocol::tensile_test::{
    smooth_tension, stepwise_tension, unload, GuardedDynamic, SmoothParams, SmoothResult,
    StepwiseParams, StepwiseResult, TensionStep,
};
use crate::statics::equilibrator::{summary, StabilityCheck, StaticEquilibrator};
use crate::statics::limit::{limit_load, rumpf_estimate, LimitLoad};
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    let law = config.law.params();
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
    let states = options
        .states
        .clone()
        .unwrap_or_else(|| default_states(&record));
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
    std::fs::create_dir_all(out).map_err(|source| RunError::Directory {
        path: out.display().to_string(),
        source,
    })?;
    let progress = options.progress;
    let mut rows = Vec::new();
    for &k in &states {
        let row = record.rows.iter().find(|r| r.index == k).expect("checked");
        let p_c = row.p_star;
        let mut packing: Packing = load_state(run_dir, k)?;
        // 1. Unload.
        if unload_to < p_c {
            let mut eq: Box<dyn Equilibrator> = match options.unload_solver {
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
                &mut packing,
                p_c,
                unload_to,
                config.protocol.steps_per_decade,
                &mut Silent,
            )?;
            let failed = reports.iter().filter(|r| !r.equilibrium).count();
            log(
                progress,
                &start,
                &format!(
                    "state {k} (P_c* = {p_c:.4}): unloaded to P* = {unload_to:.4} in {} steps ({failed} not in equilibrium), Phi {:.4} -> {:.4}",
                    reports.len(),
                    row.solid_fraction,
                    packing.solid_fraction()
                ),
            );
        }
        packing.strain_rate = [0.0; 2];
        snapshot::save(&out.join(format!("state-{k:03}-unloaded.json")), &packing)?;
        // 2. Estimates.
        let rumpf = rumpf_estimate(&packing);
        let pt_lp = if options.lp {
            match limit_load(&packing, &law, LimitLoad::IsotropicTension) {
                Ok(r) => r.load_factor,
                Err(e) => {
                    log(progress, &start, &format!("state {k}: limit load: {e}"));
                    None
                }
            }
        } else {
            None
        };
        log(
            progress,
            &start,
            &format!(
                "state {k} (P_c* = {p_c:.4}): Rumpf {rumpf:.4}, LP {}",
                pt_lp.map_or("-".into(), |x| format!("{x:.5}"))
            ),
        );
        let mut step_rows = Vec::new();
        let stepwise = StepwiseParams {
            first: options.first_fraction * rumpf,
            ..options.stepwise
        };
        let stability_check = StabilityCheck {
            tolerance: config.equilibrium.stability_tolerance,
            modes: config.equilibrium.stability_modes,
        };
        let check = move |p: &Packing, load: crate::model::Load| {
            summary(&stability_check.run(&law, p, load))
        };
        let mut run_stepwise =
            |name: &str, eq: &mut dyn Equilibrator, params: &StepwiseParams| -> StepwiseResult {
                let t0 = Instant::now();
                let mut on_step =
                    |s: &TensionStep| {
                        log(
                            progress,
                            &start,
                            &format!(
                            "state {k} stepwise {name}: t = {:.5} {}: {} (strain {:.2e}, {:.1} T0)",
                            s.tension,
                            if s.bisection { "(bisection)" } else { "" },
                            s.loss.as_ref().map_or("sustained".into(), |l| l.to_string()),
                            s.strain,
                            s.simulated_time
                        ),
                        )
                    };
                let check: Option<&crate::protocol::tensile_test::StabilityCheckFn> =
                    if params.require_stable {
                        Some(&check)
                    } else {
                        None
                    };
                let r = stepwise_tension(eq, check, &packing, params, &mut Silent, &mut on_step);
                step_rows.extend(r.steps.iter().map(|s| step_cells(name, s)));
                log(
                    progress,
                    &start,
                    &format!(
                        "state {k} stepwise {name}: P_T* = {:.5} (lost at {}), {:.1} s",
                        r.strength,
                        r.lost_at.map_or("-".into(), |x| format!("{x:.5}")),
                        t0.elapsed().as_secs_f64()
                    ),
                );
                r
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
            run_stepwise("dynamic", &mut eq, &params).strength
        });
        let pt_stepwise_static = options.stepwise_static.then(|| {
            let mut eq = static_equilibrator(config, options.static_budget);
            let params = StepwiseParams {
                require_stable: true,
                ..stepwise
            };
            run_stepwise("static", &mut eq, &params).strength
        });
        if !step_rows.is_empty() {
            write_csv(
                &out.join(format!("state-{k:03}-stepwise.csv")),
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
        let smooth: Option<SmoothResult> = if options.smooth {
            let t0 = Instant::now();
            let r = smooth_tension(
                law,
                config.dynamics,
                &packing,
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
                &out.join(format!("state-{k:03}-smooth.csv")),
                &["strain", "time", "pressure"],
                &curve,
            )?;
            log(
                progress,
                &start,
                &format!(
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
                ),
            );
            Some(r)
        } else {
            None
        };
        rows.push(TensionRow {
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
        });
        write_table(&out.join("tension.csv"), &rows)?;
    }
    write_table(&out.join("tension.csv"), &rows)?;
    Ok(rows)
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
    use crate::io::figures::{Curve, Plot, Style};
    type Pick = fn(&TensionRow) -> Option<f64>;
    let methods: [(&str, Pick); 5] = [
        ("stepwise dynamic", |r| r.pt_stepwise_dynamic),
        ("stepwise static", |r| r.pt_stepwise_static),
        ("smooth", |r| r.pt_smooth),
        ("limit LP", |r| r.pt_lp),
        ("Rumpf", |r| Some(r.rumpf)),
    ];
    // One colour per method, one line style per run.
    let styles = [
        Style::LineMarkers,
        Style::Dashed,
        Style::Markers,
        Style::Line,
    ];
    let mut curves = Vec::new();
    for (k, (label, rows)) in runs.iter().enumerate() {
        for (color, (name, pick)) in methods.iter().enumerate() {
            let points: Vec<(f64, f64)> = rows
                .iter()
                .filter_map(|r| pick(r).filter(|y| y.is_finite()).map(|y| (r.p_c, y)))
                .collect();
            if !points.is_empty() {
                curves.push(Curve {
                    label: if label.is_empty() {
                        name.to_string()
                    } else {
                        format!("{name}, {label}")
                    },
                    points,
                    errors: None,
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
