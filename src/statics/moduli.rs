//! Elastic moduli of an equilibrium state: the stiffness of the periodic cell's two strains
//! (docs/MODEL.md section 8, "Elastic moduli").
//!
//! The cell of the model is rectangular, `L_k = L_k^ref (1 + eps_k)`, and its two strains are degrees
//! of freedom of the static problem ([`super::assemble`]). Their row of the residual is
//! `R_k = A_ref (1 + eps_other) (sigma_kk - sigma_ext)` (stress compressive positive), so at an
//! equilibrium `-dR_k / d eps_l = -A_ref d sigma_kk / d eps_l`: the moduli
//!
//! `C_kl = -d sigma_kk / d eps_l = S_kl / A_ref`,
//!
//! with `S` the cell's block of the tangent `K = -dR/dq`
//! - **relaxed**: after the disks' displacements and rotations have relaxed, the Schur complement
//!   `S = K_cc - K_cd A^-1 K_dc` of the disks' block `A` (sparse solves with the factorisation of the
//!   static solver, [`super::linear`]);
//! - **affine** (Voigt): `S = K_cc`, every disk carried with the cell.
//!
//! `C11`, `C22` (axial) and `C12`, `C21` (cross) are reported; the 2D bulk modulus of the relaxed cell is
//! `B = (C11 + C12 + C21 + C22) / 4` (`dP = -B d(ln A)` under `eps_1 = eps_2`). The model's cell has no
//! shear degree of freedom: the shear modulus `C66 = d tau / d gamma` is that of a fixed cell whose
//! periodic images are sheared, `x -> x + gamma y` ([`StaticProblem::with_cell_shear`]), condensed the
//! same way from the coupling of `gamma` with the disks ([`StaticProblem::shear_coupling`]: the Schur
//! complement `K_gg - K_gd A^-1 K_dg`, one more solve with the same factorisation), beside its affine
//! value `K_gg`; [`probe_shear_modulus`] checks it by a shear probe.
//!
//! A contact whose tangential force (or rolling moment) sits at its cap has two tangents: the **loading**
//! branch (it slides on: the consistent tangent of [`crate::model::law::Tangent::Consistent`], not
//! symmetric, solved by LU) and the **elastic** branch (it sticks: the springs' own stiffness, symmetric,
//! solved by `L D L^T`). They differ only where such contacts exist; both are offered.
//!
//! Two checks, by strain probes: [`probe_moduli`], the fixed cell strained by `+-delta` along each axis
//! (the springs incremental from the state's, so they see the affine motion), Newton on the disks to a
//! tight tolerance, and the central difference of the measured stress; [`dynamic_probe_moduli`], the
//! same strain imposed on the dynamics at a slow rate over one `T0`, then the fixed cell brought to
//! equilibrium by the DEM (drag from the start: an elastic response does not depend on how its
//! motion is damped).

use super::assemble::StaticProblem;
use super::linear::{LinearSolver, TangentSolver};
use super::newton::{solve_increment, NewtonOutcome, NewtonParams};
use crate::dynamics::{DynamicEquilibrator, DynamicsParams, Integrator};
use crate::equilibrium::{Equilibrator, Silent};
use crate::model::law::Tangent;
use crate::model::stress::pressure;
use crate::model::{LawParams, Load, Packing};
use serde::{Deserialize, Serialize};

/// Which tangent a contact at its cap takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Branch {
    /// It slides on (consistent tangent).
    Loading,
    /// It sticks (the springs' stiffness).
    Elastic,
}

/// The moduli of the cell (units of `F0/a`), `C[k][l] = -d sigma_kk / d eps_l`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CellModuli {
    pub relaxed: [[f64; 2]; 2],
    pub affine: [[f64; 2]; 2],
    /// The shear modulus `C66 = d tau / d gamma` of the fixed cell under a simple shear of its
    /// periodic images, relaxed (the Schur complement of the disks' block) and affine.
    pub c66: f64,
    pub c66_affine: f64,
}

