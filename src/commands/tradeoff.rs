//! The `tradeoff` command, run time against error: what each equilibrator pays for the precision of the
//! consolidation curve `Phi(P*)` (docs/MODEL.md section 7.4), and how each one drives the residual of one
//! pressure step down (docs/MODEL.md section 5).
//!
//! 1. Curves. From one assembled state (`DIR/assembly`, as in [`crate::commands::crossval`]), the consolidation
//!    ramp is run with every [`Variant`] (dynamic ramp at several strain-rate caps and tolerances, static
//!    solver at several tolerances, FIRE if asked) into `DIR/<variant>/` (resumable run directories),
//!    and compared state by state with a reference: the static solver converged to a tight tolerance
//!    (`DIR/reference/`). For each variant: its consolidation wall time, time steps (dynamics and
//!    relaxations: a cost that does not depend on the machine's load), simulated time and Newton
//!    iterations, the largest and the rms
//!    `|Phi - Phi_ref|`, the same for `z`, and how many states met their criterion: `DIR/tradeoff.csv`
//!    ([`TRADEOFF_COLUMNS`]) and `DIR/tradeoff.svg/.png` (error against wall time, log-log).
//!
//!    The consolidation is plastic: each state depends on the path, and two solvers that both reach
//!    equilibrium exactly can still stop an avalanche at different states. The error of a variant is
//!    therefore not only its residual's: it has a floor, the avalanche-by-avalanche scatter between
//!    routes, which no tolerance removes (see `validation/crossval.md`).
//! 2. One step. From the reference state at `P* = trace_from` to the next pressure of the ramp, the
//!    residual (largest force, moment and stress residual relative to `F1`) against wall time for the
//!    dynamic ramp, FIRE and the static solver (Newton, with its relaxation fallback), each run to the
//!    reference tolerance or its time budget: `DIR/step-trace.csv` (method, wall_s, sim_time, steps,
//!    relative_residual) and `DIR/step-trace.svg/.png`.

use crate::commands::crossval::{assembled_start, consolidation_plan};
use crate::commands::run::{equilibrator, run_plan, RunOptions};
use crate::commands::{run_options, ArgHelp, ConfigSource, Output, Quiet, Resume};
use crate::equilibrium::{Equilibrator, Monitor, Progress};
use crate::io::config::{Config, Solver};
use crate::io::figures::{Curve, Plot, Style};
use crate::io::rundir::{load_state, RunError, StateRow};
use crate::io::table::write_csv;
use crate::model::Load;
use crate::statics::equilibrator::StaticEquilibrator;
use anyhow::Context;
use std::path::Path;
use std::time::Instant;

/// Run time against error: the consolidation ramp with several solvers and tolerances from one
/// assembled state, each compared with a tightly converged static reference (DIR/tradeoff.csv), and
/// the residual against wall time of one pressure step (DIR/step-trace.csv).
#[derive(clap::Args)]
#[command(arg_help("config", "A TOML config (default: the built-in quick scenario)"))]
pub struct TradeoffArgs {
    #[command(flatten)]
    pub output: Output,
    #[command(flatten)]
    pub config: ConfigSource,
    /// A variant SOLVER:TOLERANCE[:RATE] (repeatable; default: three strain-rate caps and two
    /// tolerances of the dynamic ramp, three tolerances of the static solver).
    #[arg(long = "variant", value_name = "SOLVER:TOL[:RATE]")]
    pub variants: Vec<String>,
    /// Tolerance of the static reference.
    #[arg(long, default_value_t = 1e-8)]
    pub reference_tolerance: f64,
    /// Last pressure of the ramp (default: protocol.final_pressure).
    #[arg(long)]
    pub until: Option<f64>,
    /// Trace the step from the reference state nearest this P* (0: no trace).
    #[arg(long, default_value_t = 1.0)]
    pub trace_from: f64,
    /// Simulated time (T0) the dynamic ramp and FIRE spend at most on the traced step.
    #[arg(long, default_value_t = 300.0)]
    pub trace_budget: f64,
    #[command(flatten)]
    pub resume: Resume,
    #[command(flatten)]
    pub quiet: Quiet,
}

