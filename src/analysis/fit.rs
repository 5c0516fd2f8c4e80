//! Fits of the consolidation curve `1/Phi` versus `ln P*` (docs/MODEL.md section 8, Eqs. 1-3), with
//! parameter uncertainties.
//!
//! - Eq. 1 (regime II): `1/Phi = 1/Phi_0 - lambda ln(P*/P0*)`, `lambda` the plasticity index;
//! - Eq. 2 (approach to `Phi_max`): `1/Phi = 1/Phi_max + A (P*)^(-alpha)`;
//! - Eq. 3 (interpolation):
//!   `1/Phi = 1/Phi_0 - lambda ln(P*/P0*) - (lambda/alpha) ln[1 - exp(-(P1*/P*)^alpha)]`, with
//!   `1/Phi_max = 1/Phi_0 - lambda ln(P1*/P0*)`.
//!
//! Each model gives `1/Phi` as a function of `x = ln P*`; the fits are least squares in `Phi` itself,
//! the measured quantity, whose scatter (sample to sample, or from the equilibrium tolerance) is about
//! the same all along a curve (least squares in `1/Phi` would weight the loose states `1/Phi^4` times
//! more than they deserve and misstate the uncertainties). They use the points of a pressure window
//! chosen by the caller. All three are solved by Levenberg-Marquardt (`levenberg-marquardt`, the
//! MINPACK algorithm) from a start that needs no guess: the linear least squares in `1/Phi` for Eq. 1,
//! and for Eqs. 2 and 3 the best point of a grid over the nonlinear parameters (`alpha`, and `ln P1*`)
//! with the parameters that enter linearly in `1/Phi` solved exactly. The uncertainties are the square
//! roots of the diagonal of the covariance `s^2 (J^T J)^-1` at the optimum (`s^2 = RSS / (n - p)`, `J`
//! the Jacobian of the residuals), propagated to derived quantities (`Phi_max`, `P0*`, `P1*`) to first
//! order with the full covariance; a test checks them against the scatter of repeated noisy fits.
//!
//! # `P0*` and `Phi_0`
//! Eqs. 1 and 3 depend on `Phi_0` and `P0*` only through `c = 1/Phi_0 + lambda ln P0*`, which is what
//! is fitted. `P0*` marks the end of regime I, where `Phi` leaves its assembled value; it is defined
//! here as the pressure where the fitted line `1/Phi = c - lambda ln P*` meets the plateau
//! `1/Phi = 1/Phi_assembled`: `ln P0* = (c - 1/Phi_assembled) / lambda`, so that `Phi_0 = Phi_assembled`
//! (the solid fraction of the assembled state, given by the caller with its uncertainty, e.g. the
//! sample-to-sample spread). This definition uses every point of regime II and no threshold; its
//! uncertainty combines those of `c`, `lambda` and `Phi_assembled`. Eq. 3's own `P0*` is defined the
//! same way from its own `c` and `lambda`.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use serde::{Deserialize, Serialize};

/// Why a fit cannot be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("{pressures} pressures for {fractions} solid fractions")]
    LengthMismatch { pressures: usize, fractions: usize },
    #[error("point {index}: P* = {pressure} (expected finite and > 0)")]
    BadPressure { index: usize, pressure: f64 },
    #[error("point {index}: Phi = {solid_fraction} (expected in (0, 1])")]
    BadSolidFraction { index: usize, solid_fraction: f64 },
    #[error("assembled solid fraction {value} +- {err} (expected a value in (0, 1] and err >= 0)")]
    BadAssembled { value: f64, err: f64 },
    #[error(
        "{model} has {parameters} parameters and needs at least {needed} points with P* in \
         [{min}, {max}]; there are {got}"
    )]
    TooFewPoints {
        model: &'static str,
        parameters: usize,
        needed: usize,
        got: usize,
        min: f64,
        max: f64,
    },
    #[error("{model}: the points are not distinct enough in P* to determine the parameters")]
    Singular { model: &'static str },
    #[error("{model}: the least-squares fit did not converge ({reason})")]
    NoConvergence { model: &'static str, reason: String },
    #[error(
        "{model}: the fitted plasticity index lambda = {lambda} is not positive: the window does \
         not hold a compacting curve"
    )]
    NotCompacting { model: &'static str, lambda: f64 },
}

