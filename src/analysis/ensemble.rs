//! Ensemble averages (docs/MODEL.md section 8: the consolidation curve of the paper is an average over
//! samples): the average of per-sample curves at equal `P*`, with their spread.
//!
//! The states of every sample follow the same plan, so the `k`-th loading state of every sample has the
//! same `P*`. Points are grouped by `(stage, P*)` (equal to a relative `1e-9`), in the order in which they
//! first appear; a group's mean is over the samples that have the point with a finite value (each sample
//! counts once, whatever its `N`), its spread is the sample standard deviation (`n - 1` in the
//! denominator) and its uncertainty the standard error `std / sqrt(n)`; both are NaN for one sample.

use serde::{Deserialize, Serialize};

/// One point of a per-sample curve: a state's stage, `P*` and the quantities to average.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvePoint {
    pub stage: String,
    pub p_star: f64,
    pub values: Vec<f64>,
}

/// The average of the points of several samples at one `(stage, P*)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AveragedPoint {
    pub stage: String,
    pub p_star: f64,
    /// Per quantity: the mean over the samples with a finite value.
    pub mean: Vec<f64>,
    /// Per quantity: the sample standard deviation (NaN for fewer than two values).
    pub std: Vec<f64>,
    /// Per quantity: the standard error of the mean, `std / sqrt(n)` (NaN for fewer than two values).
    pub err: Vec<f64>,
    /// Per quantity: the number `n` of samples with a finite value.
    pub count: Vec<usize>,
}

/// The mean of a set of values, its sample standard deviation and the standard error of the mean
/// (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// The mean (NaN for no values).
    pub mean: f64,
    /// The sample standard deviation, `n - 1` in the denominator (NaN for fewer than two values).
    pub std: f64,
    /// The standard error of the mean, `std / sqrt(n)` (NaN for fewer than two values).
    pub err: f64,
    /// The number `n` of values.
    pub count: usize,
}

/// The [`Spread`] of `values`, all of them (the caller leaves out what does not count).
pub fn spread(values: &[f64]) -> Spread {
    let n = values.len();
    let mean = if n > 0 {
        values.iter().sum::<f64>() / n as f64
    } else {
        f64::NAN
    };
    let std = if n > 1 {
        (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    Spread {
        mean,
        std,
        err: std / (n as f64).sqrt(),
        count: n,
    }
}

fn same_pressure(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// Average per-sample curves at equal `(stage, P*)` (module docs). Every point of a curve must have as
/// many values as the first point of the first curve.
pub fn average_at_equal_pressure(curves: &[Vec<CurvePoint>]) -> Vec<AveragedPoint> {
    let width = curves
        .iter()
        .flat_map(|c| c.first())
        .map(|p| p.values.len())
        .next()
        .unwrap_or(0);
    // Groups: (stage, P*, values of each sample).
    let mut groups: Vec<(String, f64, Vec<Vec<f64>>)> = Vec::new();
    for curve in curves {
        for point in curve {
            assert_eq!(
                point.values.len(),
                width,
                "every curve point has the same quantities"
            );
            let g = match groups
                .iter()
                .position(|(s, p, _)| *s == point.stage && same_pressure(*p, point.p_star))
            {
                Some(g) => g,
                None => {
                    groups.push((point.stage.clone(), point.p_star, vec![Vec::new(); width]));
                    groups.len() - 1
                }
            };
            for (q, v) in point.values.iter().enumerate() {
                if v.is_finite() {
                    groups[g].2[q].push(*v);
                }
            }
        }
    }
    groups
        .into_iter()
        .map(|(stage, p_star, values)| {
            let mut out = AveragedPoint {
                stage,
                p_star,
                mean: Vec::with_capacity(width),
                std: Vec::with_capacity(width),
                err: Vec::with_capacity(width),
                count: Vec::with_capacity(width),
            };
            for v in values {
                let s = spread(&v);
                out.mean.push(s.mean);
                out.std.push(s.std);
                out.err.push(s.err);
                out.count.push(s.count);
            }
            out
        })
        .collect()
}
