//! Damped Newton on one load increment.
//!
//! Solves `R(q) = 0` for the residual of [`super::assemble`] by Levenberg-Marquardt-damped Newton: each
//! iteration factorises `K + lambda diag|K|` (Marquardt's scaling: every degree of freedom damped by its
//! own diagonal stiffness, so forces, moments and cell strains alike; the linear solve is that of
//! [`super::linear`], `L D L^T` of the symmetric part with GMRES for the sliding contacts' unsymmetric
//! part, sparse LU as fallback), takes the step `dq = (K + lambda diag|K|)^-1 R`, limits its
//! largest component to `max_step`, and backtracks on the merit `|R|^2` (a few halvings; cell rows as
//! stresses, in the criterion's units). A full step
//! lowers `lambda` tenfold (towards plain Newton, quadratic convergence), a cut step raises it tenfold, a
//! failed one a hundredfold (towards small steps along the scaled residual); the run stalls when
//! `lambda` passes `1e6`. The two global translations are removed by pinning the translation of disk 0;
//! its force is still checked (it is minus the sum of all the others).
//!
//! The sparsity pattern is that of every pair of the increment's list (within the interaction range
//! plus a margin), fixed for the increment whatever contacts open or close, so the symbolic analyses
//! are built once per increment and only the values are refilled at each iteration. The two cell
//! strains couple to every disk; they are kept out of the sparse factorisation (which they would make
//! dense: measured 5x slower at N = 400) and eliminated by a bordered solve, the 2 x 2 Schur complement.
//!
//! Every ending is named: converged (the criterion of docs/MODEL.md section 5 on `R`), stalled (no step
//! decreases the merit, or the iteration budget is spent), moved (a disk went beyond the margin of the
//! increment's pair list: the caller re-references and goes on), diverged (a non-finite value or a
//! failed factorisation). The last good `q` is kept. Contacts are created and opened between
//! iterations by the residual itself (every pair of the list is evaluated at every point); the
//! equilibrator ([`super::equilibrator`]) refreshes the list between increments and falls back on a
//! relaxation when Newton stalls.

