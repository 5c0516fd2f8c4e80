//! Aggregation at fixed cell until one cluster remains (docs/MODEL.md section 7.2): ballistic (the
//! paper's, no bath) or Brownian (the gas in a Langevin bath, [`crate::dynamics::bath`]).
//!
//! The gas evolves with the dynamics, no drag and no barostat; every `check_interval` of simulated time
//! the clusters of bonded disks (`h < D0`) are counted, and the stage ends when there is one. On request
//! ([`ClusterCheck::largest_fraction`] below 1) it ends as soon as the largest cluster holds that fraction
//! of the disks: the last few small clusters, left in the pores of a network that already spans the
//! cell, move slowly and may take longer to join than the whole network took to form. The stage then
//! stops at a state of the very trajectory that would have gone on to one cluster. The work is
//! cut into chunks of `chunk_time`; each chunk starts from the packing alone (a fresh integrator), so a run
//! resumed from the state saved after any chunk follows the same trajectory bit for bit. Disks travel far
//! in the gas, so each chunk ends by renumbering them in their spatial order
//! ([`Packing::spatial_order`]): the next chunk's force loop, and the consolidation after the last one,
//! read neighbours' data from nearby memory (a function of the state alone, so resuming keeps the bits).

use crate::analysis::aggregates::{mass_radius_dimension, MassRadiusFit};
use crate::dynamics::bath::{BathNoise, LangevinBath};
use crate::dynamics::{DynamicsParams, Integrator};
use crate::equilibrium::{DynamicsError, Monitor, Progress};
use crate::model::clusters::{cluster_shapes, find_clusters, Clusters};
use crate::model::params::{check, positive, InvalidParameter};
use crate::model::{LawParams, Load, Packing};
use serde::{Deserialize, Serialize};

/// When the clusters are counted and when the stage ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterCheck {
    /// Simulated time between two counts (T0).
    pub interval: f64,
    /// The stage ends once the largest cluster holds at least this fraction of the disks; 1 is docs/MODEL.md's
    /// one cluster.
    pub largest_fraction: f64,
}

impl ClusterCheck {
    /// Count every `interval` T0 and end with one cluster, as docs/MODEL.md section 7.2 has it.
    pub fn one_cluster(interval: f64) -> Self {
        ClusterCheck {
            interval,
            largest_fraction: 1.0,
        }
    }

    /// Whether the stage is over with these clusters among `n` disks.
    pub fn done(&self, clusters: &Clusters, n: usize) -> bool {
        clusters.count == 1 || clusters.largest as f64 >= self.largest_fraction * n as f64
    }
}

/// Outcome of one chunk of aggregation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChunkOutcome {
    pub clusters: Clusters,
    /// Whether the stage is over ([`ClusterCheck::done`]).
    pub done: bool,
    pub steps: u64,
    /// `d_F` of the clusters at the end of the chunk by their masses and radii of gyration (clusters
    /// of at least [`MASS_RADIUS_MIN_DISKS`] disks), if they span a range.
    pub mass_radius: Option<MassRadiusFit>,
}

/// The smallest cluster counted in the mass-radius `d_F` of [`ChunkOutcome::mass_radius`]: below about
/// ten disks a cluster's radius of gyration is that of its few disks, not of a fractal.
pub const MASS_RADIUS_MIN_DISKS: usize = 10;

/// The bath of a Brownian aggregation, with the aggregation's step count before the chunk (the key of
/// its random numbers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BathChunk {
    pub bath: LangevinBath,
    pub steps_before: u64,
}

