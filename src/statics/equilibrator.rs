//! The static equilibrator: damped Newton on load increments, with a relaxation as fallback, and a
//! stability check of every state it returns (docs/MODEL.md sections 5 and 7, by energy minimisation).
//!
//! Under a new load the state is first taken as the reference of an increment
//! ([`super::assemble::StaticProblem`]: incremental friction from the last converged state) and Newton
//! ([`super::newton`]) looks for the equilibrium near it. Where the increment is elastic, or nearly so,
//! that is the whole work: a few iterations with one symbolic factorisation. Where it is not (a plastic
//! step of a loose packing: under the new load there is no equilibrium near the old state, bonds must
//! break and the structure fall) Newton stalls, and a relaxation carries the packing through the
//! rearrangement: the dynamics with the drag (default, the fastest measured) or FIRE, both on the same
//! force law and both updating the contact history along their path. The relaxation is stopped early,
//! as soon as its residual is below a hand-off level, and Newton is tried again from there, re-referenced;
//! each failed try lowers the hand-off level and lengthens the next relaxation, down to the criterion
//! itself. A relaxed state is returned only if it meets the criterion with the disks' own masses, as the
//! report measures it: the relaxation gives the disks its own, and the dashpots of a packing still in
//! motion depend on them (if not, it relaxes on to a lower level). A relaxation that ends on
//! its time budget with the packing still falling (residual above [`NEWTON_GATE`] times the hand-off) is
//! continued, longer, without a Newton try: Newton converges only near an equilibrium (from about 1e-2
//! F1 at P* = 1; the piecewise-smooth friction law, with kinks a few 1e-5 a apart, stops it farther
//! out). The relaxation runs at its own time step (`relaxation_time_step_factor`, default 0.5 against
//! the ramp's 0.2) and with its own masses ([`RelaxationMasses`], default uniform), which cut the cost
//! of the path. Its drag and its cell are the dynamics' by default (`relaxation_drag` unset,
//! `relaxation_cell_mass_below` 0), and its drag waits, as the ramp's does, until the state has had
//! `dynamics.drag_delay` of relaxation time: a collapse ends where the dissipation stops it, so the
//! relaxation must dissipate as the ramp does (with a heavy damped cell, 14 disk masses and 1/T0, and a drag from
//! the start, a lighter relaxation drag made the static curves denser than the ramp's by +0.015 on average
//! and +0.03 to +0.06 in regime II without rolling resistance; validation/README.md). The relaxation is most of the
//! solver's cost (validation/tradeoff.md). A
//! Newton run that moves a disk beyond its pair list's margin is
//! re-referenced and continued.
//!
//! Every state that Newton returns is checked with [`super::stability::sparse_stability`] (unless
//! `equilibrium.stability_check` is off, e.g. for an unloading ramp whose states are not tested); an unstable
//! one (a saddle of the enthalpy: Newton does not tell saddles from minima) is pushed along its lowest
//! mode and relaxed again, a bounded number of times. The report carries the stability and the solver's
//! counts (Newton iterations, factorisations, relaxations).

use super::assemble::StaticProblem;
use super::fire::{FireEquilibrator, FireParams};
use super::linear::TangentCache;
use super::newton::{relative_residual, solve_increment_with, NewtonOutcome, NewtonParams};
use super::stability::{sparse_stability, StabilityReport};
use crate::dynamics::{DynamicEquilibrator, DynamicsParams, Integrator};
use crate::equilibrium::{
    Equilibrator, EquilibriumReport, Monitor, Progress, SolverCounts, SolverError,
    StabilitySummary, Verdict,
};
use crate::model::law::stiffest_frequency;
use crate::model::params::{at_least_one, non_negative, positive, InvalidParameter};
use crate::model::stress::pressure;
use crate::model::{Grains, LawParams, Load, Packing};
use serde::{Deserialize, Serialize};

/// Which relaxation carries a packing through a plastic rearrangement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Relaxation {
    /// The dynamics with the barostat and the global drag (the dynamic ramp's own integrator).
    #[default]
    Dynamic,
    /// FIRE 2.0.
    Fire,
}