/// A consolidation curve: pressures `P*` and solid fractions `Phi`, point by point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConsolidationCurve {
    pub pressure: Vec<f64>,
    pub solid_fraction: Vec<f64>,
}

impl ConsolidationCurve {
    pub fn new(pressure: Vec<f64>, solid_fraction: Vec<f64>) -> Result<Self, FitError> {
        if pressure.len() != solid_fraction.len() {
            return Err(FitError::LengthMismatch {
                pressures: pressure.len(),
                fractions: solid_fraction.len(),
            });
        }
        if let Some(index) = pressure.iter().position(|p| !(p.is_finite() && *p > 0.0)) {
            return Err(FitError::BadPressure {
                index,
                pressure: pressure[index],
            });
        }
        if let Some(index) = solid_fraction
            .iter()
            .position(|f| !(f.is_finite() && *f > 0.0 && *f <= 1.0))
        {
            return Err(FitError::BadSolidFraction {
                index,
                solid_fraction: solid_fraction[index],
            });
        }
        Ok(ConsolidationCurve {
            pressure,
            solid_fraction,
        })
    }

    /// `(ln P*, 1/Phi)` of the points with `P*` in the window.
    fn points(&self, window: &PressureWindow) -> (Vec<f64>, Vec<f64>) {
        self.pressure
            .iter()
            .zip(&self.solid_fraction)
            .filter(|(p, _)| window.contains(**p))
            .map(|(p, f)| (p.ln(), 1.0 / f))
            .unzip()
    }
}

/// The pressures `min <= P* <= max` a fit uses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PressureWindow {
    pub min: f64,
    pub max: f64,
}

impl PressureWindow {
    pub fn new(min: f64, max: f64) -> Self {
        PressureWindow { min, max }
    }

    /// Every point.
    pub fn all() -> Self {
        PressureWindow {
            min: 0.0,
            max: f64::INFINITY,
        }
    }

    /// Every point at or above `min`.
    pub fn above(min: f64) -> Self {
        PressureWindow {
            min,
            max: f64::INFINITY,
        }
    }

    pub fn contains(&self, p: f64) -> bool {
        p >= self.min && p <= self.max
    }
}

/// The assembled state's solid fraction (the plateau of regime I) and its uncertainty.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AssembledState {
    pub solid_fraction: f64,
    pub solid_fraction_err: f64,
}

impl AssembledState {
    fn check(&self) -> Result<(), FitError> {
        let (v, e) = (self.solid_fraction, self.solid_fraction_err);
        if v.is_finite() && v > 0.0 && v <= 1.0 && e.is_finite() && e >= 0.0 {
            Ok(())
        } else {
            Err(FitError::BadAssembled { value: v, err: e })
        }
    }
}

/// Eq. 1 fitted (module docs): `p0` is `P0*`, `intercept` is `c = 1/Phi_0 + lambda ln P0*`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Eq1Fit {
    pub p0: f64,
    pub p0_err: f64,
    pub phi_0: f64,
    pub phi_0_err: f64,
    pub lambda: f64,
    pub lambda_err: f64,
    pub intercept: f64,
    pub intercept_err: f64,
    pub points: usize,
    /// Residual standard deviation of `Phi`.
    pub residual_std: f64,
    /// Smallest and largest `P*` of the points fitted.
    pub pressure_range: [f64; 2],
}

/// Eq. 2 fitted: `amplitude` is `A`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Eq2Fit {
    pub phi_max: f64,
    pub phi_max_err: f64,
    pub amplitude: f64,
    pub amplitude_err: f64,
    pub alpha: f64,
    pub alpha_err: f64,
    pub points: usize,
    /// Residual standard deviation of `Phi`.
    pub residual_std: f64,
    /// Smallest and largest `P*` of the points fitted.
    pub pressure_range: [f64; 2],
}

