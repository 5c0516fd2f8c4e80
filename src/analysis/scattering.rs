//! The scattering intensity of a packing, its fractal dimension and its blob size (docs/MODEL.md section 8).
//!
//! # What is computed
//! The intensity per unit area on the reciprocal lattice of the periodic cell,
//! `I(k) = |S(k)|^2 / A` with `S(k) = sum_j pi R_j^2 [2 J1(k R_j) / (k R_j)] exp(-i k.r_j)`,
//! `k = 2 pi (m1 / L1, m2 / L2)`, `A = L1 L2`. `S` is the Fourier transform of the indicator of the solid
//! (each disk's transform is its area times the disk form factor `F(x) = 2 J1(x)/x`). As the density is
//! real, `I(-k) = I(k)`: only the half lattice `m1 > 0`, or `m1 = 0` and `m2 > 0`, is computed, each pair
//! `+-k` once; `k = 0` (the forward intensity `(sum pi R^2)^2 / A`) is left out. Modes with
//! `|k| <= k_max` are averaged over logarithmically spaced shells of `|k|` ([`shell_average`]).
//!
//! # Two routes
//! - [`intensity_direct`]: the exact sum, `O(N x modes)`. Columns of constant `m1` run in parallel (rayon);
//!   each column is summed over disks in index order and the columns are gathered in order, so the
//!   result does not depend on the number of threads. Phases advance along a column by one complex
//!   multiplication per mode (relative drift below `1e-13` over the few hundred modes of a column).
//! - [`intensity_fft`]: a non-uniform FFT for large `N`. The form factor depends on `R_j`, so it is first
//!   interpolated in `R` by a polynomial through `p` Chebyshev nodes `R_m` on `[R_min, R_max]`:
//!   `F(k R_j) ~ sum_m l_m(R_j) F(k R_m)` (`l_m` the Lagrange basis), whence
//!   `S(k) ~ sum_m F(|k| R_m) G_m(k)` with `G_m(k) = sum_j pi R_j^2 l_m(R_j) exp(-i k.r_j)`, the
//!   transform of point weights. Because `|d^n F / dx^n| <= 1`, the interpolation error is at most
//!   `2 (k_max (R_max - R_min) / 4)^p / p!`; `p` is the smallest number meeting
//!   [`FftParams::form_factor_tolerance`] (13 nodes for diameters in `[a/2, a]` and `k_max = 4 pi / a`;
//!   one node for equal disks, where it is exact). Each `G_m` is computed by Gaussian gridding
//!   (Greengard & Lee, SIAM Rev. 46, 443 (2004)): every weight is spread onto a regular `n1 x n2` grid
//!   (whose reciprocal lattice is the cell's) with the kernel `exp(-u^2 / (4 tau))` (`u` in grid spacings,
//!   truncated to `2M` points per dimension), the grid is transformed by a real-to-complex FFT
//!   (`realfft`/`rustfft`), and the result divided by the kernel's transform
//!   `4 pi tau exp(-tau (theta_1^2 + theta_2^2))`, `theta_d = 2 pi m_d / n_d`. The grid is oversampled:
//!   its Nyquist wavenumber `pi n_d / L_d` is at least `sigma k_max` (`sigma = 2` by default), and
//!   `tau = M sigma / (4 pi (sigma - 1/2))`. The truncation and aliasing errors then fall like
//!   `exp(-pi M (1 - 1/(2 sigma - 1)))` relative to `sum_j |w_j|`. With the defaults (`M = 8`,
//!   `sigma = 2`) the two routes agree on every mode below `k_max` to `2e-8` of the rms amplitude for a
//!   polydisperse gas of 500 disks (shell averages to `4e-9`), to `1e-9` of `(pi R^2)^2 / A` for one disk
//!   and to `1e-10` on the Bragg peaks of a crystal; with `M = 3`, `sigma = 1.5` the error grows to
//!   `5e-3` (tests in `tests/analysis.rs`). Rows and columns of the FFT run in parallel, each in a fixed
//!   order: deterministic too.
//!
//! # Bessel function
//! [`bessel_j1`] and [`disk_form_factor`] are hand-written: the power series of `2 J1(x)/x` in `x^2/4`
//! (33 terms, Horner) for `|x| <= 12`, where cancellation costs at most three digits, and Hankel's
//! asymptotic expansion, stopped at its smallest term, beyond. Absolute error below `1e-11` everywhere
//! (tested against reference values and the integral `J1(x) = (1/pi) int_0^pi cos(t - x sin t) dt`).
//!
//! # Fractal dimension and blob size
//! In the fractal range `2 pi / xi << k << 2 pi / a`, `I ~ k^(-d_F)`. [`fit_fractal_dimension`] fits
//! `ln I = ln B - d_F ln k` by unweighted least squares over the shells with `k` in a range the caller
//! chooses; the uncertainty of `d_F` is the standard error of the slope from the residual variance
//! `s^2 = RSS / (n - 2)`. The residuals of a real spectrum are correlated (log-periodic for a
//! deterministic fractal), so this error is a measure of the scatter about the line, not a guarantee.
//! [`blob_size`] defines the blob size by the crossover: the plateau level `I_0` is the geometric mean of
//! the shells with `k <= k_plateau` (the caller's choice), the crossover wavenumber `k_c` is where the
//! plateau meets the fitted power law, `I_0 = B k_c^(-d_F)`, and `xi = 2 pi / k_c`. Its uncertainty
//! propagates those of `ln B`, `d_F` (with their covariance) and `ln I_0` (standard error of the mean).

