//! The dynamics on small scenes with known answers: conservation laws, sticking and bouncing collisions,
//! two disks settling at the rest gap, a triangular crystal under pressure, aggregation to one cluster.

use approx::assert_relative_eq;
use cohpack::dynamics::{DynamicEquilibrator, DynamicsParams, Integrator};
use cohpack::equilibrium::{Equilibrator, Silent};
use cohpack::model::law::{normal_potential, LawParams};
use cohpack::model::neighbors::NeighborList;
use cohpack::model::threads::with_sample_threads;
use cohpack::model::{Cell, Grains, Load, Packing};
use cohpack::protocol::aggregation::{aggregate_chunk, ClusterCheck};
use cohpack::protocol::gas;

mod common;

fn gas_packing(n: usize, law: &LawParams, seed: u64, v0_over_vstar: f64) -> Packing {
    let mut rng = rand_pcg::Pcg64::new(seed as u128, 0);
    let v0 = v0_over_vstar * gas::escape_velocity(law);
    gas::granular_gas(n, 0.36, v0, law.range(), &mut rng).unwrap()
}

/// Total energy: kinetic plus the normal potential of every interacting pair plus the spring energies.
fn total_energy(p: &Packing, it: &Integrator) -> f64 {
    let law = &it.law;
    let mut e = p.kinetic_energy();
    for (k, pair) in it.list.pairs.iter().enumerate() {
        let (i, j) = (pair[0] as usize, pair[1] as usize);
        let sh = it.list.shift[k];
        let (si, sj) = (p.position[i], p.position[j]);
        let l = p
            .cell
            .to_real([sj[0] - si[0] + sh[0], sj[1] - si[1] + sh[1]]);
        let gap = (l[0] * l[0] + l[1] * l[1]).sqrt() - p.grains.radius[i] - p.grains.radius[j];
        e += normal_potential(law, gap);
        e += it.list.tangential_force[k].powi(2) / (2.0 * law.tangential_stiffness);
    }
    e
}

#[test]
fn momentum_is_conserved_in_a_colliding_gas() {
    let law = LawParams::paper(0.005);
    let mut p = gas_packing(200, &law, 3, 3.0);
    let mut it = Integrator::new(law, DynamicsParams::default(), &mut p).unwrap();
    let scale: f64 = p
        .grains
        .mass
        .iter()
        .zip(&p.velocity)
        .map(|(m, v)| m * v[0].abs())
        .sum();
    it.run(&mut p, &Load::FixedCell, 0.0, 20_000).unwrap();
    assert!(it.forces.contacts > 0, "the gas must have collided");
    let mom = p.momentum();
    assert!(
        mom[0].abs().max(mom[1].abs()) < 1e-10 * scale,
        "momentum {mom:?} against {scale}"
    );
}

#[test]
fn energy_drift_is_bounded_without_damping_and_friction() {
    let mut law = LawParams::paper(0.0);
    law.damping_ratio = 0.0;
    law.friction = 0.0;
    let mut p = gas_packing(150, &law, 5, 3.0);
    let mut it = Integrator::new(law, DynamicsParams::default(), &mut p).unwrap();
    let e0 = total_energy(&p, &it);
    let mut worst: f64 = 0.0;
    let mut collisions = 0;
    for _ in 0..200 {
        it.run(&mut p, &Load::FixedCell, 0.0, 1000).unwrap();
        worst = worst.max((total_energy(&p, &it) - e0).abs());
        collisions += it.forces.contacts;
    }
    assert!(collisions > 10, "the gas must collide ({collisions})");
    assert!(
        worst < 1e-3 * e0.abs(),
        "energy drift {worst:.3e} of {e0:.3e}"
    );
}

/// Two equal disks approaching head on at relative speed `speed`; returns their gap after a while.
fn collide(speed: f64) -> f64 {
    let law = LawParams::paper(0.005);
    let grains = Grains::from_radii(vec![0.5, 0.5]);
    let cell = Cell::square(10.0);
    let mut p = Packing::at_rest(cell, grains, vec![[0.4, 0.5], [0.4 + 1.02 / 10.0, 0.5]]);
    p.velocity[0] = [0.5 * speed, 0.0];
    p.velocity[1] = [-0.5 * speed, 0.0];
    let mut it = Integrator::new(law, DynamicsParams::default(), &mut p).unwrap();
    let steps = ((0.3 / speed + 10.0) / it.dt) as u64;
    it.run(&mut p, &Load::FixedCell, 0.0, steps).unwrap();
    let l = p.cell.branch(p.position[0], p.position[1]);
    (l[0] * l[0] + l[1] * l[1]).sqrt() - 1.0
}

