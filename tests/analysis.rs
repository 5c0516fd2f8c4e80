//! The analyses of docs/MODEL.md section 8 on cases with known answers: the Bessel function, the scattering of
//! one disk, a crystal, an ideal gas, a diffusion-limited aggregate and the Vicsek fractal, the FFT
//! route against the direct sum, rattlers on small graphs, force statistics and the mean-normal-force
//! identity on crystals and on equilibrated packings, and the consolidation fits on synthetic curves.

use cohpack::analysis::fit::{
    fit_consolidation, fit_eq1, fit_eq2, fit_eq3, AssembledState, ConsolidationCurve, FitError,
    PressureWindow,
};
use cohpack::analysis::scattering::{
    amplitude_direct, amplitude_fft, bessel_j1, blob_size, disk_form_factor, fit_fractal_dimension,
    intensity_direct, intensity_fft, mode_count, scattering_spectrum, shell_average,
    smallest_wavenumber, FftParams, Method, Mode, Scatterers, ScatteringError, ScatteringParams,
    Shell,
};
use cohpack::analysis::structure::{
    analyse_structure, find_rattlers, interacting_pairs, StructureParams,
};
use cohpack::io::snapshot::SnapshotData;
use cohpack::model::{Cell, Grains, LawParams, Packing};
use rand::RngExt;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------------------
mod common;

// Helpers

/// A stored equilibrated packing of `benches/data/` (N = 1400).
fn bench_packing(name: &str) -> Packing {
    use std::io::Read;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/data")
        .join(name);
    let mut json = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap())
        .read_to_end(&mut json)
        .unwrap();
    let data: SnapshotData = serde_json::from_slice(&json).unwrap();
    data.into_packing(&path.display().to_string()).unwrap()
}

/// Disks of diameter 1 binned on a square grid of unit cells, for the aggregate's contact search.
struct BinnedDisks {
    half: i64,
    side: usize,
    head: Vec<i32>,
    next: Vec<i32>,
    pts: Vec<[f64; 2]>,
    /// Disk counts in blocks of `BLOCKS[b]` cells.
    counts: Vec<Vec<u32>>,
}

/// Block sizes (in cells) of the coarse occupancy grids, largest first.
const BLOCKS: [i64; 3] = [64, 16, 4];

impl BinnedDisks {
    fn new(half: i64) -> Self {
        let side = (2 * half) as usize;
        BinnedDisks {
            half,
            side,
            head: vec![-1; side * side],
            next: Vec::new(),
            pts: Vec::new(),
            counts: BLOCKS
                .iter()
                .map(|b| vec![0; (side / *b as usize + 1).pow(2)])
                .collect(),
        }
    }

    fn block_index(&self, level: usize, x: i64, y: i64) -> Option<usize> {
        let b = BLOCKS[level];
        let nb = (self.side as i64) / b + 1;
        let (bx, by) = ((x + self.half).div_euclid(b), (y + self.half).div_euclid(b));
        (bx >= 0 && by >= 0 && bx < nb && by < nb).then(|| (by * nb + bx) as usize)
    }

    /// A distance below which `p` has no disk centre, from the coarse grids (0 if none is known).
    fn free_radius(&self, p: [f64; 2]) -> f64 {
        let (cx, cy) = (p[0].floor() as i64, p[1].floor() as i64);
        for (level, &b) in BLOCKS.iter().enumerate() {
            let (bx, by) = (
                (cx + self.half).div_euclid(b),
                (cy + self.half).div_euclid(b),
            );
            let mut empty = true;
            'blocks: for dy in -1..=1 {
                for dx in -1..=1 {
                    let (x, y) = ((bx + dx) * b - self.half, (by + dy) * b - self.half);
                    if let Some(i) = self.block_index(level, x, y) {
                        if self.counts[level][i] > 0 {
                            empty = false;
                            break 'blocks;
                        }
                    }
                }
            }
            if empty {
                // p lies in the central block of an empty 3 x 3 block square.
                return b as f64;
            }
        }
        0.0
    }

    fn add(&mut self, p: [f64; 2]) {
        let (cx, cy) = (p[0].floor() as i64, p[1].floor() as i64);
        assert!(
            cx.abs() + 4 < self.half && cy.abs() + 4 < self.half,
            "the aggregate outgrew its grid"
        );
        let idx = ((cy + self.half) as usize) * self.side + (cx + self.half) as usize;
        self.next.push(self.head[idx]);
        self.head[idx] = self.pts.len() as i32;
        self.pts.push(p);
        for level in 0..BLOCKS.len() {
            let i = self.block_index(level, cx, cy).expect("inside the grid");
            self.counts[level][i] += 1;
        }
    }

    /// Disks in the cells within `reach` cells of `p`'s.
    fn near(&self, p: [f64; 2], reach: i64, out: &mut Vec<usize>) {
        out.clear();
        let (cx, cy) = (p[0].floor() as i64, p[1].floor() as i64);
        for y in (cy - reach).max(-self.half)..=(cy + reach).min(self.half - 1) {
            for x in (cx - reach).max(-self.half)..=(cx + reach).min(self.half - 1) {
                let mut k =
                    self.head[((y + self.half) as usize) * self.side + (x + self.half) as usize];
                while k >= 0 {
                    out.push(k as usize);
                    k = self.next[k as usize];
                }
            }
        }
    }
}

/// Off-lattice diffusion-limited aggregation of `n` disks of diameter 1 (real positions, seed at the
/// origin). Walkers are launched on a circle just outside the cluster and move by the largest jump
/// that cannot reach a disk (the first passage of Brownian motion on a free circle is uniform on it),
/// down to steps of 0.1 that are checked for collisions along their path; they stick at first contact.
/// A walker that wanders beyond 50 cluster radii is dropped.
fn diffusion_limited_aggregate(n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = rand_pcg::Pcg64::new(seed as u128, 0xd1a);
    let mut disks = BinnedDisks::new((4.0 * (n as f64).powf(0.6) + 20.0).ceil() as i64);
    disks.add([0.0, 0.0]);
    let mut r_max: f64 = 0.0;
    let min_step = 0.1;
    let mut near = Vec::new();
    while disks.pts.len() < n {
        let angle = rng.random_range(0.0..2.0 * PI);
        let launch = r_max + 5.0;
        let mut p = [launch * angle.cos(), launch * angle.sin()];
        let stuck = loop {
            let r = p[0].hypot(p[1]);
            if r > 50.0 * (r_max + 5.0) {
                break None;
            }
            let dir = rng.random_range(0.0..2.0 * PI);
            let u = [dir.cos(), dir.sin()];
            if r > r_max + 4.0 {
                let jump = r - r_max - 2.0;
                p = [p[0] + jump * u[0], p[1] + jump * u[1]];
                continue;
            }
            let free = disks.free_radius(p);
            if free > 3.0 {
                let jump = free - 1.0;
                p = [p[0] + jump * u[0], p[1] + jump * u[1]];
                continue;
            }
            disks.near(p, 3, &mut near);
            let pts = &disks.pts;
            let d = near
                .iter()
                .map(|&k| (pts[k][0] - p[0]).hypot(pts[k][1] - p[1]))
                .fold(3.0f64, f64::min);
            if d - 1.0 >= min_step {
                let jump = d - 1.0;
                p = [p[0] + jump * u[0], p[1] + jump * u[1]];
                continue;
            }
            // A short step: the first contact along its path, if any.
            let mut hit: Option<f64> = None;
            for &k in &near {
                let w = [p[0] - pts[k][0], p[1] - pts[k][1]];
                let b = u[0] * w[0] + u[1] * w[1];
                let c = w[0] * w[0] + w[1] * w[1] - 1.0;
                let disc = b * b - c;
                if b < 0.0 && disc >= 0.0 {
                    let t = (-b - disc.sqrt()).max(0.0);
                    if t <= min_step && hit.is_none_or(|h| t < h) {
                        hit = Some(t);
                    }
                }
            }
            match hit {
                Some(t) => break Some([p[0] + t * u[0], p[1] + t * u[1]]),
                None => p = [p[0] + min_step * u[0], p[1] + min_step * u[1]],
            }
        };
        if let Some(q) = stuck {
            r_max = r_max.max(q[0].hypot(q[1]));
            disks.add(q);
        }
    }
    disks.pts
}