/// The masses the dynamic relaxation gives the disks. An equilibrium does not depend on them, but the
/// path of the relaxation does, and in a plastic collapse the path decides which equilibrium is
/// reached: the uniform masses assemble loose aggregates without rolling resistance about 0.026 denser
/// than the dynamics (validation/table2-barostat.md), the physical ones within 0.0025. Hence the
/// physical default; the uniform masses are a faster option for scenes that do not collapse.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RelaxationMasses {
    /// The disks' own masses `m (d/a)^2` and inertias `m_i d^2 / 8`.
    #[default]
    Physical,
    /// Every disk the mass `m` of a disk of diameter `a` and the inertia `m R_i^2`. The contact
    /// stiffnesses do not depend on the size, so the lightest disks set the time step: with the
    /// physical masses a contact between two of the smallest disks has `omega_max = sqrt(24 K_T / m)`
    /// (its rim rotation is the stiffest mode), here `sqrt(4 K_T / m)`, a 2.45 times longer step; the
    /// mean mass grows only 1.7 times, so the relaxation's dynamics slows by 1.3.
    Uniform,
}

/// Parameters of the static equilibrator (config section `[statics]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StaticParams {
    /// Newton iterations per try.
    pub newton_iterations: usize,
    /// A Newton try ends after this many consecutive iterations whose line search found no decrease.
    /// The default, 8, lets the damping rise to its limit first (as many failures as that takes); 2
    /// hands a snap-through (adhesive contacts at their pull-off) to the relaxation at once. Measured
    /// (validation/static-linear.md): on the unloading ramp 13.3 -> 0.01 at N = 1400, 2 gave the same
    /// states twice as fast; on the consolidation ramp at N = 400 it moved the static curve by up to
    /// 0.033 in Phi (a Newton try that would have converged after more damping collapses instead), so
    /// it is not the default.
    pub failed_searches: usize,
    /// Largest change of one degree of freedom per Newton iteration (units of `a`, radians, strain).
    pub max_step: f64,
    /// Pairs up to this gap beyond the interaction range enter an increment's pair list (units of `a`).
    pub margin: f64,
    /// The relaxation used when Newton stalls.
    pub relaxation: Relaxation,
    /// Length of the first relaxation (T0); each failed Newton try doubles it, up to
    /// `max_relaxation_time`.
    pub relaxation_time: f64,
    pub max_relaxation_time: f64,
    /// A relaxation stops when its residual (relative to `F1`) is below this level and Newton takes
    /// over; each failed try divides it by 4, down to the equilibrium tolerance. A relaxation that ends
    /// on its time budget more than [`NEWTON_GATE`] times above it (the packing still falling) goes on
    /// without a Newton try.
    pub handoff: f64,
    /// `dt omega_max` of the dynamic relaxation (the ramp's own `dynamics.time_step_factor` is for
    /// the physical path; a relaxation needs only a stable, dissipative one). Velocity Verlet is stable
    /// below about 0.8 at z = 6 ([`crate::dynamics`]); a relaxation that blows up is run again from its
    /// start at the ramp's factor.
    pub relaxation_time_step_factor: f64,
    /// Global drag rate `gamma` (1/T0) of the dynamic relaxation; unset, the ramp's `dynamics.drag`,
    /// so that a collapse dissipates as in the dynamic ramp. A collapse with less dissipation goes
    /// further, so a drag lighter than the ramp's makes the static curves denser than the ramp's
    /// (validation/README.md, "The static relaxation's drag").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub relaxation_drag: Option<f64>,
    /// The disks' masses in the dynamic relaxation.
    pub relaxation_masses: RelaxationMasses,
    /// Below this `|P*|` the dynamic relaxation's cell is lighter: its mass is `dynamics.cell_mass`
    /// times `|P*| / relaxation_cell_mass_below` (0: always `dynamics.cell_mass`). A loose packing under
    /// a low pressure compacts at the barostat's overdamped rate, `eps_dot = (sigma - sigma_ext) A /
    /// (M_c L^2 eta_c)`; its stress mismatch is a fraction of `P*`, so with a cell mass in proportion
    /// to `P*` the collapse runs at the same strain rate at every pressure instead of slowing as
    /// `P*` falls (validation/tradeoff.md: the first state of the N = 1400 ramp went from 185 to 58 T0 of
    /// relaxation). Never lighter than [`stable_cell_mass`]. Only for a packing that starts near its
    /// load ([`StaticEquilibrator::starts_near`]): the assembly of an aggregate (about stress-free under
    /// P* = 0.01) is one long collapse whose rate sets the density it ends at, and with the light cell
    /// it ended 0.017 denser than the dynamic ramp's with a heavy damped cell (validation/README.md).
    /// Off by default: the consolidation steps' collapses, too, end denser with it (+0.007 on average
    /// over the ramps without rolling resistance, validation/README.md).
    pub relaxation_cell_mass_below: f64,
    /// How many times an unstable equilibrium is pushed along its lowest mode and relaxed again.
    pub unstable_retries: usize,
}

