//! The force loop: the law of [`super::law`] applied to every pair of a neighbour list.
//!
//! For each pair it computes the geometry (branch vector, gap, frame), the relative motion over the
//! increment (`dh/dt`, `du_T`, `d(theta_j - theta_i)`, docs/MODEL.md section 4, with the affine velocity
//! `D l` of the deforming cell included), updates the contact history and sums the forces on the disks,
//! the torques and the contact part of the stress, `sum F (x) l` (docs/MODEL.md section 5).
//!
//! The disks are cut into the blocks of a [`Partition`] (consecutive indices; runs number the disks in a
//! spatial order, so a block is a compact patch of the cell), fixed by `N` alone. A pair belongs to the
//! block of its first disk `i` (pairs are sorted with `i < j`, so a block's pairs are one stretch of the
//! list). Each block sums its pairs in pair order into its own disks; a pair whose `j` lies in a later
//! block leaves that disk's share in the block's [`Cross`] buffer for `j`'s block, which adds the buffers
//! of the earlier blocks in block order once every block is done. The virial is summed per block in
//! partial sums of [`CHUNK`] consecutive pairs, the blocks' sums added in block order. Blocks are
//! independent until that hand-over, so they run on any number of threads (here, and in the dynamics'
//! step loop, `crate::dynamics`) with the same operations in the same order: the same bits whatever
//! the number of threads. With one block (N below `2 BLOCK_DISKS`) the loop is the plain one-pass loop.
//!
//! `ROLLING` and `ADHESION` are compile-time switches: a scene without rolling resistance or adhesion
//! runs a loop with that physics compiled out.

use super::law::{contact_force, ContactHistory, LawParams, PairIncrement};
use super::neighbors::NeighborList;
use super::packing::Packing;
use rayon::prelude::*;

/// Pairs per partial sum of the virial.
pub const CHUNK: usize = 2048;

/// Fewest disks per block: a packing is cut into more than one block from `2 BLOCK_DISKS` disks.
pub const BLOCK_DISKS: usize = 2048;

/// Most blocks.
pub const MAX_BLOCKS: usize = 16;

/// The blocks of disks the force loop and the step loop work in (module docs): `blocks` runs of
/// `block_len` consecutive disks (the last one shorter), a power of two of them, at most [`MAX_BLOCKS`],
/// each of at least [`BLOCK_DISKS`] disks. A function of `N` alone, never of the number of threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Partition {
    pub disks: usize,
    pub blocks: usize,
    pub block_len: usize,
}

impl Partition {
    pub fn of(disks: usize) -> Self {
        let most = (disks / BLOCK_DISKS).clamp(1, MAX_BLOCKS);
        // The largest power of two not above `most`: blocks split evenly over 2, 4, 8, 16 threads.
        let blocks = 1 << most.ilog2();
        Partition {
            disks,
            blocks,
            block_len: disks.div_ceil(blocks).max(1),
        }
    }

    /// The disks of block `b`.
    pub fn disks_of(&self, b: usize) -> std::ops::Range<usize> {
        (b * self.block_len).min(self.disks)..((b + 1) * self.block_len).min(self.disks)
    }

    /// The block of disk `i`.
    #[inline]
    pub fn block_of(&self, i: usize) -> usize {
        i / self.block_len
    }
}

impl Default for Partition {
    fn default() -> Self {
        Partition::of(0)
    }
}

/// A pair's share for a disk of a later block: the force and torque given to its `j`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cross {
    pub disk: u32,
    pub force: [f64; 2],
    pub torque: f64,
}

/// Forces, torques and contact virial of one evaluation.
#[derive(Clone, Debug, Default)]
pub struct ForceState {
    pub force: Vec<[f64; 2]>,
    pub torque: Vec<f64>,
    /// `sum F_a l_b` over interacting pairs: `[xx, xy, yx, yy]`.
    pub virial: [f64; 4],
    /// Closed contacts after this evaluation.
    pub contacts: usize,
    /// The block hand-over (module docs): `cross[b * blocks + c]` holds block `b`'s shares for the
    /// disks of block `c > b`, in pair order.
    pub cross: Vec<Vec<Cross>>,
    /// Each block's virial and closed contacts.
    pub block_virial: Vec<[f64; 4]>,
    pub block_contacts: Vec<usize>,
}

