//! How each cost of cohpack grows with N: the costs of [`cohpack::commands::bench_scaling::COSTS`] at
//! N = 1400, 5600, 22400 and 89600 (the N = 1400 equilibrium state at P* = 1 of `configs/fig3-rr.toml`,
//! `benches/data/rr-p1.json.gz`, tiled 1x1, 2x2, 4x4, 8x8: a tiled periodic equilibrium is still an
//! equilibrium), as the criterion group `scaling/<cost>/<N>`.
//!
//! - `force-full`, `force-rolling-off`, `force-adhesion-off`: one evaluation of the force loop on the same
//!   state with the full model, with rolling resistance compiled out, with adhesion compiled out (each
//!   with its own neighbour list: without adhesion the list is shorter by the pairs within `D0`);
//! - `force-random-order`: `force-full` on the same state with its disks numbered at random (the
//!   tiled states are in tile order, near the spatial order that runs now use);
//! - `dynamics-step`: `STEP_BATCH` whole steps of the dynamics under the barostat at the state's
//!   pressure (kicks, drift, the Verlet check and any rebuild, the force loop, the cell);
//! - `neighbour-rebuild`: one Verlet-list rebuild, history carried over;
//! - `stiffness-assembly`: the residual and the values of the sparse tangent stiffness;
//! - `factorisation`: the numeric sparse LU of the disks' block of the tangent with disk 0 pinned and a
//!   small diagonal damping, its symbolic part built once (the LU fallback of `statics::linear`);
//! - `ldlt-factorisation`: the numeric `L D L^T` of the symmetric part of the disks' block, values
//!   refilled from the stiffness, symbolic part reused (`statics::linear`);
//! - `newton-setup`: the symbolic analyses of an increment (pattern, ordering, symbolic Cholesky);
//! - `newton-iteration`: `solve_increment` limited to one iteration on the increment P* = 1 -> 1.3335
//!   (tolerance 0, so it never stops before iterating): pair pattern, symbolic analysis,
//!   factorisation, solve (GMRES on the true tangent) and the line search's evaluations;
//!   `newton-iteration-reused` the same iteration of an increment whose pair list is the last
//!   one's (its symbolic analyses kept, [`cohpack::statics::linear::TangentCache`]);
//!   `newton-iteration-lu` the same with the sparse LU of the true tangent;
//! - `moduli`: the relaxed and affine moduli of the state on both branches (`statics::moduli`);
//! - `fire-iteration`: a FIRE 2.0 run of exactly `FIRE_ITERATIONS` iterations (tolerance 0) from the state;
//! - `limit-lp`: the limit-load LP for isotropic tension, capped at N = 5600 (2800 = the state tiled
//!   2x1 is added so the fit has three points);
//! - `intensity`: `I(k)` up to `k = 4 pi / a` by the FFT route.
//!
//! Short criterion settings (10 samples, 3 s of measurement): a 2-core machine shared with others is
//! noisy anyway. `COHPACK_SCALING_MAX_N=5600` skips the larger sizes (a quick check). Run it on one
//! thread (`RAYON_NUM_THREADS=1`), then `cohpack bench-scaling` writes `validation/scaling.{md,csv,svg,png}`.
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench --bench scaling`.

mod common;

use cohpack::commands::bench_scaling::{Cost, COSTS, FIRE_ITERATIONS, GROUP, STEP_BATCH};
use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::equilibrium::{Equilibrator, Silent};
use cohpack::model::forces::{compute_forces, ForceState};
use cohpack::model::law::stiffest_frequency;
use cohpack::model::neighbors::NeighborList;
use cohpack::model::{LawParams, Load, Packing};
use cohpack::statics::assemble::StaticProblem;
use cohpack::statics::fire::{FireEquilibrator, FireParams};
use cohpack::statics::limit::{limit_load, LimitLoad};
use cohpack::statics::linear::{LinearSolver, TangentCache, TangentSolver};
use cohpack::statics::newton::{
    marquardt_damping, solve_increment, solve_increment_with, NewtonParams,
};
use common::load;
use criterion::{
    criterion_group, criterion_main, BatchSize, BenchmarkGroup, BenchmarkId, Criterion, Throughput,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use std::time::Duration;

/// The pressure of the stored state and the next step of the paper's ramp.
const FROM: f64 = 1.0;
const TO: f64 = 1.333_521_432_163_324;

/// Tiles of the N = 1400 state that give `n` disks.
fn tiles(n: usize) -> (usize, usize) {
    match n / 1400 {
        1 => (1, 1),
        2 => (2, 1),
        4 => (2, 2),
        16 => (4, 4),
        64 => (8, 8),
        _ => panic!("no tiling of the N = 1400 state gives {n} disks"),
    }
}

fn cost(id: &str) -> &'static Cost {
    COSTS
        .iter()
        .find(|c| c.id == id)
        .unwrap_or_else(|| panic!("{id} is not a cost of benchreport::COSTS"))
}

type Group<'a> = BenchmarkGroup<'a, criterion::measurement::WallTime>;

/// A force-loop evaluation with the law `law` (its own neighbour list).
fn bench_force(group: &mut Group, id: &str, law: LawParams, packing: &Packing) {
    let mut p = packing.clone();
    let mut list = NeighborList::new(DynamicsParams::default().skin);
    list.build(&mut p, &law).expect("the neighbour list builds");
    let dt = DynamicsParams::default().time_step_factor / stiffest_frequency(&law, &p.grains);
    let mut out = ForceState::new(p.len());
    group.bench_function(BenchmarkId::new(id, p.len()), |b| {
        b.iter(|| compute_forces(&law, &p, &mut list, dt, &mut out))
    });
}

/// Marquardt's damping of `statics::newton` for the stiffness `stiffness`.
fn newton_damping(problem: &StaticProblem, stiffness: &[f64], lambda: f64) -> Vec<f64> {
    let mut damping = vec![0.0; problem.dofs()];
    marquardt_damping(&problem.pattern(), stiffness, lambda, &mut damping);
    damping
}

/// The disks' block of the tangent at `q = 0`, with disk 0 pinned and the diagonal damped by
/// `lambda |K_kk|` as in `statics::newton` (`lambda` large enough that rattlers do not make it singular).
fn tangent_block(problem: &StaticProblem, disks: usize) -> SparseColMat<usize, f64> {
    let q = vec![0.0; problem.dofs()];
    let eval = problem.evaluate(&q, true);
    let pattern = problem.pattern();
    let mut block: Vec<Pair<usize, usize>> = Vec::with_capacity(pattern.len() + disks);
    let mut values = Vec::with_capacity(pattern.len() + disks);
    let mut diagonal = vec![0.0; disks];
    for (p, &v) in pattern.iter().zip(&eval.stiffness) {
        if p.row < disks && p.col < disks {
            block.push(*p);
            values.push(if p.row < 2 || p.col < 2 { 0.0 } else { v });
            if p.row == p.col {
                diagonal[p.row] += v;
            }
        }
    }
    let largest = diagonal.iter().map(|d| d.abs()).fold(0.0, f64::max);
    let lambda = 1e-6;
    for (k, d) in diagonal.iter().enumerate() {
        block.push(Pair { row: k, col: k });
        values.push(if k < 2 {
            1.0
        } else {
            lambda * d.abs().max(1e-12 * largest)
        });
    }
    let (symbolic, argsort) = SymbolicSparseColMat::try_new_from_indices(disks, disks, &block)
        .expect("the pattern is within the matrix");
    SparseColMat::new_from_argsort(symbolic, &argsort, &values).expect("values match the pattern")
}

fn bench_scaling(c: &mut Criterion) {
    faer::set_global_parallelism(faer::Par::Seq);
    let Some(base) = load("rr-p1.json.gz") else {
        return;
    };
    let max_n: usize = std::env::var("COHPACK_SCALING_MAX_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(usize::MAX);
    let law = LawParams::paper(0.005);
    let mut group = c.benchmark_group(GROUP);
    group.sample_size(10);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(3));
    group.nresamples(20_000);

    let mut sizes: Vec<usize> = COSTS.iter().flat_map(|c| c.sizes.iter().copied()).collect();
    sizes.sort_unstable();
    sizes.dedup();
    for n in sizes.into_iter().filter(|&n| n <= max_n) {
        let (nx, ny) = tiles(n);
        let packing = base.tiled(nx, ny);
        assert_eq!(packing.len(), n);
        let wants = |id: &str| cost(id).sizes.contains(&n);
        let per_call = |id: &str| Throughput::Elements(n as u64 * cost(id).per_call);

        if wants("force-full") {
            group.throughput(per_call("force-full"));
            bench_force(&mut group, "force-full", law, &packing);
            let mut rolling_off = law;
            rolling_off.rolling_friction = 0.0;
            bench_force(&mut group, "force-rolling-off", rolling_off, &packing);
            let mut adhesion_off = law;
            adhesion_off.adhesion_force = 0.0;
            bench_force(&mut group, "force-adhesion-off", adhesion_off, &packing);
            // A fixed pseudo-random numbering (multiplicative: a permutation for odd N / 7919 coprime).
            let shuffled: Vec<usize> = (0..n).map(|k| (k * 7919 + 17) % n).collect();
            bench_force(
                &mut group,
                "force-random-order",
                law,
                &packing.permuted(&shuffled),
            );
        }
        if wants("dynamics-step") {
            group.throughput(per_call("dynamics-step"));
            let load = Load::Isotropic { pressure: FROM };
            // Every measured call starts from the stored state (its set-up, the neighbour list, not
            // timed), so the calls are alike whatever their number.
            group.bench_function(BenchmarkId::new("dynamics-step", n), |b| {
                b.iter_batched_ref(
                    || {
                        let mut p = packing.clone();
                        let it = Integrator::new(law, DynamicsParams::default(), &mut p)
                            .expect("the integrator starts");
                        (p, it)
                    },
                    |(p, it)| it.run(p, &load, 0.0, STEP_BATCH).expect("the state steps"),
                    BatchSize::LargeInput,
                )
            });
        }
        if wants("neighbour-rebuild") {
            group.throughput(per_call("neighbour-rebuild"));
            let mut p = packing.clone();
            let mut list = NeighborList::new(DynamicsParams::default().skin);
            list.build(&mut p, &law).expect("the neighbour list builds");
            group.bench_function(BenchmarkId::new("neighbour-rebuild", n), |b| {
                b.iter(|| list.rebuild(&mut p, &law).expect("the list rebuilds"))
            });
        }
        let problem = StaticProblem::new(law, Load::Isotropic { pressure: FROM }, &packing, 0.02);
        if wants("stiffness-assembly") {
            group.throughput(per_call("stiffness-assembly"));
            let q = vec![0.0; problem.dofs()];
            group.bench_function(BenchmarkId::new("stiffness-assembly", n), |b| {
                b.iter(|| problem.evaluate(&q, true))
            });
        }
        if wants("factorisation") {
            group.throughput(per_call("factorisation"));
            let matrix = tangent_block(&problem, 3 * n);
            let symbolic = SymbolicLu::try_new(matrix.symbolic()).expect("symbolic LU");
            let check = Lu::try_new_with_symbolic(symbolic.clone(), matrix.as_ref());
            if let Err(e) = &check {
                eprintln!("factorisation at N = {n} failed ({e:?}): not timed");
            } else {
                group.bench_function(BenchmarkId::new("factorisation", n), |b| {
                    b.iter(|| {
                        Lu::try_new_with_symbolic(symbolic.clone(), matrix.as_ref())
                            .expect("factorised above")
                    })
                });
            }
        }
        if wants("ldlt-factorisation") {
            group.throughput(per_call("ldlt-factorisation"));
            let q = vec![0.0; problem.dofs()];
            let eval = problem.evaluate(&q, true);
            let damping = newton_damping(&problem, &eval.stiffness, 1e-6);
            let mut solver =
                TangentSolver::new(&problem, LinearSolver::Ldlt).expect("symbolic analysis");
            solver
                .factorise(&eval.stiffness, &damping)
                .expect("the tangent factorises");
            group.bench_function(BenchmarkId::new("ldlt-factorisation", n), |b| {
                b.iter(|| solver.factorise(&eval.stiffness, &damping))
            });
        }
        if wants("newton-setup") {
            group.throughput(per_call("newton-setup"));
            group.bench_function(BenchmarkId::new("newton-setup", n), |b| {
                b.iter(|| TangentSolver::new(&problem, LinearSolver::Ldlt).expect("symbolic"))
            });
        }
        drop(problem);
        for (id, linear, reused) in [
            ("newton-iteration", LinearSolver::Ldlt, false),
            ("newton-iteration-reused", LinearSolver::Ldlt, true),
            ("newton-iteration-lu", LinearSolver::Lu, false),
        ] {
            if !wants(id) {
                continue;
            }
            group.throughput(per_call(id));
            let step = StaticProblem::new(law, Load::Isotropic { pressure: TO }, &packing, 0.02);
            let params = NewtonParams {
                max_iterations: 1,
                linear,
                ..Default::default()
            };
            if reused {
                // The increment after one on the same pair list: the analyses are kept.
                let mut cache = TangentCache::default();
                solve_increment_with(&step, 0.0, &params, &mut cache);
                let (_, report) = solve_increment_with(&step, 0.0, &params, &mut cache);
                eprintln!("{id} N = {n}: {:?}, {}", report.linear, report.outcome);
                group.bench_function(BenchmarkId::new(id, n), |b| {
                    b.iter(|| solve_increment_with(&step, 0.0, &params, &mut cache))
                });
                continue;
            }
            let (_, report) = solve_increment(&step, 0.0, &params);
            eprintln!(
                "{id} N = {n}: {} iteration(s), {} factorisation(s), {:?}, residual {:.2e} F1, {}",
                report.iterations,
                report.factorisations,
                report.linear,
                report.relative_residual,
                report.outcome
            );
            group.bench_function(BenchmarkId::new(id, n), |b| {
                b.iter(|| solve_increment(&step, 0.0, &params))
            });
        }
        if wants("moduli") {
            use cohpack::statics::moduli::{cell_moduli, Branch};
            group.throughput(per_call("moduli"));
            group.bench_function(BenchmarkId::new("moduli", n), |b| {
                b.iter(|| {
                    [Branch::Loading, Branch::Elastic]
                        .map(|branch| cell_moduli(&law, &packing, branch).expect("moduli"))
                })
            });
        }
        if wants("fire-iteration") {
            group.throughput(per_call("fire-iteration"));
            let mut fire = FireEquilibrator {
                law,
                params: FireParams {
                    max_iterations: FIRE_ITERATIONS,
                    ..Default::default()
                },
                dynamics: DynamicsParams::default(),
                tolerance: 0.0,
                check_interval: FIRE_ITERATIONS,
            };
            let load = Load::Isotropic { pressure: FROM };
            group.bench_function(BenchmarkId::new("fire-iteration", n), |b| {
                b.iter_batched(
                    || packing.clone(),
                    |mut p| {
                        let r = fire
                            .equilibrate(&mut p, load, &mut Silent)
                            .expect("FIRE runs");
                        assert_eq!(r.steps, FIRE_ITERATIONS);
                        r
                    },
                    BatchSize::LargeInput,
                )
            });
        }
        if wants("limit-lp") {
            group.throughput(per_call("limit-lp"));
            group.bench_function(BenchmarkId::new("limit-lp", n), |b| {
                b.iter(|| limit_load(&packing, &law, LimitLoad::IsotropicTension).expect("LP"))
            });
        }
        if wants("intensity") {
            use cohpack::analysis::scattering::{intensity_fft, FftParams, Scatterers};
            group.throughput(per_call("intensity"));
            let sample = Scatterers::from_packing(&packing).expect("scatterers");
            let k_max = 4.0 * std::f64::consts::PI;
            group.bench_function(BenchmarkId::new("intensity", n), |b| {
                b.iter(|| intensity_fft(&sample, k_max, &FftParams::default()).expect("I(k)"))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_scaling);
criterion_main!(benches);
