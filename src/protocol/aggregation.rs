//! Ballistic aggregation at fixed cell until one cluster remains (MODEL.md section 7.2).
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

use crate::dynamics::{DynamicsParams, Integrator};
use crate::equilibrium::{DynamicsError, Monitor, Progress};
use crate::model::clusters::{find_clusters, Clusters};
use crate::model::{LawParams, Load, Packing};

/// When the clusters are counted and when the stage ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterCheck {
    /// Simulated time between two counts (T0).
    pub interval: f64,
    /// The stage ends once the largest cluster holds at least this fraction of the disks; 1 is MODEL.md's
    /// one cluster.
    pub largest_fraction: f64,
}

impl ClusterCheck {
    /// Count every `interval` T0 and end with one cluster, as MODEL.md section 7.2 has it.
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
}

/// Run aggregation for at most `chunk_time`, stopping early when the stage is over.
pub fn aggregate_chunk(
    law: &LawParams,
    params: &DynamicsParams,
    packing: &mut Packing,
    chunk_time: f64,
    check: ClusterCheck,
    drag: f64,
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
        it.run(packing, &Load::FixedCell, drag, steps_per_check)?;
        clusters = find_clusters(packing, &it.list, range);
        monitor.update(&Progress {
            time: packing.time,
            steps: it.steps,
            relative_residual: f64::NAN,
            clusters: Some(clusters),
        });
    }
    it.store_history(packing);
    *packing = packing.spatially_ordered();
    Ok(ChunkOutcome {
        clusters,
        done: check.done(&clusters, n),
        steps: it.steps,
    })
}