use crate::analysis::fit::line_fit;
use crate::model::cell::wrap_unit;
use crate::model::{Cell, Packing};
use rayon::prelude::*;
use realfft::RealFftPlanner;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Why a scattering analysis cannot be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScatteringError {
    #[error("no scatterers: the sample holds no disks")]
    NoScatterers,
    #[error("{positions} positions for {radii} radii")]
    LengthMismatch { positions: usize, radii: usize },
    #[error("radius of disk {index} is {radius} (expected finite and >= 0)")]
    BadRadius { index: usize, radius: f64 },
    #[error("position of disk {index} is not finite")]
    BadPosition { index: usize },
    #[error("cell lengths {lengths:?} must be finite and positive")]
    BadCell { lengths: [f64; 2] },
    #[error(
        "empty k range: k_max = {k_max} is below the smallest wavenumber {k_min} of the cell's \
         reciprocal lattice (2 pi / max(L1, L2))"
    )]
    EmptyKRange { k_max: f64, k_min: f64 },
    #[error("bad shell binning: {0}")]
    BadBinning(String),
    #[error(
        "too few shells with positive intensity in k = [{k_lo}, {k_hi}] for a power-law fit: \
         {got} (need at least {needed})"
    )]
    TooFewShells {
        k_lo: f64,
        k_hi: f64,
        got: usize,
        needed: usize,
    },
    #[error("no shell with positive intensity at k <= {k_max} to set the plateau level")]
    NoPlateau { k_max: f64 },
    #[error("FFT parameters: {0}")]
    BadFftParams(String),
}

// ---------------------------------------------------------------------------------------------------------
// Bessel function and disk form factor

/// Number of terms of the power series kept (enough for `|x| <= SERIES_LIMIT` to `1e-17`).
const SERIES_TERMS: usize = 33;
/// Largest `|x|` evaluated by the power series.
const SERIES_LIMIT: f64 = 12.0;

/// `c_m = (-1)^m / (m! (m+1)!)`: `2 J1(x) / x = sum_m c_m (x^2/4)^m`.
const SERIES: [f64; SERIES_TERMS] = {
    let mut c = [0.0; SERIES_TERMS];
    c[0] = 1.0;
    let mut m = 1;
    while m < SERIES_TERMS {
        c[m] = -c[m - 1] / ((m * (m + 1)) as f64);
        m += 1;
    }
    c
};

/// Horner evaluation of the first `terms` terms of the series at `t = x^2/4`.
#[inline(always)]
fn form_factor_series(t: f64, terms: usize) -> f64 {
    let mut s = 0.0;
    for &c in SERIES[..terms].iter().rev() {
        s = s * t + c;
    }
    s
}

/// Fewest series terms for `2 J1(x)/x` to `1e-17` absolute at `t = x^2 / 4 <= t_max`.
fn series_terms(t_max: f64) -> usize {
    let mut term = 1.0f64;
    for m in 1..SERIES_TERMS {
        term *= t_max / ((m * (m + 1)) as f64);
        if (m * m) as f64 > t_max && term < 1e-17 {
            return m;
        }
    }
    SERIES_TERMS
}

/// Hankel's asymptotic expansion of `J1(x)` for large `x > 0`, stopped at its smallest term.
fn j1_asymptotic(x: f64) -> f64 {
    let mu = 4.0;
    let z = 8.0 * x;
    let (mut p, mut q) = (1.0, 0.0);
    let mut a = 1.0f64;
    let mut smallest = f64::INFINITY;
    for k in 1..80usize {
        let odd = (2 * k - 1) as f64;
        a *= (mu - odd * odd) / (k as f64 * z);
        if a.abs() >= smallest {
            break;
        }
        smallest = a.abs();
        match k % 4 {
            1 => q += a,
            2 => p -= a,
            3 => q -= a,
            _ => p += a,
        }
        if smallest < 1e-18 {
            break;
        }
    }
    let chi = x - 0.75 * PI;
    (2.0 / (PI * x)).sqrt() * (p * chi.cos() - q * chi.sin())
}

/// The Bessel function of the first kind of order one, `J1(x)` (absolute error below `1e-11`).
pub fn bessel_j1(x: f64) -> f64 {
    let ax = x.abs();
    if ax <= SERIES_LIMIT {
        0.5 * x * form_factor_series(0.25 * x * x, SERIES_TERMS)
    } else {
        x.signum() * j1_asymptotic(ax)
    }
}

/// The disk form factor `F(x) = 2 J1(x) / x`, `F(0) = 1`: the Fourier transform of a uniform disk of
/// radius `R` at wavenumber `k` is `pi R^2 F(k R)`.
pub fn disk_form_factor(x: f64) -> f64 {
    let ax = x.abs();
    if ax <= SERIES_LIMIT {
        form_factor_series(0.25 * ax * ax, SERIES_TERMS)
    } else {
        2.0 * j1_asymptotic(ax) / ax
    }
}

