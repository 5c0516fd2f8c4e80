//! Stability of an equilibrium state: the spectrum of the symmetric part of the tangent stiffness.
//!
//! The stiffness is that of [`super::assemble`] at the state itself (zero increment), with contacts whose
//! tangential force or rolling moment sits at its cap on the sliding branch (the tangent that holds if
//! they are loaded further). The two global translations are removed by pinning the translation of disk
//! 0. A state is
//! - **unstable** when the symmetric part has an eigenvalue below `-tol lambda_max`,
//! - **marginal** when it has no negative eigenvalue but zero modes (`|lambda| <= tol lambda_max`):
//!   rattlers, floppy chains,
//! - **stable** otherwise.
//!
//! With contacts on the sliding branch the stiffness is not symmetric, and a positive definite symmetric
//! part is a sufficient condition of stability (Hill's), not a necessary one: "unstable" here means that
//! this test fails, which a state with many sliding contacts can do while still resisting every
//! perturbation. The verdict is therefore conservative where friction is mobilised.
//!
//! This module uses dense eigenvalues, for small N (a few thousand degrees of freedom); an inertia count
//! from a sparse LDL^T or shift-invert Lanczos for large N is still to come.

use super::assemble::StaticProblem;
use crate::model::{LawParams, Load, Packing};
use faer::{Mat, Side};
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Stable,
    Marginal,
    Unstable,
}

#[derive(Clone, Debug, Serialize)]
pub struct StabilityReport {
    /// The lowest eigenvalues of the symmetric part (units of `F0/a`, mixed with `F0 a` for rotations).
    pub lowest: Vec<f64>,
    /// Largest eigenvalue.
    pub largest: f64,
    /// Eigenvalues with `|lambda| <= tol lambda_max`.
    pub floppy_modes: usize,
    /// Eigenvalues below `-tol lambda_max`.
    pub negative_modes: usize,
    pub verdict: Verdict,
}

/// Dense stability analysis (see the module docs); `tol` is relative to the largest eigenvalue.
pub fn dense_stability(
    law: &LawParams,
    packing: &Packing,
    load: Load,
    tol: f64,
    count: usize,
) -> StabilityReport {
    let problem = StaticProblem::new(*law, load, packing, 0.0);
    let n = problem.dofs();
    let q = vec![0.0; n];
    let k = problem.stiffness(&q).to_dense();
    // Symmetric part, with disk 0's translation pinned (rows and columns 0 and 1 removed).
    let m = n - 2;
    let sym = Mat::<f64>::from_fn(m, m, |r, c| 0.5 * (k[(r + 2, c + 2)] + k[(c + 2, r + 2)]));
    let mut eigenvalues = sym
        .self_adjoint_eigenvalues(Side::Lower)
        .unwrap_or_else(|_| vec![f64::NAN; m]);
    eigenvalues.sort_by(|a, b| a.total_cmp(b));
    let largest = eigenvalues.last().copied().unwrap_or(0.0);
    let scale = tol * largest.abs().max(f64::MIN_POSITIVE);
    let negative_modes = eigenvalues.iter().filter(|&&l| l < -scale).count();
    let floppy_modes = eigenvalues.iter().filter(|&&l| l.abs() <= scale).count();
    let verdict = if negative_modes > 0 || eigenvalues.iter().any(|l| !l.is_finite()) {
        Verdict::Unstable
    } else if floppy_modes > 0 {
        Verdict::Marginal
    } else {
        Verdict::Stable
    };
    StabilityReport {
        lowest: eigenvalues.iter().take(count).copied().collect(),
        largest,
        floppy_modes,
        negative_modes,
        verdict,
    }
}