/// `cohpack tradeoff`: run the variants and the reference, and print a line per variant.
pub fn execute(args: TradeoffArgs) -> anyhow::Result<()> {
    let config = args.config.load()?;
    let variants = if args.variants.is_empty() {
        default_variants(&config)
    } else {
        args.variants
            .iter()
            .map(|v| Variant::parse(v, config.dynamics.max_strain_rate))
            .collect::<Result<Vec<_>, String>>()
            .map_err(anyhow::Error::msg)?
    };
    let options = TradeoffOptions {
        variants,
        reference_tolerance: args.reference_tolerance,
        until: args.until,
        trace_from: (args.trace_from > 0.0).then_some(args.trace_from),
        trace_budget: args.trace_budget,
    };
    let out = &args.output.out;
    let rows = tradeoff(
        &config,
        out,
        &options,
        &run_options(&args.resume, &args.quiet),
    )
    .with_context(|| format!("run-time against error into {}", out.display()))?;
    for r in &rows {
        println!(
            "{:<32} wall {:>9.1} s  max |dPhi| {:.4}  rms {:.4}  ({}/{} in equilibrium)",
            r.variant.name(),
            r.wall_s,
            r.max_abs_dphi,
            r.rms_dphi,
            r.equilibria,
            r.states
        );
    }
    Ok(())
}

/// One way of running the consolidation ramp.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    pub solver: Solver,
    /// Relative tolerance of the equilibrium criterion.
    pub tolerance: f64,
    /// Cap of the cell strain rate (1/T0) of the dynamics (the dynamic ramp and the static solver's
    /// relaxations).
    pub max_strain_rate: f64,
}

impl Variant {
    /// Directory name, e.g. `dynamic-rate0.05-tol1e-4`.
    pub fn name(&self) -> String {
        // Six significant digits, so that 1e-4 / 100 reads 1e-6.
        let round = |x: f64| format!("{x:.5e}").parse::<f64>().unwrap_or(x);
        let short = |x: f64| format!("{:e}", round(x));
        match self.solver {
            Solver::Dynamic => format!(
                "dynamic-rate{}-tol{}",
                round(self.max_strain_rate),
                short(self.tolerance)
            ),
            Solver::Static => format!("static-tol{}", short(self.tolerance)),
            Solver::Fire => format!("fire-tol{}", short(self.tolerance)),
        }
    }

    /// Parse `SOLVER:TOLERANCE[:RATE]`, e.g. `dynamic:1e-4:0.05` or `static:1e-6`.
    pub fn parse(text: &str, default_rate: f64) -> Result<Variant, String> {
        let parts: Vec<&str> = text.split(':').collect();
        let bad = || {
            format!(
                "--variant {text:?}: expected SOLVER:TOLERANCE[:RATE] with SOLVER dynamic, static or \
                 fire, TOLERANCE a number > 0 and RATE a strain-rate cap > 0 (1/T0)"
            )
        };
        if parts.len() < 2 || parts.len() > 3 {
            return Err(bad());
        }
        let solver = match parts[0] {
            "dynamic" => Solver::Dynamic,
            "static" => Solver::Static,
            "fire" => Solver::Fire,
            _ => return Err(bad()),
        };
        let positive = |s: &str| s.parse::<f64>().ok().filter(|x| x.is_finite() && *x > 0.0);
        let tolerance = positive(parts[1]).ok_or_else(bad)?;
        let max_strain_rate = match parts.get(2) {
            Some(s) => positive(s).ok_or_else(bad)?,
            None => default_rate,
        };
        Ok(Variant {
            solver,
            tolerance,
            max_strain_rate,
        })
    }

    /// The config of this variant.
    pub fn config(&self, base: &Config) -> Config {
        let mut c = base.clone();
        c.equilibrium.solver = self.solver;
        c.equilibrium.tolerance = self.tolerance;
        c.dynamics.max_strain_rate = self.max_strain_rate;
        c.sample.samples = 1;
        c
    }
}

