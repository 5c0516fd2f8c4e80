//! Damped Newton on one load increment.
//!
//! Solves `R(q) = 0` for the residual of [`super::assemble`] by Levenberg-Marquardt-damped Newton: each
//! iteration factorises `K + lambda diag|K|` (Marquardt's scaling: every degree of freedom damped by its
//! own diagonal stiffness, so forces, moments and cell strains alike; sparse LU from faer, since `K` is
//! not symmetric on the sliding branch), takes the step `dq = (K + lambda diag|K|)^-1 R`, limits its
//! largest component to `max_step`, and backtracks on the merit `|R|^2` (a few halvings; cell rows as
//! stresses, in the criterion's units). A full step
//! lowers `lambda` tenfold (towards plain Newton, quadratic convergence), a cut step raises it tenfold, a
//! failed one a hundredfold (towards small steps along the scaled residual); the run stalls when
//! `lambda` passes `1e6`. The two global translations are removed by pinning the translation of disk 0;
//! its force is still checked (it is minus the sum of all the others).
//!
//! The sparsity pattern is that of every pair of the increment's list (within the interaction range
//! plus a margin), fixed for the increment whatever contacts open or close, so the symbolic structure and
//! the symbolic LU are built once per increment and only the values are refilled at each iteration.
//! The two cell strains couple to every disk; they are kept out of the sparse factorisation (which they
//! would make dense: measured 5x slower at N = 400) and eliminated by a bordered solve, the 2 x 2 Schur
//! complement `K_cc - K_cd A^-1 K_dc` with `A` the disks' block.
//!
//! Every ending is named: converged (the criterion of docs/MODEL.md section 5 on `R`), stalled (no step
//! decreases the merit, or the iteration budget is spent), moved (a disk went beyond the margin of the
//! increment's pair list: the caller re-references and goes on), diverged (a non-finite value or a
//! failed factorisation). The last good `q` is kept. Contacts are created and opened between
//! iterations by the residual itself (every pair of the list is evaluated at every point); the
//! equilibrator ([`super::equilibrator`]) refreshes the list between increments and falls back on a
//! relaxation when Newton stalls.

use super::assemble::StaticProblem;
use crate::model::law::Tangent as TangentKind;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::{Argsort, Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Conj, Mat, Par};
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
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            max_iterations: 100,
            max_step: 1e-3,
            halvings: 4,
            regularisation: 1e-12,
            consistent_below: f64::INFINITY,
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

/// The tangent of one increment with its fixed sparsity pattern: the symbolic structure of the disks'
/// block, the order in which the values fill it, and its symbolic LU, all built once and reused at every
/// iteration, as are the numeric factors' storage and the work space (faer's low-level LU: no
/// allocation per factorisation). The two cell strains couple to every disk: kept in the sparse matrix
/// they would make the LU dense, so they are eliminated by a bordered solve (the 2 x 2 Schur complement).
struct Tangent {
    /// Disk degrees of freedom (`3 N`); the cell strains, if any, follow.
    disks: usize,
    dofs: usize,
    pattern: Vec<Pair<usize, usize>>,
    symbolic: SymbolicSparseColMat<usize>,
    argsort: Argsort<usize>,
    lu: Option<SymbolicLu<usize>>,
    numeric: NumericLu<usize, f64>,
    work: MemBuffer,
    values: Vec<f64>,
}

/// One factorised tangent: the cell border (the disks' LU stays in the [`Tangent`]).
struct Factorised {
    /// `K_dc` (disks x cell), `K_cd` (cell x disks), `K_cc`.
    border: Vec<[f64; 2]>,
    border_t: Vec<[f64; 2]>,
    corner: [[f64; 2]; 2],
}

impl Tangent {
    fn new(problem: &StaticProblem) -> Result<Self, String> {
        let dofs = problem.dofs();
        let disks = 3 * problem.reference().len();
        let pattern = problem.pattern();
        let mut block: Vec<Pair<usize, usize>> = pattern
            .iter()
            .filter(|p| p.row < disks && p.col < disks)
            .copied()
            .collect();
        block.extend((0..disks).map(|k| Pair { row: k, col: k }));
        let (symbolic, argsort) = SymbolicSparseColMat::try_new_from_indices(disks, disks, &block)
            .map_err(|e| format!("stiffness pattern: {e:?}"))?;
        Ok(Tangent {
            disks,
            dofs,
            pattern,
            symbolic,
            argsort,
            lu: None,
            numeric: NumericLu::new(),
            work: MemBuffer::new(StackReq::EMPTY),
            values: Vec::with_capacity(block.len()),
        })
    }

