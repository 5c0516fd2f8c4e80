//! Time to equilibrium for one pressure step, static solver against the dynamic ramp, from the same
//! state at the same tolerance (docs/MODEL.md criterion, residuals below 1e-4 F1).
//!
//! The step is P* = 1 -> 1.3335 (one step of the paper's ramp) from the N = 1400 equilibrium state at
//! P* = 1 of `configs/fig3-rr.toml` (`benches/data/rr-p1.json.gz`), and the same state tiled 2 x 2 for
//! N = 5600 (set `COHPACK_BENCH_LARGE=1`: several minutes). Also the pieces of one Newton iteration: the
//! assembly of the residual and the stiffness, and one sparse stability check.
//!
//! Run: `cargo bench --bench static_step` (one core).

mod common;

use cohpack::dynamics::{DynamicEquilibrator, DynamicsParams};
use cohpack::equilibrium::{Equilibrator, Silent};
use cohpack::model::{LawParams, Load, Packing};
use cohpack::statics::assemble::StaticProblem;
use cohpack::statics::equilibrator::{StabilityCheck, StaticEquilibrator, StaticParams};
use common::load;
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use std::time::Duration;

const FROM: f64 = 1.0;
const TO: f64 = 1.333_521_432_163_324;

fn equilibrators(law: LawParams) -> Vec<(&'static str, Box<dyn Equilibrator>)> {
    vec![
        (
            "dynamic",
            Box::new(DynamicEquilibrator {
                law,
                params: DynamicsParams::default(),
                tolerance: 1e-4,
                check_interval: 200,
                max_time: 5000.0,
            }),
        ),
        (
            "static",
            Box::new(StaticEquilibrator {
                law,
                params: StaticParams::default(),
                dynamics: DynamicsParams::default(),
                fire: Default::default(),
                stability: Some(StabilityCheck {
                    tolerance: 1e-9,
                    modes: 6,
                }),
                tolerance: 1e-4,
                check_interval: 200,
                max_time: 5000.0,
                strain_guard: None,
                tangents: Default::default(),
            }),
        ),
    ]
}

fn bench_step(c: &mut Criterion) {
    let Some(base) = load("rr-p1.json.gz") else {
        return;
    };
    let law = LawParams::paper(0.005);
    let mut group = c.benchmark_group("pressure_step_1_to_1.33");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(60));
    let large = std::env::var("COHPACK_BENCH_LARGE").is_ok();
    for tiles in if large { vec![1usize, 2] } else { vec![1] } {
        let packing = base.tiled(tiles, tiles);
        for (name, mut e) in equilibrators(law) {
            // Report what one run reaches, beside the time.
            let mut p = packing.clone();
            let r = e
                .equilibrate(&mut p, Load::Isotropic { pressure: TO }, &mut Silent)
                .expect("the step runs");
            eprintln!(
                "{name} N = {}: Phi {:.5} -> {:.5}, equilibrium {}, residual {:.2e} F1, {:?}",
                packing.len(),
                packing.solid_fraction(),
                p.solid_fraction(),
                r.equilibrium,
                r.residuals.relative(),
                r.counts
            );
            group.bench_function(BenchmarkId::new(name, packing.len()), |b| {
                b.iter_batched(
                    || packing.clone(),
                    |mut p: Packing| {
                        e.equilibrate(&mut p, Load::Isotropic { pressure: TO }, &mut Silent)
                            .expect("the step runs")
                    },
                    BatchSize::LargeInput,
                )
            });
        }
    }
    group.finish();
}

fn bench_pieces(c: &mut Criterion) {
    let Some(base) = load("rr-p1.json.gz") else {
        return;
    };
    let law = LawParams::paper(0.005);
    let mut group = c.benchmark_group("static_pieces");
    group.sample_size(10);
    for tiles in [1usize, 2] {
        let packing = base.tiled(tiles, tiles);
        let n = packing.len();
        let load = Load::Isotropic { pressure: FROM };
        let problem = StaticProblem::new(law, load, &packing, 0.02);
        let q = vec![0.0; problem.dofs()];
        group.bench_function(BenchmarkId::new("residual_and_stiffness", n), |b| {
            b.iter(|| problem.evaluate(&q, true))
        });
        group.bench_function(BenchmarkId::new("stiffness_matrix", n), |b| {
            b.iter(|| problem.stiffness(&q))
        });
        let check = StabilityCheck {
            tolerance: 1e-9,
            modes: 6,
        };
        group.bench_function(BenchmarkId::new("sparse_stability", n), |b| {
            b.iter(|| check.run(&law, &packing, load))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_step, bench_pieces);
criterion_main!(benches);