/// The Vicsek cross of the given level on the unit lattice (`5^level` sites, `3^level` wide), centred.
fn vicsek(level: u32) -> Vec<[f64; 2]> {
    let mut pts = vec![[0.0f64, 0.0f64]];
    for l in 0..level {
        let step = 3f64.powi(l as i32);
        let mut next = Vec::with_capacity(pts.len() * 5);
        for off in [
            [0.0, 0.0],
            [step, 0.0],
            [-step, 0.0],
            [0.0, step],
            [0.0, -step],
        ] {
            next.extend(pts.iter().map(|p| [p[0] + off[0], p[1] + off[1]]));
        }
        pts = next;
    }
    pts
}

/// Real positions centred in a square cell of edge `edge`, as reduced positions.
fn centred_in_cell(pts: &[[f64; 2]], edge: f64) -> Vec<[f64; 2]> {
    pts.iter()
        .map(|p| [(p[0] + 0.5 * edge) / edge, (p[1] + 0.5 * edge) / edge])
        .collect()
}

fn radius_of_gyration(pts: &[[f64; 2]]) -> f64 {
    let n = pts.len() as f64;
    let c = [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    (pts.iter()
        .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Relative intensities `|I_a - I_b| / scale` over two mode lists of the same lattice.
fn max_intensity_gap(a: &[Mode], b: &[Mode], scale: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            assert_eq!(x.index, y.index);
            (x.intensity - y.intensity).abs() / scale
        })
        .fold(0.0, f64::max)
}

/// A polydisperse non-overlapping gas (diameters uniform in [a/2, a]) at solid fraction 0.36.
fn polydisperse_gas(n: usize, seed: u64) -> Packing {
    let mut rng = rand_pcg::Pcg64::new(seed as u128, 3);
    cohpack::protocol::gas::granular_gas(n, 0.36, 0.0, 1e-3, &mut rng).unwrap()
}

// ---------------------------------------------------------------------------------------------------------
// Bessel function

/// `J1(x)` computed with mpmath at 30 digits, rounded to the nearest double.
const J1_REFERENCE: [(f64, f64); 12] = [
    (0.1, 0.049937526036242),
    (1.0, 0.4400505857449335),
    (2.0, 0.5767248077568734),
    (3.5, 0.1373775273623272),
    (5.0, -0.32757913759146523),
    (7.5, 0.1352484275797055),
    (10.0, 0.04347274616886144),
    (12.0, -0.2234471044906276),
    (15.0, 0.20510403861352275),
    (20.0, 0.06683312417585005),
    (50.0, -0.09751182812517514),
    (100.0, -0.07714535201411216),
];

/// The first four positive zeros of `J1` (mpmath, rounded to the nearest double).
const J1_ZEROS: [f64; 4] = [
    3.8317059702075125,
    7.015586669815619,
    10.173468135062722,
    13.323691936314223,
];

#[test]
fn bessel_j1_matches_reference_values_and_zeros() {
    for (x, j1) in J1_REFERENCE {
        assert!(
            (bessel_j1(x) - j1).abs() < 1e-11,
            "J1({x}) = {}",
            bessel_j1(x)
        );
        assert_eq!(bessel_j1(-x), -bessel_j1(x), "J1 is odd");
    }
    for z in J1_ZEROS {
        assert!(
            bessel_j1(z).abs() < 1e-11,
            "J1 at its zero {z}: {}",
            bessel_j1(z)
        );
    }
}

#[test]
fn bessel_j1_matches_its_integral_representation() {
    // J1(x) = (1/2pi) int_0^2pi cos(t - x sin t) dt; the trapezoidal rule on a full period converges
    // exponentially once the number of points exceeds x by a margin.
    let points = 256;
    let mut worst: f64 = 0.0;
    for i in 0..=120 {
        let x = 0.33 * i as f64;
        let sum: f64 = (0..points)
            .map(|m| {
                let t = 2.0 * PI * m as f64 / points as f64;
                (t - x * t.sin()).cos()
            })
            .sum();
        worst = worst.max((bessel_j1(x) - sum / points as f64).abs());
    }
    assert!(worst < 1e-11, "largest deviation {worst:e}");
}

#[test]
fn the_disk_form_factor_is_two_j1_over_x() {
    assert_eq!(disk_form_factor(0.0), 1.0);
    for x in [1e-4, 0.01] {
        // 2 J1(x)/x = 1 - x^2/8 + x^4/192 - ...
        assert!((disk_form_factor(x) - (1.0 - x * x / 8.0 + x.powi(4) / 192.0)).abs() < 1e-15);
    }
    for x in [0.3, 2.0, 6.0, 11.9, 12.1, 30.0, 200.0] {
        assert!(
            (disk_form_factor(x) - 2.0 * bessel_j1(x) / x).abs() < 1e-12,
            "x = {x}"
        );
        assert_eq!(disk_form_factor(-x), disk_form_factor(x));
    }
}

// ---------------------------------------------------------------------------------------------------------
// Scattering: exact cases

#[test]
fn one_disk_scatters_its_form_factor_squared() {
    let cell = Cell {
        lengths: [7.3, 5.1],
    };
    let (position, radius) = ([[0.31, 0.77]], [0.4]);
    let sample = Scatterers::new(cell, &position, &radius).unwrap();
    let k_max = 4.0 * PI;
    let w = PI * 0.4 * 0.4;
    let scale = w * w / cell.area();
    let direct = intensity_direct(&sample, k_max).unwrap();
    let fft = intensity_fft(&sample, k_max, &FftParams::default()).unwrap();
    assert_eq!(direct.len(), mode_count(&cell, k_max).unwrap());
    assert!(direct.len() > 200);
    let exact: Vec<Mode> = direct
        .iter()
        .map(|m| Mode {
            intensity: scale * disk_form_factor(m.wavenumber * 0.4).powi(2),
            ..*m
        })
        .collect();
    assert!(direct.iter().all(|m| m.wavenumber <= k_max));
    let gap_direct = max_intensity_gap(&direct, &exact, scale);
    let gap_fft = max_intensity_gap(&fft, &exact, scale);
    eprintln!("one disk: direct {gap_direct:e}, fft {gap_fft:e} (relative to (pi R^2)^2 / A)");
    assert!(gap_direct < 1e-12);
    assert!(gap_fft < 1e-6);
}

#[test]
fn a_triangular_crystal_has_bragg_peaks_where_they_belong_and_nothing_elsewhere() {
    let (nx, ny, b, r) = (12usize, 14usize, 1.0, 0.5);
    let crystal = common::triangular_crystal_of(nx, ny, b, r);
    let sample = Scatterers::from_packing(&crystal).unwrap();
    let n = crystal.len() as f64;
    let w = PI * r * r;
    let peak_scale = (n * w).powi(2) / crystal.cell.area();
    // Two shells of peaks, at 4 pi / (sqrt 3 b) and 4 pi / b; the third is at 8 pi / (sqrt 3 b) > 14.
    let k_max = 14.0;
    // Reciprocal lattice of the triangular lattice: G = 2 pi (h / b, t / (b sqrt 3)) with t = h mod 2;
    // on the cell's lattice, m1 = h nx and m2 = t ny / 2.
    let is_bragg = |m: [i32; 2]| {
        m[0] % nx as i32 == 0 && (2 * m[1]) % ny as i32 == 0 && {
            let (h, t) = (m[0] / nx as i32, 2 * m[1] / ny as i32);
            (h - t).rem_euclid(2) == 0
        }
    };
    let mut expected_peaks = 0;
    for h in 0..=10i32 {
        for t in -20..=20i32 {
            let half_plane = h > 0 || t > 0;
            let g2 = (2.0 * PI / b).powi(2) * (h as f64 * h as f64 + t as f64 * t as f64 / 3.0);
            if half_plane && (h - t).rem_euclid(2) == 0 && g2 <= k_max * k_max {
                expected_peaks += 1;
            }
        }
    }
    for (route, modes, peak_tol, background_tol) in [
        (
            "direct",
            intensity_direct(&sample, k_max).unwrap(),
            1e-10,
            1e-20,
        ),
        (
            "fft",
            intensity_fft(&sample, k_max, &FftParams::default()).unwrap(),
            1e-6,
            1e-10,
        ),
    ] {
        let (mut peaks, mut worst_peak, mut worst_background) = (0, 0.0f64, 0.0f64);
        for m in &modes {
            if is_bragg(m.index) {
                peaks += 1;
                let exact = peak_scale * disk_form_factor(m.wavenumber * r).powi(2);
                worst_peak = worst_peak.max((m.intensity - exact).abs() / peak_scale);
            } else {
                worst_background = worst_background.max(m.intensity / peak_scale);
            }
        }
        eprintln!(
            "crystal {route}: {peaks} Bragg modes, peak error {worst_peak:e}, background {worst_background:e} \
             (relative to (N pi R^2)^2 / A)"
        );
        assert_eq!(peaks, expected_peaks, "{route}");
        assert!(worst_peak < peak_tol, "{route}");
        assert!(worst_background < background_tol, "{route}");
    }
    assert_eq!(
        expected_peaks, 6,
        "two shells of six peaks, half of them on the half lattice"
    );
}

#[test]
fn an_ideal_gas_of_tiny_disks_scatters_flat() {
    let (n, edge, r) = (2000usize, 40.0, 0.02);
    let mut rng = rand_pcg::Pcg64::new(11, 0);
    let position: Vec<[f64; 2]> = (0..n)
        .map(|_| [rng.random::<f64>(), rng.random::<f64>()])
        .collect();
    let radius = vec![r; n];
    let sample = Scatterers::new(Cell::square(edge), &position, &radius).unwrap();
    let modes = intensity_direct(&sample, 4.0 * PI).unwrap();
    let incoherent = |k: f64| cohpack::analysis::scattering::incoherent_intensity(&sample, k);
    let w = PI * r * r;
    assert!(
        (incoherent(3.0) - n as f64 * (w * disk_form_factor(3.0 * r)).powi(2) / (edge * edge))
            .abs()
            < 1e-12 * incoherent(3.0)
    );
    // I / I_self is the squared modulus of a sum of N random unit phasors over N: exponentially
    // distributed with mean 1, so that a fraction 1/e of the modes lies above the mean.
    let ratio: Vec<f64> = modes
        .iter()
        .map(|m| m.intensity / incoherent(m.wavenumber))
        .collect();
    let mean = ratio.iter().sum::<f64>() / ratio.len() as f64;
    let above = ratio.iter().filter(|&&x| x > 1.0).count() as f64 / ratio.len() as f64;
    eprintln!(
        "ideal gas: {} modes, <I/I_self> = {mean:.4}, fraction above 1 = {above:.4} (1/e = 0.3679)",
        modes.len()
    );
    assert!(modes.len() > 9000);
    assert!((mean - 1.0).abs() < 0.04);
    assert!((above - (-1.0f64).exp()).abs() < 0.02);
    let normalised: Vec<Mode> = modes
        .iter()
        .zip(&ratio)
        .map(|(m, x)| Mode {
            intensity: *x,
            ..*m
        })
        .collect();
    for shell in shell_average(&normalised, smallest_wavenumber(&sample.cell), 10.0).unwrap() {
        if shell.modes >= 100 {
            assert!(
                (shell.intensity - 1.0).abs() < 5.0 / (shell.modes as f64).sqrt(),
                "shell at k = {:.3}: {:.3} over {} modes",
                shell.k,
                shell.intensity,
                shell.modes
            );
        }
    }
}

#[test]
fn the_fft_route_agrees_with_the_direct_sum() {
    let gas = polydisperse_gas(500, 1);
    let sample = Scatterers::from_packing(&gas).unwrap();
    let k_max = 4.0 * PI;
    let direct = amplitude_direct(&sample, k_max).unwrap();
    let rms = (direct.iter().map(|s| s.norm_sqr()).sum::<f64>() / direct.len() as f64).sqrt();
    let error = |params: &FftParams| -> f64 {
        let fft = amplitude_fft(&sample, k_max, params).unwrap();
        direct
            .iter()
            .zip(&fft)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max)
            / rms
    };
    let default = error(&FftParams::default());
    let coarse = error(&FftParams {
        kernel_half_width: 3,
        oversampling: 1.5,
        form_factor_tolerance: 1e-3,
    });
    eprintln!("fft vs direct, largest |dS| / rms |S|: default {default:e}, coarse {coarse:e}");
    assert!(default < 1e-6);
    assert!(coarse > 10.0 * default && coarse < 0.05);
    // Shell averages, the quantity fitted.
    let shells =
        |modes: &[Mode]| shell_average(modes, smallest_wavenumber(&sample.cell), 10.0).unwrap();
    let (a, b) = (
        shells(&intensity_direct(&sample, k_max).unwrap()),
        shells(&intensity_fft(&sample, k_max, &FftParams::default()).unwrap()),
    );
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.intensity - y.intensity).abs() / x.intensity)
        .fold(0.0, f64::max);
    eprintln!("fft vs direct, largest relative shell difference {worst:e}");
    assert!(worst < 1e-5);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let gas = polydisperse_gas(300, 2);
    let sample = Scatterers::from_packing(&gas).unwrap();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                (
                    intensity_direct(&sample, 2.0 * PI).unwrap(),
                    intensity_fft(&sample, 2.0 * PI, &FftParams::default()).unwrap(),
                )
            })
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one.0, three.0, "direct route");
    assert_eq!(one.1, three.1, "FFT route");
}