/// The default variants: the dynamic ramp at three strain-rate caps (the config's, 4 times more and 4
/// times less) at the config's tolerance and at a 10 times looser one; the static solver at the
/// config's tolerance, 10 times looser and 100 times tighter.
pub fn default_variants(config: &Config) -> Vec<Variant> {
    let tol = config.equilibrium.tolerance;
    let rate = config.dynamics.max_strain_rate;
    let v = |solver, tolerance, max_strain_rate| Variant {
        solver,
        tolerance,
        max_strain_rate,
    };
    vec![
        v(Solver::Dynamic, tol, 4.0 * rate),
        v(Solver::Dynamic, tol, rate),
        v(Solver::Dynamic, tol, 0.25 * rate),
        v(Solver::Dynamic, 10.0 * tol, rate),
        v(Solver::Static, 10.0 * tol, rate),
        v(Solver::Static, tol, rate),
        v(Solver::Static, 0.01 * tol, rate),
    ]
}

/// Options of [`tradeoff`].
#[derive(Clone, Debug)]
pub struct TradeoffOptions {
    pub variants: Vec<Variant>,
    /// Tolerance of the static reference.
    pub reference_tolerance: f64,
    /// Last pressure of the ramp (`None`: `protocol.final_pressure`).
    pub until: Option<f64>,
    /// Pressure of the state the one-step traces start from (the nearest state of the reference);
    /// `None`: no traces.
    pub trace_from: Option<f64>,
    /// Simulated time (T0) the dynamic ramp and FIRE spend at most on the traced step.
    pub trace_budget: f64,
}

/// Columns of `tradeoff.csv`.
pub const TRADEOFF_COLUMNS: [&str; 14] = [
    "variant",
    "solver",
    "tolerance",
    "max_strain_rate",
    "states",
    "equilibria",
    "wall_s",
    "steps",
    "sim_time",
    "newton_iterations",
    "max_abs_dphi",
    "rms_dphi",
    "max_abs_dz",
    "rms_dz",
];

/// One variant against the reference.
#[derive(Clone, Debug)]
pub struct TradeoffRow {
    pub variant: Variant,
    pub states: usize,
    pub equilibria: usize,
    /// Wall time of the consolidation states (s).
    pub wall_s: f64,
    /// Time steps of the dynamics (the ramp's, or the static solver's relaxations): a cost that does
    /// not depend on the machine's load.
    pub steps: u64,
    /// Simulated time (T0) of those steps.
    pub sim_time: f64,
    /// Newton iterations of the static solver.
    pub newton_iterations: u64,
    pub max_abs_dphi: f64,
    pub rms_dphi: f64,
    pub max_abs_dz: f64,
    pub rms_dz: f64,
}

impl TradeoffRow {
    /// Compare the rows of a variant with the reference's, state by state (equal `P*`; states of the
    /// variant beyond the reference's ramp are left out, wall time included).
    pub fn compare(variant: Variant, rows: &[StateRow], reference: &[StateRow]) -> TradeoffRow {
        let pairs: Vec<(&StateRow, &StateRow)> = rows
            .iter()
            .filter_map(|r| {
                reference
                    .iter()
                    .find(|q| (q.p_star / r.p_star - 1.0).abs() < 1e-9)
                    .map(|q| (r, q))
            })
            .collect();
        let stats = |d: &dyn Fn(&StateRow, &StateRow) -> f64| {
            let (mut max, mut sum2) = (0.0f64, 0.0);
            for (r, q) in &pairs {
                let x = d(r, q);
                max = max.max(x.abs());
                sum2 += x * x;
            }
            (max, (sum2 / pairs.len().max(1) as f64).sqrt())
        };
        let (max_abs_dphi, rms_dphi) = stats(&|r, q| r.solid_fraction - q.solid_fraction);
        let (max_abs_dz, rms_dz) = stats(&|r, q| r.z - q.z);
        TradeoffRow {
            variant,
            states: pairs.len(),
            equilibria: pairs.iter().filter(|(r, _)| r.equilibrium).count(),
            wall_s: pairs.iter().map(|(r, _)| r.wall_s).sum(),
            steps: pairs.iter().map(|(r, _)| r.steps).sum(),
            sim_time: pairs.iter().map(|(r, _)| r.sim_time).sum(),
            newton_iterations: pairs.iter().map(|(r, _)| r.counts.newton_iterations).sum(),
            max_abs_dphi,
            rms_dphi,
            max_abs_dz,
            rms_dz,
        }
    }

