//! The force loop: the law of [`super::law`] applied to every pair of a neighbour list.
//!
//! For each pair it computes the geometry (branch vector, gap, frame), the relative motion over the
//! increment (`dh/dt`, `du_T`, `d(theta_j - theta_i)`, MODEL.md section 4, with the affine velocity
//! `D l` of the deforming cell included), updates the contact history and sums the forces on the disks,
//! the torques and the contact part of the stress, `sum F (x) l` (MODEL.md section 5).
//! Sums run in pair order, so the result depends on the configuration only.
//!
//! `ROLLING` and `ADHESION` are compile-time switches: a scene without rolling resistance or adhesion
//! runs a loop with that physics compiled out.

use super::law::{contact_force, ContactHistory, LawParams, PairIncrement};
use super::neighbors::NeighborList;
use super::packing::Packing;

/// Forces, torques and contact virial of one evaluation.
#[derive(Clone, Debug, Default)]
pub struct ForceState {
    pub force: Vec<[f64; 2]>,
    pub torque: Vec<f64>,
    /// `sum F_a l_b` over interacting pairs: `[xx, xy, yx, yy]`.
    pub virial: [f64; 4],
    /// Closed contacts after this evaluation.
    pub contacts: usize,
}

impl ForceState {
    pub fn new(n: usize) -> Self {
        ForceState {
            force: vec![[0.0; 2]; n],
            torque: vec![0.0; n],
            virial: [0.0; 4],
            contacts: 0,
        }
    }
}

/// Evaluate all forces for the packing's positions, advancing the contact history by the motion over
/// `dt` at the packing's (peculiar) velocities and cell strain rate.
pub fn compute_forces(
    law: &LawParams,
    packing: &Packing,
    list: &mut NeighborList,
    dt: f64,
    out: &mut ForceState,
) {
    match (law.has_rolling(), law.has_adhesion()) {
        (true, true) => compute_forces_with::<true, true>(law, packing, list, dt, out),
        (true, false) => compute_forces_with::<true, false>(law, packing, list, dt, out),
        (false, true) => compute_forces_with::<false, true>(law, packing, list, dt, out),
        (false, false) => compute_forces_with::<false, false>(law, packing, list, dt, out),
    }
}

/// [`compute_forces`] with the scene's physics chosen at compile time.
pub fn compute_forces_with<const ROLLING: bool, const ADHESION: bool>(
    law: &LawParams,
    packing: &Packing,
    list: &mut NeighborList,
    dt: f64,
    out: &mut ForceState,
) {
    let n = packing.len();
    out.force.clear();
    out.force.resize(n, [0.0; 2]);
    out.torque.clear();
    out.torque.resize(n, 0.0);
    let [l0, l1] = packing.cell.lengths;
    let [e0, e1] = packing.strain_rate;
    let range = if ADHESION { law.adhesion_range } else { 0.0 };
    let f0 = law.adhesion_force;
    let inv_range = if ADHESION {
        1.0 / law.adhesion_range
    } else {
        0.0
    };
    let s = &packing.position;
    let v = &packing.velocity;
    let w = &packing.angular_velocity;
    let radius = &packing.grains.radius;
    let force = &mut out.force;
    let torque = &mut out.torque;
    let mut virial = [0.0f64; 4];
    let mut contacts = 0usize;

    let NeighborList {
        pairs,
        shift,
        dashpot,
        in_contact,
        tangential_force,
        rolling_moment,
        ..
    } = list;

    for k in 0..pairs.len() {
        let [i, j] = pairs[k];
        let (i, j) = (i as usize, j as usize);
        let (si, sj, sh) = (s[i], s[j], shift[k]);
        let lx = l0 * (sj[0] - si[0] + sh[0]);
        let ly = l1 * (sj[1] - si[1] + sh[1]);
        let d2 = lx * lx + ly * ly;
        let (ri, rj) = (radius[i], radius[j]);
        let touch = ri + rj;
        let reach = touch + range;
        if d2 >= reach * reach {
            if in_contact[k] {
                in_contact[k] = false;
                tangential_force[k] = 0.0;
                if ROLLING {
                    rolling_moment[k] = 0.0;
                }
            }
            continue;
        }
        let d = d2.sqrt();
        let inv_d = 1.0 / d;
        let (nx, ny) = (lx * inv_d, ly * inv_d);
        let gap = d - touch;
        let (fx, fy);
        if ADHESION && gap > 0.0 {
            // Distant attractive pair: adhesion only, no history.
            if in_contact[k] {
                in_contact[k] = false;
                tangential_force[k] = 0.0;
                if ROLLING {
                    rolling_moment[k] = 0.0;
                }
            }
            let fn_ = -f0 * (1.0 - gap * inv_range);
            fx = fn_ * nx;
            fy = fn_ * ny;
        } else {
            let (tx, ty) = (-ny, nx);
            let (vi, vj) = (v[i], v[j]);
            let vrx = vj[0] - vi[0] + e0 * lx;
            let vry = vj[1] - vi[1] + e1 * ly;
            let gap_rate = vrx * nx + vry * ny;
            let mut increment = PairIncrement {
                gap_rate,
                tangential_displacement: (vrx * tx + vry * ty - (ri * w[i] + rj * w[j])) * dt,
                relative_rotation: if ROLLING { (w[j] - w[i]) * dt } else { 0.0 },
            };
            let mut history = ContactHistory {
                tangential_force: tangential_force[k],
                rolling_moment: if ROLLING { rolling_moment[k] } else { 0.0 },
            };
            if !in_contact[k] {
                // A contact is born with unstretched springs.
                in_contact[k] = true;
                history = ContactHistory::default();
                increment.tangential_displacement = 0.0;
                increment.relative_rotation = 0.0;
            }
            let pf =
                contact_force::<ROLLING, ADHESION>(law, gap, &increment, dashpot[k], &mut history);
            tangential_force[k] = history.tangential_force;
            if ROLLING {
                rolling_moment[k] = history.rolling_moment;
            }
            contacts += 1;
            fx = pf.normal_force * nx + pf.tangential_force * tx;
            fy = pf.normal_force * ny + pf.tangential_force * ty;
            torque[i] -= ri * pf.tangential_force + pf.rolling_moment;
            torque[j] += pf.rolling_moment - rj * pf.tangential_force;
        }
        force[j][0] += fx;
        force[j][1] += fy;
        force[i][0] -= fx;
        force[i][1] -= fy;
        virial[0] += fx * lx;
        virial[1] += fx * ly;
        virial[2] += fy * lx;
        virial[3] += fy * ly;
    }
    out.virial = virial;
    out.contacts = contacts;
}
