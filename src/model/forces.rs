//! The force loop: the law of [`super::law`] applied to every pair of a neighbour list.
//!
//! For each pair it computes the geometry (branch vector, gap, frame), the relative motion over the
//! increment (`dh/dt`, `du_T`, `d(theta_j - theta_i)`, docs/MODEL.md section 4, with the affine velocity
//! `D l` of the deforming cell included), updates the contact history and sums the forces on the disks,
//! the torques and the contact part of the stress, `sum F (x) l` (docs/MODEL.md section 5).
//!
//! Sums run in pair order, so the result depends on the configuration only. With more than one thread
//! and a large list ([`PARALLEL_PAIRS`]) the loop runs in two passes: the pairs in parallel chunks (each
//! pair's force and history, `pair_interaction`), then each disk gathers its pairs' forces in
//! increasing pair order ([`super::neighbors::NeighborList::incidence`]). The virial is summed in
//! partial sums of [`CHUNK`] consecutive pairs, added in chunk order, by both loops: the same
//! operations in the same order, hence the same bits whatever the number of threads.
//!
//! `ROLLING` and `ADHESION` are compile-time switches: a scene without rolling resistance or adhesion
//! runs a loop with that physics compiled out.

use super::law::{contact_force, ContactHistory, LawParams, PairIncrement};
use super::neighbors::NeighborList;
use super::packing::Packing;
use rayon::prelude::*;

/// Lists with at least this many pairs are evaluated in parallel (when the pool has threads).
pub const PARALLEL_PAIRS: usize = 16_384;

/// Pairs per parallel work item, and per partial sum of the virial.
pub const CHUNK: usize = 2048;

/// Forces, torques and contact virial of one evaluation.
#[derive(Clone, Debug, Default)]
pub struct ForceState {
    pub force: Vec<[f64; 2]>,
    pub torque: Vec<f64>,
    /// `sum F_a l_b` over interacting pairs: `[xx, xy, yx, yy]`.
    pub virial: [f64; 4],
    /// Closed contacts after this evaluation.
    pub contacts: usize,
    /// Per pair `[F_x, F_y, l_x, l_y, T_i, T_j]` (force on `j`, branch vector, torque taken from `i`
    /// and given to `j`): the parallel loop's first pass.
    pair_force: Vec<[f64; 6]>,
}

impl ForceState {
    pub fn new(n: usize) -> Self {
        ForceState {
            force: vec![[0.0; 2]; n],
            torque: vec![0.0; n],
            virial: [0.0; 4],
            contacts: 0,
            pair_force: Vec::new(),
        }
    }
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
struct Scene<'a> {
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
    let n = packing.len();
    out.force.clear();
    out.force.resize(n, [0.0; 2]);
    out.torque.clear();
    out.torque.resize(n, 0.0);
    let scene = Scene {
        law,
        lengths: packing.cell.lengths,
        strain_rate: packing.strain_rate,
        range: if ADHESION { law.adhesion_range } else { 0.0 },
        inv_range: if ADHESION {
            1.0 / law.adhesion_range
        } else {
            0.0
        },
        dt,
        position: &packing.position,
        velocity: &packing.velocity,
        angular_velocity: &packing.angular_velocity,
        radius: &packing.grains.radius,
    };
    if list.pairs.len() >= PARALLEL_PAIRS && rayon::current_num_threads() > 1 {
        parallel_loop::<ROLLING, ADHESION>(&scene, list, out);
    } else {
        sequential_loop::<ROLLING, ADHESION>(&scene, list, out);
    }
}

/// One pass: each pair's force added to its disks as it comes.
fn sequential_loop<const ROLLING: bool, const ADHESION: bool>(
    scene: &Scene,
    list: &mut NeighborList,
    out: &mut ForceState,
) {
    let NeighborList {
        pairs,
        shift,
        dashpot,
        in_contact,
        tangential_force,
        rolling_moment,
        ..
    } = list;
    let mut unused = 0.0;
    let mut virial = [0.0f64; 4];
    let mut partial = [0.0f64; 4];
    let mut contacts = 0usize;
    // The virial in partial sums of CHUNK pairs, added in order: the parallel loop's sums.
    for first in (0..pairs.len()).step_by(CHUNK) {
        for k in first..(first + CHUNK).min(pairs.len()) {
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
            let (i, j) = (i as usize, j as usize);
            contacts += usize::from(contact);
            if contact {
                out.torque[i] -= ti;
                out.torque[j] += tj;
            }
            out.force[j][0] += fx;
            out.force[j][1] += fy;
            out.force[i][0] -= fx;
            out.force[i][1] -= fy;
            partial[0] += fx * lx;
            partial[1] += fx * ly;
            partial[2] += fy * lx;
            partial[3] += fy * ly;
        }
        add_partial(&mut virial, &mut partial);
    }
    out.virial = virial;
    out.contacts = contacts;
}