/// The 2D bulk modulus `(C11 + C12 + C21 + C22) / 4` of a modulus matrix.
pub fn bulk(c: &[[f64; 2]; 2]) -> f64 {
    0.25 * (c[0][0] + c[0][1] + c[1][0] + c[1][1])
}

/// The stress tensor (`[s11, s12, s21, s22]`, compressive positive) of a packing at rest.
pub fn stress_at_rest(law: &LawParams, packing: &Packing) -> Result<[f64; 4], String> {
    let mut p = packing.clone();
    p.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
    p.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
    p.strain_rate = [0.0; 2];
    let it = Integrator::new(*law, DynamicsParams::default(), &mut p).map_err(|e| e.to_string())?;
    Ok(it.stress(&p))
}

/// The relaxed and affine moduli of `packing` (an equilibrium state) on `branch` (module docs).
pub fn cell_moduli(
    law: &LawParams,
    packing: &Packing,
    branch: Branch,
) -> Result<CellModuli, String> {
    let p = pressure(&stress_at_rest(law, packing)?);
    let problem = StaticProblem::new(*law, Load::Isotropic { pressure: p }, packing, 0.0);
    let q = vec![0.0; problem.dofs()];
    let (tangent_kind, solver) = match branch {
        Branch::Loading => (Tangent::Consistent, LinearSolver::Lu),
        Branch::Elastic => (Tangent::Elastic, LinearSolver::Ldlt),
    };
    let e = problem.evaluate_with(&q, true, tangent_kind);
    let pattern = problem.pattern();
    // Rattlers and floppy modes make the disks' block singular; they do not couple to the cell, so a
    // damping of 1e-12 of the largest diagonal stiffness on the disks holds them without moving the
    // moduli. The cell's own rows are not damped.
    let disks = 3 * packing.len();
    let mut diagonal = vec![0.0; problem.dofs()];
    for (entry, v) in pattern.iter().zip(&e.stiffness) {
        if entry.row == entry.col {
            diagonal[entry.row] += v;
        }
    }
    let largest = diagonal.iter().map(|d| d.abs()).fold(0.0, f64::max);
    let damping: Vec<f64> = (0..problem.dofs())
        .map(|k| if k < disks { 1e-12 * largest } else { 0.0 })
        .collect();
    let mut tangent = TangentSolver::with_pattern(&problem, &pattern, solver)?;
    tangent.factorise(&e.stiffness, &damping)?;
    let shear = problem.shear_coupling(&q, tangent_kind);
    let solved = tangent.solve_disks(&shear.disks);
    let relaxed_shear = shear.stiffness - dot(&shear.back, &solved);
    let area = packing.cell.area();
    let scale = |s: [[f64; 2]; 2]| s.map(|row| row.map(|v| v / area));
    Ok(CellModuli {
        relaxed: scale(tangent.condensed_cell_stiffness()),
        affine: scale(tangent.cell_block()),
        c66: relaxed_shear / area,
        c66_affine: shear.stiffness / area,
    })
}

/// The moduli by a strain probe: the fixed cell strained by `+-delta` along each axis from `packing`,
/// the disks brought to equilibrium by Newton to `tolerance` (relative to `F0`), and
/// `C_kl = -(sigma_kk(+delta e_l) - sigma_kk(-delta e_l)) / (2 delta)`.
pub fn probe_moduli(
    law: &LawParams,
    packing: &Packing,
    delta: f64,
    tolerance: f64,
) -> Result<[[f64; 2]; 2], String> {
    central_difference(delta, |strain| {
        let problem = StaticProblem::with_cell_strain(*law, packing, strain, 0.05);
        let (q, report) = solve_increment(&problem, tolerance, &NewtonParams::default());
        if report.outcome != NewtonOutcome::Converged {
            return Err(format!(
                "strain probe {strain:?}: Newton {} at {:.2e} F0",
                report.outcome, report.relative_residual
            ));
        }
        stress_at_rest(law, &problem.packing_at(&q))
    })
}