#[test]
fn the_spectrum_chooses_its_route_and_its_shells_partition_the_modes() {
    let gas = polydisperse_gas(200, 3);
    let sample = Scatterers::from_packing(&gas).unwrap();
    let auto = scattering_spectrum(&sample, &ScatteringParams::default()).unwrap();
    assert_eq!(auto.method, "direct");
    let fft = scattering_spectrum(
        &sample,
        &ScatteringParams {
            method: Method::Fft(FftParams::default()),
            ..ScatteringParams::default()
        },
    )
    .unwrap();
    assert_eq!(fft.method, "fft");
    assert_eq!(auto.modes, mode_count(&sample.cell, 4.0 * PI).unwrap());
    assert_eq!(
        auto.shells.iter().map(|s| s.modes).sum::<usize>(),
        auto.modes
    );
    for s in &auto.shells {
        assert!(
            s.k >= s.k_lo
                && s.k < s.k_hi * (1.0 + 1e-9)
                && s.k_hi <= 10f64.powf(0.1) * s.k_lo * 1.000001
        );
    }
    assert_eq!(auto.shells.len(), fft.shells.len());
}

// ---------------------------------------------------------------------------------------------------------
// Scattering: fractals

#[test]
fn a_diffusion_limited_aggregate_has_fractal_dimension_near_1_71() {
    let pts = diffusion_limited_aggregate(50_000, 1);
    let rg = radius_of_gyration(&pts);
    // Real space first: the mass within r of the seed grows like r^d_F.
    let mut dist: Vec<f64> = pts.iter().map(|p| p[0].hypot(p[1])).collect();
    dist.sort_by(f64::total_cmp);
    let r_max = *dist.last().unwrap();
    let mass_radius: Vec<(f64, f64)> = (0..12)
        .map(|i| {
            let r = 10.0 * (0.25 * r_max / 10.0).powf(i as f64 / 11.0);
            (r.ln(), (dist.partition_point(|&d| d <= r) as f64).ln())
        })
        .collect();
    let n = mass_radius.len() as f64;
    let (xm, ym) = (
        mass_radius.iter().map(|p| p.0).sum::<f64>() / n,
        mass_radius.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let d_mass = mass_radius
        .iter()
        .map(|p| (p.0 - xm) * (p.1 - ym))
        .sum::<f64>()
        / mass_radius.iter().map(|p| (p.0 - xm).powi(2)).sum::<f64>();

    // Reciprocal space: one aggregate of touching disks in a cell wide enough for the plateau.
    let edge = 14.0 * rg;
    let position = centred_in_cell(&pts, edge);
    let radius = vec![0.5; pts.len()];
    let sample = Scatterers::new(Cell::square(edge), &position, &radius).unwrap();
    let modes = intensity_fft(&sample, 0.6, &FftParams::default()).unwrap();
    let shells = shell_average(&modes, smallest_wavenumber(&sample.cell), 10.0).unwrap();
    let interference = cohpack::analysis::scattering::interference_part(&shells, &sample);
    let fit = fit_fractal_dimension(&interference, 6.0 / rg, 0.5).unwrap();
    let forward: f64 = radius.iter().map(|r| PI * r * r).sum::<f64>().powi(2) / sample.cell.area();
    let blob = blob_size(&interference, 0.5 / rg, &fit).unwrap();
    eprintln!(
        "DLA of {} disks, R_g = {rg:.1}: mass-radius d_F = {d_mass:.3}; scattering d_F = {:.3} +- {:.3} \
         over {} shells in k R_g = [6, {:.0}]; plateau {:.1} (forward intensity {forward:.1}), \
         xi = {:.0} +- {:.0} = {:.1} R_g",
        pts.len(),
        fit.fractal_dimension,
        fit.fractal_dimension_err,
        fit.shells,
        0.5 * rg,
        blob.plateau,
        blob.xi,
        blob.xi_err,
        blob.xi / rg
    );
    assert!((d_mass - 1.71).abs() < 0.1, "the generator makes a DLA");
    assert!(fit.shells >= 8);
    assert!(fit.fractal_dimension_err < 0.1);
    assert!((fit.fractal_dimension - 1.71).abs() < 0.1);
    // The plateau is the aggregate's forward intensity (its first shells are at k R_g < 1/2).
    assert!((blob.plateau / forward - 1.0).abs() < 0.15);
    // The power law meets the plateau below the Guinier knee k R_g ~ 1.
    assert!(blob.xi > 2.0 * PI * rg && blob.xi < 30.0 * rg);
}

#[test]
fn the_vicsek_fractal_has_dimension_ln5_over_ln3() {
    let level = 8;
    let size = 3f64.powi(level);
    let pts = vicsek(level as u32);
    let edge = 3.0 * size;
    let position = centred_in_cell(&pts, edge);
    let radius = vec![0.5; pts.len()];
    let sample = Scatterers::new(Cell::square(edge), &position, &radius).unwrap();
    let k_max = 0.24;
    let modes = intensity_fft(&sample, k_max, &FftParams::default()).unwrap();
    // Shells one scale factor (3) wide average the log-periodic modulation out exactly.
    let shells: Vec<Shell> = shell_average(
        &modes,
        smallest_wavenumber(&sample.cell),
        1.0 / 3f64.log10(),
    )
    .unwrap()
    .into_iter()
    .filter(|s| s.k_hi <= k_max)
    .collect();
    let interference = cohpack::analysis::scattering::interference_part(&shells, &sample);
    let fit = fit_fractal_dimension(&interference, 30.0 / size, 0.2).unwrap();
    let exact = 5f64.ln() / 3f64.ln();
    eprintln!(
        "Vicsek level {level} ({} sites): d_F = {:.4} +- {:.4} over {} shells (ln 5 / ln 3 = {exact:.4})",
        pts.len(),
        fit.fractal_dimension,
        fit.fractal_dimension_err,
        fit.shells
    );
    assert!(fit.shells >= 3);
    assert!((fit.fractal_dimension - exact).abs() < 0.015);
}

#[test]
fn the_power_law_and_the_blob_size_recover_a_known_crossover() {
    // I = I0 below k_c, I0 (k / k_c)^-d above, with 3 % log-normal noise on every shell.
    let (i0, kc, d): (f64, f64, f64) = (100.0, 0.05, 1.6);
    let noise = Normal::new(0.0, 0.03).unwrap();
    let mut rng = rand_pcg::Pcg64::new(17, 0);
    let mut draw = || -> Vec<Shell> {
        (0..30)
            .map(|i| {
                let k = 10f64.powf(-2.0 + i as f64 / 10.0);
                let clean = if k <= kc { i0 } else { i0 * (k / kc).powf(-d) };
                Shell {
                    k_lo: k,
                    k_hi: k,
                    k,
                    intensity: clean * f64::exp(noise.sample(&mut rng)),
                    intensity_err: 0.0,
                    modes: 1,
                }
            })
            .collect()
    };
    let (mut dims, mut xis, mut d_errs, mut xi_errs) = (vec![], vec![], vec![], vec![]);
    for _ in 0..300 {
        let shells = draw();
        let fit = fit_fractal_dimension(&shells, 0.1, 1.0).unwrap();
        let blob = blob_size(&shells, 0.03, &fit).unwrap();
        dims.push(fit.fractal_dimension);
        d_errs.push(fit.fractal_dimension_err);
        xis.push(blob.xi);
        xi_errs.push(blob.xi_err);
    }
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (
            m,
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt(),
        )
    };
    let ((d_mean, d_sd), (xi_mean, xi_sd)) = (stats(&dims), stats(&xis));
    let (d_err, xi_err) = (stats(&d_errs).0, stats(&xi_errs).0);
    eprintln!(
        "synthetic: d_F = {d_mean:.4} (scatter {d_sd:.4}, reported {d_err:.4}), xi = {xi_mean:.2} \
         (scatter {xi_sd:.2}, reported {xi_err:.2}; 2 pi / k_c = {:.2})",
        2.0 * PI / kc
    );
    assert!((d_mean - d).abs() < 3.0 * d_sd / (dims.len() as f64).sqrt());
    assert!(((xi_mean - 2.0 * PI / kc) / (2.0 * PI / kc)).abs() < 0.01);
    // The reported errors are the scatter of the estimates.
    assert!((d_err / d_sd - 1.0).abs() < 0.2);
    assert!((xi_err / xi_sd - 1.0).abs() < 0.2);
}

