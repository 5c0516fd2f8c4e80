//! The linear solve of one damped-Newton step: `(K + Lambda) dq = R` for the tangent `K = -dR/dq` of
//! [`super::assemble`] (docs/MODEL.md section 5) and Marquardt's diagonal damping `Lambda`.
//!
//! `K` is symmetric where no contact slides (it is then the Hessian of the enthalpy, up to the cell's
//! stretch of the branch vectors, `O(eps)` within an increment) and unsymmetric only in the rows of
//! the sliding and rolling-at-threshold contacts. So the solve is built on the symmetric part:
//!
//! - the disks' block `A` (3 unknowns per disk, disk 0's translation pinned) is factorised as
//!   `S = (A + A^T) / 2 + Lambda_d = L D L^T` by faer's sparse Cholesky (supernodal, unpivoted
//!   `L D L^T` so that indefinite matrices factor too), in a fill-reducing ordering: the approximate
//!   minimum degree of the disks' contact graph, expanded to each disk's three unknowns;
//! - the two cell strains couple to every disk and are kept out of the sparse factorisation (they would
//!   fill it); they are eliminated by a bordered solve, the 2 x 2 Schur complement
//!   `K_cc - K_cd S^-1 K_dc`;
//! - that bordered solve `M^-1` (exact where `A` is symmetric) preconditions restarted GMRES on the
//!   true, unsymmetric `K + Lambda`, from the start `M^-1 R`: with no sliding contact it is already the
//!   answer (one product with `K` checks it), with sliding contacts GMRES corrects the unsymmetric
//!   part in a few iterations. Norms are taken in the merit's weights (cell rows as stresses).
//! - where GMRES does not reach its tolerance within 20 iterations (or the factorisation fails or
//!   gives a non-finite value) the disks' block is factorised by sparse LU (faer's, with COLAMD); each
//!   fallback is counted, and after one the rest of the increment goes to the LU directly. Where many
//!   contacts slide the symmetric part is indefinite (a sliding contact's tangential row carries
//!   `mu K_N` against the normal and no tangential stiffness) and far from the true tangent: there
//!   GMRES does not converge and the LU is the right tool; where few or none slide (elastic steps,
//!   equilibria) GMRES converges in 0 to a few iterations (2 on the N = 1400 state at P* = 1).
//!
//! The symbolic analyses (the sparse structure of `A` and of its lower triangle, the ordering, the
//! symbolic Cholesky, and the symbolic LU if one is needed) depend only on the increment's pair list:
//! they are built once per pattern and every iteration only refills the values in place; a
//! [`TangentCache`] keeps them from one increment to the next while the pair list holds, and builds
//! them again (counted in [`LinearCounts::symbolic`]) when a pair enters or leaves it.

// Loops over an unknown's index that read several parallel arrays at once are clearer as index loops.
#![allow(clippy::needless_range_loop)]

use super::assemble::StaticProblem;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{Pair, SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};
use serde::{Deserialize, Serialize};

/// Which factorisation solves the Newton step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinearSolver {
    /// `L D L^T` of the symmetric part preconditioning GMRES on the true tangent, LU as fallback.
    #[default]
    Ldlt,
    /// Sparse LU of the true tangent at every step.
    Lu,
}

/// Relative tolerance of GMRES (weighted residual norm over the right side's).
pub const KRYLOV_TOLERANCE: f64 = 1e-10;
/// GMRES restart length and the most iterations before the LU fallback.
const RESTART: usize = 20;
const MAX_KRYLOV: usize = 20;

/// Counts of the linear solves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LinearCounts {
    /// Numeric factorisations (`L D L^T` or LU).
    pub factorisations: usize,
    /// Symbolic analyses (one per pattern, plus the LU's if a fallback needed one).
    pub symbolic: usize,
    /// GMRES iterations (products with `K` beyond the first check of each solve).
    pub krylov_iterations: usize,
    /// Solves that fell back on the LU.
    pub lu_fallbacks: usize,
}

/// Where a value of the problem's pattern goes.
#[derive(Clone, Copy, Debug)]
enum Slot {
    /// In the disks' block: its index in the full matrix and in the lower triangle (the entry or its
    /// transpose), and whether it is on the diagonal.
    Disks {
        full: u32,
        lower: u32,
        diagonal: bool,
    },
    /// `K_dc[row][k]`.
    Border {
        row: u32,
        k: u8,
    },
    /// `K_cd[col][k]` (row `k` of the cell, column `col`).
    BorderT {
        col: u32,
        k: u8,
    },
    Corner {
        k: u8,
        l: u8,
    },
    /// A row or column of disk 0's pinned translation.
    Pinned,
}

