//! The `unload` command: an unloading ramp from a saved state of a run, into a run directory of its
//! own (the run's config, a plan of decreasing `P*` down to `--to`), resumable like any run.

use crate::commands::run::{print_summary, resume_plan, run_plan, RunOptions, SampleSummary};
use crate::commands::{run_options, ArgHelp, Output, Quiet, Resume, RunDir};
use crate::equilibrium::Solver;
use crate::io::config::ConfigError;
use crate::io::rundir::{load_state, RunError, RunRecord};
use crate::protocol::PlannedState;
use anyhow::Context;
use std::path::Path;

/// Unload a saved state of a run: decrease P* step by step (the run's steps per decade) down to --to.
#[derive(clap::Args)]
#[command(
    arg_help("run", "The run directory holding the state"),
    arg_help("out", "Output directory of the unloading run"),
    arg_help("resume", "Continue an unloading run in --out")
)]
pub struct UnloadArgs {
    #[command(flatten)]
    pub run: RunDir,
    /// Index of the state to start from (the `index` column of states.csv).
    #[arg(long)]
    pub state: usize,
    /// Last pressure P* of the unloading ramp.
    #[arg(long)]
    pub to: f64,
    /// The equilibrator of the unloading ramp (default: the run's `equilibrium.solver`): `static`
    /// solves each elastic unloading step by Newton alone; `dynamic` or `fire`.
    #[arg(long, value_parser = ["static", "dynamic", "fire"])]
    pub solver: Option<String>,
    /// Override a key of the run's config for the unloading ramp: --set section.key=value (repeatable).
    #[arg(long)]
    pub set: Vec<String>,
    #[command(flatten)]
    pub output: Output,
    #[command(flatten)]
    pub resume: Resume,
    #[command(flatten)]
    pub quiet: Quiet,
}

/// `cohpack unload`: run (or resume) the ramp and print its summary line.
pub fn execute(args: UnloadArgs) -> anyhow::Result<()> {
    let (run, state, out) = (&args.run.run, args.state, &args.output.out);
    let solver = args.solver.as_deref().map(|s| match s {
        "static" => Solver::Static,
        "fire" => Solver::Fire,
        _ => Solver::Dynamic,
    });
    let s = run_unloading(
        run,
        state,
        args.to,
        solver,
        &args.set,
        out,
        &run_options(&args.resume, &args.quiet),
    )
    .with_context(|| {
        format!(
            "unload state {state} of {} into {}",
            run.display(),
            out.display()
        )
    })?;
    print_summary(&[s]);
    Ok(())
}

/// Start (or resume) an unloading ramp from state `state` of the run in `run_dir`, down to `to`, into
/// `out` (the run's config, with `solver` as its `equilibrium.solver` if given; `protocol.steps_per_decade`
/// sets the step), with the overrides `set` (`section.key=value`). A resumed ramp keeps the config it
/// was started with, unless given new ones.
pub fn run_unloading(
    run_dir: &Path,
    state: usize,
    to: f64,
    solver: Option<Solver>,
    set: &[String],
    out: &Path,
    options: &RunOptions,
) -> Result<SampleSummary, RunError> {
    let record = RunRecord::load(run_dir)?;
    let mut config = record.config;
    let stored = out.join("config.toml");
    if out.join("checkpoint.json").exists() && stored.exists() {
        config = crate::io::config::Config::from_file(&stored, &[])?;
    }
    if let Some(solver) = solver {
        config.equilibrium.solver = solver;
    }
    if !set.is_empty() {
        config = crate::io::config::Config::from_toml(&config.to_toml(), "the run's config", set)?;
    }
    if !out.join("checkpoint.json").exists() {
        let row = record.rows.get(state).ok_or_else(|| RunError::Input {
            path: run_dir.join("states.csv").display().to_string(),
            message: format!(
                "there is no state {state} (the run has {} states)",
                record.rows.len()
            ),
        })?;
        if !(to.is_finite() && to > 0.0 && to < row.p_star) {
            return Err(RunError::Config(ConfigError::Value {
                key: "--to".into(),
                expected: format!("a pressure in (0, {}) (below the state's P*)", row.p_star),
                got: to.to_string(),
            }));
        }
        let packing = load_state(run_dir, state)?;
        let states: Vec<PlannedState> =
            crate::protocol::ramp(row.p_star, to, config.protocol.steps_per_decade)
                .into_iter()
                .skip(1)
                .map(|pressure| PlannedState {
                    stage: crate::protocol::Stage::Unloading,
                    pressure,
                })
                .collect();
        return run_plan(&config, &packing, states, out, options);
    } else if !options.resume {
        return Err(RunError::Exists {
            dir: out.display().to_string(),
        });
    }
    resume_plan(&config, out, options)
}