#[test]
fn scattering_errors_say_what_is_wrong() {
    let cell = Cell::square(10.0);
    let (pos, rad) = ([[0.5, 0.5]], [0.5]);
    let sample = Scatterers::new(cell, &pos, &rad).unwrap();
    let e = intensity_direct(&sample, 0.5).unwrap_err();
    assert!(matches!(e, ScatteringError::EmptyKRange { .. }));
    assert!(e.to_string().contains("empty k range"));
    assert!(matches!(
        Scatterers::new(cell, &[], &[]).unwrap_err(),
        ScatteringError::NoScatterers
    ));
    assert!(matches!(
        Scatterers::new(cell, &pos, &[-1.0]).unwrap_err(),
        ScatteringError::BadRadius { index: 0, .. }
    ));
    assert!(matches!(
        Scatterers::new(cell, &pos, &[0.1, 0.2]).unwrap_err(),
        ScatteringError::LengthMismatch { .. }
    ));
    let bad = FftParams {
        oversampling: 1.0,
        ..FftParams::default()
    };
    assert!(matches!(
        intensity_fft(&sample, 2.0, &bad).unwrap_err(),
        ScatteringError::BadFftParams(_)
    ));
    let modes = intensity_direct(&sample, 4.0).unwrap();
    assert!(matches!(
        shell_average(&modes, 0.0, 10.0).unwrap_err(),
        ScatteringError::BadBinning(_)
    ));
    let shells = shell_average(&modes, smallest_wavenumber(&cell), 10.0).unwrap();
    let e = fit_fractal_dimension(&shells, 100.0, 200.0).unwrap_err();
    assert!(matches!(e, ScatteringError::TooFewShells { got: 0, .. }));
    let fit = fit_fractal_dimension(&shells, 0.5, 4.0).unwrap();
    assert!(matches!(
        blob_size(&shells, 0.1, &fit).unwrap_err(),
        ScatteringError::NoPlateau { .. }
    ));
}

