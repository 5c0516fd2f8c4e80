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
//! Two routes give the same report:
//! - [`dense_stability`]: every eigenvalue of the dense symmetric part, for small N (a cross-check);
//! - [`sparse_stability`], for any N: the largest eigenvalue by power iteration; a sparse Cholesky of
//!   `K_s + sigma I` with `sigma = tol lambda_max`, which succeeds exactly when no eigenvalue lies below
//!   `-tol lambda_max` (the inertia test: a failed pivot means a negative mode); then the `count` lowest
//!   eigenpairs by shift-invert Lanczos (full reorthogonalisation, a bounded number of steps, on
//!   `(K_s + sigma I)^-1` with the factor reused for every solve; faer's Krylov-Schur hung on exactly
//!   degenerate spectra), with the shift raised by decades until the factorisation succeeds when the state
//!   is unstable. Floppy and negative modes are counted among those `count` eigenvalues; when all of
//!   them are floppy or negative the count is a lower bound (`saturated`).

use super::assemble::StaticProblem;
use crate::equilibrium::Verdict;
use crate::model::{LawParams, Load, Packing};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, MatMut, Par, Side};
use serde::Serialize;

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
    /// The counts are lower bounds: every eigenvalue computed was floppy or negative (sparse route).
    pub saturated: bool,
    /// The eigenvector of the lowest eigenvalue over all degrees of freedom (disk 0's translation zero),
    /// when the sparse route computed it.
    pub lowest_mode: Option<Vec<f64>>,
}

fn verdict(negative_modes: usize, floppy_modes: usize, finite: bool) -> Verdict {
    if negative_modes > 0 || !finite {
        Verdict::Unstable
    } else if floppy_modes > 0 {
        Verdict::Marginal
    } else {
        Verdict::Stable
    }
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
    let finite = eigenvalues.iter().all(|l| l.is_finite());
    StabilityReport {
        lowest: eigenvalues.iter().take(count).copied().collect(),
        largest,
        floppy_modes,
        negative_modes,
        verdict: verdict(negative_modes, floppy_modes, finite),
        saturated: false,
        lowest_mode: None,
    }
}

/// The symmetric part of the tangent at the state, disk 0's translation removed, restricted to the
/// degrees of freedom that carry any stiffness; with the full index (in `0..n`) of each row kept, and
/// the number of degrees of freedom left out (each an exact zero mode: a free disk's translations and
/// rotation, a rotation held by nothing). Taking them out also keeps the Krylov iteration away from the
/// exactly degenerate invariant subspace they span.
fn symmetric_part(problem: &StaticProblem) -> (SparseColMat<usize, f64>, Vec<usize>, usize) {
    let n = problem.dofs();
    let e = problem.evaluate(&vec![0.0; n], true);
    let mut entries: Vec<(usize, usize, f64)> = Vec::with_capacity(2 * e.stiffness.len());
    let mut stiff = vec![false; n];
    for (p, &v) in problem.pattern().iter().zip(&e.stiffness) {
        if p.row < 2 || p.col < 2 || v == 0.0 {
            continue;
        }
        stiff[p.row] = true;
        stiff[p.col] = true;
        entries.push((p.row, p.col, 0.5 * v));
    }
    let active: Vec<usize> = (2..n).filter(|&k| stiff[k]).collect();
    let mut index = vec![usize::MAX; n];
    for (r, &k) in active.iter().enumerate() {
        index[k] = r;
    }
    let mut triplets: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(2 * entries.len());
    for (row, col, v) in entries {
        triplets.push(Triplet::new(index[row], index[col], v));
        triplets.push(Triplet::new(index[col], index[row], v));
    }
    // Every diagonal entry exists, so that shifting the diagonal is a refill of values.
    let m = active.len();
    triplets.extend((0..m).map(|k| Triplet::new(k, k, 0.0)));
    let k = SparseColMat::try_new_from_triplets(m, m, &triplets)
        .expect("indices are within the matrix");
    (k, active, n - 2 - m)
}