// ---------------------------------------------------------------------------------------------------------
// Samples and modes

/// What scatters: disks of radii `radius` at reduced positions `position` in a periodic cell.
/// A radius of zero is allowed (a point of zero weight); tiny disks stand for points.
#[derive(Clone, Copy, Debug)]
pub struct Scatterers<'a> {
    pub cell: Cell,
    pub position: &'a [[f64; 2]],
    pub radius: &'a [f64],
}

impl<'a> Scatterers<'a> {
    /// Check and wrap the data.
    pub fn new(
        cell: Cell,
        position: &'a [[f64; 2]],
        radius: &'a [f64],
    ) -> Result<Self, ScatteringError> {
        if !cell.lengths.iter().all(|l| l.is_finite() && *l > 0.0) {
            return Err(ScatteringError::BadCell {
                lengths: cell.lengths,
            });
        }
        if position.len() != radius.len() {
            return Err(ScatteringError::LengthMismatch {
                positions: position.len(),
                radii: radius.len(),
            });
        }
        if radius.is_empty() {
            return Err(ScatteringError::NoScatterers);
        }
        if let Some(index) = radius.iter().position(|r| !(r.is_finite() && *r >= 0.0)) {
            return Err(ScatteringError::BadRadius {
                index,
                radius: radius[index],
            });
        }
        if let Some(index) = position
            .iter()
            .position(|s| !(s[0].is_finite() && s[1].is_finite()))
        {
            return Err(ScatteringError::BadPosition { index });
        }
        Ok(Scatterers {
            cell,
            position,
            radius,
        })
    }

    /// The disks of a packing.
    pub fn from_packing(packing: &'a Packing) -> Result<Self, ScatteringError> {
        Self::new(packing.cell, &packing.position, &packing.grains.radius)
    }

    pub fn len(&self) -> usize {
        self.radius.len()
    }

    pub fn is_empty(&self) -> bool {
        self.radius.is_empty()
    }
}

/// One mode `k = 2 pi (m1 / L1, m2 / L2)` of the half lattice with its intensity per unit area.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// `[m1, m2]`.
    pub index: [i32; 2],
    /// `|k|` (units of `1/a`).
    pub wavenumber: f64,
    /// `I(k) = |S(k)|^2 / A` (units of `a^2`).
    pub intensity: f64,
}

/// A column `m1` of the half lattice, `m2` from `m2_lo` to `m2_hi`.
#[derive(Clone, Copy, Debug)]
struct Column {
    m1: i32,
    m2_lo: i32,
    m2_hi: i32,
}

impl Column {
    fn len(&self) -> usize {
        (self.m2_hi - self.m2_lo + 1) as usize
    }
}

/// Smallest nonzero wavenumber of the cell's reciprocal lattice, `2 pi / max(L1, L2)`.
pub fn smallest_wavenumber(cell: &Cell) -> f64 {
    2.0 * PI / cell.lengths[0].max(cell.lengths[1])
}

/// The half lattice `m1 > 0, or m1 = 0 and m2 > 0`, with `|k| <= k_max`, column by column.
fn half_lattice(cell: &Cell, k_max: f64) -> Result<Vec<Column>, ScatteringError> {
    let k_min = smallest_wavenumber(cell);
    if !(k_max.is_finite() && k_max >= k_min) {
        return Err(ScatteringError::EmptyKRange { k_max, k_min });
    }
    let [l1, l2] = cell.lengths;
    let (q1, q2) = (2.0 * PI / l1, 2.0 * PI / l2);
    let m1_max = (k_max / q1).floor() as i32;
    let mut columns = Vec::with_capacity(m1_max as usize + 1);
    for m1 in 0..=m1_max {
        let k1 = q1 * m1 as f64;
        let rest = k_max * k_max - k1 * k1;
        if rest < 0.0 {
            break;
        }
        let mut m2_max = (rest.sqrt() / q2).floor() as i32;
        // Guard the rounding at the edge: |k| <= k_max exactly.
        while m2_max > 0 && k1 * k1 + (q2 * m2_max as f64).powi(2) > k_max * k_max {
            m2_max -= 1;
        }
        let m2_lo = if m1 == 0 { 1 } else { -m2_max };
        if m2_lo <= m2_max {
            columns.push(Column {
                m1,
                m2_lo,
                m2_hi: m2_max,
            });
        }
    }
    if columns.is_empty() {
        return Err(ScatteringError::EmptyKRange { k_max, k_min });
    }
    Ok(columns)
}

/// Number of modes of the half lattice with `|k| <= k_max`.
pub fn mode_count(cell: &Cell, k_max: f64) -> Result<usize, ScatteringError> {
    Ok(half_lattice(cell, k_max)?.iter().map(Column::len).sum())
}

