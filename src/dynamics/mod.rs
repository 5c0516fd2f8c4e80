//! The dynamic route to equilibrium: discrete-element time integration (docs/MODEL.md section 6).
//!
//! Disks follow Newton's equations for their peculiar velocities `v_i` (relative to the affine field of
//! the deforming cell) and angular velocities, integrated with velocity Verlet (kick, drift, force, kick).
//! The contact history is advanced with the half-step velocities, which are exactly the velocities of the
//! drift, so `du_T` is the relative tangential displacement of the step.
//!
//! Equations, with `D = diag(eps_1, eps_2)` the cell strain rate `eps_k = dL_k/dt / L_k`:
//! - `m_i dv_i/dt = F_i - m_i (D + gamma) v_i`, `I_i domega_i/dt = T_i - I_i gamma omega_i`,
//!   `ds_i/dt = diag(L)^-1 v_i`; `gamma` is an optional global drag rate (zero during aggregation);
//! - the cell (an adapted Parrinello-Rahman equation for each edge, docs/barostat.md):
//!   `d eps_k / dt = (sigma_kk - sigma_ext) A / (M_c L_k^2) - eta_c eps_k`, with `M_c` the cell mass
//!   (`cell_mass` times the mean disk mass, [`DynamicsParams::cell_inertia`]), `eta_c` a damping rate
//!   of the cell (zero by default: the model's dissipation is in the contacts), and the cap
//!   `|eps_k| <= max_strain_rate`. `A / L_k^2` is the cell's aspect ratio, so with an `M_c` that does
//!   not grow with `N` the cell's response to a stress mismatch is the same at every system size. A
//!   light undamped cell (the default) is cap-limited: it reaches the cap within a fraction of `T0`
//!   and compresses at the cap until the packing resists, so the compression rate is the cap, or the
//!   rate at which the packing yields where that is slower. A heavy damped cell creeps at
//!   `(sigma_kk - sigma_ext) A / (M_c L_k^2 eta_c)` instead. The cell strains every disk affinely at
//!   once, so what sets how quasi-static a collapse is is the strain rate against the grains' own time
//!   scales (an inertial number), not a sound crossing time of the cell. Every step adds its
//!   `max_k |eps_k|` to [`Integrator::strain_rate_record`].
//! - or, for the smooth tension test (docs/MODEL.md section 7.6, [`Integrator::run_at_strain_rate`]), an
//!   imposed strain rate: `eps_1 = eps_2 = eps_dot`, i.e. `dL_k/dt = eps_dot L_k` on both edges, with no
//!   barostat and no cap (the caller chooses a small rate); the stress is then measured, not controlled.
//!
//! Time step: `dt = time_step_factor / omega_max`, with `omega_max` the largest angular frequency of
//! one contact between the two lightest disks over the normal, tangential-rotational and rolling modes
//! ([`crate::model::law::stiffest_frequency`]). Velocity Verlet is stable for `dt < 2/omega`; a disk with
//! `z` contacts has modes up to about `sqrt(z) omega_max` (about 2.5 `omega_max` for `z = 6`), so the
//! default `time_step_factor = 0.2` keeps a factor of 4 below the stability limit.

use crate::equilibrium::{DynamicsError, StrainRateRecord};
use crate::model::forces::ForceState;
use crate::model::law::{stiffest_frequency, LawParams};
use crate::model::neighbors::NeighborList;
use crate::model::params::{non_negative, positive, InvalidParameter};
use crate::model::stress::stress_tensor;
use crate::model::{Load, Packing, Residuals};
use serde::{Deserialize, Serialize};

