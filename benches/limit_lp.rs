//! Time of the limit-load LP of a frozen contact network (`statics::limit`): network from the geometry,
//! assembly and clarabel's solve, for the isotropic tensile strength.
//!
//! Packings: the N = 1400 equilibrium states at P* = 0.01 and P* = 1 of `configs/fig3-rr.toml` and
//! `configs/fig3-norr.toml` (gzipped in `benches/data/`), and the same tiled 2 x 2 for N = 5600 (the tiled
//! network has the same limit). Before timing, each state's LP tension, iteration count, trace bound and
//! Rumpf estimate are printed to stderr.
//!
//! Run: `cargo bench --bench limit_lp` (one core: clarabel's QDLDL factorisation is sequential).

mod common;

use cohpack::model::LawParams;
use cohpack::statics::limit::{limit_load, rumpf_estimate, LimitLoad, LimitNetwork};
use common::load;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::time::Duration;

fn bench_limit(c: &mut Criterion) {
    let mut group = c.benchmark_group("limit_lp");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    let cases = [
        ("rr", "p0.01", 0.005),
        ("rr", "p1", 0.005),
        ("norr", "p0.01", 0.0),
        ("norr", "p1", 0.0),
    ];
    for (series, state, rolling_friction) in cases {
        let Some(base) = load(&format!("{series}-{state}.json.gz")) else {
            continue;
        };
        let law = LawParams::paper(rolling_friction);
        for tiles in [1usize, 2] {
            let packing = base.tiled(tiles, tiles);
            let n = packing.len();
            let network = LimitNetwork::from_packing(&packing, &law).unwrap();
            let report = network
                .limit_load(&law, LimitLoad::IsotropicTension)
                .unwrap();
            eprintln!(
                "{series}/{state} N = {n}: {:?}, P_T* (LP) = {:.5}, Rumpf {:.4}, trace bound {:.4}, \
                 z = {:.3}, Phi = {:.4}, {} contacts, {} attractive pairs, {} variables, \
                 {} iterations",
                report.outcome,
                report.load_factor.unwrap_or(f64::NAN),
                rumpf_estimate(&packing),
                network.isotropic_tension_bound(),
                network.coordination(),
                packing.solid_fraction(),
                report.contacts,
                report.attractive_pairs,
                report.variables,
                report.iterations
            );
            let id = BenchmarkId::new(format!("{series}/{state}/isotropic-tension"), n);
            group.bench_function(id, |b| {
                b.iter(|| limit_load(&packing, &law, LimitLoad::IsotropicTension).unwrap());
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_limit);
criterion_main!(benches);
