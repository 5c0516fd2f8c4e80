//! The `refine` command: every state of a run refined by damped Newton to a tight tolerance (a precise
//! equilibrium, and a check that the saved state lies next to one).

use crate::commands::RunDir;
use crate::io::rundir::{load_state, RunError, RunRecord};
use crate::io::snapshot;
use crate::io::table::write_csv;
use crate::model::Load;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Refine every state of a run with damped Newton to a tight tolerance (precise equilibrium):
/// writes states/state-NNN-refined.json and RUN_DIR/refined.csv.
#[derive(clap::Args)]
pub struct RefineArgs {
    #[command(flatten)]
    pub run: RunDir,
    /// Relative tolerance of the refined states (residuals below tol F1).
    #[arg(long, default_value_t = 1e-10)]
    pub tol: f64,
}

/// `cohpack refine`: refine the states and print a line per state.
pub fn execute(args: RefineArgs) -> anyhow::Result<()> {
    for r in refine_states(&args.run.run, args.tol)? {
        println!(
            "state {:>3} P* = {:.4}: {} in {} iterations, residual {:.2e} -> {:.2e} F1, Phi {:.6} -> {:.6}, largest move {:.2e} a, {:.2} s",
            r.index,
            r.p_star,
            r.outcome,
            r.iterations,
            r.residual_before,
            r.residual_after,
            r.solid_fraction_before,
            r.solid_fraction_after,
            r.largest_displacement,
            r.wall_s
        );
    }
    Ok(())
}

/// One state of a run refined by Newton (see [`refine_states`]).
#[derive(Clone, Debug, Serialize)]
pub struct RefinedState {
    pub index: usize,
    pub p_star: f64,
    pub outcome: String,
    pub iterations: usize,
    pub residual_before: f64,
    pub residual_after: f64,
    pub solid_fraction_before: f64,
    pub solid_fraction_after: f64,
    /// Largest displacement of a disk from the saved state (units of `a`).
    pub largest_displacement: f64,
    pub wall_s: f64,
}

/// Refine every saved state of a run to a tighter tolerance with damped Newton at the state's `P*`
/// (a precise equilibrium, and a check that the saved state lies next to one). Writes
/// `states/state-NNN-refined.json` for the converged ones and `refined.csv`.
pub fn refine_states(dir: &Path, tolerance: f64) -> Result<Vec<RefinedState>, RunError> {
    use crate::statics::assemble::StaticProblem;
    use crate::statics::newton::{solve_increment, NewtonOutcome, NewtonParams};
    let record = RunRecord::load(dir)?;
    let law = record.config.law.params();
    let mut out = Vec::new();
    for row in &record.rows {
        let t0 = Instant::now();
        let packing = load_state(dir, row.index)?;
        let load = Load::Isotropic {
            pressure: row.p_star,
        };
        let problem = StaticProblem::new(law, load, &packing, 0.05);
        let zero = vec![0.0; problem.dofs()];
        let before = crate::statics::newton::relative_residual(&problem, &zero);
        let (q, report) = solve_increment(&problem, tolerance, &NewtonParams::default());
        let refined = problem.packing_at(&q);
        let n = packing.len();
        let largest_displacement = (0..n)
            .map(|i| q[3 * i].hypot(q[3 * i + 1]))
            .fold(0.0, f64::max);
        if report.outcome == NewtonOutcome::Converged {
            snapshot::save(
                &dir.join(format!("states/state-{:03}-refined.json", row.index)),
                &refined,
            )?;
        }
        out.push(RefinedState {
            index: row.index,
            p_star: row.p_star,
            outcome: report.outcome.to_string(),
            iterations: report.iterations,
            residual_before: before,
            residual_after: report.relative_residual,
            solid_fraction_before: packing.solid_fraction(),
            solid_fraction_after: refined.solid_fraction(),
            largest_displacement,
            wall_s: t0.elapsed().as_secs_f64(),
        });
    }
    let cells: Vec<Vec<String>> = out
        .iter()
        .map(|r| {
            vec![
                r.index.to_string(),
                format!("{:.6}", r.p_star),
                format!("\"{}\"", r.outcome),
                r.iterations.to_string(),
                format!("{:.3e}", r.residual_before),
                format!("{:.3e}", r.residual_after),
                format!("{:.6}", r.solid_fraction_before),
                format!("{:.6}", r.solid_fraction_after),
                format!("{:.3e}", r.largest_displacement),
                format!("{:.3}", r.wall_s),
            ]
        })
        .collect();
    write_csv(
        &dir.join("refined.csv"),
        &[
            "index",
            "p_star",
            "outcome",
            "iterations",
            "residual_before",
            "residual_after",
            "solid_fraction_before",
            "solid_fraction_after",
            "largest_displacement",
            "wall_s",
        ],
        &cells,
    )?;
    Ok(out)
}