    fn cells(&self) -> Vec<String> {
        let v = &self.variant;
        vec![
            v.name(),
            format!("{:?}", v.solver).to_lowercase(),
            format!("{:e}", v.tolerance),
            format!("{}", v.max_strain_rate),
            self.states.to_string(),
            self.equilibria.to_string(),
            format!("{:.2}", self.wall_s),
            self.steps.to_string(),
            format!("{:.2}", self.sim_time),
            self.newton_iterations.to_string(),
            format!("{:.6}", self.max_abs_dphi),
            format!("{:.6}", self.rms_dphi),
            format!("{:.4}", self.max_abs_dz),
            format!("{:.4}", self.rms_dz),
        ]
    }
}

/// One point of a residual trace.
#[derive(Clone, Copy, Debug)]
pub struct TracePoint {
    pub wall_s: f64,
    pub sim_time: f64,
    pub steps: u64,
    pub relative_residual: f64,
}

/// A monitor that records the residual against wall time.
struct Trace {
    start: Instant,
    points: Vec<TracePoint>,
}

impl Monitor for Trace {
    fn update(&mut self, p: &Progress) {
        if p.relative_residual.is_finite() {
            self.points.push(TracePoint {
                wall_s: self.start.elapsed().as_secs_f64(),
                sim_time: p.time,
                steps: p.steps,
                relative_residual: p.relative_residual,
            });
        }
    }
}

/// The residual of one pressure step against wall time, for each equilibrator (module docs, item 2).
pub fn step_traces(
    config: &Config,
    start: &crate::model::Packing,
    to: f64,
    tolerance: f64,
    budget: f64,
) -> Result<Vec<(String, Vec<TracePoint>)>, RunError> {
    let mut c = config.clone();
    c.equilibrium.tolerance = tolerance;
    c.equilibrium.max_time = budget;
    // FIRE has no physical time: its budget is the number of dynamics steps in `budget`.
    let g = &start.grains;
    let omega = crate::model::law::stiffest_frequency(&c.law.params(), g);
    c.fire.max_iterations = (budget * omega / c.dynamics.time_step_factor).ceil() as u64;
    let mut methods: Vec<(&str, Box<dyn Equilibrator>)> = vec![
        ("dynamic ramp", equilibrator(&c, Solver::Dynamic)),
        ("FIRE", equilibrator(&c, Solver::Fire)),
        (
            "static (Newton + relaxation)",
            Box::new(StaticEquilibrator {
                stability: None,
                ..crate::commands::run::static_equilibrator(&c)
            }),
        ),
    ];
    let mut out = Vec::new();
    for (name, eq) in methods.iter_mut() {
        let mut packing = start.clone();
        let mut trace = Trace {
            start: Instant::now(),
            points: Vec::new(),
        };
        let report = eq.equilibrate(&mut packing, Load::Isotropic { pressure: to }, &mut trace)?;
        trace.points.push(TracePoint {
            wall_s: trace.start.elapsed().as_secs_f64(),
            sim_time: report.simulated_time,
            steps: report.steps,
            relative_residual: report.residuals.relative(),
        });
        out.push((name.to_string(), trace.points));
    }
    Ok(out)
}