impl StaticParams {
    /// Check every value (keys relative to `[statics]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        at_least_one("newton_iterations", self.newton_iterations as f64)?;
        at_least_one("failed_searches", self.failed_searches as f64)?;
        for (key, value) in [
            ("max_step", self.max_step),
            ("margin", self.margin),
            ("relaxation_time", self.relaxation_time),
            ("max_relaxation_time", self.max_relaxation_time),
            ("handoff", self.handoff),
            (
                "relaxation_time_step_factor",
                self.relaxation_time_step_factor,
            ),
        ] {
            positive(key, value)?;
        }
        if let Some(drag) = self.relaxation_drag {
            non_negative("relaxation_drag", drag)?;
        }
        non_negative(
            "relaxation_cell_mass_below",
            self.relaxation_cell_mass_below,
        )
    }
}

impl Default for StaticParams {
    fn default() -> Self {
        StaticParams {
            newton_iterations: 10,
            failed_searches: 8,
            max_step: 1e-3,
            margin: 0.02,
            relaxation: Relaxation::Dynamic,
            relaxation_time: 2.0,
            max_relaxation_time: 32.0,
            handoff: 1e-2,
            relaxation_time_step_factor: 0.5,
            relaxation_drag: None,
            relaxation_masses: RelaxationMasses::Physical,
            relaxation_cell_mass_below: 0.0,
            unstable_retries: 2,
        }
    }
}

/// A relaxation that ends on its time budget with a residual more than this many times its hand-off
/// level is still in its rearrangement: Newton is not tried from it (it would stall, at the cost of
/// `newton_iterations` factorisations).
pub const NEWTON_GATE: f64 = 10.0;

/// Parameters of the stability check of each state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StabilityCheck {
    /// Eigenvalues within `tolerance lambda_max` of zero are floppy modes.
    pub tolerance: f64,
    /// Lowest eigenvalues computed.
    pub modes: usize,
}

impl StabilityCheck {
    pub fn run(&self, law: &LawParams, packing: &Packing, load: Load) -> StabilityReport {
        sparse_stability(law, packing, load, self.tolerance, self.modes)
    }
}

/// The stability columns of a report.
pub fn summary(r: &StabilityReport) -> StabilitySummary {
    StabilitySummary {
        lowest_eigenvalue: r.lowest.first().copied().unwrap_or(f64::NAN),
        floppy_modes: r.floppy_modes,
        negative_modes: r.negative_modes,
        verdict: r.verdict,
        saturated: r.saturated,
    }
}

pub struct StaticEquilibrator {
    pub law: LawParams,
    pub params: StaticParams,
    pub dynamics: DynamicsParams,
    pub fire: FireParams,
    /// The stability check of every converged state (`None`: no check, no push off saddles).
    pub stability: Option<StabilityCheck>,
    /// Relative tolerance of the criterion (1e-4 in docs/MODEL.md; 1e-10 for precise equilibrium).
    pub tolerance: f64,
    /// Steps between two checks of the criterion during a relaxation.
    pub check_interval: u64,
    /// Longest relaxation time spent on one state (T0) before giving up on it; 0: Newton alone (a
    /// state Newton does not bring to equilibrium is returned as it is, not relaxed).
    pub max_time: f64,
    /// A relaxation stops as soon as the cell's linear strain since the start of the call exceeds
    /// this ([`crate::model::Cell::linear_strain`]): a tension beyond the strength, whose cell would
    /// otherwise stretch for the whole budget. `None`: no guard.
    pub strain_guard: Option<f64>,
    /// The symbolic analyses of the last increment, reused by the next while its pair list holds.
    pub tangents: TangentCache,
}

impl StaticEquilibrator {
    fn newton(&self) -> NewtonParams {
        NewtonParams {
            max_iterations: self.params.newton_iterations,
            max_step: self.params.max_step,
            failed_searches: self.params.failed_searches,
            ..NewtonParams::default()
        }
    }