/// `total += partial`, then `partial = 0`.
#[inline]
fn add_partial(total: &mut [f64; 4], partial: &mut [f64; 4]) {
    for (t, p) in total.iter_mut().zip(partial.iter_mut()) {
        *t += *p;
        *p = 0.0;
    }
}

/// Two passes (module docs): the pairs in parallel chunks, then the disks gather in pair order.
fn parallel_loop<const ROLLING: bool, const ADHESION: bool>(
    scene: &Scene,
    list: &mut NeighborList,
    out: &mut ForceState,
) {
    let NeighborList {
        pairs,
        shift,
        dashpot,
        in_contact,
        tangential_force,
        rolling_moment,
        incidence_start,
        incidence,
        ..
    } = list;
    let (pairs, shift, dashpot) = (&*pairs, &*shift, &*dashpot);
    let pair_force = &mut out.pair_force;
    // Every slot is written by pass 1: no clearing pass over the buffer.
    pair_force.resize(pairs.len(), [0.0; 6]);
    // Pass 1: every pair (the non-interacting ones set to zero), with each chunk's contacts and
    // partial virial.
    let chunk = |c: usize, f: &mut [[f64; 6]], inc: &mut [bool], tf: &mut [f64], rm: &mut [f64]| {
        let mut unused = 0.0;
        let mut contacts = 0usize;
        let mut partial = [0.0f64; 4];
        for (m, slot) in f.iter_mut().enumerate() {
            let k = c * CHUNK + m;
            let rolling = if ROLLING { &mut rm[m] } else { &mut unused };
            *slot = match pair_interaction::<ROLLING, ADHESION>(
                scene,
                pairs[k],
                shift[k],
                dashpot[k],
                &mut inc[m],
                &mut tf[m],
                rolling,
            ) {
                Some((value, contact)) => {
                    contacts += usize::from(contact);
                    let [fx, fy, lx, ly, _, _] = value;
                    partial[0] += fx * lx;
                    partial[1] += fx * ly;
                    partial[2] += fy * lx;
                    partial[3] += fy * ly;
                    value
                }
                None => [0.0; 6],
            };
        }
        (contacts, partial)
    };
    let f = pair_force.par_chunks_mut(CHUNK);
    let inc = in_contact.par_chunks_mut(CHUNK);
    let tf = tangential_force.par_chunks_mut(CHUNK);
    let chunks: Vec<(usize, [f64; 4])> = if ROLLING {
        f.zip(inc)
            .zip(tf)
            .zip(rolling_moment.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (((f, inc), tf), rm))| chunk(c, f, inc, tf, rm))
            .collect()
    } else {
        f.zip(inc)
            .zip(tf)
            .enumerate()
            .map(|(c, ((f, inc), tf))| chunk(c, f, inc, tf, &mut []))
            .collect()
    };
    // Pass 2: each disk sums its pairs in increasing pair order, as the sequential loop does (a
    // non-interacting pair adds +0.0, which changes no sum that starts at +0.0).
    let pair_force = &*pair_force;
    let (start, incidence) = (&*incidence_start, &*incidence);
    out.force
        .par_chunks_mut(CHUNK)
        .zip(out.torque.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (force, torque))| {
            for (m, (f, t)) in force.iter_mut().zip(torque.iter_mut()).enumerate() {
                let p = c * CHUNK + m;
                for &e in &incidence[start[p] as usize..start[p + 1] as usize] {
                    let v = &pair_force[(e >> 1) as usize];
                    if e & 1 == 1 {
                        f[0] += v[0];
                        f[1] += v[1];
                        *t += v[5];
                    } else {
                        f[0] -= v[0];
                        f[1] -= v[1];
                        *t -= v[4];
                    }
                }
            }
        });
    // The chunks' partial virials in chunk order, as the sequential loop adds them.
    let mut virial = [0.0f64; 4];
    let mut contacts = 0;
    for (count, mut partial) in chunks {
        contacts += count;
        add_partial(&mut virial, &mut partial);
    }
    out.virial = virial;
    out.contacts = contacts;
}