/// Run the comparison of the module docs into `out`.
pub fn tradeoff(
    config: &Config,
    out: &Path,
    options: &TradeoffOptions,
    run_options: &RunOptions,
) -> Result<Vec<TradeoffRow>, RunError> {
    let (_, start) = assembled_start(config, &out.join("assembly"), run_options)?;
    let plan = consolidation_plan(config, options.until);
    let reference_variant = Variant {
        solver: Solver::Static,
        tolerance: options.reference_tolerance,
        max_strain_rate: config.dynamics.max_strain_rate,
    };
    let reference = run_plan(
        &reference_variant.config(config),
        &start,
        plan.clone(),
        &out.join("reference"),
        run_options,
    )?;
    let mut rows = Vec::new();
    for v in &options.variants {
        let summary = run_plan(
            &v.config(config),
            &start,
            plan.clone(),
            &out.join(v.name()),
            run_options,
        )?;
        rows.push(TradeoffRow::compare(
            v.clone(),
            &summary.rows,
            &reference.rows,
        ));
        // Rewritten after every variant, so a long comparison shows what it has so far.
        write_table(out, &rows)?;
    }
    if rows.is_empty() {
        write_table(out, &rows)?;
    }
    if let Some(from) = options.trace_from {
        let Some(k) = (0..reference.rows.len().saturating_sub(1)).min_by(|&a, &b| {
            let d = |i: usize| (reference.rows[i].p_star / from).ln().abs();
            d(a).total_cmp(&d(b))
        }) else {
            return Ok(rows);
        };
        let state = load_state(&out.join("reference"), reference.rows[k].index)?;
        let to = reference.rows[k + 1].p_star;
        let traces = step_traces(
            config,
            &state,
            to,
            options.reference_tolerance,
            options.trace_budget,
        )?;
        let cells: Vec<Vec<String>> = traces
            .iter()
            .flat_map(|(name, points)| {
                points.iter().map(move |p| {
                    vec![
                        name.clone(),
                        format!("{:.4}", p.wall_s),
                        format!("{:.4}", p.sim_time),
                        p.steps.to_string(),
                        format!("{:.4e}", p.relative_residual),
                    ]
                })
            })
            .collect();
        write_csv(
            &out.join("step-trace.csv"),
            &["method", "wall_s", "sim_time", "steps", "relative_residual"],
            &cells,
        )?;
        let curves: Vec<Curve> = traces
            .iter()
            .enumerate()
            .map(|(k, (name, points))| Curve {
                label: name.clone(),
                points: points
                    .iter()
                    .filter(|p| p.wall_s > 0.0 && p.relative_residual > 0.0)
                    .map(|p| (p.wall_s, p.relative_residual))
                    .collect(),
                errors: None,
                style: Style::LineMarkers,
                color: k,
            })
            .collect();
        let title = format!(
            "One pressure step P* = {:.3} -> {:.3}, N = {}",
            reference.rows[k].p_star,
            to,
            state.len()
        );
        Plot {
            title: &title,
            x_label: "wall time (s)",
            y_label: "largest residual / F1",
            log_x: true,
            log_y: true,
            curves: &curves,
        }
        .save(&out.join("step-trace"))?;
    }
    Ok(rows)
}

fn write_table(out: &Path, rows: &[TradeoffRow]) -> Result<(), RunError> {
    let cells: Vec<Vec<String>> = rows.iter().map(TradeoffRow::cells).collect();
    write_csv(&out.join("tradeoff.csv"), &TRADEOFF_COLUMNS, &cells)?;
    let mut curves = Vec::new();
    for (k, solver) in [Solver::Dynamic, Solver::Static, Solver::Fire]
        .into_iter()
        .enumerate()
    {
        let points: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.variant.solver == solver && r.wall_s > 0.0 && r.rms_dphi > 0.0)
            .map(|r| (r.wall_s, r.rms_dphi))
            .collect();
        if !points.is_empty() {
            curves.push(Curve {
                label: format!("{solver:?}").to_lowercase(),
                points,
                errors: None,
                style: Style::Markers,
                color: k,
            });
        }
    }
    if curves.is_empty() {
        return Ok(());
    }
    Plot {
        title: "Consolidation curve: error against run time",
        x_label: "wall time of the consolidation (s)",
        y_label: "rms |Phi - Phi_ref| over the states",
        log_x: true,
        log_y: true,
        curves: &curves,
    }
    .save(&out.join("tradeoff"))?;
    Ok(())
}
