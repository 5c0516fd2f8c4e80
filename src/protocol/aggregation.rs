//! Ballistic aggregation at fixed cell until one cluster remains (MODEL.md section 7.2).
//!
//! The gas evolves with the dynamics, no drag and no barostat; every `check_interval` of simulated time
//! the clusters of bonded disks (`h < D0`) are counted, and the stage ends when there is one. The work is
//! cut into chunks of `chunk_time`; each chunk starts from the packing alone (a fresh integrator), so a run
//! resumed from the state saved after any chunk follows the same trajectory bit for bit. Disks travel far
//! in the gas, so each chunk ends by renumbering them in their spatial order
//! ([`Packing::spatial_order`]): the next chunk's force loop, and the consolidation after the last one,
//! read neighbours' data from nearby memory (a function of the state alone, so resuming keeps the bits).

use crate::dynamics::{DynamicsError, DynamicsParams, Integrator};
use crate::model::clusters::count_clusters;
use crate::model::{LawParams, Load, Packing};
use crate::protocol::{Monitor, Progress};

/// Outcome of one chunk of aggregation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChunkOutcome {
    pub clusters: usize,
    pub steps: u64,
}

/// Run aggregation for at most `chunk_time`, stopping early when a single cluster remains.
pub fn aggregate_chunk(
    law: &LawParams,
    params: &DynamicsParams,
    packing: &mut Packing,
    chunk_time: f64,
    check_interval: f64,
    drag: f64,
    monitor: &mut dyn Monitor,
) -> Result<ChunkOutcome, DynamicsError> {
    let mut it = Integrator::new(*law, *params, packing)?;
    let steps_per_check = ((check_interval / it.dt).ceil() as u64).max(1);
    let checks = ((chunk_time / check_interval).ceil() as u64).max(1);
    let range = law.adhesion_range;
    let mut clusters = count_clusters(packing, &it.list, range);
    for _ in 0..checks {
        if clusters == 1 {
            break;
        }
        it.run(packing, &Load::FixedCell, drag, steps_per_check)?;
        clusters = count_clusters(packing, &it.list, range);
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
        steps: it.steps,
    })
}
