//! Protocols: sequences of loads applied to a packing (MODEL.md section 7).
//!
//! Each protocol is written once against the [`Equilibrator`] interface, which the dynamic ramp
//! ([`crate::dynamics::DynamicEquilibrator`]) implements and a static solver will implement too, so a
//! cross-validation is the same protocol run twice. Aggregation is dynamics only (it is a dynamic process).

pub mod aggregation;
pub mod gas;
pub mod tension;

use crate::model::clusters::Clusters;
use crate::model::{Load, Packing, Residuals};
use serde::Serialize;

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
    pub strain_rate: crate::dynamics::StrainRateRecord,
}

/// What a static solver did to reach a state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct SolverCounts {
    pub newton_iterations: u64,
    pub factorisations: u64,
    /// Relaxations (dynamics or FIRE) run because Newton stalled or found an unstable state.
    pub relaxations: u64,
    /// Unstable equilibria found (and pushed off along their lowest mode).
    pub unstable: u64,
}

fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The stability of a state (see [`crate::statics::stability`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct StabilitySummary {
    /// Lowest eigenvalue of the symmetric part of the tangent stiffness (units of `F0 / a`); NaN when
    /// it could not be computed (written `null` in JSON).
    #[serde(deserialize_with = "null_as_nan")]
    pub lowest_eigenvalue: f64,
    pub floppy_modes: usize,
    pub negative_modes: usize,
    pub verdict: crate::statics::stability::Verdict,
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
    Dynamics(#[from] crate::dynamics::DynamicsError),
}

/// Pressures of a geometric ramp: `p_k = p_start r^k`, `r = 10^(±1/steps_per_decade)`, from `p_start`
/// towards `p_end`, keeping every `p_k` within half a step beyond `p_end` (so `0.01 -> 13.3` at 8 steps
/// per decade gives the 26 states `0.01 ... 13.34` of the paper).
pub fn ramp(p_start: f64, p_end: f64, steps_per_decade: f64) -> Vec<f64> {
    let up = p_end >= p_start;
    let ratio = 10f64.powf(1.0 / steps_per_decade);
    let limit = if up {
        p_end * ratio.sqrt()
    } else {
        p_end / ratio.sqrt()
    };
    let mut out = Vec::new();
    for k in 0.. {
        let exponent = if up { k as f64 } else { -(k as f64) } / steps_per_decade;
        let p = p_start * 10f64.powf(exponent);
        if (up && p > limit) || (!up && p < limit) {
            break;
        }
        out.push(p);
    }
    out
}

/// One stage of a run's plan: a named load applied in turn.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct PlannedState {
    pub stage: Stage,
    pub pressure: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    Assembly,
    Consolidation,
    Unloading,
}

impl Stage {
    pub fn name(&self) -> &'static str {
        match self {
            Stage::Assembly => "assembly",
            Stage::Consolidation => "consolidation",
            Stage::Unloading => "unloading",
        }
    }
}

/// The equilibrium states of a run after aggregation: assembly at `p_assembly`, the consolidation ramp
/// up to `p_final`, then (optionally) unloading from the last state down to `unload_to`.
pub fn plan(
    p_assembly: f64,
    p_final: f64,
    steps_per_decade: f64,
    unload_to: Option<f64>,
) -> Vec<PlannedState> {
    let mut states = vec![PlannedState {
        stage: Stage::Assembly,
        pressure: p_assembly,
    }];
    let up = ramp(p_assembly, p_final, steps_per_decade);
    let top = *up.last().unwrap_or(&p_assembly);
    states.extend(up.into_iter().skip(1).map(|pressure| PlannedState {
        stage: Stage::Consolidation,
        pressure,
    }));
    if let Some(bottom) = unload_to {
        states.extend(
            ramp(top, bottom, steps_per_decade)
                .into_iter()
                .skip(1)
                .map(|pressure| PlannedState {
                    stage: Stage::Unloading,
                    pressure,
                }),
        );
    }
    states
}