/// Numerical parameters of the dynamics (units of `a`, `F0`, `m`, `T0`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsParams {
    /// `dt omega_max` (see the module docs).
    pub time_step_factor: f64,
    /// Global drag rate `gamma` (1/T0) while seeking equilibrium under load, once the cell has settled
    /// (`settle_window`) or at the latest after `drag_delay`.
    pub drag: f64,
    /// The longest time (T0) at the start of every equilibrium search during which the drag is off:
    /// the collapse that a new load sets off runs with the contacts' own dissipation only, and the
    /// drag then quenches the ringing of the tangential and rolling springs that the normal dashpot
    /// leaves (docs/barostat.md). With a `settle_window` the drag starts earlier, once the cell has
    /// settled; the default 1000 T0 is a bound for a cell that does not, about five times the
    /// longest collapse at the cap (the rr assembly's, about 200 T0). 0: the drag acts from the start.
    pub drag_delay: f64,
    /// Window (T0) over which the cell counts as settled: with a window, the drag starts before
    /// `drag_delay` is over, once the cell's mean strain rate over the last `settle_window`,
    /// `|ln(L_k(t) / L_k(t - settle_window))| / settle_window`, is below `settled_strain_rate` on both
    /// edges (a collapse runs at up to `max_strain_rate` and is then over), so the drag acts after
    /// the collapse wherever it ends (default 10 T0). 0: no window, the drag waits the whole
    /// `drag_delay`.
    pub settle_window: f64,
    /// The mean strain rate (1/T0) below which the cell counts as settled (see `settle_window`).
    pub settled_strain_rate: f64,
    /// Cell mass `M_c` in units of the mean disk mass (intensive: the same barostat at every `N`).
    /// The default 1 is light enough that the cap, not the cell's inertia, limits a collapse, and
    /// heavier than the lightest cell the time step integrates stably in the densest states (about
    /// 0.2, [`crate::statics::equilibrator::stable_cell_mass`]); docs/barostat.md.
    pub cell_mass: f64,
    /// Cell damping rate `eta_c` (1/T0); 0 by default, a dissipation the model does not have.
    pub cell_damping: f64,
    /// Cap of the cell strain rate `|dL/dt| / L` (1/T0). The paper states `0.05 / T0` as a cap; the
    /// rate its assemblies ran at is not stated, and it sets the assembled density: the default
    /// `1e-3 / T0` is the measured rate whose assembled density without rolling resistance is nearest
    /// the paper's (docs/barostat.md, validation/barostat.md).
    pub max_strain_rate: f64,
    /// Verlet skin (units of `a`).
    pub skin: f64,
}

impl DynamicsParams {
    /// The time step `dt = time_step_factor / omega_max` for the disks `grains` under `law`.
    pub fn time_step(&self, law: &LawParams, grains: &crate::model::Grains) -> f64 {
        self.time_step_factor / stiffest_frequency(law, grains)
    }

    /// The cell mass `M_c` for the disks `grains`: `cell_mass` times their mean mass.
    pub fn cell_inertia(&self, grains: &crate::model::Grains) -> f64 {
        self.cell_mass * grains.mean_mass()
    }

    /// Whether an equilibrium search of at most `max_time` (T0) can have the drag at all: there is
    /// one, and either a settle window may start it or `drag_delay` ends before the search does
    /// (the rule of [`equilibrator::DynamicEquilibrator`]).
    pub fn drag_can_start_within(&self, max_time: f64) -> bool {
        self.drag > 0.0 && (self.settle_window > 0.0 || self.drag_delay < max_time)
    }
}

impl DynamicsParams {
    /// Check every value (keys relative to `[dynamics]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("time_step_factor", self.time_step_factor)?;
        non_negative("drag_delay", self.drag_delay)?;
        non_negative("settle_window", self.settle_window)?;
        non_negative("settled_strain_rate", self.settled_strain_rate)?;
        non_negative("drag", self.drag)?;
        positive("cell_mass", self.cell_mass)?;
        non_negative("cell_damping", self.cell_damping)?;
        positive("max_strain_rate", self.max_strain_rate)?;
        positive("skin", self.skin)
    }
}

impl Default for DynamicsParams {
    fn default() -> Self {
        DynamicsParams {
            time_step_factor: 0.2,
            drag: 0.05,
            drag_delay: 1000.0,
            settle_window: 10.0,
            settled_strain_rate: 1e-5,
            cell_mass: 1.0,
            cell_damping: 0.0,
            max_strain_rate: 1e-3,
            skin: 0.1,
        }
    }
}