// ---------------------------------------------------------------------------------------------------------
// Structure

#[test]
fn rattlers_are_removed_iteratively() {
    // A triangle 0-1-2 with a dangling chain 2-3-4-5, a square 6-7-8-9 with a disk 11 resting on two of
    // its corners, and an isolated disk 10.
    let mut bonds = vec![
        [0, 1],
        [1, 2],
        [0, 2],
        [2, 3],
        [3, 4],
        [4, 5],
        [6, 7],
        [7, 8],
        [8, 9],
        [6, 9],
        [6, 11],
        [7, 11],
    ];
    let rattlers = |bonds: &[[u32; 2]], m: usize| -> Vec<usize> {
        find_rattlers(12, bonds, m)
            .iter()
            .enumerate()
            .filter(|(_, r)| **r)
            .map(|(i, _)| i)
            .collect()
    };
    assert_eq!(rattlers(&bonds, 2), vec![3, 4, 5, 10]);
    // With three contacts required, the removal cascades through everything.
    assert_eq!(rattlers(&bonds, 3), (0..12).collect::<Vec<_>>());
    assert_eq!(rattlers(&bonds, 1), vec![10]);
    bonds.reverse();
    bonds.swap(0, 5);
    assert_eq!(
        rattlers(&bonds, 2),
        vec![3, 4, 5, 10],
        "independent of the order"
    );
}

/// A crystal whose contacts all carry the normal force `normal_force` (units of F0).
fn loaded_crystal(law: &LawParams, normal_force: f64) -> Packing {
    let overlap = (normal_force + law.adhesion_force) / law.normal_stiffness;
    common::triangular_crystal_of(10, 12, 1.0 - overlap, 0.5)
}

#[test]
fn a_loaded_crystal_has_six_equal_contacts_per_disk_and_obeys_the_identity() {
    let law = LawParams::paper(0.005);
    for normal_force in [2.0, -0.4] {
        let crystal = loaded_crystal(&law, normal_force);
        let report = analyse_structure(&law, &crystal, &StructureParams::default()).unwrap();
        let (c, f, id) = (&report.coordination, &report.forces, &report.identity);
        assert_eq!(c.contacts, 3 * crystal.len());
        assert_eq!(c.coordination, 6.0);
        assert_eq!((c.rattlers, c.coordination_without_rattlers), (0, 6.0));
        assert!((f.mean_normal_force - normal_force).abs() < 1e-9);
        assert!(f.normal_force_std < 1e-9);
        if normal_force > 0.0 {
            assert_eq!(f.compressive_fraction, 1.0);
        } else {
            assert_eq!(f.tensile_fraction, 1.0);
        }
        // F_N / <F_N> = 1 for every contact.
        let h = &f.histogram;
        // (1 is a bin edge: rounding puts each value on either side of it.)
        let bin = h.edges.iter().position(|&e| e == 1.0).unwrap();
        assert_eq!(h.counts[bin - 1] + h.counts[bin], c.contacts);
        // P = (1/2A) sum F_N |l|, with 3N contacts of length b.
        let b = 1.0 - (normal_force + 1.0) / law.normal_stiffness;
        let p = 3.0 * crystal.len() as f64 * normal_force * b / (2.0 * crystal.cell.area());
        assert!((report.pressure - p).abs() < 1e-9 * p.abs());
        // Equal disks: the identity is exact up to the overlap, |l| = 2R (1 - overlap).
        assert!((id.mean_normal_force / id.sample_moments_prediction - 1.0).abs() < 1e-4);
        assert!((id.branch_length_prediction - id.mean_normal_force).abs() < 1e-12);
        // The uniform law's moments, <R^2> / <R> = 7a/18 instead of a/2 for equal disks: 7/9.
        assert!(
            (id.uniform_law_prediction / id.sample_moments_prediction - 7.0 / 9.0).abs() < 1e-12
        );
    }
}

#[test]
fn a_disk_on_a_single_contact_is_a_rattler_with_a_vanishing_force() {
    let law = LawParams::paper(0.0);
    let mut crystal = loaded_crystal(&law, 2.0);
    // Replace disk 25 (inside row 2) by a small disk at rest on its left neighbour 24, at the gap
    // h0 = -F0 / K_N where the elastic force balances adhesion.
    let (nx, vacancy, neighbour) = (10usize, 25usize, 24usize);
    let l = crystal.cell.lengths;
    let small = 0.25;
    let contact_distance = 0.5 + small + law.rest_gap();
    let s = crystal.position[neighbour];
    crystal.position[vacancy] = [s[0] + contact_distance / l[0], s[1]];
    let mut radius = crystal.grains.radius.clone();
    radius[vacancy] = small;
    crystal.grains = Grains::from_radii(radius);
    assert_eq!(vacancy / nx, neighbour / nx);
    let params = StructureParams::default();
    let report = analyse_structure(&law, &crystal, &params).unwrap();
    let (c, f) = (&report.coordination, &report.forces);
    let pairs = interacting_pairs(&law, &crystal);
    let lone = pairs
        .iter()
        .find(|p| p.i as usize == neighbour && p.j as usize == vacancy)
        .expect("the small disk touches its neighbour");
    assert!(
        lone.normal_force.abs() < 1e-9,
        "F_N = {}",
        lone.normal_force
    );
    assert_eq!(
        pairs
            .iter()
            .filter(|p| p.i as usize == vacancy || p.j as usize == vacancy)
            .count(),
        1
    );
    assert_eq!(c.rattlers, 1);
    assert_eq!(c.backbone_contacts, c.contacts - 1);
    assert!(
        (c.coordination_without_rattlers
            - 2.0 * (c.contacts - 1) as f64 / (crystal.len() - 1) as f64)
            .abs()
            < 1e-12
    );
    assert!((f.vanishing_fraction - 1.0 / c.contacts as f64).abs() < 1e-12);
    assert!(
        (f.tensile_fraction + f.vanishing_fraction + f.compressive_fraction - 1.0).abs() < 1e-12
    );
    assert_eq!(
        f.vanishing_threshold,
        params.vanishing_force * report.pressure.max(1.0)
    );
}