/// The numeric LU fallback, with its symbolic part.
struct LuFactors {
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
}

/// The tangent of one increment with its symbolic analyses, refilled and factorised at each step.
pub struct TangentSolver {
    kind: LinearSolver,
    /// Disk unknowns `3 N`; the cell strains, if any, follow.
    disks: usize,
    dofs: usize,
    slots: Vec<Slot>,
    full: SymbolicSparseColMat<usize>,
    full_values: Vec<f64>,
    full_diagonal: Vec<usize>,
    lower: SymbolicSparseColMat<usize>,
    lower_values: Vec<f64>,
    lower_diagonal: Vec<usize>,
    cholesky: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    lu: Option<LuFactors>,
    /// Did the last numeric factorisation of `S` succeed?
    ldlt_ok: bool,
    /// Is the last factorisation the LU of the true block (no GMRES needed)?
    lu_current: bool,
    /// Has GMRES failed on this increment? Then every later step goes to the LU directly: the
    /// tangent that defeated it (many sliding contacts, whose symmetric part is indefinite and far
    /// from the true tangent) is there at the next iterations too.
    krylov_failed: bool,
    border: Vec<[f64; 2]>,
    border_t: Vec<[f64; 2]>,
    corner: [[f64; 2]; 2],
    /// `S^-1 K_dc` (or `A^-1 K_dc` after an LU), the Schur complement and its inverse.
    border_solved: Vec<[f64; 2]>,
    schur: [[f64; 2]; 2],
    schur_inverse: [[f64; 2]; 2],
    work: MemBuffer,
    pub counts: LinearCounts,
}

/// The tangent solver of the last increment, kept for the next: its symbolic analyses (structures,
/// ordering, symbolic Cholesky and LU) hold as long as the next increment has the same pairs and
/// unknowns ([`StaticProblem::pair_indices`]), as it has while no pair enters or leaves the list (an
/// elastic step, most unloading and tension steps). Other pairs, or another [`LinearSolver`], build
/// them again.
#[derive(Default)]
pub struct TangentCache {
    kept: Option<Kept>,
    /// Increments that found the analyses of the one before them and reused them.
    pub reused: usize,
}

/// One entry of a problem's pattern ([`StaticProblem::pattern`]).
type Pattern = Pair<usize, usize>;

/// A solver with what it was built for.
struct Kept {
    pairs: Vec<[u32; 2]>,
    dofs: usize,
    pattern: Vec<Pair<usize, usize>>,
    solver: TangentSolver,
}

impl TangentCache {
    /// A solver for `problem` and its pattern ([`StaticProblem::pattern`]): the kept one, its
    /// per-increment state and counts reset, if it was built for the same pairs, unknowns and kind;
    /// else a new one, kept in its place.
    pub fn solver(
        &mut self,
        problem: &StaticProblem,
        kind: LinearSolver,
    ) -> Result<(&[Pattern], &mut TangentSolver), String> {
        let pairs = problem.pair_indices();
        let fits = matches!(&self.kept, Some(k) if k.solver.kind == kind
            && k.dofs == problem.dofs() && k.pairs == pairs);
        if fits {
            self.reused += 1;
        } else {
            self.kept = None;
            let pattern = problem.pattern();
            let solver = TangentSolver::with_pattern(problem, &pattern, kind)?;
            self.kept = Some(Kept {
                pairs,
                dofs: problem.dofs(),
                pattern,
                solver,
            });
        }
        let kept = self.kept.as_mut().expect("a solver was just kept");
        if fits {
            kept.solver.start_increment();
        }
        Ok((&kept.pattern, &mut kept.solver))
    }

    /// The counts of the kept solver's increment (none where the last build failed).
    pub fn counts(&self) -> Option<LinearCounts> {
        self.kept.as_ref().map(|k| k.solver.counts)
    }
}

/// Position of `node` in a sorted neighbour list.
fn position(list: &[u32], node: u32) -> usize {
    list.binary_search(&node)
        .expect("every block of the pattern is in the graph")
}

