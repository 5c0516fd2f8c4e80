//! Protocols: sequences of loads applied to a packing (docs/MODEL.md section 7).
//!
//! Each protocol is written once against the [`crate::equilibrium::Equilibrator`] contract, which the
//! dynamic ramp ([`crate::dynamics::DynamicEquilibrator`]) and the static solver
//! ([`crate::statics::equilibrator::StaticEquilibrator`]) implement, so a cross-validation is the same
//! protocol run twice. Aggregation is dynamics only (it is a dynamic process).

pub mod aggregation;
pub mod gas;
pub mod tensile_test;

use crate::model::params::{positive, InvalidParameter};
use serde::{Deserialize, Serialize};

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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedState {
    pub stage: Stage,
    pub pressure: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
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

/// The loading programme (docs/MODEL.md sections 7.3 to 7.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolConfig {
    /// Assembly pressure `P*` (the initial state).
    pub assembly_pressure: f64,
    /// Last pressure of the consolidation ramp `P*`.
    pub final_pressure: f64,
    /// Pressure steps per decade (8: a factor `10^(1/8)` per step).
    pub steps_per_decade: f64,
    /// If set, unload from the last consolidated state down to this `P*`.
    pub unload_to: Option<f64>,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        ProtocolConfig {
            assembly_pressure: 0.01,
            final_pressure: 13.3,
            steps_per_decade: 8.0,
            unload_to: None,
        }
    }
}

impl ProtocolConfig {
    /// Check every value (keys relative to `[protocol]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("assembly_pressure", self.assembly_pressure)?;
        positive("final_pressure", self.final_pressure)?;
        positive("steps_per_decade", self.steps_per_decade)?;
        if let Some(u) = self.unload_to {
            positive("unload_to", u)?;
        }
        Ok(())
    }
}