/// Eq. 3 fitted: `p0` is `P0*` (module docs), `p1` is `P1*`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Eq3Fit {
    pub p0: f64,
    pub p0_err: f64,
    pub phi_0: f64,
    pub phi_0_err: f64,
    pub lambda: f64,
    pub lambda_err: f64,
    pub phi_max: f64,
    pub phi_max_err: f64,
    pub alpha: f64,
    pub alpha_err: f64,
    pub p1: f64,
    pub p1_err: f64,
    pub intercept: f64,
    pub intercept_err: f64,
    pub points: usize,
    /// Residual standard deviation of `Phi`.
    pub residual_std: f64,
    /// Smallest and largest `P*` of the points fitted.
    pub pressure_range: [f64; 2],
}

impl Eq3Fit {
    /// `1/Phi` of the fitted Eq. 3 at `P*`.
    pub fn inverse_solid_fraction(&self, pressure: f64) -> f64 {
        Eq3.value(
            &[self.intercept, self.lambda, self.alpha, self.p1.ln()],
            pressure.ln(),
        )
    }
}

/// `ln P0*` from the intercept and slope, and its variance (module docs).
fn regime_one_end(
    intercept: f64,
    lambda: f64,
    cov: [[f64; 2]; 2],
    assembled: &AssembledState,
) -> (f64, f64) {
    let inv_phi = 1.0 / assembled.solid_fraction;
    let log_p0 = (intercept - inv_phi) / lambda;
    let g = [1.0 / lambda, -log_p0 / lambda];
    let mut var = 0.0;
    for a in 0..2 {
        for b in 0..2 {
            var += g[a] * cov[a][b] * g[b];
        }
    }
    let d_phi = assembled.solid_fraction_err / (lambda * assembled.solid_fraction.powi(2));
    (log_p0, var + d_phi * d_phi)
}

fn check_points(
    model: &'static str,
    parameters: usize,
    x: &[f64],
    window: &PressureWindow,
) -> Result<(), FitError> {
    if x.len() <= parameters {
        return Err(FitError::TooFewPoints {
            model,
            parameters,
            needed: parameters + 1,
            got: x.len(),
            min: window.min,
            max: window.max,
        });
    }
    Ok(())
}

/// A straight line `y = c + b t` fitted by least squares ([`line_fit`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// `c` and `b`.
    pub intercept: f64,
    pub slope: f64,
    /// The residual sum of squares.
    pub rss: f64,
    /// Standard errors of `c` and `b` and their covariance, from the residuals (NaN with two points).
    pub intercept_err: f64,
    pub slope_err: f64,
    pub covariance: f64,
}

/// Linear least squares of `y = c + b t`, `None` if the `t` are all equal.
pub fn line_fit(t: &[f64], y: &[f64]) -> Option<LineFit> {
    let n = t.len() as f64;
    let tm = t.iter().sum::<f64>() / n;
    let ym = y.iter().sum::<f64>() / n;
    let stt: f64 = t.iter().map(|v| (v - tm).powi(2)).sum();
    if stt.is_nan() || stt <= 1e-14 * (1.0 + tm * tm) * n {
        return None;
    }
    let sty: f64 = t.iter().zip(y).map(|(a, b)| (a - tm) * (b - ym)).sum();
    let b = sty / stt;
    let c = ym - b * tm;
    let rss: f64 = t.iter().zip(y).map(|(a, v)| (v - c - b * a).powi(2)).sum();
    let s2 = if n > 2.0 { rss / (n - 2.0) } else { f64::NAN };
    Some(LineFit {
        intercept: c,
        slope: b,
        rss,
        intercept_err: (s2 * (1.0 / n + tm * tm / stt)).sqrt(),
        slope_err: (s2 / stt).sqrt(),
        covariance: -tm * s2 / stt,
    })
}