impl ForceState {
    pub fn new(n: usize) -> Self {
        ForceState {
            force: vec![[0.0; 2]; n],
            torque: vec![0.0; n],
            virial: [0.0; 4],
            contacts: 0,
            cross: Vec::new(),
            block_virial: Vec::new(),
            block_contacts: Vec::new(),
        }
    }

    /// Size the buffers for `partition`'s disks and blocks (the forces themselves are set by the loop).
    pub fn prepare(&mut self, partition: &Partition) {
        self.force.resize(partition.disks, [0.0; 2]);
        self.torque.resize(partition.disks, 0.0);
        let b = partition.blocks;
        self.cross.resize_with(b * b, Vec::new);
        self.block_virial.resize(b, [0.0; 4]);
        self.block_contacts.resize(b, 0);
    }

    /// The total virial and contacts from the blocks' sums, added in block order.
    pub fn total_from_blocks(&mut self) {
        self.virial = sum_in_order(&self.block_virial);
        self.contacts = self.block_contacts.iter().sum();
    }
}

/// `first + second + ...` in that order (the first term as it is: a single term keeps its bits).
pub fn sum_in_order(terms: &[[f64; 4]]) -> [f64; 4] {
    let mut total = terms[0];
    for t in &terms[1..] {
        for (a, b) in total.iter_mut().zip(t) {
            *a += b;
        }
    }
    total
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

/// What the loop reads of the packing and the law, for one evaluation.
pub struct Scene<'a> {
    law: &'a LawParams,
    lengths: [f64; 2],
    strain_rate: [f64; 2],
    range: f64,
    inv_range: f64,
    dt: f64,
    position: &'a [[f64; 2]],
    velocity: &'a [[f64; 2]],
    angular_velocity: &'a [f64],
    radius: &'a [f64],
}

impl<'a> Scene<'a> {
    /// The scene of `packing` for an increment `dt`.
    pub fn of(law: &'a LawParams, packing: &'a Packing, dt: f64) -> Self {
        Scene::new(
            law,
            [packing.cell.lengths, packing.strain_rate],
            dt,
            [&packing.position, &packing.velocity],
            &packing.angular_velocity,
            &packing.grains.radius,
        )
    }

    /// The scene of a cell `[lengths, strain_rate]` and disks `[position, velocity]`,
    /// `angular_velocity`, `radius`, for an increment `dt` (the step loop's view of a packing).
    pub fn new(
        law: &'a LawParams,
        cell: [[f64; 2]; 2],
        dt: f64,
        [position, velocity]: [&'a [[f64; 2]]; 2],
        angular_velocity: &'a [f64],
        radius: &'a [f64],
    ) -> Self {
        let range = law.range();
        Scene {
            law,
            lengths: cell[0],
            strain_rate: cell[1],
            range,
            inv_range: if range > 0.0 { 1.0 / range } else { 0.0 },
            dt,
            position,
            velocity,
            angular_velocity,
            radius,
        }
    }
}

/// The interaction of one pair (`pair`, its image `shift`, dashpot `dashpot`) with its history
/// (`in_contact`, `tangential`, `rolling`) advanced: `Some([F_x, F_y, l_x, l_y, T_i, T_j])` (force on
/// `j`, branch vector, torque taken from `i`, torque given to `j`) and whether it is a closed contact,
/// or `None` when the pair does not interact.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_interaction<const ROLLING: bool, const ADHESION: bool>(
    scene: &Scene,
    pair: [u32; 2],
    shift: [f64; 2],
    dashpot: f64,
    in_contact: &mut bool,
    tangential: &mut f64,
    rolling: &mut f64,
) -> Option<([f64; 6], bool)> {
    let [i, j] = pair;
    let (i, j) = (i as usize, j as usize);
    let (si, sj) = (scene.position[i], scene.position[j]);
    let [l0, l1] = scene.lengths;
    let lx = l0 * (sj[0] - si[0] + shift[0]);
    let ly = l1 * (sj[1] - si[1] + shift[1]);
    let d2 = lx * lx + ly * ly;
    let (ri, rj) = (scene.radius[i], scene.radius[j]);
    let touch = ri + rj;
    let reach = touch + scene.range;
    let open = |in_contact: &mut bool, tangential: &mut f64, rolling: &mut f64| {
        if *in_contact {
            *in_contact = false;
            *tangential = 0.0;
            if ROLLING {
                *rolling = 0.0;
            }
        }
    };
    if d2 >= reach * reach {
        open(in_contact, tangential, rolling);
        return None;
    }
    let d = d2.sqrt();
    let inv_d = 1.0 / d;
    let (nx, ny) = (lx * inv_d, ly * inv_d);
    let gap = d - touch;
    if ADHESION && gap > 0.0 {
        // Distant attractive pair: adhesion only, no history.
        open(in_contact, tangential, rolling);
        let fn_ = -scene.law.adhesion_force * (1.0 - gap * scene.inv_range);
        return Some(([fn_ * nx, fn_ * ny, lx, ly, 0.0, 0.0], false));
    }
    let (tx, ty) = (-ny, nx);
    let (vi, vj) = (scene.velocity[i], scene.velocity[j]);
    let w = scene.angular_velocity;
    let [e0, e1] = scene.strain_rate;
    let vrx = vj[0] - vi[0] + e0 * lx;
    let vry = vj[1] - vi[1] + e1 * ly;
    let gap_rate = vrx * nx + vry * ny;
    let mut increment = PairIncrement {
        gap_rate,
        tangential_displacement: (vrx * tx + vry * ty - (ri * w[i] + rj * w[j])) * scene.dt,
        relative_rotation: if ROLLING {
            (w[j] - w[i]) * scene.dt
        } else {
            0.0
        },
    };
    let mut history = ContactHistory {
        tangential_force: *tangential,
        rolling_moment: if ROLLING { *rolling } else { 0.0 },
    };
    if !*in_contact {
        // A contact is born with unstretched springs.
        *in_contact = true;
        history = ContactHistory::default();
        increment.tangential_displacement = 0.0;
        increment.relative_rotation = 0.0;
    }
    let pf = contact_force::<ROLLING, ADHESION>(scene.law, gap, &increment, dashpot, &mut history);
    *tangential = history.tangential_force;
    if ROLLING {
        *rolling = history.rolling_moment;
    }
    let fx = pf.normal_force * nx + pf.tangential_force * tx;
    let fy = pf.normal_force * ny + pf.tangential_force * ty;
    let torque_i = ri * pf.tangential_force + pf.rolling_moment;
    let torque_j = pf.rolling_moment - rj * pf.tangential_force;
    Some(([fx, fy, lx, ly, torque_i, torque_j], true))
}