    /// The cell mass of the relaxation under `load` ([`StaticParams::relaxation_cell_mass_below`]),
    /// in units of the mean disk mass like `dynamics.cell_mass`, for the disks of `packing` (the
    /// relaxation's own masses). It is never lighter than [`stable_cell_mass`] nor heavier than
    /// `dynamics.cell_mass`.
    pub fn relaxation_cell_mass(&self, load: Load, packing: &Packing) -> f64 {
        let below = self.params.relaxation_cell_mass_below;
        let mass = self.dynamics.cell_mass;
        match load {
            Load::Isotropic { pressure } if below > 0.0 => (mass * (pressure.abs() / below))
                .max(stable_cell_mass(&self.law, packing))
                .min(mass),
            _ => mass,
        }
    }

    /// Does `packing` start near `load`: an isotropic load whose pressure it already carries at least
    /// half of (with the sign of the load)? A consolidation or unloading step starts at the last
    /// state's pressure, a factor 10^(1/8) away; the aggregate under its assembly pressure carries
    /// about none. Fixed-cell loads have no pressure to approach.
    pub fn starts_near(&self, load: Load, packing: &Packing) -> Result<bool, SolverError> {
        let Load::Isotropic { pressure: target } = load else {
            return Ok(false);
        };
        let (it, p) = self.measured(packing)?;
        let carried = pressure(&it.stress(&p));
        Ok(carried * target.signum() >= 0.5 * target.abs())
    }

    /// Has `packing`'s cell strained beyond [`StaticEquilibrator::strain_guard`] from the edge lengths
    /// `reference`?
    fn ran_away(&self, packing: &Packing, reference: [f64; 2]) -> bool {
        self.strain_guard
            .is_some_and(|guard| packing.cell.linear_strain(reference) > guard)
    }

    /// Does `packing` meet the criterion under `load` as the report measures it: with the disks' own
    /// masses, the dashpots acting on the velocities it has?
    fn meets_criterion(&self, packing: &Packing, load: Load) -> Result<bool, SolverError> {
        let (it, p) = self.measured(packing)?;
        Ok(it.residuals(&p, &load).is_equilibrium(self.tolerance))
    }

    /// A copy of `packing` and the dynamics' forces on it, for measuring it without touching it.
    fn measured(&self, packing: &Packing) -> Result<(Integrator, Packing), SolverError> {
        let mut p = packing.clone();
        let it = Integrator::new(self.law, self.dynamics, &mut p)?;
        Ok((it, p))
    }

    /// Relax for at most `time` (T0) or until the residual is below `tolerance`, with the light cell
    /// of [`StaticParams::relaxation_cell_mass_below`] when `light_cell`.
    /// `elapsed` is the relaxation time this state has had before (T0): the drag waits for what is left
    /// of `dynamics.drag_delay`, as in the dynamic ramp.
    /// `reference` is the cell's edge lengths at the start of the step, for the strain guard.
    #[allow(clippy::too_many_arguments)]
    fn relax(
        &self,
        packing: &mut Packing,
        load: Load,
        light_cell: bool,
        tolerance: f64,
        time: f64,
        elapsed: f64,
        reference: [f64; 2],
        monitor: &mut dyn Monitor,
    ) -> Result<EquilibriumReport, SolverError> {
        let runaway = |p: &Packing| self.ran_away(p, reference);
        match self.params.relaxation {
            Relaxation::Dynamic => {
                let physical = match self.params.relaxation_masses {
                    RelaxationMasses::Physical => None,
                    RelaxationMasses::Uniform => {
                        let uniform = uniform_masses(&packing.grains);
                        Some(std::mem::replace(&mut packing.grains, uniform))
                    }
                };
                let cell_mass = if light_cell {
                    self.relaxation_cell_mass(load, packing)
                } else {
                    self.dynamics.cell_mass
                };
                let relax =
                    |time_step_factor: f64, packing: &mut Packing, monitor: &mut dyn Monitor| {
                        DynamicEquilibrator {
                            law: self.law,
                            params: DynamicsParams {
                                time_step_factor,
                                drag: self.params.relaxation_drag.unwrap_or(self.dynamics.drag),
                                drag_delay: (self.dynamics.drag_delay - elapsed).max(0.0),
                                cell_mass,
                                ..self.dynamics
                            },
                            tolerance,
                            check_interval: self.check_interval,
                            max_time: time,
                        }
                        .equilibrate_unless(packing, load, monitor, &runaway)
                    };
                let start = packing.clone();
                let fast = self.params.relaxation_time_step_factor;
                let result = match relax(fast, packing, monitor) {
                    Err(SolverError::Dynamics(crate::equilibrium::DynamicsError::Unstable {
                        ..
                    })) if fast > self.dynamics.time_step_factor => {
                        *packing = start;
                        relax(self.dynamics.time_step_factor, packing, monitor)
                    }
                    result => result,
                };
                if let Some(grains) = physical {
                    packing.grains = grains;
                }
                result
            }
            Relaxation::Fire => {
                // FIRE has no physical time: its budget is the number of dynamics steps in `time`.
                let g = &packing.grains;
                let omega = stiffest_frequency(&self.law, g);
                let steps = (time * omega / self.dynamics.time_step_factor).ceil() as u64;
                let time_before = packing.time;
                let mut report = FireEquilibrator {
                    law: self.law,
                    params: FireParams {
                        max_iterations: steps.max(1),
                        ..self.fire
                    },
                    dynamics: self.dynamics,
                    tolerance,
                    check_interval: self.check_interval,
                }
                .equilibrate(packing, load, monitor)?;
                // Count the pseudo time as the dynamics' time it stands for.
                let pseudo = report.steps as f64 * self.dynamics.time_step_factor / omega;
                packing.time = time_before + pseudo;
                report.simulated_time = pseudo;
                Ok(report)
            }
        }
    }
}