#[test]
fn a_slow_collision_sticks_and_a_fast_one_bounces() {
    let vstar = gas::escape_velocity(&LawParams::paper(0.005));
    let slow = collide(0.3 * vstar);
    assert!(slow < 1e-3, "slow collision must stay bonded, gap {slow}");
    let fast = collide(20.0 * vstar);
    assert!(fast > 1e-3, "fast collision must bounce apart, gap {fast}");
}

#[test]
fn two_disks_settle_at_the_rest_gap() {
    let law = LawParams::paper(0.005);
    let grains = Grains::from_radii(vec![0.5, 0.3]);
    let cell = Cell::square(10.0);
    let mut p = Packing::at_rest(
        cell,
        grains,
        vec![[0.4, 0.5], [0.4 + (0.8 + 2e-4) / 10.0, 0.5]],
    );
    let mut eq = DynamicEquilibrator {
        law,
        params: DynamicsParams::default(),
        tolerance: 1e-6,
        check_interval: 100,
        max_time: 200.0,
    };
    let report = eq
        .equilibrate(&mut p, Load::FixedCell, &mut Silent)
        .unwrap();
    assert!(report.equilibrium, "{report:?}");
    let l = p.cell.branch(p.position[0], p.position[1]);
    let gap = (l[0] * l[0] + l[1] * l[1]).sqrt() - 0.8;
    assert_relative_eq!(gap, law.rest_gap(), max_relative = 1e-3);
    assert_eq!(p.contacts.len(), 1);
}

#[test]
fn a_triangular_crystal_under_pressure_reaches_the_analytic_strain() {
    // Equal disks (d = a) on a triangular lattice: P = sqrt(3) F_N / d, F_N = K_N (-h) - F0, d = a + h.
    let law = LawParams::paper(0.005);
    let (nx, ny) = (8usize, 8usize);
    let d_initial = 1.0 - 1e-5;
    let mut position = Vec::new();
    for row in 0..ny {
        for col in 0..nx {
            let x = (col as f64 + 0.5 * (row % 2) as f64) / nx as f64;
            let y = (row as f64 + 0.5) / ny as f64;
            position.push([x, y]);
        }
    }
    let cell = Cell {
        lengths: [
            nx as f64 * d_initial,
            ny as f64 * d_initial * 3f64.sqrt() / 2.0,
        ],
    };
    let grains = Grains::from_radii(vec![0.5; nx * ny]);
    let mut p = Packing::at_rest(cell, grains, position);
    let pressure = 2.0;
    let mut eq = DynamicEquilibrator {
        law,
        params: DynamicsParams::default(),
        tolerance: 1e-6,
        check_interval: 200,
        max_time: 500.0,
    };
    let report = eq
        .equilibrate(&mut p, Load::Isotropic { pressure }, &mut Silent)
        .unwrap();
    assert!(report.equilibrium, "{report:?}");
    // Solve the analytic spacing: F_N = P d / sqrt(3), -h = (F_N + F0) / K_N, d = 1 + h.
    let mut d = 1.0;
    for _ in 0..50 {
        let fn_ = pressure * d / 3f64.sqrt();
        d = 1.0 - (fn_ + 1.0) / law.normal_stiffness;
    }
    assert_relative_eq!(p.cell.lengths[0] / nx as f64, d, max_relative = 1e-7);
    assert_relative_eq!(
        p.cell.lengths[1] / (ny as f64 * 3f64.sqrt() / 2.0),
        d,
        max_relative = 1e-7
    );
    assert_eq!(p.contacts.len(), 3 * nx * ny);
    assert_relative_eq!(report.pressure, pressure, max_relative = 1e-5);
}

