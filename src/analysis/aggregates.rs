//! The fractal dimension of the clusters of an aggregating gas from their masses and radii of
//! gyration, `M ∝ R_g^d_F` over the clusters present at one time (docs/MODEL.md section 8): the
//! mass-radius route to `d_F`, which measures the clusters themselves while they are smaller than their
//! distances, where the scattering intensity of the whole cell sees them interpenetrate.

use crate::analysis::fit::line_fit;
use crate::model::clusters::ClusterShape;
use serde::{Deserialize, Serialize};

/// `ln M = c + d_F ln R_g` fitted over clusters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MassRadiusFit {
    pub fractal_dimension: f64,
    /// Standard error of `d_F` from the residuals.
    pub fractal_dimension_err: f64,
    /// The clusters fitted and the range of their radii of gyration (units of `a`).
    pub clusters: usize,
    pub radius_lo: f64,
    pub radius_hi: f64,
}

/// Fit `d_F` over the clusters of at least `min_disks` disks; `None` with fewer than three such
/// clusters or radii that do not span a factor of two (no range to fit a power over).
pub fn mass_radius_dimension(shapes: &[ClusterShape], min_disks: usize) -> Option<MassRadiusFit> {
    let (x, y): (Vec<f64>, Vec<f64>) = shapes
        .iter()
        .filter(|s| s.disks >= min_disks)
        .map(|s| (s.radius_of_gyration.ln(), s.mass.ln()))
        .unzip();
    if x.len() < 3 {
        return None;
    }
    let radius_lo = x.iter().copied().fold(f64::INFINITY, f64::min).exp();
    let radius_hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max).exp();
    if radius_hi < 2.0 * radius_lo {
        return None;
    }
    let line = line_fit(&x, &y)?;
    Some(MassRadiusFit {
        fractal_dimension: line.slope,
        fractal_dimension_err: line.slope_err,
        clusters: x.len(),
        radius_lo,
        radius_hi,
    })
}