/// `C_kl = -(sigma_kk(+delta e_l) - sigma_kk(-delta e_l)) / (2 delta)` from the stress that
/// `stress_under` measures under each cell strain.
fn central_difference(
    delta: f64,
    mut stress_under: impl FnMut([f64; 2]) -> Result<[f64; 4], String>,
) -> Result<[[f64; 2]; 2], String> {
    let mut c = [[0.0; 2]; 2];
    for l in 0..2 {
        let mut stress = Vec::new();
        for sign in [1.0, -1.0] {
            let mut strain = [0.0; 2];
            strain[l] = sign * delta;
            stress.push(stress_under(strain)?);
        }
        for (k, row) in c.iter_mut().enumerate() {
            let diagonal = 3 * k;
            row[l] = -(stress[0][diagonal] - stress[1][diagonal]) / (2.0 * delta);
        }
    }
    Ok(c)
}

/// The moduli by a dynamic strain probe (module docs): each strain `+-delta e_l` reached at a constant
/// rate over `T0`, then the fixed cell equilibrated by the dynamics to `tolerance` (relative to `F0`)
/// within `max_time`; `C_kl` from the central difference of the stress.
pub fn dynamic_probe_moduli(
    law: &LawParams,
    dynamics: &DynamicsParams,
    packing: &Packing,
    delta: f64,
    tolerance: f64,
    max_time: f64,
) -> Result<[[f64; 2]; 2], String> {
    let params = DynamicsParams {
        drag_delay: 0.0,
        ..*dynamics
    };
    central_difference(delta, |strain| {
        let mut p = packing.clone();
        p.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
        p.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
        let mut it = Integrator::new(*law, params, &mut p).map_err(|e| e.to_string())?;
        let steps = (1.0 / it.dt).ceil() as u64;
        let rates = strain.map(|e| (1.0 + e).ln() / (steps as f64 * it.dt));
        it.run_at_strain_rates(&mut p, rates, params.drag, steps)
            .map_err(|e| e.to_string())?;
        // The springs the ramp loaded go on into the relaxation.
        it.store_history(&mut p);
        p.strain_rate = [0.0; 2];
        let report = DynamicEquilibrator {
            law: *law,
            params,
            tolerance,
            check_interval: 200,
            max_time,
        }
        .equilibrate(&mut p, Load::FixedCell, &mut Silent)
        .map_err(|e| e.to_string())?;
        if !report.equilibrium {
            return Err(format!(
                "dynamic strain probe {strain:?}: no equilibrium within {max_time} T0 \
                 (residual {:.2e} F0)",
                report.residuals.relative()
            ));
        }
        stress_at_rest(law, &p)
    })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The shear modulus `C66 = d tau / d gamma` by a static shear probe: the periodic images sheared by
/// `+-delta` (`x -> x + gamma y`, [`StaticProblem::with_cell_shear`]) at a fixed cell, Newton on the
/// disks to `tolerance`, and the central difference of the shear stress `tau = -(s12 + s21) / 2`
/// (tensile positive): the check of the condensed [`CellModuli::c66`].
pub fn probe_shear_modulus(
    law: &LawParams,
    packing: &Packing,
    delta: f64,
    tolerance: f64,
) -> Result<f64, String> {
    let mut tau = Vec::new();
    for sign in [1.0, -1.0] {
        let problem = StaticProblem::with_cell_shear(*law, packing, sign * delta, 0.05);
        let (q, report) = solve_increment(&problem, tolerance, &NewtonParams::default());
        if report.outcome != NewtonOutcome::Converged {
            return Err(format!(
                "shear probe {:+e}: Newton {} at {:.2e} F0",
                sign * delta,
                report.outcome,
                report.relative_residual
            ));
        }
        let s = problem.virial_stress(&q);
        tau.push(-0.5 * (s[1] + s[2]));
    }
    Ok((tau[0] - tau[1]) / (2.0 * delta))
}