fn modes_from_amplitudes(cell: &Cell, columns: &[Column], amplitude: &[Complex64]) -> Vec<Mode> {
    let [l1, l2] = cell.lengths;
    let inv_area = 1.0 / cell.area();
    let mut out = Vec::with_capacity(amplitude.len());
    let mut it = amplitude.iter();
    for c in columns {
        let k1 = 2.0 * PI * c.m1 as f64 / l1;
        for m2 in c.m2_lo..=c.m2_hi {
            let k2 = 2.0 * PI * m2 as f64 / l2;
            let s = it.next().expect("one amplitude per mode");
            out.push(Mode {
                index: [c.m1, m2],
                wavenumber: (k1 * k1 + k2 * k2).sqrt(),
                intensity: s.norm_sqr() * inv_area,
            });
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------------------
// Direct sum

/// `I(k)` on every mode of the half lattice with `|k| <= k_max`, by the exact direct sum (see the
/// module docs). Modes come column by column (`m1` ascending, then `m2` ascending).
pub fn intensity_direct(sample: &Scatterers, k_max: f64) -> Result<Vec<Mode>, ScatteringError> {
    let amplitude = amplitude_direct(sample, k_max)?;
    let columns = half_lattice(&sample.cell, k_max)?;
    Ok(modes_from_amplitudes(&sample.cell, &columns, &amplitude))
}

/// The amplitudes `S(k)` of [`intensity_direct`], in the same order.
pub fn amplitude_direct(
    sample: &Scatterers,
    k_max: f64,
) -> Result<Vec<Complex64>, ScatteringError> {
    let columns = half_lattice(&sample.cell, k_max)?;
    let [l1, l2] = sample.cell.lengths;
    let weight: Vec<f64> = sample.radius.iter().map(|r| PI * r * r).collect();
    let quarter_r2: Vec<f64> = sample.radius.iter().map(|r| 0.25 * r * r).collect();
    let r_max = sample.radius.iter().cloned().fold(0.0, f64::max);
    let x_max = k_max * r_max;
    // Within the series' range every form factor is one Horner chain of a fixed length.
    let terms = (x_max <= SERIES_LIMIT).then(|| series_terms(0.25 * x_max * x_max));
    let per_column: Vec<Vec<Complex64>> = columns
        .par_iter()
        .map(|c| {
            let len = c.len();
            let k1 = 2.0 * PI * c.m1 as f64 / l1;
            let k2: Vec<f64> = (c.m2_lo..=c.m2_hi)
                .map(|m2| {
                    let k2 = 2.0 * PI * m2 as f64 / l2;
                    k1 * k1 + k2 * k2
                })
                .collect();
            let mut re = vec![0.0; len];
            let mut im = vec![0.0; len];
            for (j, s) in sample.position.iter().enumerate() {
                let turns = (c.m1 as f64 * s[0]).fract() + (c.m2_lo as f64 * s[1]).fract();
                let (sin0, cos0) = (-2.0 * PI * turns).sin_cos();
                let (sin_step, cos_step) = (-2.0 * PI * s[1]).sin_cos();
                let (mut pr, mut pi) = (cos0, sin0);
                let (w, q) = (weight[j], quarter_r2[j]);
                let r = sample.radius[j];
                for idx in 0..len {
                    let f = match terms {
                        Some(t) => form_factor_series(k2[idx] * q, t),
                        None => disk_form_factor(k2[idx].sqrt() * r),
                    };
                    let a = w * f;
                    re[idx] += a * pr;
                    im[idx] += a * pi;
                    let next = pr * cos_step - pi * sin_step;
                    pi = pr * sin_step + pi * cos_step;
                    pr = next;
                }
            }
            re.into_iter()
                .zip(im)
                .map(|(r, i)| Complex64::new(r, i))
                .collect()
        })
        .collect();
    Ok(per_column.into_iter().flatten().collect())
}

// ---------------------------------------------------------------------------------------------------------
// FFT route

/// Parameters of the FFT route (see the module docs for the error they give).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FftParams {
    /// Half width `M` of the Gaussian spreading kernel, in grid spacings (`2M` points per dimension).
    pub kernel_half_width: usize,
    /// Oversampling `sigma > 1`: the grid's Nyquist wavenumber is at least `sigma k_max`.
    pub oversampling: f64,
    /// Bound on the error of the interpolation of the form factor in `R` (absolute, `F(0) = 1`).
    pub form_factor_tolerance: f64,
}

impl Default for FftParams {
    fn default() -> Self {
        FftParams {
            kernel_half_width: 8,
            oversampling: 2.0,
            form_factor_tolerance: 1e-10,
        }
    }
}

/// The grid of the FFT route for a cell and `k_max`: `[n1, n2]`, sizes with factors 2, 3, 5 and 7 only.
pub fn fft_grid(cell: &Cell, k_max: f64, params: &FftParams) -> [usize; 2] {
    cell.lengths.map(|l| {
        let needed = (params.oversampling * k_max * l / PI).ceil() as usize;
        smooth_size(needed.max(2 * params.kernel_half_width + 2))
    })
}

/// The smallest even number `>= n` whose prime factors are 2, 3, 5 and 7.
fn smooth_size(n: usize) -> usize {
    let mut m = n.max(2);
    loop {
        if m.is_multiple_of(2) {
            let mut r = m;
            for p in [2, 3, 5, 7] {
                while r.is_multiple_of(p) {
                    r /= p;
                }
            }
            if r == 1 {
                return m;
            }
        }
        m += 1;
    }
}

/// Chebyshev nodes in `R` for the interpolation of the form factor (see the module docs).
fn radius_nodes(
    r_lo: f64,
    r_hi: f64,
    k_max: f64,
    tolerance: f64,
) -> Result<Vec<f64>, ScatteringError> {
    let width = r_hi - r_lo;
    if width <= 0.0 {
        return Ok(vec![r_lo]);
    }
    let ratio = k_max * width / 4.0;
    let mut bound = 2.0;
    for n in 1..=64usize {
        bound *= ratio / n as f64;
        if bound <= tolerance {
            let mid = 0.5 * (r_lo + r_hi);
            let half = 0.5 * width;
            return Ok((0..n)
                .map(|m| mid + half * (PI * (2 * m + 1) as f64 / (2 * n) as f64).cos())
                .collect());
        }
    }
    Err(ScatteringError::BadFftParams(format!(
        "the form factor cannot be interpolated to {tolerance:e} with 64 nodes for radii in \
         [{r_lo}, {r_hi}] up to k = {k_max}: use the direct route"
    )))
}

/// Lagrange basis `l_m(r)` of the nodes.
fn lagrange_basis(nodes: &[f64], r: f64, out: &mut [f64]) {
    for (m, (o, &xm)) in out.iter_mut().zip(nodes).enumerate() {
        let mut l = 1.0;
        for (i, &xi) in nodes.iter().enumerate() {
            if i != m {
                l *= (r - xi) / (xm - xi);
            }
        }
        *o = l;
    }
}

/// `I(k)` on the same modes as [`intensity_direct`], by the FFT route (see the module docs).
pub fn intensity_fft(
    sample: &Scatterers,
    k_max: f64,
    params: &FftParams,
) -> Result<Vec<Mode>, ScatteringError> {
    let amplitude = amplitude_fft(sample, k_max, params)?;
    let columns = half_lattice(&sample.cell, k_max)?;
    Ok(modes_from_amplitudes(&sample.cell, &columns, &amplitude))
}

/// The amplitudes `S(k)` of [`intensity_fft`], in the same order.
pub fn amplitude_fft(
    sample: &Scatterers,
    k_max: f64,
    params: &FftParams,
) -> Result<Vec<Complex64>, ScatteringError> {
    if params.kernel_half_width < 2 || params.kernel_half_width > 32 {
        return Err(ScatteringError::BadFftParams(format!(
            "kernel_half_width = {} (expected 2 to 32)",
            params.kernel_half_width
        )));
    }
    if !(params.oversampling.is_finite() && params.oversampling > 1.0) {
        return Err(ScatteringError::BadFftParams(format!(
            "oversampling = {} (expected > 1)",
            params.oversampling
        )));
    }
    if params.form_factor_tolerance.is_nan() || params.form_factor_tolerance <= 0.0 {
        return Err(ScatteringError::BadFftParams(format!(
            "form_factor_tolerance = {} (expected > 0)",
            params.form_factor_tolerance
        )));
    }
    let columns = half_lattice(&sample.cell, k_max)?;
    let cell = sample.cell;
    let [l1, l2] = cell.lengths;
    let [n1, n2] = fft_grid(&cell, k_max, params);
    let half_width = params.kernel_half_width;
    let width = 2 * half_width;
    let sigma = params.oversampling;
    let tau = half_width as f64 * sigma / (4.0 * PI * (sigma - 0.5));

    // Separable kernel weights of every disk, shared by all nodes.
    let kernel = |u: f64, n: usize, first: &mut usize, g: &mut [f64]| {
        let base = u.floor() as isize - half_width as isize + 1;
        *first = base.rem_euclid(n as isize) as usize;
        for (a, ga) in g.iter_mut().enumerate() {
            let d = u - (base + a as isize) as f64;
            *ga = (-d * d / (4.0 * tau)).exp();
        }
    };
    let n = sample.len();
    let mut first = vec![[0usize; 2]; n];
    let mut gx = vec![0.0; n * width];
    let mut gy = vec![0.0; n * width];
    for (j, s) in sample.position.iter().enumerate() {
        let (u1, u2) = (wrap_unit(s[0]) * n1 as f64, wrap_unit(s[1]) * n2 as f64);
        kernel(
            u1,
            n1,
            &mut first[j][0],
            &mut gx[j * width..(j + 1) * width],
        );
        kernel(
            u2,
            n2,
            &mut first[j][1],
            &mut gy[j * width..(j + 1) * width],
        );
    }

    let r_lo = sample.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    let r_hi = sample.radius.iter().cloned().fold(0.0, f64::max);
    let nodes = radius_nodes(r_lo, r_hi, k_max, params.form_factor_tolerance)?;
    let mut basis = vec![0.0; nodes.len()];
    let mut node_weight = vec![vec![0.0; n]; nodes.len()];
    for (j, &r) in sample.radius.iter().enumerate() {
        lagrange_basis(&nodes, r, &mut basis);
        for (m, l) in basis.iter().enumerate() {
            node_weight[m][j] = PI * r * r * l;
        }
    }

    let r2c = RealFftPlanner::<f64>::new().plan_fft_forward(n1);
    let c2c = FftPlanner::<f64>::new().plan_fft_forward(n2);
    let h1 = n1 / 2 + 1;
    let mut grid = vec![0.0; n1 * n2];
    let mut spectrum = vec![Complex64::new(0.0, 0.0); n2 * h1];
    let total: usize = columns.iter().map(Column::len).sum();
    let mut amplitude = vec![Complex64::new(0.0, 0.0); total];

    for (m, r_node) in nodes.iter().enumerate() {
        // Spread the node's point weights (sequential: a fixed order of the sums).
        grid.iter_mut().for_each(|g| *g = 0.0);
        for j in 0..n {
            let w = node_weight[m][j];
            if w == 0.0 {
                continue;
            }
            let [f1, f2] = first[j];
            let gxj = &gx[j * width..(j + 1) * width];
            for (b, gyb) in gy[j * width..(j + 1) * width].iter().enumerate() {
                let row = (f2 + b) % n2;
                let wy = w * gyb;
                let cells = &mut grid[row * n1..(row + 1) * n1];
                for (a, gxa) in gxj.iter().enumerate() {
                    cells[(f1 + a) % n1] += wy * gxa;
                }
            }
        }
        // Real-to-complex along dimension 1, row by row.
        grid.par_chunks_mut(n1)
            .zip(spectrum.par_chunks_mut(h1))
            .for_each_init(
                || r2c.make_scratch_vec(),
                |scratch, (row, out)| {
                    r2c.process_with_scratch(row, out, scratch)
                        .expect("row and spectrum lengths match the plan");
                },
            );
        // Complex FFT along dimension 2 for the columns that hold modes; deconvolve the kernel.
        let per_column: Vec<Vec<Complex64>> = columns
            .par_iter()
            .map_init(
                || {
                    (
                        vec![Complex64::new(0.0, 0.0); n2],
                        vec![Complex64::new(0.0, 0.0); c2c.get_inplace_scratch_len()],
                    )
                },
                |(buffer, scratch), c| {
                    for (i2, b) in buffer.iter_mut().enumerate() {
                        *b = spectrum[i2 * h1 + c.m1 as usize];
                    }
                    c2c.process_with_scratch(buffer, scratch);
                    let theta1 = 2.0 * PI * c.m1 as f64 / n1 as f64;
                    let k1 = 2.0 * PI * c.m1 as f64 / l1;
                    (c.m2_lo..=c.m2_hi)
                        .map(|m2| {
                            let theta2 = 2.0 * PI * m2 as f64 / n2 as f64;
                            let kernel_transform =
                                4.0 * PI * tau * (-tau * (theta1 * theta1 + theta2 * theta2)).exp();
                            let k2 = 2.0 * PI * m2 as f64 / l2;
                            let form = disk_form_factor((k1 * k1 + k2 * k2).sqrt() * r_node);
                            buffer[m2.rem_euclid(n2 as i32) as usize] * (form / kernel_transform)
                        })
                        .collect()
                },
            )
            .collect();
        for (acc, v) in amplitude.iter_mut().zip(per_column.into_iter().flatten()) {
            *acc += v;
        }
    }
    Ok(amplitude)
}

// ---------------------------------------------------------------------------------------------------------
// Shells and the whole spectrum

/// A shell of `|k|`: the modes with `k_lo <= |k| < k_hi`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Shell {
    pub k_lo: f64,
    pub k_hi: f64,
    /// Mean `|k|` of the shell's modes.
    pub k: f64,
    /// Mean `I(k)` over the shell's modes.
    pub intensity: f64,
    /// Standard error of that mean (zero for a single mode).
    pub intensity_err: f64,
    pub modes: usize,
}

/// Average the modes over shells `k_min 10^(b / bins_per_decade) <= |k| < k_min 10^((b+1) /
/// bins_per_decade)`; modes below `k_min` are left out, empty shells are skipped.
pub fn shell_average(
    modes: &[Mode],
    k_min: f64,
    bins_per_decade: f64,
) -> Result<Vec<Shell>, ScatteringError> {
    if !(k_min.is_finite() && k_min > 0.0) {
        return Err(ScatteringError::BadBinning(format!(
            "k_min = {k_min} (expected > 0)"
        )));
    }
    if !(bins_per_decade.is_finite() && bins_per_decade > 0.0) {
        return Err(ScatteringError::BadBinning(format!(
            "bins_per_decade = {bins_per_decade} (expected > 0)"
        )));
    }
    let bpd = bins_per_decade;
    // (count, sum k, sum I, sum I^2) per bin, summed in mode order.
    let mut bins: Vec<(usize, f64, f64, f64)> = Vec::new();
    for m in modes {
        if m.wavenumber < k_min {
            continue;
        }
        // A mode on an edge (to rounding) belongs to the upper shell.
        let b = (bpd * (m.wavenumber / k_min).log10() + 1e-9).floor() as usize;
        if b >= bins.len() {
            bins.resize(b + 1, (0, 0.0, 0.0, 0.0));
        }
        let e = &mut bins[b];
        e.0 += 1;
        e.1 += m.wavenumber;
        e.2 += m.intensity;
        e.3 += m.intensity * m.intensity;
    }
    Ok(bins
        .iter()
        .enumerate()
        .filter(|(_, e)| e.0 > 0)
        .map(|(b, &(count, sk, si, si2))| {
            let c = count as f64;
            let mean = si / c;
            let err = if count > 1 {
                ((si2 / c - mean * mean).max(0.0) * c / (c - 1.0) / c).sqrt()
            } else {
                0.0
            };
            Shell {
                k_lo: k_min * 10f64.powf(b as f64 / bpd),
                k_hi: k_min * 10f64.powf((b + 1) as f64 / bpd),
                k: sk / c,
                intensity: mean,
                intensity_err: err,
                modes: count,
            }
        })
        .collect())
}

/// The incoherent (self) part of the intensity, `I_self(k) = sum_j (pi R_j^2 F(k R_j))^2 / A`: what
/// `I(k)` tends to where the phases of distinct disks are uncorrelated (large `k`, or an ideal gas).
/// The fractal law describes the interference part `I - I_self` (the pair correlations): the fractal
/// range of a spectrum is where `I >> I_self`.
pub fn incoherent_intensity(sample: &Scatterers, k: f64) -> f64 {
    sample
        .radius
        .iter()
        .map(|r| (PI * r * r * disk_form_factor(k * r)).powi(2))
        .sum::<f64>()
        / sample.cell.area()
}

/// The shells with the incoherent intensity at each shell's mean `k` subtracted (the error is kept).
pub fn interference_part(shells: &[Shell], sample: &Scatterers) -> Vec<Shell> {
    shells
        .iter()
        .map(|s| Shell {
            intensity: s.intensity - incoherent_intensity(sample, s.k),
            ..*s
        })
        .collect()
}

/// How `I(k)` is computed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Method {
    Direct,
    Fft(FftParams),
    /// The direct sum while `N x modes <= 2e7` (a fraction of a second), the FFT route beyond.
    Auto,
}

