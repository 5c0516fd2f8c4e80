//! The step loop of [`super::Integrator`] (the velocity-Verlet step and the cell equation of the
//! module docs of [`super`], docs/MODEL.md section 6), run block by block over the force loop's
//! [`Partition`] on one or more threads.
//!
//! A thread owns a fixed run of blocks for a whole run of steps: its disks' kicks, drift and Verlet
//! check, its blocks' pairs (`crate::model::forces`), its disks' share of the kinetic stress. The
//! threads meet at a barrier after the drift (the force loop reads every disk's position), after the
//! force loop (each block adds the shares the earlier blocks left for its disks) and, under the
//! barostat, after the second kick (the cell's equation needs the whole stress). Every thread advances
//! its own copy of the cell from the same numbers in the same order, so the copies agree to the bit
//! and the cell needs no hand-over. The sums that cross blocks (virial, kinetic stress, each disk's
//! force) are added in block order, and the blocks depend on `N` only: the same bits whatever the
//! number of threads. When the Verlet list must be rebuilt the run of steps stops after the drift and
//! the caller rebuilds the list, then starts the next run at the force loop. A run of fewer than
//! [`PARALLEL_DISK_STEPS`] disk-steps (a bath's few steps between two kicks) stays on one thread.

use super::Integrator;
use crate::equilibrium::StrainRateRecord;
use crate::model::cell::Cell;
use crate::model::forces::{block_forces, gather_cross, sum_in_order, BlockPairs, Scene};
use crate::model::stress::{kinetic_sum, stress_from_blocks};
use crate::model::Packing;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs of fewer disk-steps (steps times disks) than this stay on one thread: about 1.5 ms of the gas's
/// steps, against the 30-60 microseconds a helper thread costs to start and join.
pub const PARALLEL_DISK_STEPS: usize = 250_000;

/// Why a run of steps stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Stop {
    /// All the steps asked for are taken.
    Done,
    /// The disks have drifted so far that the Verlet list must be rebuilt before the force loop.
    Rebuild,
}

/// The cell as the loop carries it: each thread its own copy, all equal.
#[derive(Clone, Copy, Debug)]
struct CellState {
    cell: Cell,
    strain_rate: [f64; 2],
    /// `d eps / dt` of the last evaluation (barostat only).
    acceleration: [f64; 2],
    time: f64,
}

/// The loop's fixed numbers for one run.
#[derive(Clone, Copy, Debug)]
pub(super) struct Controls {
    pub target: [f64; 2],
    pub drag: f64,
    pub cap: f64,
    pub cell_mass: f64,
    pub cell_damping: f64,
}

/// Take up to `*left` steps from the packing's state (from the force loop when `from_forces`: the
/// drift of the step is done and the list was just rebuilt), on up to `it.threads` threads (one for a
/// short run). `*left` counts down the steps taken; the packing's cell, strain rate and time, the
/// integrator's cell acceleration, step count, strain-rate record and forces are brought up to date.
pub(super) fn run_steps<
    const ROLLING: bool,
    const ADHESION: bool,
    const BAROSTAT: bool,
    const IMPOSED: bool,