#[test]
fn aggregation_ends_with_one_cluster() {
    let law = LawParams::paper(0.005);
    let mut p = gas_packing(60, &law, 11, 1.0);
    let params = DynamicsParams::default();
    let mut outcome = None;
    for _ in 0..40 {
        let o = aggregate_chunk(
            &law,
            &params,
            &mut p,
            50.0,
            ClusterCheck::one_cluster(1.0),
            0.0,
            None,
            &mut Silent,
        )
        .unwrap();
        outcome = Some(o);
        if o.done {
            break;
        }
    }
    let c = outcome.unwrap().clusters;
    assert_eq!(c.count, 1, "still {c:?} at t = {}", p.time);
    assert_eq!(c.largest, 60);
    // Every disk is bonded to the cluster: the number of bonds is at least N - 1.
    assert!(p.contacts.len() >= 59, "{} contacts", p.contacts.len());
}

#[test]
fn aggregation_can_end_when_the_largest_cluster_holds_a_fraction_of_the_disks() {
    let law = LawParams::paper(0.005);
    let gas = gas_packing(60, &law, 11, 1.0);
    let params = DynamicsParams::default();
    let check = ClusterCheck {
        interval: 1.0,
        largest_fraction: 0.9,
    };
    let mut early = gas.clone();
    let o = aggregate_chunk(
        &law,
        &params,
        &mut early,
        2000.0,
        check,
        0.0,
        None,
        &mut Silent,
    )
    .unwrap();
    assert!(o.done);
    assert!(o.clusters.largest >= 54, "{:?}", o.clusters);
    assert!(
        o.clusters.count > 1,
        "the fraction must end the stage before one cluster: {:?}",
        o.clusters
    );
    // The early end is a state of the trajectory that goes on to one cluster: the same number of checks
    // with the one-cluster criterion gives the same bits (a check lasts a whole number of steps, a little
    // over `interval`).
    let checks = ((early.time - gas.time) / check.interval).floor();
    let mut same = gas.clone();
    let r = aggregate_chunk(
        &law,
        &params,
        &mut same,
        checks * check.interval,
        ClusterCheck::one_cluster(1.0),
        0.0,
        None,
        &mut Silent,
    )
    .unwrap();
    assert!(!r.done);
    assert_eq!(r.steps, o.steps);
    assert_eq!(r.clusters, o.clusters);
    assert_eq!(same.time.to_bits(), early.time.to_bits());
    assert_eq!(same.position, early.position);
    assert_eq!(same.velocity, early.velocity);
}

#[test]
fn a_time_step_past_the_stability_limit_is_detected() {
    let law = LawParams::paper(0.005);
    let mut p = gas_packing(100, &law, 2, 1.0);
    let params = DynamicsParams {
        time_step_factor: 5.0,
        ..Default::default()
    };
    let mut eq = DynamicEquilibrator {
        law,
        params,
        tolerance: 1e-4,
        check_interval: 100,
        max_time: 200.0,
    };
    let err = eq
        .equilibrate(&mut p, Load::Isotropic { pressure: 1.0 }, &mut Silent)
        .expect_err("must blow up");
    let text = err.to_string();
    assert!(
        text.contains("blew up") && text.contains("time_step_factor"),
        "{text}"
    );
}