impl Equilibrator for StaticEquilibrator {
    fn name(&self) -> &'static str {
        "static"
    }

    fn equilibrate(
        &mut self,
        packing: &mut Packing,
        load: Load,
        monitor: &mut dyn Monitor,
    ) -> Result<EquilibriumReport, SolverError> {
        let start = packing.time;
        let mut counts = SolverCounts::default();
        let mut steps = 0u64;
        let mut strain_rate = crate::equilibrium::StrainRateRecord::default();
        let mut relaxation_time = self.params.relaxation_time;
        let mut handoff = self.params.handoff.max(self.tolerance);
        // The lowest hand-off level: the criterion itself, lowered when a relaxation meets it with its
        // own masses but not with the disks' (below).
        let mut floor = self.tolerance;
        let mut unstable_left = self.params.unstable_retries;
        let mut last_stability: Option<StabilityReport> = None;
        let newton = self.newton();
        let light_cell = self.starts_near(load, packing)?;
        let reference = packing.cell.lengths;
        let mut try_newton = true;
        loop {
            // Newton from the current state, re-referenced while it keeps moving beyond its margin.
            if try_newton {
                let mut moves = 0;
                let (candidate, outcome) = loop {
                    let problem = StaticProblem::new(self.law, load, packing, self.params.margin);
                    let before = relative_residual(&problem, &vec![0.0; problem.dofs()]);
                    let (q, report) =
                        solve_increment_with(&problem, self.tolerance, &newton, &mut self.tangents);
                    counts.newton_iterations += report.iterations as u64;
                    counts.factorisations += report.factorisations as u64;
                    counts.symbolic_analyses += report.linear.symbolic as u64;
                    // No time steps in a Newton try: the relaxations report their own steps, and a
                    // monitor that counts the steps since its last update would count them twice.
                    monitor.update(&Progress {
                        time: packing.time - start,
                        steps: 0,
                        relative_residual: report.relative_residual,
                        clusters: None,
                    });
                    match report.outcome {
                        NewtonOutcome::Moved { .. }
                            if report.relative_residual < before && moves < 50 =>
                        {
                            moves += 1;
                            *packing = keep_time(problem.packing_at(&q), packing.time);
                        }
                        outcome => {
                            break (keep_time(problem.packing_at(&q), packing.time), outcome)
                        }
                    }
                };
                if outcome == NewtonOutcome::Converged {
                    let Some(check) = &self.stability else {
                        *packing = candidate;
                        break;
                    };
                    let stability = check.run(&self.law, &candidate, load);
                    let unstable = stability.verdict == Verdict::Unstable;
                    if !unstable || unstable_left == 0 || packing.time - start >= self.max_time {
                        *packing = candidate;
                        last_stability = Some(stability);
                        break;
                    }
                    // A saddle: push it along its lowest mode, then relax to the criterion itself.
                    unstable_left -= 1;
                    counts.unstable += 1;
                    *packing = match &stability.lowest_mode {
                        Some(mode) => push_along(&self.law, load, &candidate, mode),
                        None => candidate,
                    };
                    handoff = self.tolerance;
                }
            }
            if packing.time - start >= self.max_time || self.ran_away(packing, reference) {
                break;
            }
            counts.relaxations += 1;
            let time = relaxation_time.min(self.max_time - (packing.time - start));
            let elapsed = packing.time - start;
            let r = self.relax(
                packing, load, light_cell, handoff, time, elapsed, reference, monitor,
            )?;
            steps += r.steps;
            strain_rate.join(&r.strain_rate);
            // A relaxation with nothing to do at the lowest level: the state meets the criterion as
            // the relaxation measures it, yet Newton did not converge from it. No time passes in this
            // loop then, so it would never end: stop here if the state meets the criterion as the
            // report measures it too. The two differ for a packing still in motion: the relaxation
            // gives the disks its own masses, and the dashpots, so the net forces, depend on them. If
            // not, relax on to a level twice lower, down to 1/64 of the tolerance.
            if r.steps == 0 && handoff <= floor {
                if floor <= self.tolerance / 64.0 || self.meets_criterion(packing, load)? {
                    break;
                }
                floor *= 0.5;
                handoff = floor;
                continue;
            }
            relaxation_time = (2.0 * relaxation_time).min(self.params.max_relaxation_time);
            // Still falling at the end of its budget: relax on, longer, before any Newton try.
            try_newton = r.residuals.relative() <= NEWTON_GATE * handoff
                || relaxation_time >= self.params.max_relaxation_time;
            if try_newton {
                handoff = (0.25 * handoff).max(floor);
            }
        }
        // The final state, measured as the dynamics measures it.
        let it = Integrator::new(self.law, self.dynamics, packing)?;
        let residuals = it.residuals(packing, &load);
        Ok(EquilibriumReport {
            residuals,
            equilibrium: residuals.is_equilibrium(self.tolerance),
            steps,
            simulated_time: packing.time - start,
            pressure: pressure(&it.stress(packing)),
            contacts: it.forces.contacts,
            counts,
            stability: last_stability.as_ref().map(summary),
            strain_rate,
        })
    }
}