>(
    it: &mut Integrator,
    p: &mut Packing,
    controls: Controls,
    left: &mut u64,
    from_forces: bool,
) -> Stop {
    let partition = it.list.partition;
    let blocks = partition.blocks;
    // Helper threads cost a spawn each (30-60 microseconds measured on 2 cores): a short run stays
    // on the calling thread.
    let threads = if (*left as usize).saturating_mul(partition.disks) >= PARALLEL_DISK_STEPS {
        it.threads.clamp(1, blocks)
    } else {
        1
    };
    let dt = it.dt;
    it.forces.prepare(&partition);
    let start = CellState {
        cell: p.cell,
        strain_rate: p.strain_rate,
        acceleration: it.cell_acceleration.unwrap_or([0.0; 2]),
        time: p.time,
    };
    // Everything the threads share. Each is written, between two barriers, only by the owner of the
    // block it belongs to, and read by other threads only in a later stretch (module docs).
    let position = Shared::new(&mut p.position);
    let velocity = Shared::new(&mut p.velocity);
    let rotation = Shared::new(&mut p.rotation);
    let angular_velocity = Shared::new(&mut p.angular_velocity);
    let force = Shared::new(&mut it.forces.force);
    let torque = Shared::new(&mut it.forces.torque);
    let cross = Shared::new(&mut it.forces.cross);
    let block_virial = Shared::new(&mut it.forces.block_virial);
    let block_contacts = Shared::new(&mut it.forces.block_contacts);
    let in_contact = Shared::new(&mut it.list.in_contact);
    let tangential = Shared::new(&mut it.list.tangential_force);
    let rolling = Shared::new(&mut it.list.rolling_moment);
    let mut displacement = vec![0.0f64; blocks];
    let displacement = Shared::new(&mut displacement);
    let mut kinetic = vec![[0.0f64; 4]; blocks];
    let kinetic = Shared::new(&mut kinetic);
    let (law, list, grains) = (&it.law, &it.list, &p.grains);
    let record = it.strain_rate_record;
    let steps_wanted = *left;
    let barrier = Barrier::new(threads);
    let start_virial = sum_in_order(&it.forces.block_virial);
    let start_known = it.cell_acceleration.is_some();

    // Block `b`'s disks: a half kick `v += dt/2 (F/m - c v)`, `omega += dt/2 (T/I - c_w omega)` with
    // `kick = [c_x, c_y, c_w]`, then a drift `s += drift v`, `theta += dt omega`, either or both.
    // Called by a thread on its own blocks only, in a stretch where no other thread reads their disks
    // (the SAFETY of the slices taken here).
    let half_step = |b: usize, kick: Option<[f64; 3]>, drift: Option<[f64; 2]>| unsafe {
        let r = partition.disks_of(b);
        let (s, v, th, w) = (
            position.part(r.clone()),
            velocity.part(r.clone()),
            rotation.part(r.clone()),
            angular_velocity.part(r.clone()),
        );
        let (f, t) = (force.part(r.clone()), torque.part(r.clone()));
        let (inv_mass, inv_inertia) = (&grains.inv_mass[r.clone()], &grains.inv_inertia[r]);
        let disks = Disks {
            s,
            v,
            th,
            w,
            f,
            t,
            inv_mass,
            inv_inertia,
        };
        match (kick, drift) {
            (Some(kick), Some(drift)) => disks.half_step::<true, true>(dt, kick, drift),
            (Some(kick), None) => disks.half_step::<true, false>(dt, kick, [0.0; 2]),
            (None, Some(drift)) => disks.half_step::<false, true>(dt, [0.0; 3], drift),
            (None, None) => {}
        }
    };

    let work = |thread: usize| -> (CellState, Stop, u64, StrainRateRecord) {
        let _poison = barrier.poison_on_panic();
        let mine = (thread * blocks / threads)..((thread + 1) * blocks / threads);
        let mut state = start;
        let mut record = record;
        let mut taken = 0u64;
        let mut at_forces = from_forces;
        let mut known_acceleration = start_known;
        let half = 0.5 * dt;
        loop {
            if !at_forces {
                // First kick (the strain rate of the last step) and drift (the new cell).
                let [e0, e1] = state.strain_rate;
                let (c0, c1) = (controls.drag + e0, controls.drag + e1);
                let first_kick = [c0, c1, controls.drag];
                let mut kicked = false;
                if BAROSTAT && !known_acceleration {
                    // The cell's first acceleration, from the stress after the first kick.
                    for b in mine.clone() {
                        // Block `b` is this thread's.
                        half_step(b, Some(first_kick), None);
                        let r = partition.disks_of(b);
                        let from = if b == 0 { start_virial } else { [0.0; 4] };
                        // SAFETY: block `b`'s disks and slot `b` are this thread's.
                        unsafe {
                            kinetic.part(b..b + 1)[0] =
                                kinetic_sum(from, velocity.part(r.clone()), &grains.mass[r]);
                        }
                    }
                    barrier.wait();
                    // SAFETY: written before the barrier, next written after two more.
                    let sigma = unsafe { stress_from_blocks(kinetic.all(), &state.cell) };
                    state.acceleration = cell_acceleration(&controls, &state, sigma);
                    known_acceleration = true;
                    kicked = true;
                }
                if BAROSTAT {
                    for k in 0..2 {
                        state.strain_rate[k] = (state.strain_rate[k]
                            + half * state.acceleration[k])
                            .clamp(-controls.cap, controls.cap);
                        state.cell.lengths[k] *= (state.strain_rate[k] * dt).exp();
                    }
                }
                if IMPOSED {
                    for k in 0..2 {
                        state.cell.lengths[k] *= (state.strain_rate[k] * dt).exp();
                    }
                }
                let [l0, l1] = state.cell.lengths;
                let drift = [dt / l0, dt / l1];
                for b in mine.clone() {
                    let r = partition.disks_of(b);
                    // SAFETY: block `b` is this thread's; no other thread touches its disks now.
                    unsafe {
                        half_step(b, (!kicked).then_some(first_kick), Some(drift));
                        let largest = list.largest_displacement2(
                            r.start,
                            position.part(r.clone()),
                            state.cell.lengths,
                        );
                        displacement.part(b..b + 1)[0] = largest;
                    }
                }
                barrier.wait();
                // SAFETY: every slot was written before the barrier; none is written until the next
                // stretch of drifts, two barriers on.
                let largest = unsafe { displacement.all() }
                    .iter()
                    .fold(0.0, |a, &b| b.max(a));
                if list.rebuild_due(largest, state.cell.lengths) {
                    return (state, Stop::Rebuild, taken, record);
                }
            }
            at_forces = false;
            crate::model::cpu::clear_upper_vector_state();
            {
                // SAFETY: between the barriers no thread writes a position or velocity; each block's
                // forces, history and hand-over buffers are its owner's alone.
                let scene = unsafe {
                    Scene::new(
                        law,
                        [state.cell.lengths, state.strain_rate],
                        dt,
                        [position.all(), velocity.all()],
                        angular_velocity.all(),
                        &grains.radius,
                    )
                };
                for b in mine.clone() {
                    let r = partition.disks_of(b);
                    let pairs = list.block_start[b]..list.block_start[b + 1];
                    let rolling_pairs = if ROLLING { pairs.clone() } else { 0..0 };
                    unsafe {
                        let block = BlockPairs {
                            pairs: &list.pairs[pairs.clone()],
                            shift: &list.shift[pairs.clone()],
                            dashpot: &list.dashpot[pairs.clone()],
                            in_contact: in_contact.part(pairs.clone()),
                            tangential_force: tangential.part(pairs),
                            rolling_moment: rolling.part(rolling_pairs),
                        };
                        let (virial, contacts) = block_forces::<ROLLING, ADHESION>(
                            &scene,
                            &partition,
                            block,
                            r.start,
                            force.part(r.clone()),
                            torque.part(r),
                            cross.part(b * blocks..(b + 1) * blocks),
                        );
                        block_virial.part(b..b + 1)[0] = virial;
                        block_contacts.part(b..b + 1)[0] = contacts;
                    }
                }
            }
            barrier.wait();
            // The hand-over, the second kick and the kinetic stress.
            {
                let [e0, e1] = state.strain_rate;
                let (c0, c1) = (controls.drag + e0, controls.drag + e1);
                // SAFETY: the buffers and the block virials are only read until the next force loop.
                let (cross, virial) = unsafe { (cross.all(), sum_in_order(block_virial.all())) };
                for b in mine.clone() {
                    let r = partition.disks_of(b);
                    // SAFETY: block `b`'s disks are this thread's.
                    let (f, t) = unsafe { (force.part(r.clone()), torque.part(r.clone())) };
                    gather_cross(&partition, b, cross, f, t);
                    half_step(b, Some([c0, c1, controls.drag]), None);
                    if BAROSTAT {
                        let from = if b == 0 { virial } else { [0.0; 4] };
                        // SAFETY: as above.
                        let v = unsafe { velocity.part(r.clone()) };
                        let sum = kinetic_sum(from, v, &grains.mass[r]);
                        // SAFETY: slot `b` is this thread's.
                        unsafe { kinetic.part(b..b + 1)[0] = sum };
                    }
                }
            }
            if BAROSTAT {
                barrier.wait();
                // SAFETY: written before the barrier, next written after two more.
                let sigma = unsafe { stress_from_blocks(kinetic.all(), &state.cell) };
                state.acceleration = cell_acceleration(&controls, &state, sigma);
                for (rate, a) in state.strain_rate.iter_mut().zip(&state.acceleration) {
                    *rate = (*rate + half * a).clamp(-controls.cap, controls.cap);
                }
            }
            if BAROSTAT || IMPOSED {
                record.add(state.strain_rate, dt);
            }
            state.time += dt;
            taken += 1;
            if taken == steps_wanted {
                return (state, Stop::Done, taken, record);
            }
        }
    };

    let (state, stop, taken, record) = if threads == 1 {
        work(0)
    } else {
        std::thread::scope(|scope| {
            let others: Vec<_> = (1..threads)
                .map(|t| {
                    let work = &work;
                    scope.spawn(move || work(t))
                })
                .collect();
            let first = work(0);
            for other in others {
                other.join().expect("a step thread panicked");
            }
            first
        })
    };
    p.cell = state.cell;
    p.strain_rate = state.strain_rate;
    p.time = state.time;
    if BAROSTAT {
        it.cell_acceleration = Some(state.acceleration);
    }
    it.strain_rate_record = record;
    it.steps += taken;
    *left -= taken;
    it.forces.total_from_blocks();
    stop
}