/// The integrator: owns the neighbour list and the forces of the last evaluation (caches only; the state
/// is the [`Packing`]).
pub struct Integrator {
    pub law: LawParams,
    pub params: DynamicsParams,
    pub dt: f64,
    pub list: NeighborList,
    pub forces: ForceState,
    /// Steps taken by this integrator.
    pub steps: u64,
    /// Cell acceleration `d eps / dt` of the last evaluation (`None` before the first barostat step,
    /// which then computes it from the forces of [`Integrator::new`]).
    cell_acceleration: Option<[f64; 2]>,
    /// The cell's strain rate over the steps taken (see [`StrainRateRecord`]).
    pub strain_rate_record: StrainRateRecord,
    /// Threads of the step loop ([`crate::model::threads::sample_threads`] by default); the results
    /// are the same bits for any number.
    pub threads: usize,
}

impl Integrator {
    /// Set up for a packing: build the neighbour list from the packing's contact history and evaluate the
    /// forces (with no history increment), so that the state alone determines what follows.
    pub fn new(
        law: LawParams,
        params: DynamicsParams,
        packing: &mut Packing,
    ) -> Result<Self, DynamicsError> {
        let mut it = Integrator {
            law,
            params,
            dt: params.time_step(&law, &packing.grains),
            list: NeighborList::new(params.skin),
            forces: ForceState::new(packing.len()),
            steps: 0,
            cell_acceleration: None,
            strain_rate_record: StrainRateRecord::default(),
            threads: crate::model::threads::sample_threads(),
        };
        it.list.build(packing, &law)?;
        crate::model::forces::compute_forces(&law, packing, &mut it.list, 0.0, &mut it.forces);
        Ok(it)
    }

    /// Write the contact history back into the packing.
    pub fn store_history(&self, packing: &mut Packing) {
        self.list.store_history(packing);
    }

    /// Residuals of the current state under a load.
    pub fn residuals(&self, packing: &Packing, load: &Load) -> Residuals {
        Residuals::measure(packing, &self.forces, load)
    }

    /// Stress tensor of the current state.
    pub fn stress(&self, packing: &Packing) -> [f64; 4] {
        stress_tensor(packing, &self.forces)
    }

    /// Advance `n` steps under the load with the drag rate `drag`, then check for a blow-up
    /// ([`Integrator::check_stable`]).
    pub fn run(
        &mut self,
        packing: &mut Packing,
        load: &Load,
        drag: f64,
        n: u64,
    ) -> Result<(), DynamicsError> {
        self.advance(packing, load, drag, n)?;
        self.check_stable(packing)
    }

    /// [`Integrator::run`] without the blow-up check, for a caller that updates the disks between
    /// short runs (the bath, every few steps) and checks once after them: the check is a pass over
    /// every disk, as costly as a few of those updates.
    pub fn advance(
        &mut self,
        packing: &mut Packing,
        load: &Load,
        drag: f64,
        n: u64,
    ) -> Result<(), DynamicsError> {
        let rolling = self.law.has_rolling();
        let adhesion = self.law.has_adhesion();
        match (load.target_stress(), rolling, adhesion) {
            (None, true, true) => {
                self.run_with::<true, true, false, false>(packing, [0.0; 2], drag, n)
            }
            (None, true, false) => {
                self.run_with::<true, false, false, false>(packing, [0.0; 2], drag, n)
            }
            (None, false, true) => {
                self.run_with::<false, true, false, false>(packing, [0.0; 2], drag, n)
            }
            (None, false, false) => {
                self.run_with::<false, false, false, false>(packing, [0.0; 2], drag, n)
            }
            (Some(t), true, true) => self.run_with::<true, true, true, false>(packing, t, drag, n),
            (Some(t), true, false) => {
                self.run_with::<true, false, true, false>(packing, t, drag, n)
            }
            (Some(t), false, true) => {
                self.run_with::<false, true, true, false>(packing, t, drag, n)
            }
            (Some(t), false, false) => {
                self.run_with::<false, false, true, false>(packing, t, drag, n)
            }
        }
    }

