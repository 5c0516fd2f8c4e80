//! The equilibrium contract: what every solver that brings a packing to equilibrium under a load
//! promises ([`Equilibrator`]), what it reports ([`EquilibriumReport`], with the stability summary and
//! the cell's strain-rate record), how it fails ([`SolverError`]) and how it shows progress
//! ([`Monitor`]). The equilibrium criterion itself is docs/MODEL.md section 5 (`model::Residuals`).
//!
//! The contract sits on `model` alone: the protocols (`protocol`) are written against it, and the
//! dynamic ramp (`dynamics`) and the static solver (`statics`) implement it, so neither side depends on
//! the other.

use crate::model::clusters::Clusters;
use crate::model::neighbors::NeighborError;
use crate::model::params::{at_least_one, check, positive, InvalidParameter};
use crate::model::{Load, Packing, Residuals};
use serde::{Deserialize, Serialize};

/// What an equilibrator reports about one equilibrium search.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EquilibriumReport {
    pub residuals: Residuals,
    /// Did the state meet the equilibrium criterion?
    pub equilibrium: bool,
    /// Solver iterations (time steps for the dynamics).
    pub steps: u64,
    /// Simulated time spent (zero for a static solver).
    pub simulated_time: f64,
    /// Measured pressure `P*` of the final state.
    pub pressure: f64,
    /// Closed contacts of the final state.
    pub contacts: usize,
    /// The static solver's own counts (zero for the dynamics).
    pub counts: SolverCounts,
    /// The stability check of the final state, when the solver made one.
    pub stability: Option<StabilitySummary>,
    /// The cell's strain rate along the search (the dynamics' steps; a static solver's relaxations).
    pub strain_rate: StrainRateRecord,
}

/// What a static solver did to reach a state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolverCounts {
    pub newton_iterations: u64,
    pub factorisations: u64,
    /// Symbolic analyses of the tangent (orderings and symbolic factorisations): one per increment
    /// whose pair list differs from the last one's, none where it is kept.
    #[serde(default)]
    pub symbolic_analyses: u64,
    /// Relaxations (dynamics or FIRE) run because Newton stalled or found an unstable state.
    pub relaxations: u64,
    /// Unstable equilibria found (and pushed off along their lowest mode).
    pub unstable: u64,
}

fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The stability of a state (see `statics::stability`, which computes it).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilitySummary {
    /// Lowest eigenvalue of the symmetric part of the tangent stiffness (units of `F0 / a`); NaN when
    /// it could not be computed (written `null` in JSON).
    #[serde(deserialize_with = "null_as_nan")]
    pub lowest_eigenvalue: f64,
    pub floppy_modes: usize,
    pub negative_modes: usize,
    pub verdict: Verdict,
    /// The mode counts are lower bounds.
    pub saturated: bool,
}

/// Progress of a long computation, for display.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub time: f64,
    /// Time steps (or iterations) of the reporting solver call so far; a new call starts from zero.
    pub steps: u64,
    /// Largest residual relative to `F1` (NaN when not measured).
    pub relative_residual: f64,
    /// The clusters (aggregation only).
    pub clusters: Option<Clusters>,
}

/// Receives progress from solvers; drivers decide how to show it.
pub trait Monitor {
    fn update(&mut self, progress: &Progress);
}

/// A monitor that shows nothing.
pub struct Silent;

impl Monitor for Silent {
    fn update(&mut self, _: &Progress) {}
}

/// Brings a packing to equilibrium under a load. The packing is left in the final state (with its
/// contact history stored), whether or not the criterion was met.
pub trait Equilibrator {
    fn name(&self) -> &'static str;
    fn equilibrate(
        &mut self,
        packing: &mut Packing,
        load: Load,
        monitor: &mut dyn Monitor,
    ) -> Result<EquilibriumReport, SolverError>;
}

/// A solver failure that ends the run (the caller keeps the last good state).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Stable,
    Marginal,
    Unstable,
}

