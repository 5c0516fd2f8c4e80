//! FIRE 2.0 relaxation to equilibrium (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020)), in
//! mass-weighted coordinates, with the same force loop as the dynamics.
//!
//! The degrees of freedom are the disk positions and rotations and, under an imposed stress, the cell
//! strains (generalized force `Q_k = A (sigma_kk - sigma_ext)` on `eps_k`, inertia `M_c L_k^2` as in the
//! dynamics). Each iteration: the power `P = F . v` of the disks decides whether the pseudo time step grows
//! (`P > 0` for more than `n_delay` iterations: `dt *= f_inc` up to `dt_max`, `alpha *= f_alpha`) or
//! the motion stops (`P <= 0`: `v = 0`, `dt *= f_dec` down to `dt_min`, `alpha = alpha_start`); then
//! semi-implicit Euler with the FIRE mixing `v <- (1 - alpha) v + alpha |v| F / |F|` (norms in
//! mass-weighted coordinates). Each cell strain is moved by the same Euler step but stopped on its own
//! power (`Q_k eps_dot_k < 0`, quick-min): with the disks' frequent restarts it would otherwise never
//! gather speed. The relative move of contacting disks per iteration (non-affine
//! translation, rim rotation, and the cell strain times a contact's length) is capped at
//! `max_displacement` (well below `D0` and `|h0|`) by scaling the whole move, so the history is updated along the
//! path exactly as in the dynamics (increments `v dt`, the same return mapping). The normal dashpot is
//! switched off: it would only add dissipation. The stop is on the residuals of docs/MODEL.md section 5 (forces,
//! moments, stress; the kinetic part of the stress is not counted), never on the energy.

use crate::dynamics::DynamicsParams;
use crate::equilibrium::{Equilibrator, EquilibriumReport, Monitor, Progress, SolverError};
use crate::model::forces::{compute_forces, ForceState};
use crate::model::law::stiffest_frequency;
use crate::model::neighbors::NeighborList;
use crate::model::params::{at_least_one, positive, InvalidParameter};
use crate::model::stress::pressure;
use crate::model::{LawParams, Load, Packing, Residuals};
use serde::{Deserialize, Serialize};

/// FIRE 2.0 parameters; time steps in units of the dynamics' `dt` (`time_step_factor / omega_max`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FireParams {
    pub dt_start: f64,
    pub dt_max: f64,
    pub dt_min: f64,
    pub n_delay: u32,
    pub f_inc: f64,
    pub f_dec: f64,
    pub alpha_start: f64,
    pub f_alpha: f64,
    /// Largest move of a disk per iteration (units of `a`).
    pub max_displacement: f64,
    /// Give up after this many iterations per state.
    pub max_iterations: u64,
}

impl FireParams {
    /// Check every value (keys relative to `[fire]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        for (key, value) in [
            ("dt_start", self.dt_start),
            ("dt_max", self.dt_max),
            ("dt_min", self.dt_min),
            ("f_inc", self.f_inc),
            ("f_dec", self.f_dec),
            ("alpha_start", self.alpha_start),
            ("f_alpha", self.f_alpha),
            ("max_displacement", self.max_displacement),
        ] {
            positive(key, value)?;
        }
        at_least_one("max_iterations", self.max_iterations as f64)
    }
}

impl Default for FireParams {
    fn default() -> Self {
        FireParams {
            dt_start: 1.0,
            dt_max: 10.0,
            dt_min: 0.02,
            n_delay: 20,
            f_inc: 1.1,
            f_dec: 0.5,
            alpha_start: 0.25,
            f_alpha: 0.99,
            max_displacement: 1e-6,
            max_iterations: 50_000_000,
        }
    }
}

/// FIRE as an [`Equilibrator`].
pub struct FireEquilibrator {
    pub law: LawParams,
    pub params: FireParams,
    /// Skin, cell mass and strain-rate cap come from the dynamics' parameters.
    pub dynamics: DynamicsParams,
    pub tolerance: f64,
    /// Iterations between two checks of the criterion.
    pub check_interval: u64,
}

