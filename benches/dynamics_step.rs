//! Throughput of one dynamics step (force loop, integration, barostat) on equilibrated packings, in
//! particle-steps per second (criterion's "elements/s").
//!
//! Packings: the N = 1400 states at P* = 0.01 and P* = 1 of `configs/fig3-rr.toml` and
//! `configs/fig3-norr.toml` (stored gzipped in `benches/data/`, made by `cohpack run`), and the same tiled 2 x 2
//! for N = 5600 (a periodic equilibrium tiled is still an equilibrium). Variants: the full model, rolling
//! resistance off, adhesion off, and a fixed cell: what a scene saves by not having a piece of physics.
//!
//! The steps right after a dense product of `faer` (`dynamics_step_after_dense_product/rr/p0.01/full/1400`:
//! what a run's stability check leaves before the next state).
//!
//! The aggregation stage: ballistic against Brownian (`aggregation_step/<kind>/5600`).
//!
//! Run: `cargo bench --bench dynamics_step` (one core: the step is sequential).

mod common;

use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::model::{LawParams, Load};
use common::load;
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};

const STEPS: u64 = 200;

fn bench_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("dynamics_step");
    group.sample_size(20);
    let cases = [
        ("rr", "p0.01", 0.01),
        ("rr", "p1", 1.0),
        ("norr", "p0.01", 0.01),
        ("norr", "p1", 1.0),
    ];
    for (series, state, pressure) in cases {
        let Some(base) = load(&format!("{series}-{state}.json.gz")) else {
            continue;
        };
        for tiles in [1usize, 2] {
            let packing = base.tiled(tiles, tiles);
            let n = packing.len();
            let mut variants: Vec<(&str, LawParams, Load)> = Vec::new();
            let load = Load::Isotropic { pressure };
            if series == "rr" {
                variants.push(("full", LawParams::paper(0.005), load));
                variants.push(("rolling-off", LawParams::paper(0.0), load));
                let mut no_adhesion = LawParams::paper(0.005);
                no_adhesion.adhesion_force = 0.0;
                variants.push(("adhesion-off", no_adhesion, load));
                variants.push(("fixed-cell", LawParams::paper(0.005), Load::FixedCell));
            } else {
                variants.push(("rolling-off", LawParams::paper(0.0), load));
            }
            for (variant, law, load) in variants {
                group.throughput(Throughput::Elements(n as u64 * STEPS));
                let id = BenchmarkId::new(format!("{series}/{state}/{variant}"), n);
                // Every measured batch starts from the stored state, so a variant whose physics moves the
                // state (adhesion off) is timed on the same scene as the others.
                group.bench_function(id, |b| {
                    b.iter_batched_ref(
                        || {
                            let mut p = packing.clone();
                            let it =
                                Integrator::new(law, DynamicsParams::default(), &mut p).unwrap();
                            (p, it)
                        },
                        |(p, it)| it.run(p, &load, 0.2, STEPS).unwrap(),
                        BatchSize::LargeInput,
                    );
                });
            }
        }
    }
    group.finish();
}

/// The steps right after a dense product of `faer` (as a run's stability check leaves the processor
/// before the next state): the same steps as `dynamics_step/rr/p0.01/full`, each batch set up with a
/// 300 x 300 product first (`model::cpu`: the contact loops clear the vector state on entry).
fn bench_after_dense_product(c: &mut Criterion) {
    let mut group = c.benchmark_group("dynamics_step_after_dense_product");
    group.sample_size(20);
    let Some(packing) = load("rr-p0.01.json.gz") else {
        return;
    };
    let law = LawParams::paper(0.005);
    let load = Load::Isotropic { pressure: 0.01 };
    let a = faer::Mat::<f64>::from_fn(300, 300, |i, j| ((i + 2 * j) % 7) as f64);
    group.throughput(Throughput::Elements(packing.len() as u64 * STEPS));
    group.bench_function(BenchmarkId::new("rr/p0.01/full", packing.len()), |b| {
        b.iter_batched_ref(
            || {
                let mut p = packing.clone();
                let it = Integrator::new(law, DynamicsParams::default(), &mut p).unwrap();
                std::hint::black_box(&a * &a);
                (p, it)
            },
            |(p, it)| it.run(p, &load, 0.2, STEPS).unwrap(),
            // Each measured call right after its own product.
            BatchSize::PerIteration,
        );
    });
    group.finish();
}

/// Steps of the aggregation stage per measured call.
const AGGREGATION_STEPS: u64 = 2000;

/// The aggregation stage, ballistic against Brownian (the Langevin bath of `dynamics::bath` at the
/// frictions of a diffusion-limited gas): `aggregate_chunk` over `AGGREGATION_STEPS` steps of the paper's
/// N = 5600 gas, four cluster counts, from the same gas each call. Throughput in particle-steps.
fn bench_aggregation(c: &mut Criterion) {
    use cohpack::dynamics::bath::{BathNoise, LangevinBath};
    use cohpack::equilibrium::Silent;
    use cohpack::model::law::stiffest_frequency;
    use cohpack::protocol::aggregation::{aggregate_chunk, BathChunk, ClusterCheck};
    use cohpack::protocol::gas;
    let mut group = c.benchmark_group("aggregation_step");
    group.sample_size(10);
    let law = LawParams::paper(0.005);
    let n = 5600;
    let mut rng = rand_pcg::Pcg64::new(1, 0);
    let v0 = gas::escape_velocity(&law);
    let base = gas::granular_gas(n, 0.36, v0, law.range(), &mut rng).unwrap();
    let params = DynamicsParams::default();
    let dt = params.time_step_factor / stiffest_frequency(&law, &base.grains);
    let time = AGGREGATION_STEPS as f64 * dt;
    let check = ClusterCheck::one_cluster(time / 4.0);
    let kinds: [(&str, Option<f64>, BathNoise); 5] = [
        ("ballistic", None, BathNoise::Gaussian),
        ("brownian-gamma-10", Some(10.0), BathNoise::Gaussian),
        ("brownian-gamma-100", Some(100.0), BathNoise::Gaussian),
        ("brownian-uniform-gamma-10", Some(10.0), BathNoise::Uniform),
        (
            "brownian-uniform-gamma-100",
            Some(100.0),
            BathNoise::Uniform,
        ),
    ];
    for (kind, friction, noise) in kinds {
        let bath = friction.map(|gamma| BathChunk {
            bath: LangevinBath {
                temperature: 0.1 * 0.5 * law.adhesion_force * law.adhesion_range,
                friction: gamma,
                steps: ((0.05 / gamma / dt).round() as u64).max(1),
                seed: 1,
                sample: 0,
                noise,
            },
            steps_before: 0,
        });
        group.throughput(Throughput::Elements(n as u64 * AGGREGATION_STEPS));
        group.bench_function(BenchmarkId::new(kind, n), |b| {
            b.iter_batched_ref(
                || base.clone(),
                |p| aggregate_chunk(&law, &params, p, time, check, 0.0, bath, &mut Silent).unwrap(),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    bench_steps,
    bench_after_dense_product,
    bench_aggregation
);
criterion_main!(benches);