/// Parameters of [`scattering_spectrum`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScatteringParams {
    /// Largest `|k|` (units of `1/a`); `4 pi` by default.
    pub k_max: f64,
    /// Shells per decade of `|k|` (need not be an integer); 10 by default.
    pub bins_per_decade: f64,
    pub method: Method,
}

impl Default for ScatteringParams {
    fn default() -> Self {
        ScatteringParams {
            k_max: 4.0 * PI,
            bins_per_decade: 10.0,
            method: Method::Auto,
        }
    }
}

/// The shell-averaged intensity of a sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spectrum {
    /// Cell area `A`.
    pub area: f64,
    /// Smallest lattice wavenumber `2 pi / max(L1, L2)` (the first shell's lower edge).
    pub k_min: f64,
    pub k_max: f64,
    /// Number of modes of the half lattice below `k_max`.
    pub modes: usize,
    /// `"direct"` or `"fft"`.
    pub method: String,
    pub shells: Vec<Shell>,
}

/// `I(k)` averaged over logarithmic shells from the smallest lattice wavenumber up to `k_max`.
pub fn scattering_spectrum(
    sample: &Scatterers,
    params: &ScatteringParams,
) -> Result<Spectrum, ScatteringError> {
    let modes_total = mode_count(&sample.cell, params.k_max)?;
    let method = match params.method {
        Method::Auto if (sample.len() as f64) * (modes_total as f64) <= 2e7 => Method::Direct,
        Method::Auto => Method::Fft(FftParams::default()),
        m => m,
    };
    let (modes, name) = match method {
        Method::Fft(p) => (intensity_fft(sample, params.k_max, &p)?, "fft"),
        _ => (intensity_direct(sample, params.k_max)?, "direct"),
    };
    let k_min = smallest_wavenumber(&sample.cell);
    Ok(Spectrum {
        area: sample.cell.area(),
        k_min,
        k_max: params.k_max,
        modes: modes.len(),
        method: name.into(),
        shells: shell_average(&modes, k_min, params.bins_per_decade)?,
    })
}