/// The lightest cell (in units of the mean disk mass, as `dynamics.cell_mass`) whose mode the
/// dynamics' time step integrates stably: its frequency `sqrt(K_cc,k / (M_c L_k^2))` at most the disks'
/// `omega_max`, with `K_cc,k = (K_N + K_T) sum_c l_k^2` a bound on the affine stiffness of the cell
/// strain `eps_k` over the present contacts (`l` a contact's branch vector), doubled for the contacts a
/// collapse adds.
pub fn stable_cell_mass(law: &LawParams, packing: &Packing) -> f64 {
    let mut sum = [0.0f64; 2];
    for c in &packing.contacts {
        let l = packing.cell.branch(
            packing.position[c.i as usize],
            packing.position[c.j as usize],
        );
        sum[0] += l[0] * l[0];
        sum[1] += l[1] * l[1];
    }
    let omega = stiffest_frequency(law, &packing.grains);
    let stiffness = 2.0 * (law.normal_stiffness + law.tangential_stiffness);
    let mean = packing.grains.mean_mass();
    (0..2)
        .map(|k| stiffness * sum[k] / (omega * omega * packing.cell.lengths[k].powi(2) * mean))
        .fold(0.0, f64::max)
}

/// The disks of [`RelaxationMasses::Uniform`]: the same radii, mass 1 (`m`) and inertia `R_i^2`.
fn uniform_masses(grains: &Grains) -> Grains {
    let n = grains.len();
    let inertia: Vec<f64> = grains.radius.iter().map(|r| r * r).collect();
    Grains {
        radius: grains.radius.clone(),
        mass: vec![1.0; n],
        inv_mass: vec![1.0; n],
        inv_inertia: inertia.iter().map(|i| 1.0 / i).collect(),
        inertia,
    }
}

/// A static state keeps the physical time of the packing it came from.
fn keep_time(mut p: Packing, time: f64) -> Packing {
    p.time = time;
    p
}

/// Move a state along a mode so that the largest disk displacement is `D0 / 10`.
fn push_along(law: &LawParams, load: Load, packing: &Packing, mode: &[f64]) -> Packing {
    let n = packing.len();
    let largest = (0..n)
        .map(|i| mode[3 * i].hypot(mode[3 * i + 1]))
        .fold(0.0, f64::max);
    if largest == 0.0 || !largest.is_finite() {
        return packing.clone();
    }
    let scale = 0.1 * law.adhesion_range / largest;
    let problem = StaticProblem::new(*law, load, packing, law.adhesion_range);
    let q: Vec<f64> = mode.iter().map(|x| x * scale).collect();
    keep_time(problem.packing_at(&q), packing.time)
}