/// Run aggregation for at most `chunk_time`, stopping early when the stage is over; with a bath, every
/// `bath.steps` steps of the dynamics sit between two half `O` steps, the halves between two intervals
/// drawn as one ([`crate::dynamics::bath`]).
#[allow(clippy::too_many_arguments)]
pub fn aggregate_chunk(
    law: &LawParams,
    params: &DynamicsParams,
    packing: &mut Packing,
    chunk_time: f64,
    check: ClusterCheck,
    drag: f64,
    bath: Option<BathChunk>,
    monitor: &mut dyn Monitor,
) -> Result<ChunkOutcome, DynamicsError> {
    let mut it = Integrator::new(*law, *params, packing)?;
    let steps_per_check = ((check.interval / it.dt).ceil() as u64).max(1);
    let checks = ((chunk_time / check.interval).ceil() as u64).max(1);
    let range = law.adhesion_range;
    let n = packing.len();
    let mut clusters = find_clusters(packing, &it.list, range);
    for _ in 0..checks {
        if check.done(&clusters, n) {
            break;
        }
        match bath {
            None => it.run(packing, &Load::FixedCell, drag, steps_per_check)?,
            Some(BathChunk { bath, steps_before }) => {
                // The closing half of each interval merged with the opening half of the next.
                let scales = bath.thermal_scales(packing);
                let mut owed = 0.0;
                let mut left = steps_per_check;
                while left > 0 {
                    let k = left.min(bath.steps);
                    let half = 0.5 * k as f64 * it.dt;
                    bath.apply(packing, &scales, owed + half, steps_before + it.steps, 0);
                    it.advance(packing, &Load::FixedCell, drag, k)?;
                    owed = half;
                    left -= k;
                }
                bath.apply(packing, &scales, owed, steps_before + it.steps, 1);
                it.check_stable(packing)?;
            }
        }
        clusters = find_clusters(packing, &it.list, range);
        monitor.update(&Progress {
            time: packing.time,
            steps: it.steps,
            relative_residual: f64::NAN,
            clusters: Some(clusters),
        });
    }
    let shapes = cluster_shapes(packing, &it.list, range, MASS_RADIUS_MIN_DISKS);
    it.store_history(packing);
    *packing = packing.spatially_ordered();
    Ok(ChunkOutcome {
        clusters,
        done: check.done(&clusters, n),
        steps: it.steps,
        mass_radius: mass_radius_dimension(&shapes, MASS_RADIUS_MIN_DISKS),
    })
}

/// How the gas moves while it aggregates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AggregationKind {
    /// Free flight between collisions (the paper's).
    #[default]
    Ballistic,
    /// In a Langevin bath ([`crate::dynamics::bath`]).
    Brownian,
}

impl AggregationKind {
    pub fn is_ballistic(&self) -> bool {
        *self == AggregationKind::Ballistic
    }
}

/// The aggregation stage (docs/MODEL.md section 7.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AggregationConfig {
    /// `ballistic` (the default, the paper's) or `brownian` (a Langevin bath during this stage only).
    #[serde(skip_serializing_if = "AggregationKind::is_ballistic")]
    pub kind: AggregationKind,
    /// Brownian only: the bath temperature `kT` in units of the adhesion energy `F0 D0 / 2` (below 1
    /// a bond does not break thermally in practice).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bath_temperature: Option<f64>,
    /// Brownian only: the bath friction `gamma` (1/T0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// Brownian only: simulated time between two updates of the bath (T0); unset, `0.05 / friction`
    /// (so that `friction x interval = 0.05`), at least one step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bath_interval: Option<f64>,
    /// Brownian only: the distribution of the bath's kicks, `gaussian` (the default) or `uniform`
    /// (unit variance, cheaper to draw; [`crate::dynamics::bath`]).
    #[serde(skip_serializing_if = "BathNoise::is_gaussian")]
    pub bath_noise: BathNoise,
    /// Give up if more than one cluster remains after this simulated time (T0).
    pub max_time: f64,
    /// Simulated time between two cluster counts (T0).
    pub check_interval: f64,
    /// Simulated time between two checkpoints of the aggregating gas (T0).
    pub checkpoint_interval: f64,
    /// `dt omega_max` of the aggregation; unset, the dynamics' `dynamics.time_step_factor`. The gas has
    /// few contacts per disk, far from the stability limit of a dense packing (validation/README.md,
    /// "The aggregation's time step").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_step_factor: Option<f64>,
    /// The stage ends once the largest cluster holds at least this fraction of the disks. 1, the default, is
    /// docs/MODEL.md's one cluster; below 1 the last small clusters, which wander slowly in the pores of a
    /// network that already spans the cell, are left where they are (validation/README.md, "Ending
    /// the aggregation before the last small clusters join").
    pub largest_cluster_fraction: f64,
}