/// The step loop and the force loop give the same bits on any number of threads: a vibrating crystal
/// of 10^4 disks (four blocks of the force loop) with rolling resistance and adhesion, 60 steps under
/// the barostat (drifting fast enough that the Verlet list is rebuilt on the way), then at an imposed strain
/// rate and in a fixed cell, on one, two and three threads (the step loop, the rebuilds and the force
/// loop of the set-up); and one list build and force evaluation on one and two threads.
#[test]
fn the_loops_give_the_same_bits_on_any_number_of_threads() {
    use cohpack::model::forces::{compute_forces, ForceState};
    let law = LawParams::paper(0.005);
    let mut base = common::triangular_crystal(100, 100, 1.0 - 1e-4);
    let mut rng = rand_pcg::Pcg64::new(7, 0);
    use rand::RngExt;
    for (v, w) in base
        .velocity
        .iter_mut()
        .zip(base.angular_velocity.iter_mut())
    {
        // A common drift carries every disk a skin's width within the 60 steps.
        *v = [
            4.0 + rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ];
        *w = rng.random_range(-1.0..1.0);
    }
    let run = |threads: usize| {
        let mut p = base.clone();
        let mut it = Integrator::new(law, DynamicsParams::default(), &mut p).unwrap();
        assert_eq!(it.threads, threads);
        assert_eq!(it.list.partition.blocks, 4);
        it.run(&mut p, &Load::Isotropic { pressure: 0.5 }, 0.2, 60)
            .unwrap();
        assert!(it.list.rebuilds >= 2, "the list was never rebuilt");
        // Runs long enough to use the threads.
        assert!(30 * p.len() >= cohpack::dynamics::PARALLEL_DISK_STEPS);
        it.run_at_strain_rate(&mut p, 1e-3, 0.2, 30).unwrap();
        p.strain_rate = [0.0; 2];
        it.run(&mut p, &Load::FixedCell, 0.2, 30).unwrap();
        it.store_history(&mut p);
        (p, it.forces.virial, it.forces.contacts, it.forces.force)
    };
    let run = |threads: usize| with_sample_threads(threads, || run(threads));
    let one = run(1);
    assert!(one.2 > 0);
    for threads in [2, 3] {
        let other = run(threads);
        assert_eq!(one.1.map(f64::to_bits), other.1.map(f64::to_bits));
        assert_eq!(one.2, other.2);
        assert!(one.3 == other.3, "the forces differ on {threads} threads");
        assert!(one.0 == other.0, "the states differ on {threads} threads");
    }
    let evaluate = |threads: usize| {
        with_sample_threads(threads, || {
            let mut p = one.0.clone();
            let mut list = NeighborList::new(0.1);
            list.build(&mut p, &law).unwrap();
            let mut forces = ForceState::new(p.len());
            compute_forces(&law, &p, &mut list, 1e-3, &mut forces);
            (
                forces.force,
                forces.torque,
                forces.virial,
                list.pairs,
                list.shift,
                list.tangential_force,
            )
        })
    };
    assert!(
        evaluate(1) == evaluate(2),
        "the list or the force loop differs on two threads"
    );
}

/// Four disks at rest, far apart, in a square cell: no contact, no kinetic stress, so the cell feels only
/// the imposed pressure and follows its own equation alone.
fn isolated_disks() -> Packing {
    let grains = Grains::from_radii(vec![0.5, 0.4, 0.3, 0.45]);
    let position = vec![[0.1, 0.1], [0.6, 0.1], [0.1, 0.6], [0.6, 0.6]];
    Packing::at_rest(Cell::square(40.0), grains, position)
}

/// The cell equation `d eps/dt = (sigma - sigma_ext) A / (M_c L^2) - eta_c eps` with `sigma = 0`:
/// undamped, the cell accelerates uniformly, `eps(t) = -P t / M_c`, until the cap holds it at
/// `-max_strain_rate`; damped, it creeps towards `-P / (M_c eta_c)`, reaching
/// `-P (1 - exp(-eta_c t)) / (M_c eta_c)`. The record of the steps has the largest rate and the
/// time average of `|eps|`.
#[test]
fn the_cell_accelerates_to_its_cap_undamped_and_creeps_when_damped() {
    let law = LawParams::paper(0.0);
    let pressure = 0.01;
    let load = Load::Isotropic { pressure };
    let params = |cell_mass: f64, cell_damping: f64| DynamicsParams {
        drag: 0.0,
        cell_mass,
        cell_damping,
        max_strain_rate: 0.05,
        ..DynamicsParams::default()
    };
    // Undamped: uniform acceleration, then the cap.
    let mut p = isolated_disks();
    let undamped = params(0.5, 0.0);
    let mass = undamped.cell_inertia(&p.grains);
    let mut it = Integrator::new(law, undamped, &mut p).unwrap();
    let steps = (1.0 / it.dt).round() as u64;
    it.run(&mut p, &load, 0.0, steps).unwrap();
    let t = p.time;
    for k in 0..2 {
        assert_relative_eq!(p.strain_rate[k], -pressure * t / mass, max_relative = 1e-9);
    }
    let to_cap = 0.05 * mass / pressure;
    it.run(&mut p, &load, 0.0, ((to_cap + 1.0) / it.dt) as u64)
        .unwrap();
    assert_eq!(p.strain_rate, [-0.05, -0.05]);
    let record = it.strain_rate_record;
    assert_eq!(record.max, 0.05);
    assert_relative_eq!(record.time, p.time, max_relative = 1e-12);
    // The time average of a ramp to the cap followed by time at the cap.
    let expected = (0.5 * 0.05 * to_cap + 0.05 * (p.time - to_cap)) / p.time;
    assert_relative_eq!(record.mean(), expected, max_relative = 1e-3);

    // Damped: the overdamped creep of the former default cell.
    let mut p = isolated_disks();
    let damped = params(14.0, 1.0);
    let mass = damped.cell_inertia(&p.grains);
    let mut it = Integrator::new(law, damped, &mut p).unwrap();
    it.run(&mut p, &load, 0.0, (3.0 / it.dt) as u64).unwrap();
    let creep = pressure / mass;
    let expected = -creep * (1.0 - (-p.time).exp());
    assert_relative_eq!(p.strain_rate[0], expected, max_relative = 1e-3);
    assert!(it.strain_rate_record.max < creep);
}