use super::assemble::StaticProblem;
use super::linear::{LinearCounts, LinearSolver, TangentCache};
use crate::model::law::Tangent as TangentKind;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct NewtonParams {
    pub max_iterations: usize,
    /// Largest change of one degree of freedom per iteration (units of `a`, radians, strain).
    pub max_step: f64,
    /// Backtracking halvings per iteration.
    pub halvings: usize,
    /// Initial Levenberg-Marquardt damping, relative to each degree of freedom's diagonal stiffness.
    pub regularisation: f64,
    /// Below this relative residual the exact tangent is used; above it, the elastic one
    /// ([`TangentKind::Elastic`]: sliding springs keep their stiffness), which is never singular where
    /// springs slide but converges only linearly. The default (infinity) is the exact tangent always:
    /// with Marquardt's damping it was as fast or faster on plastic steps of the quick run (N = 400).
    pub consistent_below: f64,
    /// The factorisation of each step ([`super::linear`]).
    pub linear: LinearSolver,
    /// Consecutive iterations whose line search finds no decrease before the run is called stalled
    /// (each raises the damping a hundredfold; the run stalls anyway when it passes `1e6`). A caller
    /// with a fallback (the equilibrator's relaxation) gives up early: at a snap-through (adhesive
    /// contacts reaching their pull-off) no damping finds a decrease, and the escalation only costs
    /// factorisations.
    pub failed_searches: usize,
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            max_iterations: 100,
            max_step: 1e-3,
            halvings: 4,
            regularisation: 1e-12,
            consistent_below: f64::INFINITY,
            linear: LinearSolver::Ldlt,
            failed_searches: usize::MAX,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum NewtonOutcome {
    Converged,
    /// No step decreases the residual, or the iteration budget is spent.
    Stalled {
        reason: String,
    },
    /// A disk moved beyond the reach of the increment's pair list: re-reference and go on.
    Moved {
        reason: String,
    },
    /// A non-finite value or a failed factorisation.
    Diverged {
        reason: String,
    },
}

impl std::fmt::Display for NewtonOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NewtonOutcome::Converged => write!(f, "converged"),
            NewtonOutcome::Stalled { reason } => write!(f, "stalled: {reason}"),
            NewtonOutcome::Moved { reason } => write!(f, "moved: {reason}"),
            NewtonOutcome::Diverged { reason } => write!(f, "diverged: {reason}"),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NewtonReport {
    pub outcome: NewtonOutcome,
    pub iterations: usize,
    pub factorisations: usize,
    /// Largest residual relative to `F1` at the last good point.
    pub relative_residual: f64,
    /// The linear solves: symbolic analyses, GMRES iterations, LU fallbacks.
    pub linear: LinearCounts,
}

/// Largest residual of the problem at `q` relative to `F1` (disk 0 included).
pub fn relative_residual(problem: &StaticProblem, q: &[f64]) -> f64 {
    relative_residual_of(problem, q, &problem.evaluate(q, false).residual)
}

/// Largest residual relative to `F1` (forces, moments, and stress `Q_k (1 + eps_k) / A`).
fn relative_residual_of(problem: &StaticProblem, q: &[f64], r: &[f64]) -> f64 {
    let n = problem.reference().len();
    let scale = problem.load.force_scale();
    let mut worst: f64 = 0.0;
    for i in 0..n {
        worst = worst
            .max(r[3 * i].hypot(r[3 * i + 1]))
            .max(r[3 * i + 2].abs());
    }
    if problem.has_cell_dofs() {
        let l = problem.reference().cell.lengths;
        let area = l[0] * l[1] * (1.0 + q[3 * n]) * (1.0 + q[3 * n + 1]);
        for k in 0..2 {
            worst = worst.max((r[3 * n + k] * (1.0 + q[3 * n + k]) / area).abs());
        }
    }
    worst / scale
}

/// The merit `|R|^2` of the line search, in the units of the criterion: forces and moments as they are,
/// each cell row as the stress it stands for times `a` (`Q_k (1 + eps_k) / A`, as in
/// [`relative_residual`]); unscaled, the cell rows (`A` times a stress) would outweigh every disk's by
/// the cell area and the line search would trade the disks' balance for the cell's. Disk 0's translation
/// (pinned) is left out.
fn merit(problem: &StaticProblem, q: &[f64], r: &[f64]) -> f64 {
    let disks = 3 * problem.reference().len();
    let mut sum: f64 = r[2..disks].iter().map(|x| x * x).sum();
    if problem.has_cell_dofs() {
        let l = problem.reference().cell.lengths;
        let area = l[0] * l[1] * (1.0 + q[disks]) * (1.0 + q[disks + 1]);
        for k in 0..2 {
            sum += (r[disks + k] * (1.0 + q[disks + k]) / area).powi(2);
        }
    }
    sum
}

/// Marquardt's damping `lambda |K_kk|` of every unknown (floored at 1e-12 of the largest diagonal
/// stiffness, so that a free unknown is still damped) into `damping`, from the stiffness values
/// aligned with `pattern`.
pub fn marquardt_damping(
    pattern: &[faer::sparse::Pair<usize, usize>],
    stiffness: &[f64],
    lambda: f64,
    damping: &mut [f64],
) {
    damping.iter_mut().for_each(|d| *d = 0.0);
    for (p, v) in pattern.iter().zip(stiffness) {
        if p.row == p.col {
            damping[p.row] += v;
        }
    }
    let floor = 1e-12 * damping.iter().map(|d| d.abs()).fold(0.0, f64::max).max(1.0);
    damping
        .iter_mut()
        .for_each(|d| *d = lambda * d.abs().max(floor));
}

/// Newton iterations from `q = 0` until the relative residual is below `tolerance`.
pub fn solve_increment(
    problem: &StaticProblem,
    tolerance: f64,
    params: &NewtonParams,
) -> (Vec<f64>, NewtonReport) {
    solve_increment_with(problem, tolerance, params, &mut TangentCache::default())
}

/// As [`solve_increment`], with the symbolic analyses of `cache` where the pattern is the one they
/// were built for (a sequence of increments on the same pair list analyses it once).
pub fn solve_increment_with(
    problem: &StaticProblem,
    tolerance: f64,
    params: &NewtonParams,
    cache: &mut TangentCache,
) -> (Vec<f64>, NewtonReport) {
    let (q, mut report) = iterate(problem, tolerance, params, cache);
    if let Some(counts) = cache.counts() {
        report.linear = counts;
        report.factorisations = counts.factorisations;
    }
    (q, report)
}

/// The iterations of [`solve_increment_with`], with the tangent's solver from `cache`.
fn iterate(
    problem: &StaticProblem,
    tolerance: f64,
    params: &NewtonParams,
    cache: &mut TangentCache,
) -> (Vec<f64>, NewtonReport) {
    // faer's own threads were slower than one at these sizes on 2 cores (N = 1400: 40 ms against
    // 5 ms per factorisation), and one thread keeps the bits independent of the machine.
    faer::set_global_parallelism(faer::Par::Seq);
    let n = problem.dofs();
    let mut q = vec![0.0; n];
    let kind = |relative: f64| {
        if relative < params.consistent_below {
            TangentKind::Consistent
        } else {
            TangentKind::Elastic
        }
    };
    let mut eval = problem.evaluate_with(&q, true, TangentKind::Elastic);
    let mut relative = relative_residual_of(problem, &q, &eval.residual);
    let factorisations = 0;
    let mut lambda = params.regularisation;
    let mut damping = vec![0.0; n];
    let report = |outcome, iterations, factorisations, relative| NewtonReport {
        outcome,
        iterations,
        factorisations,
        relative_residual: relative,
        linear: LinearCounts::default(),
    };
    let diverged = |reason: String, iterations, factorisations, relative| {
        report(
            NewtonOutcome::Diverged { reason },
            iterations,
            factorisations,
            relative,
        )
    };
    // The solver first, so that every report after this point has its counts.
    let (pattern, tangent) = match cache.solver(problem, params.linear) {
        Ok(kept) => kept,
        Err(reason) => return (q, diverged(reason, 0, 0, relative)),
    };
    if !relative.is_finite() {
        let reason = "non-finite residual at the start".to_string();
        return (q, diverged(reason, 0, 0, relative));
    }
    // The weights of the merit: cell rows as the stresses they stand for.
    let weights = |q: &[f64]| -> Vec<f64> {
        let disks = 3 * problem.reference().len();
        let mut w = vec![1.0; n];
        if problem.has_cell_dofs() {
            let l = problem.reference().cell.lengths;
            let area = l[0] * l[1] * (1.0 + q[disks]) * (1.0 + q[disks + 1]);
            for k in 0..2 {
                w[disks + k] = (1.0 + q[disks + k]) / area;
            }
        }
        w
    };
    let mut failures = 0;
    for iteration in 0..params.max_iterations {
        if relative < tolerance {
            return (
                q,
                report(
                    NewtonOutcome::Converged,
                    iteration,
                    factorisations,
                    relative,
                ),
            );
        }
        // Marquardt's scaling: the damping of each degree of freedom is its own diagonal stiffness, so
        // forces, moments and cell strains are damped alike whatever their units.
        marquardt_damping(pattern, &eval.stiffness, lambda, &mut damping);
        if let Err(reason) = tangent.factorise(&eval.stiffness, &damping) {
            return (q, diverged(reason, iteration, factorisations, relative));
        }
        // Disk 0's translation is pinned: its two rows are not equations (its force is minus the sum of
        // all the others, and is checked with them).
        let mut step = tangent.solve(&eval.residual, &weights(&q));
        if step.iter().any(|x| !x.is_finite()) {
            lambda = (lambda * 100.0).max(1e-6);
            continue;
        }
        let largest = step.iter().map(|x| x.abs()).fold(0.0, f64::max);
        if largest > params.max_step {
            let s = params.max_step / largest;
            step.iter_mut().for_each(|x| *x *= s);
        }
        // Backtracking on |R|^2; a step that needs cutting raises the damping for the next one.
        let m0 = merit(problem, &q, &eval.residual);
        let mut accepted = None;
        let mut t = 1.0;
        for _ in 0..params.halvings {
            let trial: Vec<f64> = q.iter().zip(&step).map(|(a, b)| a + t * b).collect();
            let e = problem.evaluate_with(&trial, true, kind(relative));
            if e.residual.iter().all(|x| x.is_finite()) && merit(problem, &trial, &e.residual) < m0
            {
                accepted = Some((trial, e));
                break;
            }
            t *= 0.5;
        }
        if accepted.is_some() {
            failures = 0;
        } else {
            failures += 1;
        }
        match accepted {
            Some((trial, e)) => {
                q = trial;
                eval = e;
                relative = relative_residual_of(problem, &q, &eval.residual);
                lambda = if t == 1.0 {
                    (lambda * 0.1).max(params.regularisation)
                } else {
                    lambda * 10.0
                };
            }
            None if lambda < 1e6 && failures < params.failed_searches => {
                lambda = (lambda * 100.0).max(1e-6)
            }
            None => {
                let reason =
                    "no step along the regularised Newton direction decreases |R|".to_string();
                return (
                    q,
                    report(
                        NewtonOutcome::Stalled { reason },
                        iteration,
                        factorisations,
                        relative,
                    ),
                );
            }
        }
        let moved = (0..problem.reference().len())
            .map(|i| q[3 * i].hypot(q[3 * i + 1]))
            .fold(0.0, f64::max);
        if moved > 0.5 * problem.margin {
            let reason = format!("a disk moved {moved:.3e} a, beyond half the pair-list margin");
            return (
                q,
                report(
                    NewtonOutcome::Moved { reason },
                    iteration + 1,
                    factorisations,
                    relative,
                ),
            );
        }
    }
    if relative < tolerance {
        return (
            q,
            report(
                NewtonOutcome::Converged,
                params.max_iterations,
                factorisations,
                relative,
            ),
        );
    }
    let reason = "iteration budget spent".to_string();
    (
        q,
        report(
            NewtonOutcome::Stalled { reason },
            params.max_iterations,
            factorisations,
            relative,
        ),
    )
}