impl AggregationConfig {
    /// When the stage counts its clusters and when it ends.
    pub fn cluster_check(&self) -> ClusterCheck {
        ClusterCheck {
            interval: self.check_interval,
            largest_fraction: self.largest_cluster_fraction,
        }
    }

    /// The bath of sample `sample` of seed `seed` under `law` with the aggregation's time step `dt`;
    /// `None` for a ballistic aggregation.
    pub fn bath(&self, law: &LawParams, dt: f64, seed: u64, sample: u64) -> Option<LangevinBath> {
        if self.kind.is_ballistic() {
            return None;
        }
        let friction = self.friction.unwrap_or(f64::NAN);
        let interval = self.bath_interval.unwrap_or(0.05 / friction);
        Some(LangevinBath {
            temperature: self.bath_temperature.unwrap_or(f64::NAN)
                * 0.5
                * law.adhesion_force
                * law.adhesion_range,
            friction,
            steps: ((interval / dt).round() as u64).max(1),
            seed,
            sample,
            noise: self.bath_noise,
        })
    }

    /// The dynamics of the aggregation: `dynamics` with this stage's time step factor.
    pub fn dynamics(&self, dynamics: &DynamicsParams) -> DynamicsParams {
        DynamicsParams {
            time_step_factor: self.time_step_factor.unwrap_or(dynamics.time_step_factor),
            ..*dynamics
        }
    }
}

impl Default for AggregationConfig {
    fn default() -> Self {
        AggregationConfig {
            kind: AggregationKind::Ballistic,
            bath_temperature: None,
            friction: None,
            bath_interval: None,
            bath_noise: BathNoise::Gaussian,
            max_time: 20000.0,
            check_interval: 1.0,
            checkpoint_interval: 50.0,
            time_step_factor: None,
            largest_cluster_fraction: 1.0,
        }
    }
}

impl AggregationConfig {
    /// Check every value (keys relative to `[aggregation]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("max_time", self.max_time)?;
        positive("check_interval", self.check_interval)?;
        positive("checkpoint_interval", self.checkpoint_interval)?;
        if let Some(factor) = self.time_step_factor {
            positive("time_step_factor", factor)?;
        }
        match self.kind {
            AggregationKind::Brownian => {
                let needed = |key: &str, value: Option<f64>, what: &str| match value {
                    Some(v) => positive(key, v),
                    None => Err(InvalidParameter {
                        key: key.into(),
                        expected: format!("{what} (needed by kind = \"brownian\")"),
                        got: "no value".into(),
                    }),
                };
                needed(
                    "bath_temperature",
                    self.bath_temperature,
                    "a temperature > 0 in units of F0 D0 / 2",
                )?;
                needed("friction", self.friction, "a friction rate > 0 (1/T0)")?;
                if let Some(interval) = self.bath_interval {
                    positive("bath_interval", interval)?;
                }
            }
            AggregationKind::Ballistic => {
                for (key, value) in [
                    ("bath_temperature", self.bath_temperature),
                    ("friction", self.friction),
                    ("bath_interval", self.bath_interval),
                ] {
                    if let Some(v) = value {
                        check(
                            key,
                            v,
                            "no value: the key belongs to kind = \"brownian\"",
                            |_| false,
                        )?;
                    }
                }
                if !self.bath_noise.is_gaussian() {
                    return Err(InvalidParameter {
                        key: "bath_noise".into(),
                        expected: "no value: the key belongs to kind = \"brownian\"".into(),
                        got: format!("{:?}", self.bath_noise).to_lowercase(),
                    });
                }
            }
        }
        check(
            "largest_cluster_fraction",
            self.largest_cluster_fraction,
            "a number in (0, 1]",
            |x| x > 0.0 && x <= 1.0,
        )
    }
}