// ---------------------------------------------------------------------------------------------------------
// Fractal dimension and blob size

/// The power law `I = B k^(-d_F)` fitted to the shells of a `k` range (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    pub fractal_dimension: f64,
    /// Standard error of `d_F` from the residuals.
    pub fractal_dimension_err: f64,
    /// `ln B`.
    pub log_prefactor: f64,
    pub log_prefactor_err: f64,
    /// Covariance of `ln B` and `d_F`.
    pub covariance: f64,
    /// The fitted range `[k_lo, k_hi]` and the number of shells in it.
    pub k_lo: f64,
    pub k_hi: f64,
    pub shells: usize,
    /// Residual standard deviation of `ln I`.
    pub residual_std: f64,
}

impl PowerLawFit {
    /// The fitted `I(k)`.
    pub fn intensity(&self, k: f64) -> f64 {
        (self.log_prefactor - self.fractal_dimension * k.ln()).exp()
    }
}

/// Fit `ln I = ln B - d_F ln k` over the shells with `k_lo <= k <= k_hi` (mean `k` of the shell) and
/// positive intensity; at least three are needed for an error from the residuals.
pub fn fit_fractal_dimension(
    shells: &[Shell],
    k_lo: f64,
    k_hi: f64,
) -> Result<PowerLawFit, ScatteringError> {
    let (x, y): (Vec<f64>, Vec<f64>) = shells
        .iter()
        .filter(|s| s.k >= k_lo && s.k <= k_hi && s.intensity > 0.0)
        .map(|s| (s.k.ln(), s.intensity.ln()))
        .unzip();
    let n = x.len();
    let too_few = ScatteringError::TooFewShells {
        k_lo,
        k_hi,
        got: n,
        needed: 3,
    };
    if n < 3 {
        return Err(too_few);
    }
    let line = line_fit(&x, &y).ok_or(too_few)?;
    Ok(PowerLawFit {
        fractal_dimension: -line.slope,
        fractal_dimension_err: line.slope_err,
        log_prefactor: line.intercept,
        log_prefactor_err: line.intercept_err,
        // d_F = -b.
        covariance: -line.covariance,
        k_lo,
        k_hi,
        shells: n,
        residual_std: (line.rss / (n as f64 - 2.0)).sqrt(),
    })
}