/// A slice the threads of the loop share, each writing only the parts it owns (module docs).
struct Shared<T> {
    ptr: *mut T,
    len: usize,
}

impl<T> Clone for Shared<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Shared<T> {}

// SAFETY: the loop's barriers keep every element's writer apart from its readers (module docs).
unsafe impl<T: Send> Send for Shared<T> {}
unsafe impl<T: Send + Sync> Sync for Shared<T> {}

impl<T> Shared<T> {
    fn new(slice: &mut [T]) -> Self {
        Shared {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
        }
    }

    /// The whole slice, to read.
    ///
    /// # Safety
    /// No thread writes any element while the returned slice lives.
    unsafe fn all<'a>(self) -> &'a [T] {
        std::slice::from_raw_parts(self.ptr, self.len)
    }

    /// The elements `range`, to write.
    ///
    /// # Safety
    /// No other thread reads or writes any of them while the returned slice lives.
    unsafe fn part<'a>(self, range: Range<usize>) -> &'a mut [T] {
        assert!(range.start <= range.end && range.end <= self.len);
        std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.end - range.start)
    }
}

/// A barrier that spins: the threads meet two or three times a step, a few hundred microseconds
/// apart, too often to sleep between. It yields to the system after a while, and a thread that
/// panics poisons it so that the others panic instead of waiting for ever.
struct Barrier {
    threads: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
    poisoned: AtomicBool,
}