impl Verdict {
    pub fn name(&self) -> &'static str {
        match self {
            Verdict::Stable => "stable",
            Verdict::Marginal => "marginal",
            Verdict::Unstable => "unstable",
        }
    }
}

/// The cell strain rate seen over a run of steps: the largest `max_k |eps_k|` and its time integral,
/// so that a stage can report how fast its cell actually moved (against the cap and the grains' own
/// time scales). Steps with a fixed cell are not recorded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StrainRateRecord {
    /// Largest `max_k |eps_k|` over the steps (1/T0).
    pub max: f64,
    /// `integral max_k |eps_k| dt` over the steps.
    pub integral: f64,
    /// Time covered (T0).
    pub time: f64,
}

impl StrainRateRecord {
    /// Add one step of length `dt` at the strain rate `rate`.
    #[inline]
    pub fn add(&mut self, rate: [f64; 2], dt: f64) {
        let r = rate[0].abs().max(rate[1].abs());
        self.max = self.max.max(r);
        self.integral += r * dt;
        self.time += dt;
    }

    /// Join the record of a later run of steps.
    pub fn join(&mut self, other: &StrainRateRecord) {
        self.max = self.max.max(other.max);
        self.integral += other.integral;
        self.time += other.time;
    }

    /// Time average of `max_k |eps_k|` (1/T0); zero over no time.
    pub fn mean(&self) -> f64 {
        if self.time > 0.0 {
            self.integral / self.time
        } else {
            0.0
        }
    }
}

/// Why the dynamics stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    #[error(transparent)]
    Neighbors(#[from] NeighborError),
    #[error(
        "the integration blew up at t = {time:.4} T0 (step {step}): {reason}; the time step \
         dt = {dt:.3e} T0 is probably past the stability limit (lower dynamics.time_step_factor)"
    )]
    Unstable {
        time: f64,
        step: u64,
        dt: f64,
        reason: String,
    },
}

/// The equilibrium criterion and how long to look for it (docs/MODEL.md section 5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EquilibriumConfig {
    /// Relative tolerance of the criterion (forces below `tol F1`, moments below `tol F1 a`, stress within
    /// `tol F1 / a`).
    pub tolerance: f64,
    /// Time steps between two checks of the criterion.
    pub check_interval: u64,
    /// Longest simulated time spent on one state (T0); the state is recorded with `equilibrium = false`
    /// if the criterion is not met by then (dynamic solver; FIRE stops at `fire.max_iterations`).
    pub max_time: f64,
    /// Which equilibrator brings each state to equilibrium.
    pub solver: Solver,
    /// Check the stability of every state (lowest eigenvalues of the symmetric tangent stiffness,
    /// `statics::stability`); the static solver always does.
    pub stability_check: bool,
    /// Eigenvalues within `stability_tolerance lambda_max` of zero count as floppy modes.
    pub stability_tolerance: f64,
    /// How many of the lowest eigenvalues are computed.
    pub stability_modes: usize,
}

/// The equilibrators a run can use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// The dynamic ramp (DEM with the barostat and the drag).
    #[default]
    Dynamic,
    /// FIRE 2.0 relaxation (statics).
    Fire,
    /// Damped Newton on the sparse stiffness, with a relaxation where Newton stalls (statics).
    Static,
}

impl Default for EquilibriumConfig {
    fn default() -> Self {
        EquilibriumConfig {
            tolerance: 1e-4,
            check_interval: 200,
            max_time: 5000.0,
            solver: Solver::Dynamic,
            stability_check: true,
            stability_tolerance: 1e-9,
            stability_modes: 6,
        }
    }
}

impl EquilibriumConfig {
    /// Check every value (keys relative to `[equilibrium]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("tolerance", self.tolerance)?;
        at_least_one("check_interval", self.check_interval as f64)?;
        positive("max_time", self.max_time)?;
        check(
            "stability_tolerance",
            self.stability_tolerance,
            "a finite number in (0, 1)",
            |x| x > 0.0 && x < 1.0,
        )?;
        at_least_one("stability_modes", self.stability_modes as f64)
    }
}