#[test]
fn equilibrated_packings_obey_the_mean_force_identity() {
    for (name, mu_r, target) in [
        ("rr-p0.01.json.gz", 0.005, 0.01),
        ("rr-p1.json.gz", 0.005, 1.0),
        ("norr-p0.01.json.gz", 0.0, 0.01),
        ("norr-p1.json.gz", 0.0, 1.0),
    ] {
        let packing = bench_packing(name);
        let law = LawParams::paper(mu_r);
        let params = StructureParams::default();
        let report = analyse_structure(&law, &packing, &params).unwrap();
        let (c, f, id) = (&report.coordination, &report.forces, &report.identity);
        eprintln!(
            "{name}: Phi {:.4}, z {:.3}, z* {:.3}, rattlers {:.3}, tensile {:.3}, vanishing {:.3}, \
             <F_N> {:.5}, 7 pi a P / (9 z Phi) {:.5} (ratio {:.4}), <|l|> / 2<R> {:.4}, \
             branch-length prediction ratio {:.4}",
            report.solid_fraction,
            c.coordination,
            c.coordination_without_rattlers,
            c.rattler_fraction,
            f.tensile_fraction,
            f.vanishing_fraction,
            id.mean_normal_force,
            id.uniform_law_prediction,
            id.mean_normal_force / id.uniform_law_prediction,
            id.mean_branch_length / id.twice_mean_radius,
            id.mean_normal_force / id.branch_length_prediction,
        );
        // The pair forces rebuilt from the state carry the imposed pressure (docs/MODEL.md section 5
        // tolerance: 1e-4 F1 / a on each diagonal stress component).
        assert!((report.pressure - target).abs() < 2e-4 * target.max(1.0));
        assert_eq!(c.contacts, packing.contacts.len());
        // The identity holds to a few per cent. Of what it neglects, large disks have more contacts
        // (<|l|> > 2 <R>) and both that and their larger forces make it overestimate <F_N>.
        let ratio = id.mean_normal_force / id.uniform_law_prediction;
        assert!(ratio < 1.0 && ratio > 0.93, "ratio {ratio}");
        assert!(id.mean_branch_length > id.twice_mean_radius);
        assert!(id.mean_branch_length < 1.03 * id.twice_mean_radius);
        assert!((id.mean_normal_force / id.branch_length_prediction - 1.0).abs() < 0.04);
        // Every backbone disk keeps at least min_contacts force-bearing contacts within the backbone.
        let pairs = interacting_pairs(&law, &packing);
        let bonds: Vec<[u32; 2]> = pairs
            .iter()
            .filter(|p| {
                p.in_contact()
                    && (p.force_magnitude() > f.vanishing_threshold
                        || p.rolling_moment.abs() > f.vanishing_threshold)
            })
            .map(|p| [p.i, p.j])
            .collect();
        let rattler = find_rattlers(packing.len(), &bonds, params.min_contacts);
        let mut degree = vec![0; packing.len()];
        for b in &bonds {
            if !rattler[b[0] as usize] && !rattler[b[1] as usize] {
                degree[b[0] as usize] += 1;
                degree[b[1] as usize] += 1;
            }
        }
        assert!((0..packing.len()).all(|i| rattler[i] || degree[i] >= params.min_contacts));
        assert_eq!(rattler.iter().filter(|r| **r).count(), c.rattlers);
        assert!(c.rattler_fraction < 0.2);
    }
}

// ---------------------------------------------------------------------------------------------------------
// Consolidation fits

/// Parameters of a synthetic consolidation curve (chosen for the tests, not taken from the paper).
#[derive(Clone, Copy)]
struct Truth {
    phi_assembled: f64,
    p0: f64,
    lambda: f64,
    alpha: f64,
    p1: f64,
}

impl Truth {
    fn phi_max(&self) -> f64 {
        1.0 / (1.0 / self.phi_assembled - self.lambda * (self.p1 / self.p0).ln())
    }

    /// The plateau below `P0*`, Eq. 3 (with `Phi_0 = Phi_assembled`) above, on the 26 pressures
    /// `0.01 x 10^(k/8)` of the consolidation protocol, with normal noise of deviation `sigma` on `Phi`.
    fn curve(&self, sigma: f64, seed: u64) -> ConsolidationCurve {
        let mut rng = rand_pcg::Pcg64::new(seed as u128, 77);
        let noise = Normal::new(0.0, sigma.max(1e-300)).unwrap();
        let pressure: Vec<f64> = (0..26).map(|k| 0.01 * 10f64.powf(k as f64 / 8.0)).collect();
        let phi = pressure
            .iter()
            .map(|&p| {
                let clean = if p < self.p0 {
                    self.phi_assembled
                } else {
                    let u = (self.p1 / p).powf(self.alpha);
                    1.0 / (1.0 / self.phi_assembled
                        - self.lambda * (p / self.p0).ln()
                        - self.lambda / self.alpha * (1.0 - (-u).exp()).ln())
                };
                clean
                    + if sigma > 0.0 {
                        noise.sample(&mut rng)
                    } else {
                        0.0
                    }
            })
            .collect();
        ConsolidationCurve::new(pressure, phi).unwrap()
    }
}

const LOOSE: Truth = Truth {
    phi_assembled: 0.48,
    p0: 0.022,
    lambda: 0.3,
    alpha: 1.0,
    p1: 0.4,
};

const STIFF: Truth = Truth {
    phi_assembled: 0.52,
    p0: 0.03,
    lambda: 0.2,
    alpha: 1.2,
    p1: 1.0,
};

fn assembled(t: &Truth) -> AssembledState {
    AssembledState {
        solid_fraction: t.phi_assembled,
        solid_fraction_err: 0.0,
    }
}

#[test]
fn noise_free_curves_are_fitted_exactly() {
    for t in [LOOSE, STIFF] {
        let curve = t.curve(0.0, 0);
        let fit = fit_eq3(&curve, PressureWindow::above(t.p0), &assembled(&t)).unwrap();
        for (got, want, what) in [
            (fit.p0, t.p0, "P0"),
            (fit.lambda, t.lambda, "lambda"),
            (fit.alpha, t.alpha, "alpha"),
            (fit.p1, t.p1, "P1"),
            (fit.phi_max, t.phi_max(), "Phi_max"),
        ] {
            assert!((got / want - 1.0).abs() < 1e-6, "{what}: {got} vs {want}");
        }
        assert!(fit.residual_std < 1e-9);
        // The fitted curve passes through every point above P0*.
        for (p, phi) in curve.pressure.iter().zip(&curve.solid_fraction) {
            if *p >= t.p0 {
                assert!((fit.inverse_solid_fraction(*p) - 1.0 / phi).abs() < 1e-8);
            }
        }
    }
}

