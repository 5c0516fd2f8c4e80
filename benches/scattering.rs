//! Cost of the scattering intensity `I(k)` up to `k = 4 pi / a` (docs/MODEL.md section 8), by the FFT route
//! at the largest sample size of the paper (`N = 10976`) and by the exact direct sum at smaller `N`, in
//! modes per second (criterion's "elements/s").
//!
//! Samples: random non-overlapping gases of disks with diameters uniform in `[a/2, a]` at solid fraction
//! 0.36 (the gas of docs/MODEL.md section 7.1: the loosest state, hence the largest cell and the most modes
//! for a given `N`). The cost of `I(k)` depends on `N`, the cell and `k_max`, not on the arrangement.
//!
//! Run: `cargo bench --bench scattering` (both routes use rayon; give it the cores you have).

use cohpack::analysis::scattering::{
    intensity_direct, intensity_fft, mode_count, FftParams, Scatterers,
};
use cohpack::model::Packing;
use cohpack::protocol::gas::granular_gas;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::f64::consts::PI;

fn gas(n: usize) -> Packing {
    let mut rng = rand_pcg::Pcg64::new(2009, n as u128);
    granular_gas(n, 0.36, 0.0, 1e-3, &mut rng).expect("a gas at solid fraction 0.36 can be placed")
}

fn bench_scattering(c: &mut Criterion) {
    let k_max = 4.0 * PI;
    let mut group = c.benchmark_group("scattering");
    group.sample_size(10);
    for n in [1400usize, 10976] {
        let packing = gas(n);
        let sample = Scatterers::from_packing(&packing).unwrap();
        let modes = mode_count(&packing.cell, k_max).unwrap();
        group.throughput(Throughput::Elements(modes as u64));
        group.bench_with_input(BenchmarkId::new("fft", n), &sample, |b, s| {
            b.iter(|| intensity_fft(s, k_max, &FftParams::default()).unwrap())
        });
    }
    for n in [700usize, 1400] {
        let packing = gas(n);
        let sample = Scatterers::from_packing(&packing).unwrap();
        let modes = mode_count(&packing.cell, k_max).unwrap();
        group.throughput(Throughput::Elements(modes as u64));
        group.bench_with_input(BenchmarkId::new("direct", n), &sample, |b, s| {
            b.iter(|| intensity_direct(s, k_max).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench_scattering);
criterion_main!(benches);