/// An equilibrium search from `start` under P* = 0.01 for `max_time` (T0), with a tolerance no search
/// meets, so that it runs the whole time; the drag `drag` after `drag_delay`, or once the cell has
/// settled over `window` at `rate`.
fn drag_search(
    start: &Packing,
    drag: f64,
    drag_delay: f64,
    window: f64,
    rate: f64,
    max_time: f64,
) -> Packing {
    let mut p = start.clone();
    let mut eq = DynamicEquilibrator {
        law: LawParams::paper(0.005),
        params: DynamicsParams {
            drag,
            drag_delay,
            settle_window: window,
            settled_strain_rate: rate,
            ..DynamicsParams::default()
        },
        tolerance: 1e-12,
        check_interval: 50,
        max_time,
    };
    eq.equilibrate(&mut p, Load::Isotropic { pressure: 0.01 }, &mut Silent)
        .unwrap();
    p
}

/// With `drag_delay`, an equilibrium search runs its first `drag_delay` T0 without the drag: the same
/// bits as a search with no drag over that time, and other bits than one with the drag from the start.
#[test]
fn the_drag_waits_for_its_delay() {
    let start = common::aggregating_gas(&LawParams::paper(0.005), 60, 2, 20.0);
    let search =
        |drag, drag_delay, max_time| drag_search(&start, drag, drag_delay, 0.0, 0.0, max_time);
    let delayed = search(2.0, 1.0, 0.9);
    assert_eq!(delayed.position, search(0.0, 0.0, 0.9).position);
    assert_eq!(delayed.velocity, search(0.0, 0.0, 0.9).velocity);
    assert_ne!(delayed.velocity, search(2.0, 0.0, 0.9).velocity);
    // After the delay the drag acts.
    assert_ne!(
        search(2.0, 1.0, 2.0).velocity,
        search(0.0, 0.0, 2.0).velocity
    );
}

/// With `settle_window`, the drag starts once the cell's mean strain rate over a whole window is below
/// `settled_strain_rate`: while the gas collapses at the cap it stays off (the drag-free bits), and a
/// rate no collapse can reach lets it start at the first check a window in, as `drag_delay` would.
#[test]
fn the_drag_waits_for_the_cell_to_settle() {
    let start = common::aggregating_gas(&LawParams::paper(0.005), 60, 2, 20.0);
    let search = |drag, drag_delay, window, rate, max_time| {
        drag_search(&start, drag, drag_delay, window, rate, max_time)
    };
    let free = search(0.0, 0.0, 0.0, 0.0, 0.9);
    // The loose gas under P* = 0.01 compresses at the cap for far longer than this search.
    let collapsing = search(2.0, 1e9, 0.2, 1e-5, 0.9);
    assert_eq!(collapsing.position, free.position);
    assert_eq!(collapsing.velocity, free.velocity);
    // Any motion is below a rate of 1 / T0, ten times the cap: settled once a window is recorded.
    let settled = search(2.0, 1e9, 0.5, 1.0, 0.9);
    assert_eq!(settled.velocity, search(2.0, 0.5, 0.0, 0.0, 0.9).velocity);
    assert_ne!(settled.velocity, free.velocity);
}
