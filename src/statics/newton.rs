//! Damped Newton on one load increment (first version).
//!
//! Solves `R(q) = 0` for the residual of [`super::assemble`]: each iteration factorises the tangent
//! `K + lambda I` (sparse LU from faer, since `K` is not symmetric on the sliding branch; `lambda` a small
//! Levenberg regularisation that grows when a step fails), takes the step `dq = (K + lambda I)^-1 R`,
//! limits its largest component to `max_step`, and backtracks on the merit `|R|^2` until it decreases.
//! The two global translations are removed by pinning the translation of disk 0.
//!
//! Every ending is named: converged (the criterion of MODEL.md section 5 on `R`), stalled (no step
//! decreases the merit, or the iteration budget is spent), diverged (a non-finite value, a failed
//! factorisation, or a move beyond the margin of the increment's pair list). The last good `q` is kept.
//!
//! Still to come (issue 3): reuse of the symbolic factorisation while the pattern holds, contact lists
//! refreshed between increments inside an equilibrator, FIRE as fallback.

use super::assemble::StaticProblem;
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::Mat;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct NewtonParams {
    pub max_iterations: usize,
    /// Largest change of one degree of freedom per iteration (units of `a`, radians, strain).
    pub max_step: f64,
    /// Backtracking halvings per iteration.
    pub halvings: usize,
    /// Initial Levenberg regularisation, relative to the largest diagonal entry of `K`.
    pub regularisation: f64,
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            max_iterations: 100,
            max_step: 1e-3,
            halvings: 30,
            regularisation: 1e-12,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Outcome {
    Converged,
    Stalled { reason: String },
    Diverged { reason: String },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NewtonReport {
    pub outcome: Outcome,
    pub iterations: usize,
    pub factorisations: usize,
    /// Largest residual relative to `F1` at the last good point.
    pub relative_residual: f64,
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

fn merit(r: &[f64]) -> f64 {
    r.iter().skip(2).map(|x| x * x).sum()
}

/// Newton iterations from `q = 0` until the relative residual is below `tolerance`.
pub fn solve_increment(
    problem: &StaticProblem,
    tolerance: f64,
    params: &NewtonParams,
) -> (Vec<f64>, NewtonReport) {
    let n = problem.dofs();
    let mut q = vec![0.0; n];
    let mut eval = problem.evaluate(&q, true);
    pin(&mut eval.residual);
    let mut relative = relative_residual_of(problem, &q, &eval.residual);
    let mut factorisations = 0;
    let mut lambda_rel = params.regularisation;
    let report = |outcome, iterations, factorisations, relative| NewtonReport {
        outcome,
        iterations,
        factorisations,
        relative_residual: relative,
    };
    for iteration in 0..params.max_iterations {
        if relative < tolerance {
            return (
                q,
                report(Outcome::Converged, iteration, factorisations, relative),
            );
        }
        let max_diagonal = eval
            .stiffness
            .iter()
            .filter(|t| t.row == t.col)
            .map(|t| t.val.abs())
            .fold(0.0, f64::max)
            .max(1.0);
        let mut triplets: Vec<Triplet<usize, usize, f64>> = eval
            .stiffness
            .iter()
            .filter(|t| t.row >= 2 && t.col >= 2)
            .copied()
            .collect();
        triplets.extend((0..n).map(|k| {
            let v = if k < 2 {
                1.0
            } else {
                lambda_rel * max_diagonal
            };
            Triplet::new(k, k, v)
        }));
        factorisations += 1;
        let lu = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| format!("stiffness assembly failed: {e:?}"))
            .and_then(|k| {
                k.sp_lu()
                    .map_err(|e| format!("LU factorisation failed: {e:?}"))
            });
        let lu = match lu {
            Ok(lu) => lu,
            Err(reason) => {
                let outcome = Outcome::Diverged { reason };
                return (q, report(outcome, iteration, factorisations, relative));
            }
        };
        let rhs = Mat::<f64>::from_fn(n, 1, |r, _| eval.residual[r]);
        let dq = lu.solve(&rhs);
        let mut step: Vec<f64> = (0..n).map(|r| dq[(r, 0)]).collect();
        if step.iter().any(|x| !x.is_finite()) {
            lambda_rel = (lambda_rel * 100.0).max(1e-10);
            continue;
        }
        let largest = step.iter().map(|x| x.abs()).fold(0.0, f64::max);
        if largest > params.max_step {
            let s = params.max_step / largest;
            step.iter_mut().for_each(|x| *x *= s);
        }
        // Backtracking on |R|^2.
        let m0 = merit(&eval.residual);
        let mut accepted = None;
        let mut t = 1.0;
        for _ in 0..params.halvings {
            let trial: Vec<f64> = q.iter().zip(&step).map(|(a, b)| a + t * b).collect();
            let mut e = problem.evaluate(&trial, true);
            pin(&mut e.residual);
            if e.residual.iter().all(|x| x.is_finite()) && merit(&e.residual) < m0 {
                accepted = Some((trial, e));
                break;
            }
            t *= 0.5;
        }
        match accepted {
            Some((trial, e)) => {
                q = trial;
                eval = e;
                relative = relative_residual_of(problem, &q, &eval.residual);
                lambda_rel = (lambda_rel * 0.1).max(params.regularisation);
            }
            None if lambda_rel < 1e-2 => lambda_rel = (lambda_rel * 1000.0).max(1e-10),
            None => {
                let reason =
                    "no step along the regularised Newton direction decreases |R|".to_string();
                return (
                    q,
                    report(
                        Outcome::Stalled { reason },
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
                    Outcome::Diverged { reason },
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
                Outcome::Converged,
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
            Outcome::Stalled { reason },
            params.max_iterations,
            factorisations,
            relative,
        ),
    )
}

/// Pin the translation of disk 0: its two residual components are not equations.
fn pin(residual: &mut [f64]) {
    residual[0] = 0.0;
    residual[1] = 0.0;
}