#[test]
fn eq3_recovers_known_parameters_from_a_noisy_curve() {
    for (t, seed) in [(LOOSE, 1), (STIFF, 2)] {
        let curve = t.curve(1e-3, seed);
        let fits =
            fit_consolidation(&curve, &assembled(&t), PressureWindow::new(t.p0, 0.1)).unwrap();
        let fit = fits.eq3;
        eprintln!(
            "Eq. 3, noise 1e-3: P0 {:.4} +- {:.4} ({}), lambda {:.4} +- {:.4} ({}), alpha {:.3} +- {:.3} ({}), \
             P1 {:.3} +- {:.3} ({}), Phi_max {:.4} +- {:.4} ({:.4})",
            fit.p0, fit.p0_err, t.p0, fit.lambda, fit.lambda_err, t.lambda, fit.alpha, fit.alpha_err,
            t.alpha, fit.p1, fit.p1_err, t.p1, fit.phi_max, fit.phi_max_err, t.phi_max()
        );
        for (got, err, want, what) in [
            (fit.p0, fit.p0_err, t.p0, "P0"),
            (fit.lambda, fit.lambda_err, t.lambda, "lambda"),
            (fit.alpha, fit.alpha_err, t.alpha, "alpha"),
            (fit.p1, fit.p1_err, t.p1, "P1"),
            (fit.phi_max, fit.phi_max_err, t.phi_max(), "Phi_max"),
        ] {
            assert!(
                (got - want).abs() < 3.5 * err,
                "{what}: {got} +- {err} vs {want}"
            );
            assert!(err > 0.0 && err < 0.2 * want, "{what}: error {err}");
        }
        assert_eq!(fit.phi_0, t.phi_assembled);
        // Eq. 1 on regime II alone finds the same end of the plateau.
        assert!((fits.eq1.p0 - t.p0).abs() < 3.5 * fits.eq1.p0_err);
        assert!((fits.eq1.lambda - t.lambda).abs() < 3.5 * fits.eq1.lambda_err);
    }
}