    /// Factorise `K + diag(damping)` with disk 0's translation pinned (identity rows and columns).
    fn factorise(&mut self, stiffness: &[f64], damping: &[f64]) -> Result<Factorised, String> {
        let m = self.disks;
        let mut border = vec![[0.0; 2]; m];
        let mut border_t = vec![[0.0; 2]; m];
        let mut corner = [[0.0; 2]; 2];
        self.values.clear();
        for (p, &v) in self.pattern.iter().zip(stiffness) {
            let pinned = p.row < 2 || p.col < 2;
            match (p.row < m, p.col < m) {
                (true, true) => self.values.push(if pinned { 0.0 } else { v }),
                (true, false) if !pinned => border[p.row][p.col - m] += v,
                (false, true) if !pinned => border_t[p.col][p.row - m] += v,
                (false, false) => corner[p.row - m][p.col - m] += v,
                _ => {}
            }
        }
        self.values
            .extend((0..m).map(|k| if k < 2 { 1.0 } else { damping[k] }));
        for k in m..self.dofs {
            corner[k - m][k - m] += damping[k];
        }
        let matrix =
            SparseColMat::new_from_argsort(self.symbolic.clone(), &self.argsort, &self.values)
                .map_err(|e| format!("stiffness assembly failed: {e:?}"))?;
        if self.lu.is_none() {
            let symbolic = factorize_symbolic_lu(matrix.symbolic(), Default::default())
                .map_err(|e| format!("symbolic LU failed: {e:?}"))?;
            let work = StackReq::any_of(&[
                symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
                symbolic.solve_in_place_scratch::<f64>(3, Par::Seq),
            ]);
            self.work = MemBuffer::try_new(work).map_err(|e| format!("LU work space: {e:?}"))?;
            self.lu = Some(symbolic);
        }
        let symbolic = self.lu.as_ref().expect("set above");
        symbolic
            .factorize_numeric_lu(
                &mut self.numeric,
                matrix.as_ref(),
                Par::Seq,
                MemStack::new(&mut self.work),
                Default::default(),
            )
            .map_err(|e| format!("LU factorisation failed: {e:?}"))?;
        Ok(Factorised {
            border,
            border_t,
            corner,
        })
    }
}

impl Tangent {
    /// Solve `(K + damping) dq = rhs` with the last factorisation `f` (disk 0's translation rows of `rhs`
    /// ignored).
    fn solve(&mut self, f: &Factorised, rhs: &[f64]) -> Vec<f64> {
        let m = f.border.len();
        let cells = rhs.len() - m;
        let disk_rhs = |r: usize| if r < 2 { 0.0 } else { rhs[r] };
        // A^-1 [r_d, K_dc]: the disks' response to the residual and to each cell strain.
        let columns = 1 + cells;
        let mut x = Mat::<f64>::from_fn(m, columns, |r, c| {
            if c == 0 {
                disk_rhs(r)
            } else {
                f.border[r][c - 1]
            }
        });
        let symbolic = self.lu.as_ref().expect("solve follows a factorisation");
        LuRef::new_unchecked(symbolic, &self.numeric).solve_in_place_with_conj(
            Conj::No,
            x.as_mut(),
            Par::Seq,
            MemStack::new(&mut self.work),
        );
        let mut dq: Vec<f64> = (0..m).map(|r| x[(r, 0)]).collect();
        if cells == 0 {
            return dq;
        }
        // Schur complement S = K_cc - K_cd A^-1 K_dc, right side r_c - K_cd A^-1 r_d.
        let mut s = f.corner;
        let mut b = [rhs[m], rhs[m + 1]];
        for r in 0..m {
            for k in 0..2 {
                b[k] -= f.border_t[r][k] * x[(r, 0)];
                for l in 0..2 {
                    s[k][l] -= f.border_t[r][k] * x[(r, 1 + l)];
                }
            }
        }
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let eps = [
            (s[1][1] * b[0] - s[0][1] * b[1]) / det,
            (s[0][0] * b[1] - s[1][0] * b[0]) / det,
        ];
        for (r, v) in dq.iter_mut().enumerate() {
            *v -= x[(r, 1)] * eps[0] + x[(r, 2)] * eps[1];
        }
        dq.extend(eps);
        dq
    }
}

/// Newton iterations from `q = 0` until the relative residual is below `tolerance`.
pub fn solve_increment(
    problem: &StaticProblem,
    tolerance: f64,
    params: &NewtonParams,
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
    let mut factorisations = 0;
    let mut lambda = params.regularisation;
    let mut damping = vec![0.0; n];
    let report = |outcome, iterations, factorisations, relative| NewtonReport {
        outcome,
        iterations,
        factorisations,
        relative_residual: relative,
    };
    let diverged = |reason: String, iterations, factorisations, relative| {
        report(
            NewtonOutcome::Diverged { reason },
            iterations,
            factorisations,
            relative,
        )
    };
    if !relative.is_finite() {
        let reason = "non-finite residual at the start".to_string();
        return (q, diverged(reason, 0, 0, relative));
    }
    let mut tangent = match Tangent::new(problem) {
        Ok(t) => t,
        Err(reason) => return (q, diverged(reason, 0, 0, relative)),
    };
    let pattern = problem.pattern();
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
        damping.iter_mut().for_each(|d| *d = 0.0);
        for (p, v) in pattern.iter().zip(&eval.stiffness) {
            if p.row == p.col {
                damping[p.row] += v;
            }
        }
        let floor = 1e-12 * damping.iter().map(|d| d.abs()).fold(0.0, f64::max).max(1.0);
        damping
            .iter_mut()
            .for_each(|d| *d = lambda * d.abs().max(floor));
        factorisations += 1;
        let lu = match tangent.factorise(&eval.stiffness, &damping) {
            Ok(lu) => lu,
            Err(reason) => {
                return (q, diverged(reason, iteration, factorisations, relative));
            }
        };
        // Disk 0's translation is pinned: its two rows are not equations (its force is minus the sum of
        // all the others, and is checked with them).
        let mut step = tangent.solve(&lu, &eval.residual);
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
            None if lambda < 1e6 => lambda = (lambda * 100.0).max(1e-6),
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