impl Barrier {
    fn new(threads: usize) -> Self {
        Barrier {
            threads,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            poisoned: AtomicBool::new(false),
        }
    }

    fn wait(&self) {
        if self.threads == 1 {
            return;
        }
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.store(generation + 1, Ordering::Release);
            return;
        }
        let mut spins = 0u32;
        while self.generation.load(Ordering::Acquire) == generation {
            if self.poisoned.load(Ordering::Relaxed) {
                panic!("another step thread panicked");
            }
            spins += 1;
            if spins < 1 << 14 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }

    fn poison_on_panic(&self) -> PoisonOnPanic<'_> {
        PoisonOnPanic(self)
    }
}

struct PoisonOnPanic<'a>(&'a Barrier);

impl Drop for PoisonOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.poisoned.store(true, Ordering::Relaxed);
        }
    }
}

/// The cell's equation: `d eps_k / dt = (sigma_kk - sigma_ext) A / (M_c L_k^2) - eta_c eps_k`.
fn cell_acceleration(controls: &Controls, state: &CellState, sigma: [f64; 4]) -> [f64; 2] {
    let area = state.cell.area();
    let mut acceleration = [0.0; 2];
    for (k, &diag) in [sigma[0], sigma[3]].iter().enumerate() {
        let l = state.cell.lengths[k];
        acceleration[k] = (diag - controls.target[k]) * area / (controls.cell_mass * l * l)
            - controls.cell_damping * state.strain_rate[k];
    }
    acceleration
}

/// One block's disks, for a half step.
struct Disks<'a> {
    s: &'a mut [[f64; 2]],
    v: &'a mut [[f64; 2]],
    th: &'a mut [f64],
    w: &'a mut [f64],
    f: &'a [[f64; 2]],
    t: &'a [f64],
    inv_mass: &'a [f64],
    inv_inertia: &'a [f64],
}

impl Disks<'_> {
    /// `KICK`: `v += dt/2 (F/m - c v)`, `omega += dt/2 (T/I - c_w omega)` with `[c_x, c_y, c_w] =
    /// kick`; then `DRIFT`: `s += drift v` (`drift = dt / L`), `theta += dt omega`.
    #[inline(always)]
    fn half_step<const KICK: bool, const DRIFT: bool>(
        self,
        dt: f64,
        [c0, c1, cw]: [f64; 3],
        [inv0, inv1]: [f64; 2],
    ) {
        let half = 0.5 * dt;
        for d in 0..self.s.len() {
            let v = &mut self.v[d];
            let w = &mut self.w[d];
            if KICK {
                v[0] += half * (self.f[d][0] * self.inv_mass[d] - c0 * v[0]);
                v[1] += half * (self.f[d][1] * self.inv_mass[d] - c1 * v[1]);
                *w += half * (self.t[d] * self.inv_inertia[d] - cw * *w);
            }
            if DRIFT {
                self.s[d][0] += inv0 * v[0];
                self.s[d][1] += inv1 * v[1];
                self.th[d] += dt * *w;
            }
        }
    }
}
