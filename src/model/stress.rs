//! Stress tensor, per-disk residuals and the equilibrium test (docs/MODEL.md section 5).
//!
//! `sigma = (1/A) [sum_contacts F (x) l + sum_i m_i v_i (x) v_i]` (compression positive), `P` its half
//! trace. A state is in equilibrium when, with `F1 = max(F0, a |P_target|)`, every disk's net force is
//! below `tol F1`, every net moment below `tol F1 a`, and every controlled stress component within
//! `tol F1 / a` of its target (`tol = 1e-4` by default).

use super::cell::Cell;
use super::forces::{sum_in_order, ForceState, Partition, MAX_BLOCKS};
use super::packing::Packing;
use serde::Serialize;

/// The stress tensor `[xx, xy, yx, yy]` (units of `F0/a`).
pub fn stress_tensor(packing: &Packing, forces: &ForceState) -> [f64; 4] {
    // The kinetic part block by block, the force loop's blocks (`Partition`), the virial the first
    // block's first term: the sums of the step loop, on any thread count.
    let partition = Partition::of(packing.len());
    let mut sums = [[0.0; 4]; MAX_BLOCKS];
    for (b, sum) in sums.iter_mut().enumerate().take(partition.blocks) {
        let r = partition.disks_of(b);
        let from = if b == 0 { forces.virial } else { [0.0; 4] };
        *sum = kinetic_sum(from, &packing.velocity[r.clone()], &packing.grains.mass[r]);
    }
    stress_from_blocks(&sums[..partition.blocks], &packing.cell)
}

/// The stress from the blocks' sums `sum F (x) l + sum m v (x) v` (as [`stress_tensor`] makes them),
/// added in block order, over the cell's area.
pub fn stress_from_blocks(blocks: &[[f64; 4]], cell: &Cell) -> [f64; 4] {
    let inv_area = 1.0 / cell.area();
    sum_in_order(blocks).map(|x| x * inv_area)
}

/// `from + sum m v (x) v` over the disks of velocities `velocity` and masses `mass`, in their order.
#[inline]
pub fn kinetic_sum(from: [f64; 4], velocity: &[[f64; 2]], mass: &[f64]) -> [f64; 4] {
    let mut s = from;
    for (v, m) in velocity.iter().zip(mass) {
        s[0] += m * v[0] * v[0];
        s[1] += m * v[0] * v[1];
        s[2] += m * v[1] * v[0];
        s[3] += m * v[1] * v[1];
    }
    s
}

/// Pressure `P = (sigma_11 + sigma_22) / 2`.
pub fn pressure(stress: &[f64; 4]) -> f64 {
    0.5 * (stress[0] + stress[3])
}

/// The load an equilibrium is sought under.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Load {
    /// Fixed cell: no stress is controlled.
    FixedCell,
    /// Imposed isotropic stress `sigma_11 = sigma_22 = P*` (compression positive, negative in tension).
    Isotropic { pressure: f64 },
}

impl Load {
    /// Force scale `F1 = max(F0, a |P|)` of the equilibrium criterion.
    pub fn force_scale(&self) -> f64 {
        match self {
            Load::FixedCell => 1.0,
            Load::Isotropic { pressure } => pressure.abs().max(1.0),
        }
    }

    /// Target diagonal stress, if controlled.
    pub fn target_stress(&self) -> Option<[f64; 2]> {
        match self {
            Load::FixedCell => None,
            Load::Isotropic { pressure } => Some([*pressure, *pressure]),
        }
    }
}

/// Residuals of a state against the equilibrium criterion, in absolute units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Residuals {
    pub max_force: f64,
    pub max_moment: f64,
    pub max_stress: f64,
    /// `F1` of the criterion.
    pub force_scale: f64,
}

impl Residuals {
    /// Measure the residuals of the last force evaluation under a load.
    pub fn measure(packing: &Packing, forces: &ForceState, load: &Load) -> Self {
        let max_force = forces
            .force
            .iter()
            .map(|f| (f[0] * f[0] + f[1] * f[1]).sqrt())
            .fold(0.0, f64::max);
        let max_moment = forces.torque.iter().map(|t| t.abs()).fold(0.0, f64::max);
        let max_stress = match load.target_stress() {
            None => 0.0,
            Some(target) => {
                let s = stress_tensor(packing, forces);
                (s[0] - target[0]).abs().max((s[3] - target[1]).abs())
            }
        };
        Residuals {
            max_force,
            max_moment,
            max_stress,
            force_scale: load.force_scale(),
        }
    }

    /// The equilibrium test at relative tolerance `tol` (non-finite residuals never pass).
    pub fn is_equilibrium(&self, tol: f64) -> bool {
        let bound = tol * self.force_scale;
        self.max_force < bound && self.max_moment < bound && self.max_stress < bound
    }

    /// Largest residual relative to `F1`.
    pub fn relative(&self) -> f64 {
        self.max_force.max(self.max_moment).max(self.max_stress) / self.force_scale
    }
}