#[test]
fn eq3_uncertainties_are_the_scatter_of_repeated_fits() {
    let t = LOOSE;
    let runs = 200;
    let mut est: Vec<[f64; 4]> = Vec::new();
    let mut err: Vec<[f64; 4]> = Vec::new();
    for seed in 0..runs {
        let fit = fit_eq3(
            &t.curve(1e-3, 1000 + seed),
            PressureWindow::above(t.p0),
            &assembled(&t),
        )
        .unwrap();
        est.push([fit.lambda, fit.alpha, fit.p1, fit.phi_max]);
        err.push([fit.lambda_err, fit.alpha_err, fit.p1_err, fit.phi_max_err]);
    }
    let truth = [t.lambda, t.alpha, t.p1, t.phi_max()];
    for (k, name) in ["lambda", "alpha", "P1", "Phi_max"].iter().enumerate() {
        let n = runs as f64;
        let mean = est.iter().map(|e| e[k]).sum::<f64>() / n;
        let sd = (est.iter().map(|e| (e[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let reported = err.iter().map(|e| e[k]).sum::<f64>() / n;
        eprintln!("{name}: mean {mean:.4} (true {:.4}), scatter {sd:.4}, mean reported error {reported:.4}", truth[k]);
        assert!((reported / sd - 1.0).abs() < 0.25, "{name}");
        assert!((mean - truth[k]).abs() < 0.3 * sd, "{name}: bias");
    }
}

#[test]
fn eq1_finds_the_end_of_the_plateau_and_the_plasticity_index() {
    // A plateau, then the pure Eq. 1 line.
    let (phi_a, p0, lambda) = (0.47, 0.025, 0.33);
    let mut rng = rand_pcg::Pcg64::new(5, 5);
    let noise = Normal::new(0.0, 1e-3).unwrap();
    let pressure: Vec<f64> = (0..13).map(|k| 0.01 * 10f64.powf(k as f64 / 8.0)).collect();
    let phi: Vec<f64> = pressure
        .iter()
        .map(|&p| {
            let clean = if p < p0 {
                phi_a
            } else {
                1.0 / (1.0 / phi_a - lambda * (p / p0).ln())
            };
            clean + noise.sample(&mut rng)
        })
        .collect();
    let curve = ConsolidationCurve::new(pressure, phi).unwrap();
    let sharp = AssembledState {
        solid_fraction: phi_a,
        solid_fraction_err: 0.0,
    };
    let fit = fit_eq1(&curve, PressureWindow::above(p0), &sharp).unwrap();
    eprintln!(
        "Eq. 1: P0 {:.4} +- {:.4} ({p0}), lambda {:.4} +- {:.4} ({lambda})",
        fit.p0, fit.p0_err, fit.lambda, fit.lambda_err
    );
    assert!((fit.p0 - p0).abs() < 3.0 * fit.p0_err && fit.p0_err < 0.2 * p0);
    assert!((fit.lambda - lambda).abs() < 3.0 * fit.lambda_err && fit.lambda_err < 0.05 * lambda);
    assert_eq!(fit.points, 9);
    // An uncertain plateau makes P0* less certain, not the slope.
    let blurred = AssembledState {
        solid_fraction: phi_a,
        solid_fraction_err: 0.005,
    };
    let fit2 = fit_eq1(&curve, PressureWindow::above(p0), &blurred).unwrap();
    assert!(fit2.p0_err > 2.0 * fit.p0_err);
    assert_eq!((fit2.lambda, fit2.phi_0_err), (fit.lambda, 0.005));
}

#[test]
fn eq2_recovers_the_approach_to_the_largest_solid_fraction() {
    let (phi_max, amplitude, alpha) = (0.79, 0.09, 0.85);
    let mut rng = rand_pcg::Pcg64::new(8, 1);
    let noise = Normal::new(0.0, 5e-4).unwrap();
    let pressure: Vec<f64> = (8..26).map(|k| 0.01 * 10f64.powf(k as f64 / 8.0)).collect();
    let phi: Vec<f64> = pressure
        .iter()
        .map(|&p| 1.0 / (1.0 / phi_max + amplitude * p.powf(-alpha)) + noise.sample(&mut rng))
        .collect();
    let curve = ConsolidationCurve::new(pressure, phi).unwrap();
    let fit = fit_eq2(&curve, PressureWindow::all()).unwrap();
    eprintln!(
        "Eq. 2: Phi_max {:.4} +- {:.4}, A {:.4} +- {:.4}, alpha {:.3} +- {:.3}",
        fit.phi_max, fit.phi_max_err, fit.amplitude, fit.amplitude_err, fit.alpha, fit.alpha_err
    );
    assert!((fit.phi_max - phi_max).abs() < 3.0 * fit.phi_max_err);
    assert!((fit.amplitude - amplitude).abs() < 3.0 * fit.amplitude_err);
    assert!((fit.alpha - alpha).abs() < 3.0 * fit.alpha_err && fit.alpha_err < 0.1);
}

#[test]
fn fits_report_clear_errors() {
    assert!(matches!(
        ConsolidationCurve::new(vec![0.1, 0.2], vec![0.5]).unwrap_err(),
        FitError::LengthMismatch { .. }
    ));
    assert!(matches!(
        ConsolidationCurve::new(vec![0.1, -0.2], vec![0.5, 0.6]).unwrap_err(),
        FitError::BadPressure { index: 1, .. }
    ));
    assert!(matches!(
        ConsolidationCurve::new(vec![0.1, 0.2], vec![0.5, 1.6]).unwrap_err(),
        FitError::BadSolidFraction { index: 1, .. }
    ));
    let curve = LOOSE.curve(1e-3, 3);
    let e = fit_eq3(&curve, PressureWindow::new(1.0, 2.0), &assembled(&LOOSE)).unwrap_err();
    assert!(
        matches!(
            e,
            FitError::TooFewPoints {
                needed: 5,
                got: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("needs at least 5 points"));
    let e = fit_eq1(&curve, PressureWindow::new(0.001, 0.02), &assembled(&LOOSE)).unwrap_err();
    assert!(
        matches!(
            e,
            FitError::NotCompacting { .. } | FitError::TooFewPoints { .. }
        ),
        "{e}"
    );
    let bad = AssembledState {
        solid_fraction: 0.0,
        solid_fraction_err: 0.0,
    };
    assert!(matches!(
        fit_eq1(&curve, PressureWindow::all(), &bad).unwrap_err(),
        FitError::BadAssembled { .. }
    ));
}

#[test]
fn fits_serialise_with_the_expected_field_names() {
    let t = LOOSE;
    let fits = fit_consolidation(
        &t.curve(1e-3, 4),
        &assembled(&t),
        PressureWindow::new(t.p0, 0.1),
    )
    .unwrap();
    let json = serde_json::to_value(fits).unwrap();
    for key in ["p0", "p0_err", "phi_0", "phi_0_err", "lambda", "lambda_err"] {
        assert!(json["eq1"][key].is_number(), "eq1.{key}");
    }
    for key in [
        "p0",
        "p0_err",
        "phi_0",
        "phi_0_err",
        "lambda",
        "lambda_err",
        "phi_max",
        "phi_max_err",
        "alpha",
        "alpha_err",
        "p1",
        "p1_err",
    ] {
        assert!(json["eq3"][key].is_number(), "eq3.{key}");
    }
    let back: cohpack::analysis::fit::ConsolidationFits = serde_json::from_value(json).unwrap();
    assert_eq!(back, fits);
}

/// A contact counts as sliding when its spring is on the Coulomb cap `mu F_e`, as rolling when its
/// moment is on `mu_R F_e`; below the cap, out of contact, or with no elastic force it counts as neither.
#[test]
fn mobilised_contacts_are_those_on_their_caps() {
    use cohpack::analysis::structure::{mobilisation, InteractingPair};
    let law = LawParams::paper(0.005);
    let overlap = 1e-5;
    let elastic = law.normal_stiffness * overlap;
    let pair = |gap: f64, tangential: f64, rolling: f64| InteractingPair {
        i: 0,
        j: 1,
        branch: [1.0, 0.0],
        gap,
        normal_force: 0.0,
        tangential_force: tangential,
        rolling_moment: rolling,
    };
    let coulomb = law.friction * elastic;
    let cap = law.rolling_friction * elastic;
    let pairs = [
        pair(-overlap, coulomb, 0.0),         // sliding
        pair(-overlap, -coulomb, -cap),       // sliding and rolling, negative sense
        pair(-overlap, 0.999 * coulomb, cap), // rolling only
        pair(-overlap, 0.5 * coulomb, 0.5 * cap),
        pair(0.0, 0.0, 0.0),  // touching: no elastic force, no cap
        pair(1e-4, 0.0, 0.0), // a distant attractive pair: not a contact
    ];
    let m = mobilisation(&law, &pairs);
    assert_eq!(m.contacts, 5);
    assert!((m.sliding - 0.4).abs() < 1e-12);
    assert!((m.rolling.unwrap() - 0.4).abs() < 1e-12);
    let without_rolling = mobilisation(&LawParams::paper(0.0), &pairs);
    assert_eq!(without_rolling.rolling, None);
    assert_eq!(mobilisation(&law, &[]).sliding, 0.0);
}

/// Disks of radius 1/2 at real positions `r` in a `lengths` cell (wrapped into it), with the list of
/// the paper's law built.
fn bonded_scene(
    lengths: [f64; 2],
    r: &[[f64; 2]],
) -> (Packing, cohpack::model::neighbors::NeighborList) {
    let s = r
        .iter()
        .map(|p| {
            [
                (p[0] / lengths[0]).rem_euclid(1.0),
                (p[1] / lengths[1]).rem_euclid(1.0),
            ]
        })
        .collect();
    let mut packing = Packing::at_rest(Cell { lengths }, Grains::from_radii(vec![0.5; r.len()]), s);
    let mut list = cohpack::model::neighbors::NeighborList::new(0.1);
    list.build(&mut packing, &LawParams::paper(0.005)).unwrap();
    (packing, list)
}

/// A straight chain of `n` disks, `spacing` apart (bonded), from `start` along x.
fn chain(start: [f64; 2], n: usize, spacing: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| [start[0] + k as f64 * spacing, start[1]])
        .collect()
}

/// A chain's radius of gyration is `d^2 (n^2 - 1) / 12 + R^2 / 2`, also when it crosses the cell's edge;
/// a chain that closes on itself around the periodic cell has none and is left out, and so are clusters
/// below the size asked for.
#[test]
fn cluster_shapes_unwrap_each_cluster_through_its_bonds() {
    use cohpack::model::clusters::cluster_shapes;
    let d = 1.0 - 1e-4;
    let range = LawParams::paper(0.005).adhesion_range;
    let expected = (d * d * 24.0 / 12.0 + 0.125f64).sqrt();
    // Inside the cell, across its x edge (twice, once near the y edge), and a chain too short.
    let mut r = chain([10.0, 10.0], 5, d);
    r.extend(chain([37.5, 20.0], 5, d));
    r.extend(chain([37.5, 39.6], 5, d));
    r.extend(chain([5.0, 30.0], 3, d));
    let (p, list) = bonded_scene([40.0, 40.0], &r);
    let shapes = cluster_shapes(&p, &list, range, 4);
    assert_eq!(shapes.len(), 3, "{shapes:?}");
    for s in &shapes {
        assert_eq!(s.disks, 5);
        assert!(
            (s.radius_of_gyration - expected).abs() < 1e-9 * expected,
            "{s:?}"
        );
        assert!((s.mass - 5.0 * p.grains.mass[0]).abs() < 1e-12);
    }
    assert_eq!(cluster_shapes(&p, &list, range, 2).len(), 4);
    // A ring: 12 disks around a cell 12 d wide.
    let ring = chain([0.2, 3.0], 12, d);
    let (p, list) = bonded_scene([12.0 * d, 6.0], &ring);
    assert!(cluster_shapes(&p, &list, range, 2).is_empty());
}

/// The mass-radius fit gives `d_F = 1` on straight chains and `d_F = 2` on compact square blocks.
#[test]
fn the_mass_radius_dimension_of_chains_is_one_and_of_blocks_two() {
    use cohpack::analysis::aggregates::mass_radius_dimension;
    use cohpack::model::clusters::cluster_shapes;
    let d = 1.0 - 1e-4;
    let range = LawParams::paper(0.005).adhesion_range;
    let mut chains = Vec::new();
    for (row, n) in [10, 14, 20, 28, 40].into_iter().enumerate() {
        chains.extend(chain([5.0, 5.0 + 5.0 * row as f64], n, d));
    }
    let (p, list) = bonded_scene([100.0, 100.0], &chains);
    let fit = mass_radius_dimension(&cluster_shapes(&p, &list, range, 10), 10).unwrap();
    assert_eq!(fit.clusters, 5);
    assert!((fit.fractal_dimension - 1.0).abs() < 0.01, "{fit:?}");
    let mut blocks = Vec::new();
    let mut x0 = 5.0;
    for k in [4usize, 6, 8, 11, 16] {
        for a in 0..k {
            blocks.extend(chain([x0, 5.0 + a as f64 * d], k, d));
        }
        x0 += k as f64 + 5.0;
    }
    let (p, list) = bonded_scene([100.0, 100.0], &blocks);
    let fit = mass_radius_dimension(&cluster_shapes(&p, &list, range, 10), 10).unwrap();
    assert_eq!(fit.clusters, 5);
    assert!((fit.fractal_dimension - 2.0).abs() < 0.03, "{fit:?}");
    assert!(fit.fractal_dimension_err < 0.03, "{fit:?}");
    // Clusters of one size only: no range, no fit.
    let same: Vec<[f64; 2]> = (0..4)
        .flat_map(|row| chain([5.0, 5.0 + 5.0 * row as f64], 12, d))
        .collect();
    let (p, list) = bonded_scene([100.0, 100.0], &same);
    assert!(mass_radius_dimension(&cluster_shapes(&p, &list, range, 10), 10).is_none());
}
