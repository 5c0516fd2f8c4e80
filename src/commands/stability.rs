//! The `stability` command: the stability of every equilibrium state of a run, from the lowest
//! eigenvalues of its symmetric tangent stiffness ([`crate::statics::stability`]), into
//! `RUN_DIR/stability.csv`.

use crate::commands::RunDir;
use crate::io::rundir::{load_state, RunRecord};
use crate::io::table::write_csv;
use crate::model::Load;
use crate::statics::stability::{dense_stability, sparse_stability};

/// Columns of `stability.csv`.
pub const STABILITY_COLUMNS: [&str; 8] = [
    "index",
    "stage",
    "p_star",
    "verdict",
    "negative_modes",
    "floppy_modes",
    "lowest_eigenvalue",
    "largest_eigenvalue",
];

/// Stability of every equilibrium state of a run (the lowest eigenvalues of the symmetric tangent
/// stiffness: dense up to --max-dofs unknowns, sparse above): writes RUN_DIR/stability.csv.
#[derive(clap::Args)]
pub struct StabilityArgs {
    #[command(flatten)]
    pub run: RunDir,
    /// Relative tolerance for zero modes.
    #[arg(long, default_value_t = 1e-9)]
    pub tol: f64,
    /// Dense eigenvalues (every one, O(n^3)) up to this many degrees of freedom; sparse (inertia test
    /// and shift-invert Lanczos for the lowest ones) beyond.
    #[arg(long, default_value_t = 5000)]
    pub max_dofs: usize,
}

/// `cohpack stability`: check each state (a line each) and write the table.
pub fn execute(args: StabilityArgs) -> anyhow::Result<()> {
    let StabilityArgs { run, tol, max_dofs } = args;
    let run = run.run;
    let record = RunRecord::load(&run)?;
    let dofs = 3 * record.config.sample.n + 2;
    let law = record.config.law.params();
    let mut rows = Vec::new();
    for row in &record.rows {
        let packing = load_state(&run, row.index)?;
        let load = Load::Isotropic {
            pressure: row.p_star,
        };
        let r = if dofs <= max_dofs {
            dense_stability(&law, &packing, load, tol, 3)
        } else {
            sparse_stability(&law, &packing, load, tol, 6)
        };
        println!(
            "state {:>3} P* = {:.4}: {:?}, {} negative, {} zero modes, lowest {:.3e}",
            row.index, row.p_star, r.verdict, r.negative_modes, r.floppy_modes, r.lowest[0]
        );
        rows.push(vec![
            row.index.to_string(),
            row.stage.clone(),
            format!("{:.6}", row.p_star),
            format!("{:?}", r.verdict).to_lowercase(),
            r.negative_modes.to_string(),
            r.floppy_modes.to_string(),
            format!("{:.6e}", r.lowest[0]),
            format!("{:.6e}", r.largest),
        ]);
    }
    write_csv(&run.join("stability.csv"), &STABILITY_COLUMNS, &rows)?;
    Ok(())
}