impl Equilibrator for FireEquilibrator {
    fn name(&self) -> &'static str {
        "fire"
    }

    fn equilibrate(
        &mut self,
        packing: &mut Packing,
        load: Load,
        monitor: &mut dyn Monitor,
    ) -> Result<EquilibriumReport, SolverError> {
        let mut law = self.law;
        law.damping_ratio = 0.0;
        let fp = self.params;
        let g = packing.grains.clone();
        let n = packing.len();
        let omega = stiffest_frequency(&law, &g);
        let unit_dt = self.dynamics.time_step_factor / omega;
        let (dt_max, dt_min) = (fp.dt_max * unit_dt, fp.dt_min * unit_dt);
        let mut dt = fp.dt_start * unit_dt;
        let mut alpha = fp.alpha_start;
        let mut positive = 0u32;
        let target = load.target_stress();
        let cell_mass = self.dynamics.cell_inertia(&g);

        packing.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
        packing.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
        packing.strain_rate = [0.0; 2];
        let mut list = NeighborList::new(self.dynamics.skin);
        list.build(packing, &law)
            .map_err(crate::equilibrium::DynamicsError::from)?;
        let mut forces = ForceState::new(n);
        compute_forces(&law, packing, &mut list, 0.0, &mut forces);
        let cell_force = |p: &Packing, f: &ForceState| -> [f64; 2] {
            match target {
                None => [0.0; 2],
                Some(t) => [
                    f.virial[0] - t[0] * p.cell.area(),
                    f.virial[3] - t[1] * p.cell.area(),
                ],
            }
        };
        let mut residuals = static_residuals(packing, &forces, &load);
        let mut iterations = 0u64;
        while !residuals.is_equilibrium(self.tolerance) && iterations < fp.max_iterations {
            for _ in 0..self.check_interval {
                let q = cell_force(packing, &forces);
                // Power, in physical units (the sign is all that matters).
                let mut power = 0.0;
                for i in 0..n {
                    let (f, v) = (forces.force[i], packing.velocity[i]);
                    power +=
                        f[0] * v[0] + f[1] * v[1] + forces.torque[i] * packing.angular_velocity[i];
                }
                // The cell strains stop on their own power (quick-min), so that the many restarts of
                // the disks do not pin the cell.
                for (rate, force) in packing.strain_rate.iter_mut().zip(&q) {
                    if *rate * force < 0.0 {
                        *rate = 0.0;
                    }
                }
                if power > 0.0 {
                    positive += 1;
                    if positive > fp.n_delay {
                        dt = (dt * fp.f_inc).min(dt_max);
                        alpha *= fp.f_alpha;
                    }
                } else {
                    positive = 0;
                    dt = (dt * fp.f_dec).max(dt_min);
                    alpha = fp.alpha_start;
                    packing.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
                    packing.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
                }
                // Semi-implicit Euler, then the mixing, in mass-weighted norms.
                let l = packing.cell.lengths;
                let cell_inertia = [cell_mass * l[0] * l[0], cell_mass * l[1] * l[1]];
                let (mut v2, mut f2) = (0.0, 0.0);
                for i in 0..n {
                    let f = forces.force[i];
                    let v = &mut packing.velocity[i];
                    v[0] += dt * f[0] * g.inv_mass[i];
                    v[1] += dt * f[1] * g.inv_mass[i];
                    let w = &mut packing.angular_velocity[i];
                    *w += dt * forces.torque[i] * g.inv_inertia[i];
                    v2 += g.mass[i] * (v[0] * v[0] + v[1] * v[1]) + g.inertia[i] * *w * *w;
                    f2 += (f[0] * f[0] + f[1] * f[1]) * g.inv_mass[i]
                        + forces.torque[i].powi(2) * g.inv_inertia[i];
                }
                if target.is_some() {
                    for k in 0..2 {
                        packing.strain_rate[k] += dt * q[k] / cell_inertia[k];
                    }
                }
                if f2 > 0.0 {
                    let mix = alpha * (v2 / f2).sqrt();
                    for i in 0..n {
                        let f = forces.force[i];
                        let v = &mut packing.velocity[i];
                        v[0] = (1.0 - alpha) * v[0] + mix * f[0] * g.inv_mass[i];
                        v[1] = (1.0 - alpha) * v[1] + mix * f[1] * g.inv_mass[i];
                        let w = &mut packing.angular_velocity[i];
                        *w = (1.0 - alpha) * *w + mix * forces.torque[i] * g.inv_inertia[i];
                    }
                }
                // Cap the move of every disk (translation, rim rotation, cell edge) by scaling the whole move.
                let mut largest: f64 = 0.0;
                for i in 0..n {
                    let v = packing.velocity[i];
                    let r = g.radius[i];
                    largest = largest.max(
                        (v[0] * v[0] + v[1] * v[1]).sqrt()
                            + (packing.angular_velocity[i] * r).abs(),
                    );
                }
                // The cell strain moves a contact's branch vector by eps_dot dt |l|, |l| <= 2 R_max + D0.
                let reach = 2.0 * g.max_radius() + law.adhesion_range;
                for rate in &packing.strain_rate {
                    largest = largest.max((rate * reach).abs());
                }
                if largest * dt > fp.max_displacement {
                    let scale = fp.max_displacement / (largest * dt);
                    packing
                        .velocity
                        .iter_mut()
                        .for_each(|v| *v = [v[0] * scale, v[1] * scale]);
                    packing
                        .angular_velocity
                        .iter_mut()
                        .for_each(|w| *w *= scale);
                    packing.strain_rate = packing.strain_rate.map(|e| e * scale);
                }
                // The move, then the forces with the history advanced along it.
                for k in 0..2 {
                    packing.cell.lengths[k] *= 1.0 + packing.strain_rate[k] * dt;
                }
                let l = packing.cell.lengths;
                for i in 0..n {
                    let v = packing.velocity[i];
                    packing.position[i][0] += dt * v[0] / l[0];
                    packing.position[i][1] += dt * v[1] / l[1];
                    packing.rotation[i] += dt * packing.angular_velocity[i];
                }
                if list.needs_rebuild(packing) {
                    list.rebuild(packing, &law)
                        .map_err(crate::equilibrium::DynamicsError::from)?;
                }
                compute_forces(&law, packing, &mut list, dt, &mut forces);
                iterations += 1;
            }
            residuals = static_residuals(packing, &forces, &load);
            if !residuals.relative().is_finite() {
                return Err(SolverError::Dynamics(
                    crate::equilibrium::DynamicsError::Unstable {
                        time: packing.time,
                        step: iterations,
                        dt,
                        reason: "FIRE produced a non-finite residual".into(),
                    },
                ));
            }
            monitor.update(&Progress {
                time: 0.0,
                steps: iterations,
                relative_residual: residuals.relative(),
                clusters: None,
            });
        }
        packing.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
        packing.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
        packing.strain_rate = [0.0; 2];
        list.store_history(packing);
        let residuals = static_residuals(packing, &forces, &load);
        Ok(EquilibriumReport {
            residuals,
            equilibrium: residuals.is_equilibrium(self.tolerance),
            steps: iterations,
            simulated_time: 0.0,
            pressure: pressure(&forces.virial.map(|x| x / packing.cell.area())),
            contacts: forces.contacts,
            counts: Default::default(),
            stability: None,
            // FIRE's cell moves in pseudo time: it has no physical strain rate.
            strain_rate: Default::default(),
        })
    }
}

/// Residuals without the kinetic part of the stress (FIRE velocities are not physical).
fn static_residuals(packing: &Packing, forces: &ForceState, load: &Load) -> Residuals {
    let mut at_rest = Residuals::measure(packing, forces, load);
    if let Some(t) = load.target_stress() {
        let a = packing.cell.area();
        at_rest.max_stress = (forces.virial[0] / a - t[0])
            .abs()
            .max((forces.virial[3] / a - t[1]).abs());
    }
    at_rest
}