/// [`compute_forces`] with the scene's physics chosen at compile time.
pub fn compute_forces_with<const ROLLING: bool, const ADHESION: bool>(
    law: &LawParams,
    packing: &Packing,
    list: &mut NeighborList,
    dt: f64,
    out: &mut ForceState,
) {
    super::cpu::clear_upper_vector_state();
    let partition = list.partition;
    debug_assert_eq!(partition.disks, packing.len());
    out.prepare(&partition);
    let scene = Scene::of(law, packing, dt);
    let (b, len) = (partition.blocks, partition.block_len);
    let ForceState {
        force,
        torque,
        cross,
        block_virial,
        block_contacts,
        ..
    } = out;
    {
        let work: Vec<_> = list
            .block_pairs()
            .into_iter()
            .zip(force.chunks_mut(len).zip(torque.chunks_mut(len)))
            .zip(cross.chunks_mut(b))
            .zip(block_virial.iter_mut().zip(block_contacts.iter_mut()))
            .enumerate()
            .collect();
        type Work<'a, 'b> = (
            usize,
            (
                (
                    (BlockPairs<'a>, (&'b mut [[f64; 2]], &'b mut [f64])),
                    &'b mut [Vec<Cross>],
                ),
                (&'b mut [f64; 4], &'b mut usize),
            ),
        );
        let block = |(k, (((pairs, (f, t)), c), (v, n))): Work| {
            let first = partition.disks_of(k).start;
            (*v, *n) = block_forces::<ROLLING, ADHESION>(&scene, &partition, pairs, first, f, t, c);
        };
        let parallel = b > 1 && super::threads::sample_threads() > 1;
        if parallel {
            work.into_par_iter().for_each(block);
        } else {
            work.into_iter().for_each(block);
        }
    }
    if b > 1 {
        let cross = &*cross;
        let gather = |(k, (f, t)): (usize, (&mut [[f64; 2]], &mut [f64]))| {
            gather_cross(&partition, k, cross, f, t)
        };
        let blocks: Vec<_> = force
            .chunks_mut(len)
            .zip(torque.chunks_mut(len))
            .enumerate()
            .collect();
        if super::threads::sample_threads() > 1 {
            blocks.into_par_iter().for_each(gather);
        } else {
            blocks.into_iter().for_each(gather);
        }
    }
    out.total_from_blocks();
}

/// One block's pairs with their contact history: the stretch of the neighbour list the block owns.
pub struct BlockPairs<'a> {
    pub pairs: &'a [[u32; 2]],
    pub shift: &'a [[f64; 2]],
    pub dashpot: &'a [f64],
    pub in_contact: &'a mut [bool],
    pub tangential_force: &'a mut [f64],
    /// Empty without rolling resistance.
    pub rolling_moment: &'a mut [f64],
}

