//! The Langevin bath of the Brownian aggregation against the Langevin results for free disks: the
//! Maxwell distribution of the velocities and spins, `<m v_x^2> = <I omega^2> = kT`, and the
//! mean-square displacement `<dx^2> = 2 (kT / m gamma) (t - (1 - exp(-gamma t)) / gamma)` per axis;
//! and its random numbers are a function of the sample and the step.

use cohpack::dynamics::bath::{BathNoise, LangevinBath};
use cohpack::dynamics::DynamicsParams;
use cohpack::equilibrium::Silent;
use cohpack::model::law::stiffest_frequency;
use cohpack::model::{LawParams, Packing};
use cohpack::protocol::aggregation::{aggregate_chunk, BathChunk, ClusterCheck};
use cohpack::protocol::gas;

const GAMMA: f64 = 5.0;

/// A very dilute gas of `n` disks (no collision within the test's times) and the bath for it.
fn free_gas(n: usize, interval_steps: u64, noise: BathNoise) -> (LawParams, Packing, LangevinBath) {
    let law = LawParams::paper(0.005);
    let mut rng = rand_pcg::Pcg64::new(3, 0);
    let p = gas::granular_gas(n, 1e-4, 1e-3, law.range(), &mut rng).unwrap();
    let bath = LangevinBath {
        temperature: 2.0 * 0.5 * law.adhesion_force * law.adhesion_range,
        friction: GAMMA,
        steps: interval_steps,
        seed: 1,
        sample: 0,
        noise,
    };
    (law, p, bath)
}

fn run(law: &LawParams, p: &mut Packing, bath: LangevinBath, time: f64, steps_before: u64) -> u64 {
    aggregate_chunk(
        law,
        &DynamicsParams::default(),
        p,
        time,
        ClusterCheck::one_cluster(0.1),
        0.0,
        Some(BathChunk { bath, steps_before }),
        &mut Silent,
    )
    .unwrap()
    .steps
}

/// `<m v_x^2> / kT`, `<m v_y^2> / kT`, `<I omega^2> / kT`.
fn equipartition(p: &Packing, kt: f64) -> [f64; 3] {
    let n = p.len() as f64;
    let g = &p.grains;
    let mut s = [0.0; 3];
    for i in 0..p.len() {
        s[0] += g.mass[i] * p.velocity[i][0].powi(2);
        s[1] += g.mass[i] * p.velocity[i][1].powi(2);
        s[2] += g.inertia[i] * p.angular_velocity[i].powi(2);
    }
    s.map(|x| x / (n * kt))
}

/// The excess kurtosis of the velocity components and the spin, each scaled by its disk's thermal
/// spread (0 for the Maxwell distribution).
fn excess_kurtosis(p: &Packing, kt: f64) -> f64 {
    let g = &p.grains;
    let mut xs = Vec::new();
    for i in 0..p.len() {
        let (sv, sw) = ((kt / g.mass[i]).sqrt(), (kt / g.inertia[i]).sqrt());
        xs.extend([
            p.velocity[i][0] / sv,
            p.velocity[i][1] / sv,
            p.angular_velocity[i] / sw,
        ]);
    }
    let n = xs.len() as f64;
    let m2 = xs.iter().map(|x| x * x).sum::<f64>() / n;
    let m4 = xs.iter().map(|x| x.powi(4)).sum::<f64>() / n;
    m4 / (m2 * m2) - 3.0
}

#[test]
fn free_disks_reach_the_bath_temperature_and_diffuse_as_langevin_says() {
    for (interval_steps, noise) in [
        (1, BathNoise::Gaussian),
        (40, BathNoise::Gaussian),
        (40, BathNoise::Uniform),
    ] {
        let (law, mut p, bath) = free_gas(4000, interval_steps, noise);
        let dt = DynamicsParams::default().time_step_factor / stiffest_frequency(&law, &p.grains);
        bath.validate(dt).unwrap();
        // From a cold gas to the bath's temperature: 10 / gamma.
        let steps = run(&law, &mut p, bath, 10.0 / GAMMA, 0);
        assert!(p.contacts.is_empty(), "the gas must stay free");
        let e = equipartition(&p, bath.temperature);
        for (k, x) in e.iter().enumerate() {
            assert!(
                (x - 1.0).abs() < 0.08,
                "k = {interval_steps} steps, {noise:?}, component {k}: {e:?}"
            );
        }
        // Maxwell's distribution, not only its variance: one uniform kick would give -1.2; the sum of
        // many gives about -1.2 gamma tau = -0.031 here, within the statistical error (0.045 for
        // 12 000 numbers).
        let kurtosis = excess_kurtosis(&p, bath.temperature);
        assert!(
            kurtosis.abs() < 0.2,
            "k = {interval_steps}, {noise:?}: excess kurtosis {kurtosis}"
        );
        // The mean-square displacement over t = 2 / gamma, per disk's own diffusion constant.
        let start = p.clone();
        let t0 = start.time;
        run(&law, &mut p, bath, 2.0 / GAMMA, steps);
        let t = p.time - t0;
        let l = p.cell.lengths;
        // Each chunk ends by renumbering the disks in space: find each disk by its radius (drawn from
        // a continuous distribution, so distinct).
        let by_radius: std::collections::HashMap<u64, usize> = (0..start.len())
            .map(|i| (start.grains.radius[i].to_bits(), i))
            .collect();
        assert_eq!(by_radius.len(), start.len());
        let mut ratio = 0.0;
        for i in 0..p.len() {
            let j = by_radius[&p.grains.radius[i].to_bits()];
            let mut d2 = 0.0;
            for (a, length) in l.iter().enumerate() {
                let mut ds = p.position[i][a] - start.position[j][a];
                ds -= ds.round();
                d2 += (ds * length).powi(2);
            }
            let d = bath.temperature * p.grains.inv_mass[i] / GAMMA;
            let expected = 2.0 * 2.0 * d * (t - (1.0 - (-GAMMA * t).exp()) / GAMMA);
            ratio += d2 / expected;
        }
        ratio /= p.len() as f64;
        assert!(
            (ratio - 1.0).abs() < 0.08,
            "k = {interval_steps}, {noise:?}: <dr^2> / Langevin = {ratio}"
        );
    }
}

#[test]
fn the_bath_draws_the_same_numbers_for_the_same_step_and_others_for_another() {
    let (law, p, bath) = free_gas(200, 10, BathNoise::Gaussian);
    let go = |steps_before: u64| {
        let mut q = p.clone();
        run(&law, &mut q, bath, 0.2, steps_before);
        q
    };
    let (a, b, c) = (go(0), go(0), go(1000));
    assert!(a == b, "the same chunk gave other bits");
    assert!(
        a.velocity != c.velocity,
        "another step drew the same numbers"
    );
    let other = LangevinBath { sample: 1, ..bath };
    let mut d = p.clone();
    run(&law, &mut d, other, 0.2, 0);
    assert!(
        a.velocity != d.velocity,
        "another sample drew the same numbers"
    );
    let uniform = LangevinBath {
        noise: BathNoise::Uniform,
        ..bath
    };
    let (mut e, mut f) = (p.clone(), p.clone());
    run(&law, &mut e, uniform, 0.2, 0);
    run(&law, &mut f, uniform, 0.2, 0);
    assert!(e == f, "the same uniform chunk gave other bits");
    assert!(
        a.velocity != e.velocity,
        "the uniform kicks are the normal ones"
    );
}