/// Smallest and largest `P*` of points given by `ln P*`.
fn range_of(x: &[f64]) -> [f64; 2] {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    [lo.exp(), hi.exp()]
}

/// Fit Eq. 1 to the points of the window; `P0*` from the assembled state (module docs).
pub fn fit_eq1(
    curve: &ConsolidationCurve,
    window: PressureWindow,
    assembled: &AssembledState,
) -> Result<Eq1Fit, FitError> {
    assembled.check()?;
    let (x, y) = curve.points(&window);
    check_points(Eq1::NAME, Eq1::PARAMETERS, &x, &window)?;
    let line = line_fit(&x, &y).ok_or(FitError::Singular { model: Eq1::NAME })?;
    let (c, b) = (line.intercept, line.slope);
    let s = least_squares(&Eq1, &x, &y, &[c, -b])?;
    let (c, lambda) = (s.p[0], s.p[1]);
    if lambda.is_nan() || lambda <= 0.0 {
        return Err(FitError::NotCompacting {
            model: Eq1::NAME,
            lambda,
        });
    }
    let cov = [
        [s.cov[(0, 0)], s.cov[(0, 1)]],
        [s.cov[(1, 0)], s.cov[(1, 1)]],
    ];
    let (log_p0, var_log_p0) = regime_one_end(c, lambda, cov, assembled);
    let p0 = log_p0.exp();
    Ok(Eq1Fit {
        p0,
        p0_err: p0 * var_log_p0.sqrt(),
        phi_0: assembled.solid_fraction,
        phi_0_err: assembled.solid_fraction_err,
        lambda,
        lambda_err: cov[1][1].sqrt(),
        intercept: c,
        intercept_err: cov[0][0].sqrt(),
        points: x.len(),
        residual_std: s.residual_std,
        pressure_range: range_of(&x),
    })
}

// ---------------------------------------------------------------------------------------------------------
// Nonlinear models

/// A model `y(x; p)` with its gradient in `p`.
trait CurveModel {
    const NAME: &'static str;
    const PARAMETERS: usize;
    fn value_gradient(&self, p: &[f64], x: f64, grad: &mut [f64]) -> f64;
    fn value(&self, p: &[f64], x: f64) -> f64 {
        let mut g = [0.0; 8];
        self.value_gradient(p, x, &mut g[..Self::PARAMETERS])
    }
}

/// Eq. 1 in `x = ln P*`: `y = c - lambda x`, `p = [c, lambda]`.
struct Eq1;

impl CurveModel for Eq1 {
    const NAME: &'static str = "Eq. 1";
    const PARAMETERS: usize = 2;
    fn value_gradient(&self, p: &[f64], x: f64, grad: &mut [f64]) -> f64 {
        grad[0] = 1.0;
        grad[1] = -x;
        p[0] - p[1] * x
    }
}

/// Eq. 2 in `x = ln P*`: `y = b + A exp(-alpha x)`, `p = [b, A, alpha]`, `b = 1/Phi_max`.
struct Eq2;

impl CurveModel for Eq2 {
    const NAME: &'static str = "Eq. 2";
    const PARAMETERS: usize = 3;
    fn value_gradient(&self, p: &[f64], x: f64, grad: &mut [f64]) -> f64 {
        let e = (-p[2] * x).exp();
        grad[0] = 1.0;
        grad[1] = e;
        grad[2] = -p[1] * x * e;
        p[0] + p[1] * e
    }
}

/// `ln(1 - exp(-u))` for `u > 0`, accurate at both ends.
fn ln_one_minus_exp_neg(u: f64) -> f64 {
    if u > std::f64::consts::LN_2 {
        (-(-u).exp()).ln_1p()
    } else {
        (-(-u).exp_m1()).ln()
    }
}

/// Eq. 3 in `x = ln P*`: `y = c - lambda x - (lambda/alpha) ln[1 - exp(-u)]`, `u = exp(alpha (q - x))`,
/// `p = [c, lambda, alpha, q = ln P1*]`.
struct Eq3;