    /// Advance `n` steps with both cell edges stretched at the imposed strain rate `rate` (1/T0):
    /// `dL_k/dt = rate L_k`, the disks following the affine field plus their peculiar motion (module
    /// docs), with the drag rate `drag`. No stress is controlled and `max_strain_rate` does not apply
    /// (the caller imposes the rate). The packing's `strain_rate` is set to `[rate, rate]` and left so;
    /// set it back to zero before a fixed-cell run.
    pub fn run_at_strain_rate(
        &mut self,
        packing: &mut Packing,
        rate: f64,
        drag: f64,
        n: u64,
    ) -> Result<(), DynamicsError> {
        self.run_at_strain_rates(packing, [rate; 2], drag, n)
    }

    /// As [`Integrator::run_at_strain_rate`], each edge at its own rate: `dL_k/dt = rates[k] L_k`.
    pub fn run_at_strain_rates(
        &mut self,
        packing: &mut Packing,
        rates: [f64; 2],
        drag: f64,
        n: u64,
    ) -> Result<(), DynamicsError> {
        packing.strain_rate = rates;
        match (self.law.has_rolling(), self.law.has_adhesion()) {
            (true, true) => self.run_with::<true, true, false, true>(packing, [0.0; 2], drag, n),
            (true, false) => self.run_with::<true, false, false, true>(packing, [0.0; 2], drag, n),
            (false, true) => self.run_with::<false, true, false, true>(packing, [0.0; 2], drag, n),
            (false, false) => {
                self.run_with::<false, false, false, true>(packing, [0.0; 2], drag, n)
            }
        }?;
        self.check_stable(packing)
    }

    /// Detect a blow-up: non-finite state, or a disk moving more than a tenth of its radius per step.
    pub fn check_stable(&self, packing: &Packing) -> Result<(), DynamicsError> {
        let fail = |reason: String| {
            Err(DynamicsError::Unstable {
                time: packing.time,
                step: self.steps,
                dt: self.dt,
                reason,
            })
        };
        if !packing.is_finite() || !self.forces.force.iter().flatten().all(|f| f.is_finite()) {
            return fail("a non-finite position, velocity or force appeared".into());
        }
        for (i, v) in packing.velocity.iter().enumerate() {
            let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
            let r = packing.grains.radius[i];
            let spin = packing.angular_velocity[i].abs() * r;
            if (speed + spin) * self.dt > 0.1 * r {
                return fail(format!(
                    "disk {i} moves {:.3e} a per step, over a tenth of its radius",
                    (speed + spin) * self.dt
                ));
            }
        }
        Ok(())
    }

    /// `BAROSTAT`: the Parrinello-Rahman cell; `IMPOSED`: the cell deforms at the packing's fixed
    /// `strain_rate` (never both; neither is a fixed cell). The steps run in [`step_loop`], stopping
    /// for each rebuild of the Verlet list.
    fn run_with<
        const ROLLING: bool,
        const ADHESION: bool,
        const BAROSTAT: bool,
        const IMPOSED: bool,
    >(
        &mut self,
        p: &mut Packing,
        target: [f64; 2],
        drag: f64,
        n: u64,
    ) -> Result<(), DynamicsError> {
        if n == 0 {
            return Ok(());
        }
        // The mean disk mass is a pass over the disks: only for the barostat.
        let cell_mass = if BAROSTAT {
            self.params.cell_inertia(&p.grains)
        } else {
            0.0
        };
        let cell_damping = self.params.cell_damping;
        let controls = step_loop::Controls {
            target,
            drag,
            cap: self.params.max_strain_rate,
            cell_mass,
            cell_damping,
        };
        let mut left = n;
        let mut from_forces = false;
        while step_loop::run_steps::<ROLLING, ADHESION, BAROSTAT, IMPOSED>(
            self,
            p,
            controls,
            &mut left,
            from_forces,
        ) == step_loop::Stop::Rebuild
        {
            self.list.rebuild(p, &self.law)?;
            from_forces = true;
        }
        Ok(())
    }
}

pub mod bath;
pub mod equilibrator;
mod step_loop;
pub use equilibrator::DynamicEquilibrator;
pub use step_loop::PARALLEL_DISK_STEPS;