/// The blob size from the plateau and the power law (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlobSize {
    /// `xi = 2 pi / k_c` (units of `a`).
    pub xi: f64,
    pub xi_err: f64,
    /// `k_c`, where the plateau meets the power law.
    pub crossover_wavenumber: f64,
    /// Plateau level `I_0` (geometric mean of the plateau shells) and its standard error.
    pub plateau: f64,
    pub plateau_err: f64,
    pub plateau_shells: usize,
}

/// The blob size: the plateau is made of the shells with `k <= k_plateau` (and positive intensity).
pub fn blob_size(
    shells: &[Shell],
    k_plateau: f64,
    fit: &PowerLawFit,
) -> Result<BlobSize, ScatteringError> {
    let logs: Vec<(f64, f64)> = shells
        .iter()
        .filter(|s| s.k <= k_plateau && s.intensity > 0.0)
        .map(|s| (s.intensity.ln(), s.intensity_err / s.intensity))
        .collect();
    if logs.is_empty() {
        return Err(ScatteringError::NoPlateau { k_max: k_plateau });
    }
    let n = logs.len() as f64;
    let level = logs.iter().map(|l| l.0).sum::<f64>() / n;
    let level_var = if logs.len() > 1 {
        logs.iter().map(|l| (l.0 - level).powi(2)).sum::<f64>() / (n - 1.0) / n
    } else {
        logs[0].1 * logs[0].1
    };
    let d = fit.fractal_dimension;
    let log_kc = (fit.log_prefactor - level) / d;
    let var = (fit.log_prefactor_err.powi(2)
        + level_var
        + log_kc * log_kc * fit.fractal_dimension_err.powi(2)
        - 2.0 * log_kc * fit.covariance)
        / (d * d);
    let kc = log_kc.exp();
    let xi = 2.0 * PI / kc;
    Ok(BlobSize {
        xi,
        xi_err: xi * var.max(0.0).sqrt(),
        crossover_wavenumber: kc,
        plateau: level.exp(),
        plateau_err: level.exp() * level_var.sqrt(),
        plateau_shells: logs.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_terms_reach_the_series_accuracy() {
        for x in [0.5, 2.0, 6.3, 9.0, 12.0] {
            let t = 0.25 * x * x;
            let n = series_terms(t);
            let exact = form_factor_series(t, SERIES_TERMS);
            assert!((form_factor_series(t, n) - exact).abs() < 1e-15, "x = {x}");
        }
    }

    #[test]
    fn the_two_expansions_meet_at_the_switch() {
        for x in [SERIES_LIMIT - 1e-9, SERIES_LIMIT, SERIES_LIMIT + 1e-9] {
            let series = 0.5 * x * form_factor_series(0.25 * x * x, SERIES_TERMS);
            assert!((series - j1_asymptotic(x)).abs() < 1e-11);
        }
    }

    #[test]
    fn smooth_sizes_are_even_and_smooth() {
        assert_eq!(smooth_size(800), 800);
        assert_eq!(smooth_size(801), 810);
        assert_eq!(smooth_size(3), 4);
        assert_eq!(smooth_size(943), 960);
    }

    #[test]
    fn the_lagrange_basis_sums_to_one_and_interpolates_the_form_factor() {
        let nodes = radius_nodes(0.25, 0.5, 4.0 * PI, 1e-10).unwrap();
        let mut l = vec![0.0; nodes.len()];
        for r in [0.25, 0.3, 0.41, 0.5] {
            lagrange_basis(&nodes, r, &mut l);
            assert!((l.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            for k in [0.1, 3.0, 4.0 * PI] {
                let interp: f64 = nodes
                    .iter()
                    .zip(&l)
                    .map(|(rm, lm)| lm * disk_form_factor(k * rm))
                    .sum();
                assert!(
                    (interp - disk_form_factor(k * r)).abs() < 1e-10,
                    "r {r} k {k}"
                );
            }
        }
    }
}