/// `K_s + sigma I` for a matrix whose diagonal entries all exist.
fn shifted(k: &SparseColMat<usize, f64>, sigma: f64) -> SparseColMat<usize, f64> {
    let mut m = k.clone();
    let (symbolic, values) = m.parts_mut();
    let (col_ptr, row_idx) = (symbolic.col_ptr(), symbolic.row_idx());
    for c in 0..symbolic.ncols() {
        for idx in col_ptr[c]..col_ptr[c + 1] {
            if row_idx[idx] == c {
                values[idx] += sigma;
            }
        }
    }
    m
}

/// The eigenvalue of largest magnitude of a symmetric matrix, by power iteration (to a few per cent).
fn largest_eigenvalue(k: &SparseColMat<usize, f64>) -> f64 {
    let m = k.nrows();
    let mut x = Mat::<f64>::from_fn(m, 1, |r, _| 1.0 + ((r * 7919) % 13) as f64 / 13.0);
    let mut lambda = 0.0;
    for _ in 0..60 {
        let norm = x.norm_l2();
        if !norm.is_finite() {
            return f64::NAN;
        }
        if norm == 0.0 {
            return lambda;
        }
        x *= faer::Scale(1.0 / norm);
        let y = k * &x;
        lambda = (x.transpose() * &y)[(0, 0)];
        x = y;
    }
    lambda
}