impl CurveModel for Eq3 {
    const NAME: &'static str = "Eq. 3";
    const PARAMETERS: usize = 4;
    fn value_gradient(&self, p: &[f64], x: f64, grad: &mut [f64]) -> f64 {
        let (c, lambda, alpha, q) = (p[0], p[1], p[2], p[3]);
        let u = (alpha * (q - x)).exp();
        let l = ln_one_minus_exp_neg(u);
        // u e^-u / (1 - e^-u) = u / (e^u - 1): 1 at u -> 0, 0 at u -> inf.
        let g = if u > 0.0 { u / u.exp_m1() } else { 1.0 };
        grad[0] = 1.0;
        grad[1] = -x - l / alpha;
        grad[2] = lambda * l / (alpha * alpha) - lambda / alpha * (q - x) * g;
        grad[3] = -lambda * g;
        c - lambda * x - lambda / alpha * l
    }
}

/// The least-squares problem of a model on points, for `levenberg-marquardt`: residuals
/// `1/y(x_i; p) - Phi_i` for data `y_i = 1/Phi_i`.
struct Problem<'a, M: CurveModel> {
    model: &'a M,
    x: &'a [f64],
    y: &'a [f64],
    p: DVector<f64>,
}

impl<M: CurveModel> LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_, M> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.p.copy_from(p);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let r = DVector::from_iterator(
            self.x.len(),
            self.x
                .iter()
                .zip(self.y)
                .map(|(&x, &y)| 1.0 / self.model.value(self.p.as_slice(), x) - 1.0 / y),
        );
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let np = M::PARAMETERS;
        let mut j = DMatrix::zeros(self.x.len(), np);
        let mut g = vec![0.0; np];
        for (row, &x) in self.x.iter().enumerate() {
            let y = self.model.value_gradient(self.p.as_slice(), x, &mut g);
            for (col, v) in g.iter().enumerate() {
                j[(row, col)] = -v / (y * y);
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// A converged nonlinear fit: parameters, covariance, residual standard deviation.
struct Solution {
    p: Vec<f64>,
    cov: DMatrix<f64>,
    residual_std: f64,
}

fn least_squares<M: CurveModel>(
    model: &M,
    x: &[f64],
    y: &[f64],
    start: &[f64],
) -> Result<Solution, FitError> {
    let problem = Problem {
        model,
        x,
        y,
        p: DVector::from_column_slice(start),
    };
    let (problem, report) = LevenbergMarquardt::new()
        .with_patience(400)
        .minimize(problem);
    if !report.termination.was_successful() {
        return Err(FitError::NoConvergence {
            model: M::NAME,
            reason: format!("{:?}", report.termination),
        });
    }
    let j = problem.jacobian().ok_or(FitError::NoConvergence {
        model: M::NAME,
        reason: "non-finite Jacobian at the optimum".into(),
    })?;
    let r = problem.residuals().ok_or(FitError::NoConvergence {
        model: M::NAME,
        reason: "non-finite residuals at the optimum".into(),
    })?;
    let dof = (x.len() - M::PARAMETERS) as f64;
    let s2 = r.norm_squared() / dof;
    let normal = j.transpose() * &j;
    let inv = normal
        .cholesky()
        .ok_or(FitError::Singular { model: M::NAME })?
        .inverse();
    Ok(Solution {
        p: problem.p.as_slice().to_vec(),
        cov: inv * s2,
        residual_std: s2.sqrt(),
    })
}

/// For a model `y = p_lin[0] + p_lin[1] t(x; theta)` linear in two parameters, the best of a grid over
/// `theta`: returns `(rss, c, b, theta)`.
fn grid_start<T: Fn(f64, &[f64]) -> f64>(
    x: &[f64],
    y: &[f64],
    thetas: &[Vec<f64>],
    basis: T,
) -> Option<(f64, f64, f64, Vec<f64>)> {
    let mut best: Option<(f64, f64, f64, Vec<f64>)> = None;
    for theta in thetas {
        let t: Vec<f64> = x.iter().map(|&xi| basis(xi, theta)).collect();
        if !t.iter().all(|v| v.is_finite()) {
            continue;
        }
        if let Some(line) = line_fit(&t, y) {
            if best.as_ref().is_none_or(|bst| line.rss < bst.0) {
                best = Some((line.rss, line.intercept, line.slope, theta.clone()));
            }
        }
    }
    best
}

/// Exponents `alpha` tried for the start: 0.1 to 5, logarithmically.
fn alpha_grid() -> Vec<f64> {
    (0..40).map(|i| 0.1 * 50f64.powf(i as f64 / 39.0)).collect()
}

/// Fit Eq. 2 to the points of the window.
pub fn fit_eq2(curve: &ConsolidationCurve, window: PressureWindow) -> Result<Eq2Fit, FitError> {
    let (x, y) = curve.points(&window);
    check_points(Eq2::NAME, Eq2::PARAMETERS, &x, &window)?;
    let thetas: Vec<Vec<f64>> = alpha_grid().into_iter().map(|a| vec![a]).collect();
    let (_, b, amp, theta) = grid_start(&x, &y, &thetas, |xi, th| (-th[0] * xi).exp())
        .ok_or(FitError::Singular { model: Eq2::NAME })?;
    let s = least_squares(&Eq2, &x, &y, &[b, amp, theta[0]])?;
    let phi_max = 1.0 / s.p[0];
    Ok(Eq2Fit {
        phi_max,
        phi_max_err: phi_max * phi_max * s.cov[(0, 0)].sqrt(),
        amplitude: s.p[1],
        amplitude_err: s.cov[(1, 1)].sqrt(),
        alpha: s.p[2],
        alpha_err: s.cov[(2, 2)].sqrt(),
        points: x.len(),
        residual_std: s.residual_std,
        pressure_range: range_of(&x),
    })
}

/// Fit Eq. 3 to the points of the window; `P0*` from the assembled state (module docs).
pub fn fit_eq3(
    curve: &ConsolidationCurve,
    window: PressureWindow,
    assembled: &AssembledState,
) -> Result<Eq3Fit, FitError> {
    assembled.check()?;
    let (x, y) = curve.points(&window);
    check_points(Eq3::NAME, Eq3::PARAMETERS, &x, &window)?;
    // Start: for each (alpha, ln P1*) on a grid, c and lambda by linear least squares.
    let (x_lo, x_hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let mut thetas = Vec::new();
    for alpha in alpha_grid().into_iter().step_by(2) {
        for i in 0..=40 {
            let q = x_lo - 1.0 + (x_hi - x_lo + 3.0) * i as f64 / 40.0;
            thetas.push(vec![alpha, q]);
        }
    }
    let basis = |xi: f64, th: &[f64]| -> f64 {
        let u = (th[0] * (th[1] - xi)).exp();
        -xi - ln_one_minus_exp_neg(u) / th[0]
    };
    // Only starts with a compacting slope (lambda > 0) are admissible.
    let admissible: Vec<Vec<f64>> = thetas
        .into_iter()
        .filter(|th| {
            let t: Vec<f64> = x.iter().map(|&xi| basis(xi, th)).collect();
            line_fit(&t, &y).is_some_and(|line| line.slope > 0.0)
        })
        .collect();
    let (_, c, lambda, theta) =
        grid_start(&x, &y, &admissible, basis).ok_or(FitError::Singular { model: Eq3::NAME })?;
    let s = least_squares(&Eq3, &x, &y, &[c, lambda, theta[0], theta[1]])?;
    let (c, lambda, alpha, q) = (s.p[0], s.p[1], s.p[2], s.p[3]);
    if lambda.is_nan() || lambda <= 0.0 {
        return Err(FitError::NotCompacting {
            model: Eq3::NAME,
            lambda,
        });
    }
    let cov = |a: usize, b: usize| s.cov[(a, b)];
    let quad = |g: &[f64; 4]| -> f64 {
        let mut v = 0.0;
        for a in 0..4 {
            for b in 0..4 {
                v += g[a] * cov(a, b) * g[b];
            }
        }
        v
    };
    let phi_max = 1.0 / (c - lambda * q);
    let f2 = phi_max * phi_max;
    let phi_max_var = quad(&[-f2, f2 * q, 0.0, f2 * lambda]);
    let (log_p0, var_log_p0) = regime_one_end(
        c,
        lambda,
        [[cov(0, 0), cov(0, 1)], [cov(1, 0), cov(1, 1)]],
        assembled,
    );
    let (p0, p1) = (log_p0.exp(), q.exp());
    Ok(Eq3Fit {
        p0,
        p0_err: p0 * var_log_p0.sqrt(),
        phi_0: assembled.solid_fraction,
        phi_0_err: assembled.solid_fraction_err,
        lambda,
        lambda_err: cov(1, 1).sqrt(),
        phi_max,
        phi_max_err: phi_max_var.sqrt(),
        alpha,
        alpha_err: cov(2, 2).sqrt(),
        p1,
        p1_err: p1 * cov(3, 3).sqrt(),
        intercept: c,
        intercept_err: cov(0, 0).sqrt(),
        points: x.len(),
        residual_std: s.residual_std,
        pressure_range: range_of(&x),
    })
}

/// The fits a consolidation report writes (`fits.json`: objects `eq1` and `eq3`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConsolidationFits {
    pub eq1: Eq1Fit,
    pub eq3: Eq3Fit,
}

/// Eq. 1 on the caller's regime-II window, then Eq. 3 on every point at or above Eq. 1's `P0*`
/// (regime I, the plateau, is not described by Eq. 3).
pub fn fit_consolidation(
    curve: &ConsolidationCurve,
    assembled: &AssembledState,
    eq1_window: PressureWindow,
) -> Result<ConsolidationFits, FitError> {
    let eq1 = fit_eq1(curve, eq1_window, assembled)?;
    let eq3 = fit_eq3(curve, PressureWindow::above(eq1.p0), assembled)?;
    Ok(ConsolidationFits { eq1, eq3 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_gradient<M: CurveModel>(model: &M, p: &[f64], xs: &[f64]) {
        let mut g = vec![0.0; M::PARAMETERS];
        for &x in xs {
            model.value_gradient(p, x, &mut g);
            for k in 0..M::PARAMETERS {
                let h = 1e-6 * (1.0 + p[k].abs());
                let (mut pp, mut pm) = (p.to_vec(), p.to_vec());
                pp[k] += h;
                pm[k] -= h;
                let fd = (model.value(&pp, x) - model.value(&pm, x)) / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{} d/dp{k} at x = {x}: {fd} vs {}",
                    M::NAME,
                    g[k]
                );
            }
        }
    }

    #[test]
    fn model_gradients_match_finite_differences() {
        let xs: Vec<f64> = (0..30).map(|i| -5.0 + 0.25 * i as f64).collect();
        check_gradient(&Eq2, &[1.3, 0.05, 0.9], &xs);
        check_gradient(&Eq3, &[1.5, 0.3, 1.1, -1.0], &xs);
        check_gradient(&Eq3, &[1.5, 0.2, 0.6, 0.5], &xs);
    }

    #[test]
    fn ln_one_minus_exp_neg_is_accurate_at_both_ends() {
        for u in [1e-3f64, 0.5, 0.7, 1.0, 5.0, 20.0] {
            let reference = (1.0 - (-u).exp()).ln();
            let got = ln_one_minus_exp_neg(u);
            assert!(
                (got - reference).abs() <= 1e-12 * reference.abs() + 1e-15,
                "u = {u}"
            );
        }
        // Small u: ln u - u/2 + u^2/24; large u: -exp(-u).
        let u = 1e-12f64;
        assert!((ln_one_minus_exp_neg(u) - (u.ln() - 0.5 * u)).abs() < 1e-15);
        let u = 50.0f64;
        assert!((ln_one_minus_exp_neg(u) + (-u).exp()).abs() < 1e-30);
    }
}