/// One block's pairs in one pass (module docs): the forces and torques of the block's own disks
/// (`force`, `torque`, the disks from `first` on, set here from zero), the shares for disks of later
/// blocks pushed to `cross[c]` (`c` their block; cleared here), the history advanced. Returns the
/// block's virial (partial sums of [`CHUNK`] pairs added in order) and closed contacts.
#[allow(clippy::too_many_arguments)]
pub fn block_forces<const ROLLING: bool, const ADHESION: bool>(
    scene: &Scene,
    partition: &Partition,
    block: BlockPairs,
    first: usize,
    force: &mut [[f64; 2]],
    torque: &mut [f64],
    cross: &mut [Vec<Cross>],
) -> ([f64; 4], usize) {
    force.fill([0.0; 2]);
    torque.fill(0.0);
    cross.iter_mut().for_each(Vec::clear);
    let BlockPairs {
        pairs,
        shift,
        dashpot,
        in_contact,
        tangential_force,
        rolling_moment,
    } = block;
    // The same length for every per-pair slice lets the loop index them unchecked.
    let n = pairs.len();
    let (shift, dashpot) = (&shift[..n], &dashpot[..n]);
    let (in_contact, tangential_force) = (&mut in_contact[..n], &mut tangential_force[..n]);
    let rolling_moment = if ROLLING {
        &mut rolling_moment[..n]
    } else {
        rolling_moment
    };
    let own = force.len();
    let mut unused = 0.0;
    let mut virial = [0.0f64; 4];
    let mut partial = [0.0f64; 4];
    let mut contacts = 0usize;
    for start in (0..pairs.len()).step_by(CHUNK) {
        for k in start..(start + CHUNK).min(pairs.len()) {
            let rolling = if ROLLING {
                &mut rolling_moment[k]
            } else {
                &mut unused
            };
            let Some(([fx, fy, lx, ly, ti, tj], contact)) = pair_interaction::<ROLLING, ADHESION>(
                scene,
                pairs[k],
                shift[k],
                dashpot[k],
                &mut in_contact[k],
                &mut tangential_force[k],
                rolling,
            ) else {
                continue;
            };
            let [i, j] = pairs[k];
            let i = i as usize - first;
            let local_j = (j as usize).wrapping_sub(first);
            contacts += usize::from(contact);
            if local_j < own {
                if contact {
                    torque[i] -= ti;
                    torque[local_j] += tj;
                }
                force[local_j][0] += fx;
                force[local_j][1] += fy;
            } else {
                if contact {
                    torque[i] -= ti;
                }
                // Adding +0.0 changes no sum that starts at +0.0: an open pair's torque share is 0.
                cross[partition.block_of(j as usize)].push(Cross {
                    disk: j,
                    force: [fx, fy],
                    torque: if contact { tj } else { 0.0 },
                });
            }
            force[i][0] -= fx;
            force[i][1] -= fy;
            partial[0] += fx * lx;
            partial[1] += fx * ly;
            partial[2] += fy * lx;
            partial[3] += fy * ly;
        }
        add_partial(&mut virial, &mut partial);
    }
    (virial, contacts)
}

/// Add to block `b`'s disks (`force`, `torque`) the shares the earlier blocks left for them, block
/// after block, each in pair order (`cross` as in [`ForceState::cross`]).
pub fn gather_cross(
    partition: &Partition,
    b: usize,
    cross: &[Vec<Cross>],
    force: &mut [[f64; 2]],
    torque: &mut [f64],
) {
    let first = partition.disks_of(b).start;
    for source in 0..b {
        for c in &cross[source * partition.blocks + b] {
            let d = c.disk as usize - first;
            force[d][0] += c.force[0];
            force[d][1] += c.force[1];
            torque[d] += c.torque;
        }
    }
}

/// `total += partial`, then `partial = 0`.
#[inline]
fn add_partial(total: &mut [f64; 4], partial: &mut [f64; 4]) {
    for (t, p) in total.iter_mut().zip(partial.iter_mut()) {
        *t += *p;
        *p = 0.0;
    }
}