/// The largest eigenvalues `mu` of `(K_s + sigma I)^-1` and their vectors, by Lanczos with full
/// reorthogonalisation on the Cholesky factor (a bounded number of steps, no restart: it always ends);
/// returns how many were computed.
fn shift_invert_lanczos(
    factor: Llt<usize, f64>,
    m: usize,
    mut vectors: MatMut<'_, f64>,
    mu: &mut [f64],
) -> usize {
    let count = mu.len();
    let steps = (8 * count).max(60).min(m);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    // A deterministic, unstructured start vector (splitmix64 of the row index).
    let mut v: Vec<f64> = (0..m)
        .map(|r| {
            let mut z = (r as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            0.5 + (z ^ (z >> 31)) as f64 / u64::MAX as f64
        })
        .collect();
    let norm = dot(&v, &v).sqrt();
    v.iter_mut().for_each(|x| *x /= norm);
    let (mut basis, mut alpha, mut beta): (Vec<Vec<f64>>, Vec<f64>, Vec<f64>) =
        (Vec::new(), Vec::new(), Vec::new());
    for j in 0..steps {
        let mut w = Mat::<f64>::from_fn(m, 1, |r, _| v[r]);
        factor.solve_in_place(w.as_mut());
        let mut w: Vec<f64> = (0..m).map(|r| w[(r, 0)]).collect();
        if w.iter().any(|x| !x.is_finite()) {
            break;
        }
        let a = dot(&w, &v);
        alpha.push(a);
        basis.push(std::mem::take(&mut v));
        for _ in 0..2 {
            for b in &basis {
                let c = dot(&w, b);
                w.iter_mut().zip(b).for_each(|(x, y)| *x -= c * y);
            }
        }
        let next = dot(&w, &w).sqrt();
        if j + 1 == steps || next.is_nan() || next <= 1e-12 * a.abs() {
            break;
        }
        beta.push(next);
        v = w.into_iter().map(|x| x / next).collect();
    }
    let k = alpha.len();
    if k == 0 {
        return 0;
    }
    let t = Mat::<f64>::from_fn(k, k, |r, c| {
        if r == c {
            alpha[r]
        } else if r + 1 == c || c + 1 == r {
            beta[r.min(c)]
        } else {
            0.0
        }
    });
    let Ok(eigen) = t.self_adjoint_eigen(Side::Lower) else {
        return 0;
    };
    let found = count.min(k);
    for c in 0..found {
        let idx = k - 1 - c;
        mu[c] = eigen.S()[idx];
        for r in 0..m {
            vectors[(r, c)] = (0..k).map(|j| basis[j][r] * eigen.U()[(j, idx)]).sum();
        }
    }
    found
}

/// Sparse stability analysis (see the module docs); `tol` is relative to the largest eigenvalue and
/// `count` eigenvalues are computed (at least 1).
pub fn sparse_stability(
    law: &LawParams,
    packing: &Packing,
    load: Load,
    tol: f64,
    count: usize,
) -> StabilityReport {
    faer::set_global_parallelism(Par::Seq);
    let problem = StaticProblem::new(*law, load, packing, 0.0);
    let (k, active, free) = symmetric_part(&problem);
    let m = k.nrows();
    let largest = largest_eigenvalue(&k);
    let unfinished = |largest: f64| StabilityReport {
        lowest: vec![f64::NAN],
        largest,
        floppy_modes: 0,
        negative_modes: 0,
        verdict: Verdict::Unstable,
        saturated: false,
        lowest_mode: None,
    };
    // The eigenvalue of largest magnitude sets the scale (it is negative on a pair that only attracts).
    let magnitude = largest.abs();
    if m == 0 || k.val().iter().all(|&v| v == 0.0) {
        // No stiffness at all (disks apart): every mode is floppy.
        return StabilityReport {
            lowest: vec![0.0; count.clamp(1, (m + free).max(1))],
            largest: 0.0,
            floppy_modes: m + free,
            negative_modes: 0,
            verdict: Verdict::Marginal,
            saturated: false,
            lowest_mode: None,
        };
    }
    if !largest.is_finite() || magnitude == 0.0 {
        return unfinished(largest);
    }
    let scale = tol * magnitude;
    // The inertia test at -scale, then a shift that makes the matrix positive definite.
    let mut sigma = scale;
    let mut positive_at_threshold = true;
    let factor = loop {
        match shifted(&k, sigma).sp_cholesky(Side::Lower) {
            Ok(f) => break f,
            Err(_) if sigma < 2.0 * magnitude => {
                positive_at_threshold = false;
                sigma *= 10.0;
            }
            Err(_) => return unfinished(largest),
        }
    };
    let count = count.clamp(1, m);
    let (mut vectors, mut mu) = (Mat::<f64>::zeros(m, count), vec![0.0; count]);
    let found = if m < 64 {
        // A tiny system is solved densely.
        let eigen = k
            .to_dense()
            .self_adjoint_eigen(Side::Lower)
            .expect("dense symmetric eigendecomposition");
        for (c, mu) in mu.iter_mut().enumerate() {
            *mu = 1.0 / (eigen.S()[c] + sigma);
            vectors.col_mut(c).copy_from(eigen.U().col(c));
        }
        count
    } else {
        shift_invert_lanczos(factor, m, vectors.as_mut(), &mut mu)
    };
    let mut pairs: Vec<(f64, usize)> = (0..found).map(|c| (1.0 / mu[c] - sigma, c)).collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let computed: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let mut negative_modes = computed.iter().filter(|&&l| l < -scale).count();
    if !positive_at_threshold {
        negative_modes = negative_modes.max(1);
    }
    let floppy_modes = free + computed.iter().filter(|&&l| l.abs() <= scale).count();
    // The left-out degrees of freedom are exact zeros among the lowest eigenvalues.
    let mut lowest = computed.clone();
    lowest.extend(std::iter::repeat_n(0.0, free.min(count)));
    lowest.sort_by(|a, b| a.total_cmp(b));
    lowest.truncate(count);
    let lowest_mode = pairs.first().map(|&(_, c)| {
        let mut v = vec![0.0; problem.dofs()];
        for (r, &full) in active.iter().enumerate() {
            v[full] = vectors[(r, c)];
        }
        v
    });
    let finite = lowest.iter().all(|l| l.is_finite()) && !lowest.is_empty();
    StabilityReport {
        saturated: negative_modes + floppy_modes - free >= found,
        lowest: if lowest.is_empty() {
            vec![f64::NAN]
        } else {
            lowest
        },
        largest,
        floppy_modes,
        negative_modes,
        verdict: verdict(negative_modes, floppy_modes, finite),
        lowest_mode,
    }
}