impl TangentSolver {
    /// The symbolic analyses for the pattern of `problem` ([`StaticProblem::pattern`]).
    pub fn new(problem: &StaticProblem, kind: LinearSolver) -> Result<Self, String> {
        Self::with_pattern(problem, &problem.pattern(), kind)
    }

    /// As [`TangentSolver::new`], with the pattern already built.
    pub fn with_pattern(
        problem: &StaticProblem,
        pattern: &[Pair<usize, usize>],
        kind: LinearSolver,
    ) -> Result<Self, String> {
        let dofs = problem.dofs();
        let nodes = problem.reference().len();
        let disks = 3 * nodes;
        // The disks' graph: neighbour lists (the disk itself included), sorted.
        let mut neighbours: Vec<Vec<u32>> = (0..nodes as u32).map(|a| vec![a]).collect();
        for p in pattern {
            if p.row < disks && p.col < disks && p.row % 3 == 0 && p.col % 3 == 0 {
                neighbours[p.col / 3].push((p.row / 3) as u32);
            }
        }
        for list in &mut neighbours {
            list.sort_unstable();
            list.dedup();
        }
        // Column pointers of the full block (3 rows per neighbour) and of its lower triangle.
        let mut full_ptr = Vec::with_capacity(disks + 1);
        let mut lower_ptr = Vec::with_capacity(disks + 1);
        let (mut full_rows, mut lower_rows) = (Vec::new(), Vec::new());
        let mut above = vec![0usize; nodes];
        for (a, list) in neighbours.iter().enumerate() {
            let own = position(list, a as u32);
            above[a] = own;
            for s in 0..3 {
                full_ptr.push(full_rows.len());
                lower_ptr.push(lower_rows.len());
                for &b in list {
                    for t in 0..3 {
                        full_rows.push(3 * b as usize + t);
                    }
                }
                lower_rows.extend(3 * a + s..3 * a + 3);
                for &b in &list[own + 1..] {
                    lower_rows.extend(3 * b as usize..3 * b as usize + 3);
                }
            }
        }
        full_ptr.push(full_rows.len());
        lower_ptr.push(lower_rows.len());
        // The slot of block (row node b, column unknown col) in both matrices; the three rows of a
        // block are consecutive, so the search runs once per block.
        let block_slots = |b: usize, col: usize| -> (usize, usize) {
            let (a, s) = (col / 3, col % 3);
            let k = position(&neighbours[a], b as u32);
            let full = full_ptr[col] + 3 * k;
            // Below the diagonal block the rows follow one another; in it and above it (where the
            // transpose is stored) the slot is found per entry.
            let lower = if b > a {
                lower_ptr[col] + (3 - s) + 3 * (k - above[a] - 1)
            } else {
                usize::MAX
            };
            (full, lower)
        };
        let lower_of = |row: usize, col: usize| -> usize {
            let (row, col) = (row.max(col), row.min(col));
            let (a, s, b, t) = (col / 3, col % 3, row / 3, row % 3);
            let start = lower_ptr[col];
            if a == b {
                start + t - s
            } else {
                let k = position(&neighbours[a], b as u32) - above[a] - 1;
                start + (3 - s) + 3 * k + t
            }
        };
        let full_diagonal: Vec<usize> = (0..disks)
            .map(|k| full_ptr[k] + 3 * position(&neighbours[k / 3], (k / 3) as u32) + k % 3)
            .collect();
        let lower_diagonal: Vec<usize> = (0..disks).map(|k| lower_ptr[k]).collect();
        let mut cached: Option<((usize, usize), (usize, usize))> = None;
        let slots = pattern
            .iter()
            .map(|p| {
                let (row, col) = (p.row, p.col);
                let pinned = row < 2 || col < 2;
                match (row < disks, col < disks) {
                    _ if pinned && row < disks && col < disks => Slot::Pinned,
                    (true, true) => {
                        let key = (row / 3, col);
                        let (full, lower) = match cached {
                            Some((k, slots)) if k == key => slots,
                            _ => {
                                let slots = block_slots(key.0, col);
                                cached = Some((key, slots));
                                slots
                            }
                        };
                        let t = row % 3;
                        let lower = if lower == usize::MAX {
                            lower_of(row, col)
                        } else {
                            lower + t
                        };
                        Slot::Disks {
                            full: (full + t) as u32,
                            lower: lower as u32,
                            diagonal: row == col,
                        }
                    }
                    _ if pinned => Slot::Pinned,
                    (true, false) => Slot::Border {
                        row: row as u32,
                        k: (col - disks) as u8,
                    },
                    (false, true) => Slot::BorderT {
                        col: col as u32,
                        k: (row - disks) as u8,
                    },
                    (false, false) => Slot::Corner {
                        k: (row - disks) as u8,
                        l: (col - disks) as u8,
                    },
                }
            })
            .collect();
        let full_values = vec![0.0; full_rows.len()];
        let lower_values = vec![0.0; lower_rows.len()];
        let full = SymbolicSparseColMat::new_checked(disks, disks, full_ptr, None, full_rows);
        let lower = SymbolicSparseColMat::new_checked(disks, disks, lower_ptr, None, lower_rows);
        // Minimum degree on the disks' graph, each disk's three unknowns kept together.
        let order = node_ordering(&neighbours)?;
        let forward: Vec<usize> = order
            .iter()
            .flat_map(|&a| [3 * a, 3 * a + 1, 3 * a + 2])
            .collect();
        let mut inverse = vec![0usize; disks];
        for (k, &f) in forward.iter().enumerate() {
            inverse[f] = k;
        }
        let perm = faer::perm::PermRef::new_checked(&forward, &inverse, disks);
        let cholesky = factorize_symbolic_cholesky(
            lower.as_ref(),
            Side::Lower,
            SymmetricOrdering::Custom(perm),
            // Supernodal always: on these matrices faer's automatic choice took the simplicial
            // factorisation at N = 1400, twice slower (5.2 against 2.6 ms).
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .map_err(|e| format!("symbolic Cholesky failed: {e:?}"))?;
        let l_values = vec![0.0; cholesky.len_val()];
        let work = StackReq::any_of(&[
            cholesky.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            cholesky.solve_in_place_scratch::<f64>(2, Par::Seq),
        ]);
        let work = MemBuffer::try_new(work).map_err(|e| format!("LDLT work space: {e:?}"))?;
        Ok(TangentSolver {
            kind,
            disks,
            dofs,
            slots,
            full,
            full_values,
            full_diagonal,
            lower,
            lower_values,
            lower_diagonal,
            cholesky,
            l_values,
            lu: None,
            ldlt_ok: false,
            lu_current: false,
            krylov_failed: false,
            border: vec![[0.0; 2]; disks],
            border_t: vec![[0.0; 2]; disks],
            corner: [[0.0; 2]; 2],
            border_solved: vec![[0.0; 2]; disks],
            schur: [[0.0; 2]; 2],
            schur_inverse: [[0.0; 2]; 2],
            work,
            counts: LinearCounts {
                symbolic: 1,
                ..LinearCounts::default()
            },
        })
    }

    /// Start a new increment on the same pattern: no factorisation yet, GMRES trusted again, the
    /// counts from zero (no symbolic analysis: they are reused).
    fn start_increment(&mut self) {
        self.ldlt_ok = false;
        self.lu_current = false;
        self.krylov_failed = false;
        self.counts = LinearCounts::default();
    }

    /// Number of unknowns.
    pub fn dofs(&self) -> usize {
        self.dofs
    }

    /// Refill the values from the stiffness `stiffness` (aligned with the pattern) and the damping
    /// `damping` (one per unknown), and factorise.
    pub fn factorise(&mut self, stiffness: &[f64], damping: &[f64]) -> Result<(), String> {
        let m = self.disks;
        self.full_values.iter_mut().for_each(|v| *v = 0.0);
        self.lower_values.iter_mut().for_each(|v| *v = 0.0);
        self.border.iter_mut().for_each(|b| *b = [0.0; 2]);
        self.border_t.iter_mut().for_each(|b| *b = [0.0; 2]);
        self.corner = [[0.0; 2]; 2];
        for (slot, &v) in self.slots.iter().zip(stiffness) {
            match *slot {
                Slot::Disks {
                    full,
                    lower,
                    diagonal,
                } => {
                    self.full_values[full as usize] += v;
                    self.lower_values[lower as usize] += if diagonal { v } else { 0.5 * v };
                }
                Slot::Border { row, k } => self.border[row as usize][k as usize] += v,
                Slot::BorderT { col, k } => self.border_t[col as usize][k as usize] += v,
                Slot::Corner { k, l } => self.corner[k as usize][l as usize] += v,
                Slot::Pinned => {}
            }
        }
        for k in 0..m {
            let d = if k < 2 { 1.0 } else { damping[k] };
            self.full_values[self.full_diagonal[k]] += d;
            self.lower_values[self.lower_diagonal[k]] += d;
        }
        for k in m..self.dofs {
            self.corner[k - m][k - m] += damping[k];
        }
        self.counts.factorisations += 1;
        self.lu_current = false;
        self.ldlt_ok = false;
        if self.kind == LinearSolver::Ldlt && !self.krylov_failed {
            let matrix = SparseColMatRef::new(self.lower.as_ref(), &self.lower_values);
            let ok = self
                .cholesky
                .factorize_numeric_ldlt(
                    &mut self.l_values,
                    matrix,
                    Side::Lower,
                    LdltRegularization::default(),
                    Par::Seq,
                    MemStack::new(&mut self.work),
                    Default::default(),
                )
                .is_ok();
            self.ldlt_ok = ok && self.l_values.iter().all(|v| v.is_finite());
            if self.ldlt_ok && self.prepare_border() {
                return Ok(());
            }
            self.counts.lu_fallbacks += 1;
        }
        self.factorise_lu()
    }

    /// Factorise the true disks' block by LU (its symbolic part built at the first call).
    fn factorise_lu(&mut self) -> Result<(), String> {
        let matrix = SparseColMatRef::new(self.full.as_ref(), &self.full_values);
        if self.lu.is_none() {
            let symbolic = factorize_symbolic_lu(matrix.symbolic(), Default::default())
                .map_err(|e| format!("symbolic LU failed: {e:?}"))?;
            let work = StackReq::any_of(&[
                symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
                symbolic.solve_in_place_scratch::<f64>(2, Par::Seq),
                self.cholesky
                    .factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
                self.cholesky.solve_in_place_scratch::<f64>(2, Par::Seq),
            ]);
            self.work = MemBuffer::try_new(work).map_err(|e| format!("LU work space: {e:?}"))?;
            self.lu = Some(LuFactors {
                symbolic,
                numeric: NumericLu::new(),
            });
            self.counts.symbolic += 1;
        }
        let lu = self.lu.as_mut().expect("set above");
        lu.symbolic
            .factorize_numeric_lu(
                &mut lu.numeric,
                matrix,
                Par::Seq,
                MemStack::new(&mut self.work),
                Default::default(),
            )
            .map_err(|e| format!("LU factorisation failed: {e:?}"))?;
        self.lu_current = true;
        if self.prepare_border() {
            Ok(())
        } else {
            Err("the cell's Schur complement is singular or not finite".to_string())
        }
    }

    /// Solve the disks' block in place with the current factorisation (`S` or the LU of `A`).
    fn disks_solve(&mut self, rhs: MatMut<'_, f64>) {
        let stack = MemStack::new(&mut self.work);
        if self.lu_current {
            let lu = self.lu.as_ref().expect("an LU factorisation is current");
            LuRef::new_unchecked(&lu.symbolic, &lu.numeric).solve_in_place_with_conj(
                Conj::No,
                rhs,
                Par::Seq,
                stack,
            );
        } else {
            LdltRef::new(&self.cholesky, &self.l_values).solve_in_place_with_conj(
                Conj::No,
                rhs,
                Par::Seq,
                stack,
            );
        }
    }

    /// `S^-1 K_dc` and the inverse Schur complement of the cell; false if it is not usable.
    fn prepare_border(&mut self) -> bool {
        let m = self.disks;
        let cells = self.dofs - m;
        if cells == 0 {
            return true;
        }
        let mut x = faer::Mat::<f64>::from_fn(m, 2, |r, c| self.border[r][c]);
        self.disks_solve(x.as_mut());
        let mut s = self.corner;
        for r in 0..m {
            self.border_solved[r] = [x[(r, 0)], x[(r, 1)]];
            for k in 0..2 {
                for l in 0..2 {
                    s[k][l] -= self.border_t[r][k] * x[(r, l)];
                }
            }
        }
        self.schur = s;
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        self.schur_inverse = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        self.schur_inverse.iter().flatten().all(|v| v.is_finite())
    }

    /// The cell's stiffness with the disks relaxed, `K_cc - K_cd A^-1 K_dc`, from the last
    /// factorisation (exact when it is an LU, or when the disks' block is symmetric); zero without cell
    /// degrees of freedom.
    pub fn condensed_cell_stiffness(&self) -> [[f64; 2]; 2] {
        self.schur
    }

    /// `A^-1 rhs` for the disks' block `A` alone (the cell strains held) with the last factorisation:
    /// exact when it is an LU, or when the block is symmetric. Disk 0's translation rows of `rhs` are
    /// ignored and its translation is 0 (a right-hand side without net force loses nothing by it).
    pub fn solve_disks(&mut self, rhs: &[f64]) -> Vec<f64> {
        let m = self.disks;
        let mut x = faer::Mat::<f64>::from_fn(m, 1, |r, _| if r < 2 { 0.0 } else { rhs[r] });
        self.disks_solve(x.as_mut());
        (0..m).map(|r| x[(r, 0)]).collect()
    }

    /// The cell's own block `K_cc` (the disks held at their affine positions), damping included.
    pub fn cell_block(&self) -> [[f64; 2]; 2] {
        self.corner
    }

    /// The bordered solve with the current factorisation: `M^-1 rhs` (disk 0's translation rows of
    /// `rhs` ignored).
    fn apply_factors(&mut self, rhs: &[f64]) -> Vec<f64> {
        let m = self.disks;
        let mut dq = self.solve_disks(rhs);
        if self.dofs == m {
            return dq;
        }
        let mut b = [rhs[m], rhs[m + 1]];
        for r in 0..m {
            for (k, bk) in b.iter_mut().enumerate() {
                *bk -= self.border_t[r][k] * dq[r];
            }
        }
        let si = self.schur_inverse;
        let eps = [
            si[0][0] * b[0] + si[0][1] * b[1],
            si[1][0] * b[0] + si[1][1] * b[1],
        ];
        for (r, v) in dq.iter_mut().enumerate() {
            *v -= self.border_solved[r][0] * eps[0] + self.border_solved[r][1] * eps[1];
        }
        dq.extend(eps);
        dq
    }

    /// `(K + Lambda) x` with the values of the last factorisation (pinned rows: identity).
    fn product(&self, x: &[f64]) -> Vec<f64> {
        let m = self.disks;
        let mut y = vec![0.0; self.dofs];
        let ptr = self.full.col_ptr();
        let rows = self.full.row_idx();
        for col in 0..m {
            let xc = x[col];
            if xc == 0.0 {
                continue;
            }
            for k in ptr[col]..ptr[col + 1] {
                y[rows[k]] += self.full_values[k] * xc;
            }
        }
        if self.dofs > m {
            let eps = [x[m], x[m + 1]];
            for (r, yr) in y.iter_mut().enumerate().take(m) {
                *yr += self.border[r][0] * eps[0] + self.border[r][1] * eps[1];
            }
            for k in 0..2 {
                let mut sum = self.corner[k][0] * eps[0] + self.corner[k][1] * eps[1];
                for r in 0..m {
                    sum += self.border_t[r][k] * x[r];
                }
                y[m + k] = sum;
            }
        }
        y
    }

    /// Solve `(K + Lambda) dq = rhs` after [`TangentSolver::factorise`], the residual measured in the
    /// weights `weights` (one per unknown). Disk 0's translation rows of `rhs` are ignored and its
    /// translation stays 0.
    pub fn solve(&mut self, rhs: &[f64], weights: &[f64]) -> Vec<f64> {
        let mut b = rhs.to_vec();
        b[0] = 0.0;
        b[1] = 0.0;
        let x = self.apply_factors(&b);
        if self.lu_current {
            return x;
        }
        match self.gmres(&b, x, weights) {
            Some(x) => x,
            None => {
                self.counts.lu_fallbacks += 1;
                self.krylov_failed = true;
                match self.factorise_lu() {
                    Ok(()) => self.apply_factors(&b),
                    Err(_) => vec![f64::NAN; self.dofs],
                }
            }
        }
    }

    /// Right-preconditioned restarted GMRES on `W (K + Lambda) M^-1 y = W b` from `x0`; `None` if it
    /// does not reach [`KRYLOV_TOLERANCE`] within [`MAX_KRYLOV`] iterations.
    fn gmres(&mut self, b: &[f64], x0: Vec<f64>, weights: &[f64]) -> Option<Vec<f64>> {
        let n = self.dofs;
        let weighted_norm = |v: &[f64]| -> f64 {
            v.iter()
                .zip(weights)
                .map(|(a, w)| (a * w).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let target = KRYLOV_TOLERANCE * weighted_norm(b);
        let mut x = x0;
        let mut used = 0;
        loop {
            let kx = self.product(&x);
            let r: Vec<f64> = (0..n).map(|k| (b[k] - kx[k]) * weights[k]).collect();
            let beta = r.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !beta.is_finite() {
                return None;
            }
            if beta <= target {
                return Some(x);
            }
            if used >= MAX_KRYLOV {
                return None;
            }
            // Arnoldi on the weighted, preconditioned operator, with Givens rotations.
            let mut basis: Vec<Vec<f64>> = vec![r.iter().map(|v| v / beta).collect()];
            let mut z: Vec<Vec<f64>> = Vec::new();
            let mut h: Vec<Vec<f64>> = Vec::new();
            let mut rotations: Vec<(f64, f64)> = Vec::new();
            let mut g = vec![beta];
            let steps = RESTART.min(MAX_KRYLOV - used);
            for j in 0..steps {
                used += 1;
                self.counts.krylov_iterations += 1;
                let unweighted: Vec<f64> =
                    basis[j].iter().zip(weights).map(|(v, w)| v / w).collect();
                let zj = self.apply_factors(&unweighted);
                let mut w: Vec<f64> = self
                    .product(&zj)
                    .iter()
                    .zip(weights)
                    .map(|(v, w)| v * w)
                    .collect();
                let mut column = vec![0.0; j + 2];
                for (i, vi) in basis.iter().enumerate() {
                    let hij: f64 = vi.iter().zip(&w).map(|(a, b)| a * b).sum();
                    column[i] = hij;
                    w.iter_mut().zip(vi).for_each(|(a, b)| *a -= hij * b);
                }
                let norm = w.iter().map(|v| v * v).sum::<f64>().sqrt();
                column[j + 1] = norm;
                for (i, &(c, s)) in rotations.iter().enumerate() {
                    let (a, b) = (column[i], column[i + 1]);
                    column[i] = c * a + s * b;
                    column[i + 1] = -s * a + c * b;
                }
                let (a, b) = (column[j], column[j + 1]);
                let rho = a.hypot(b);
                let (c, s) = if rho == 0.0 {
                    (1.0, 0.0)
                } else {
                    (a / rho, b / rho)
                };
                column[j] = rho;
                column[j + 1] = 0.0;
                rotations.push((c, s));
                g.push(-s * g[j]);
                g[j] *= c;
                h.push(column);
                z.push(zj);
                let done = g[j + 1].abs() <= target || norm == 0.0 || !norm.is_finite();
                if done {
                    break;
                }
                basis.push(w.iter().map(|v| v / norm).collect());
            }
            // Back substitution for the coefficients, then x += Z y.
            let k = h.len();
            let mut y = vec![0.0; k];
            for i in (0..k).rev() {
                let mut sum = g[i];
                for (l, yl) in y.iter().enumerate().take(k).skip(i + 1) {
                    sum -= h[l][i] * yl;
                }
                y[i] = sum / h[i][i];
            }
            for (zj, yj) in z.iter().zip(&y) {
                x.iter_mut().zip(zj).for_each(|(a, b)| *a += yj * b);
            }
        }
    }
}

/// Approximate minimum degree order of the disks' graph (faer's AMD on the node adjacency).
fn node_ordering(neighbours: &[Vec<u32>]) -> Result<Vec<usize>, String> {
    let nodes = neighbours.len();
    let mut ptr = Vec::with_capacity(nodes + 1);
    let mut rows = Vec::new();
    for list in neighbours {
        ptr.push(rows.len());
        rows.extend(list.iter().map(|&b| b as usize));
    }
    ptr.push(rows.len());
    let graph = SymbolicSparseColMat::new_checked(nodes, nodes, ptr, None, rows);
    let mut forward = vec![0usize; nodes];
    let mut inverse = vec![0usize; nodes];
    let nnz = graph.compute_nnz();
    let mut work = MemBuffer::try_new(faer::sparse::linalg::amd::order_scratch::<usize>(
        nodes, nnz,
    ))
    .map_err(|e| format!("ordering work space: {e:?}"))?;
    faer::sparse::linalg::amd::order(
        &mut forward,
        &mut inverse,
        graph.as_ref(),
        Default::default(),
        MemStack::new(&mut work),
    )
    .map_err(|e| format!("minimum degree ordering failed: {e:?}"))?;
    Ok(forward)
}
