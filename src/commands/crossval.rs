//! The `crossval` command: cross-validation of the two equilibrators. The same consolidation ramp
//! (docs/MODEL.md section 7.4) from the same assembled state, once with the dynamic ramp and once with the
//! static solver, each dynamic state re-checked with the static residual and the stability test.
//!
//! Layout of `DIR` (each a run directory of its own, resumable):
//! - `assembly/`: gas, aggregation and assembly at `protocol.assembly_pressure` (dynamics);
//! - `dynamic/`, `static/`: the consolidation ramp from that assembled state with each solver;
//! - `crossval.csv` (columns [`CROSSVAL_COLUMNS`]) and `crossval.svg` / `crossval.png`, Phi(P*) from both.

use crate::commands::run::{run_plan, run_sample, RunOptions, SampleSummary};
use crate::commands::{run_options, ArgHelp, ConfigSource, Output, Quiet, Resume};
use crate::io::config::{Config, Solver};
use crate::io::plot::{Chart, Series};
use crate::io::rundir::{load_state, RunError, StateRow};
use crate::io::table::write_csv;
use crate::model::{Load, Packing};
use crate::protocol::{ramp, PlannedState, Stage};
use crate::statics::assemble::StaticProblem;
use crate::statics::newton::relative_residual;
use anyhow::Context;
use std::path::Path;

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
}

/// `cohpack crossval`: run the comparison and print its largest difference and the wall times.
pub fn execute(args: CrossvalArgs) -> anyhow::Result<()> {
    let config = args.config.load()?;
    let out = &args.output.out;
    let rows = crossval(&config, out, &run_options(&args.resume, &args.quiet))
        .with_context(|| format!("cross-validation into {}", out.display()))?;
    let worst = rows.iter().map(|r| r.delta_phi().abs()).fold(0.0, f64::max);
    let wall = |f: fn(&CrossRow) -> f64| rows.iter().skip(1).map(f).sum::<f64>();
    let (wd, ws) = (wall(|r| r.dynamic.wall_s), wall(|r| r.stat.wall_s));
    println!(
        "{}: {} states, largest |Phi_static - Phi_dynamic| = {worst:.4}; consolidation wall time dynamic {wd:.1} s, static {ws:.1} s (x{:.2})",
        out.join("crossval.csv").display(),
        rows.len(),
        wd / ws
    );
    Ok(())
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
    let law = config.law.params();
    let first = assembled.rows[0].clone();
    let mut rows = Vec::new();
    for (k, (d, s)) in std::iter::once((&first, &first))
        .chain(ramps[0].rows.iter().zip(&ramps[1].rows))
        .enumerate()
    {
        let packing = if k == 0 {
            start.clone()
        } else {
            load_state(&out.join("dynamic"), d.index)?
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
