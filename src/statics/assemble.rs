//! The static problem: residual vector and sparse tangent stiffness of a packing under a load, for the
//! static solver (docs/MODEL.md sections 4 and 5).
//!
//! Degrees of freedom, measured from a reference state (the last converged one): for every disk the
//! displacement `u_i` (in the reference cell's units) and the rotation `dtheta_i`; under an imposed
//! stress, the two cell strains `eps_k` with `L_k = L_k^ref (1 + eps_k)`. The current branch vector of a
//! pair is `l = D w`, `w = l_ref + u_j - u_i`, `D = diag(1 + eps_1, 1 + eps_2)`.
//!
//! The residual `R(q)` is the generalized force on every degree of freedom: the net force and moment on
//! each disk, and for each cell strain `Q_k = sum_pairs F_k w_k - sigma_ext A / (1 + eps_k)
//! = A (sigma_kk - sigma_ext) / (1 + eps_k)`, so `R = 0` is equilibrium at the imposed stress (the
//! stationarity of the enthalpy `U + sigma_ext A` where the springs are elastic).
//!
//! Friction is incremental: the tangential spring and the rolling spring of a contact start from their
//! values in the reference state, advance by the relative motion of the increment
//! (`du_T = (l - l_ref).t - R_i dtheta_i - R_j dtheta_j`, `d(theta_j - theta_i)`), and are returned onto
//! the Coulomb and rolling caps within the increment ([`crate::model::law::pair_response`], the same
//! return mapping as the dynamics). A contact that closes during the increment starts from zero.
//!
//! The stiffness `K = -dR/dq` is the exact Jacobian of this residual, assembled with `faer` from the
//! per-pair blocks that the law provides (`d(F, T_i, T_j)/d(l, theta_i, theta_j)`) and the chain rule
//! through `l = D w`: elastic, sliding and rolling-at-threshold branches, the negative stiffness of the
//! attractive range, the rotation of the contact frame, and the cell rows and columns (including the
//! external-load term `dQ_1/d eps_2 = dQ_2/d eps_1 = -sigma_ext A_ref`). On the sliding branch it is not
//! symmetric.

use crate::model::law::{pair_response, ContactHistory, LawParams, PairResponse, Tangent};
use crate::model::neighbors::candidate_pairs;
use crate::model::{Contact, Load, Packing};
use faer::sparse::{Pair, SparseColMat, Triplet};

/// A pair that can interact during the increment.
#[derive(Clone, Copy, Debug)]
struct StaticPair {
    i: usize,
    j: usize,
    l_ref: [f64; 2],
    history_ref: Option<ContactHistory>,
}

/// The static problem of one load increment from a reference state.
pub struct StaticProblem {
    pub law: LawParams,
    pub load: Load,
    reference: Packing,
    pairs: Vec<StaticPair>,
    /// Largest displacement (units of `a`) for which the pair list is complete.
    pub margin: f64,
    /// Cell strains imposed on a fixed cell (zero unless [`StaticProblem::with_cell_strain`]): the
    /// branch vectors are `l = D w` with `D = diag(1 + strain)`, and the springs advance by the affine
    /// motion as by any other.
    imposed_strain: [f64; 2],
    /// Simple shear of the periodic images imposed on a fixed cell (zero unless
    /// [`StaticProblem::with_cell_shear`]): `l_x = (1 + strain_1) w_x + shear w_y`.
    imposed_shear: f64,
}

/// The coupling of an imposed shear with the disks ([`StaticProblem::shear_coupling`]).
pub struct ShearCoupling {
    /// `K_dg = -dR_d / d gamma`, one per disk unknown.
    pub disks: Vec<f64>,
    /// `K_gd = -dQ_gamma / dq_d`.
    pub back: Vec<f64>,
    /// `K_gg = -dQ_gamma / d gamma`.
    pub stiffness: f64,
}

/// Residual (and optionally the stiffness) at one point.
pub struct Evaluation {
    pub residual: Vec<f64>,
    /// Values of `K = -dR/dq` aligned with [`StaticProblem::pattern`] (duplicates to be summed); empty
    /// when the stiffness was not asked for.
    pub stiffness: Vec<f64>,
    /// History of the closed contacts at this point, sorted.
    pub contacts: Vec<Contact>,
}

impl StaticProblem {
    /// Set up from a reference packing; pairs within the interaction range plus `margin` are kept.
    pub fn new(law: LawParams, load: Load, reference: &Packing, margin: f64) -> Self {
        let mut reference = reference.clone();
        reference.wrap();
        let history: std::collections::HashMap<(u32, u32), ContactHistory> = reference
            .contacts
            .iter()
            .map(|c| ((c.i, c.j), c.history))
            .collect();
        let pairs = candidate_pairs(
            &reference.cell,
            &reference.position,
            &reference.grains.radius,
            law.range() + margin,
        )
        .into_iter()
        .map(|([i, j], shift)| {
            let (si, sj) = (
                reference.position[i as usize],
                reference.position[j as usize],
            );
            StaticPair {
                i: i as usize,
                j: j as usize,
                l_ref: reference
                    .cell
                    .to_real([sj[0] - si[0] + shift[0], sj[1] - si[1] + shift[1]]),
                history_ref: history.get(&(i, j)).copied(),
            }
        })
        .collect();
        StaticProblem {
            law,
            load,
            reference,
            pairs,
            margin,
            imposed_strain: [0.0; 2],
            imposed_shear: 0.0,
        }
    }

    /// A fixed cell strained by `strain` (`L_k = L_k^ref (1 + strain_k)`) from the reference packing:
    /// the disks free, the friction springs incremental from the reference's (a strain probe).
    pub fn with_cell_strain(
        law: LawParams,
        reference: &Packing,
        strain: [f64; 2],
        margin: f64,
    ) -> Self {
        let mut problem = StaticProblem::new(law, Load::FixedCell, reference, margin);
        problem.imposed_strain = strain;
        problem
    }

    /// A fixed cell under the simple shear `shear` of its periodic images from the reference packing
    /// (`x -> x + shear y` for the whole periodic system, the image above shifted by `shear L_2`): the
    /// disks free, the springs incremental from the reference's (a shear probe). Only residuals and
    /// the disks' stiffness are defined for it ([`StaticProblem::virial_stress`] measures the stress):
    /// [`StaticProblem::packing_at`] cannot write a sheared cell.
    pub fn with_cell_shear(law: LawParams, reference: &Packing, shear: f64, margin: f64) -> Self {
        let mut problem = StaticProblem::new(law, Load::FixedCell, reference, margin);
        problem.imposed_shear = shear;
        problem
    }

    /// The stress `sum_pairs F (x) l / A` of the pairs at `q` (`[s11, s12, s21, s22]`, compressive
    /// positive, `F` the force on `j`), in the deformed cell: the contact part of the dynamics'
    /// stress tensor of a packing at rest.
    pub fn virial_stress(&self, q: &[f64]) -> [f64; 4] {
        let deformation = self.deformation(q);
        let mut s = [0.0; 4];
        for pair in &self.pairs {
            let (_, l, response) = self.pair_at(pair, q, deformation, Tangent::Consistent);
            if let Some(r) = response {
                let f = r.force;
                s[0] += f[0] * l[0];
                s[1] += f[0] * l[1];
                s[2] += f[1] * l[0];
                s[3] += f[1] * l[1];
            }
        }
        let stretch = deformation.0;
        let l = self.reference.cell.lengths;
        let area = l[0] * l[1] * stretch[0] * stretch[1];
        s.map(|v| v / area)
    }

    /// The tangent of the imposed shear `gamma` ([`StaticProblem::with_cell_shear`]) at `q`, beside
    /// the disks' block of [`StaticProblem::evaluate_with`] (same `tangent`): its conjugate
    /// generalized force is `Q_gamma = sum_pairs F_x w_y` (`= A s12` at an unstrained cell, since
    /// `dl / d gamma = (w_y, 0)`), and the coupling holds `K_dg = -dR_d / d gamma`,
    /// `K_gd = -dQ_gamma / dq_d` and `K_gg = -dQ_gamma / d gamma`. With the disks' block `A`, the
    /// relaxed shear stiffness at a fixed cell is the Schur complement `K_gg - K_gd A^-1 K_dg`.
    pub fn shear_coupling(&self, q: &[f64], tangent: Tangent) -> ShearCoupling {
        let deformation = self.deformation(q);
        let disks = 3 * self.reference.len();
        let mut out = ShearCoupling {
            disks: vec![0.0; disks],
            back: vec![0.0; disks],
            stiffness: 0.0,
        };
        for pair in &self.pairs {
            let (w, _, response) = self.pair_at(pair, q, deformation, tangent);
            let Some(r) = response else { continue };
            let jac = r.jacobian;
            let (i, j) = (pair.i, pair.j);
            // d(F_x, F_y, T_i, T_j) / d gamma through dl / d gamma = (w_y, 0).
            let d = [0, 1, 2, 3].map(|a| jac[a][0] * w[1]);
            let dr = [-d[0], -d[1], d[2], d[0], d[1], d[3]];
            let g = local_gradient(&r, w, deformation);
            for (c, dof) in [3 * i, 3 * i + 1, 3 * i + 2, 3 * j, 3 * j + 1, 3 * j + 2]
                .into_iter()
                .enumerate()
            {
                out.disks[dof] -= dr[c];
                out.back[dof] -= g[c][0] * w[1] + r.force[0] * dw(c, 1);
            }
            out.stiffness -= d[0] * w[1];
        }
        out
    }

    /// One pair at `q` under the deformation `(stretch, shear)`: `w = l_ref + u_j - u_i`, the branch
    /// vector `l`, and the law's response (`None` beyond the interaction range).
    fn pair_at(
        &self,
        pair: &StaticPair,
        q: &[f64],
        (stretch, shear): ([f64; 2], f64),
        tangent: Tangent,
    ) -> ([f64; 2], [f64; 2], Option<PairResponse>) {
        let (i, j) = (pair.i, pair.j);
        let w = [
            pair.l_ref[0] + q[3 * j] - q[3 * i],
            pair.l_ref[1] + q[3 * j + 1] - q[3 * i + 1],
        ];
        let l = [stretch[0] * w[0] + shear * w[1], stretch[1] * w[1]];
        let radius = &self.reference.grains.radius;
        let response = pair_response(
            &self.law,
            l,
            pair.l_ref,
            [radius[i], radius[j]],
            [q[3 * i + 2], q[3 * j + 2]],
            pair.history_ref,
            tangent,
        );
        (w, l, response)
    }

    /// The cell's stretch `1 + eps_k` and the imposed shear at `q`.
    fn deformation(&self, q: &[f64]) -> ([f64; 2], f64) {
        let n = self.reference.len();
        let eps = if self.has_cell_dofs() {
            [q[3 * n], q[3 * n + 1]]
        } else {
            self.imposed_strain
        };
        ([1.0 + eps[0], 1.0 + eps[1]], self.imposed_shear)
    }

    /// Does the load control the cell (two strain degrees of freedom)?
    pub fn has_cell_dofs(&self) -> bool {
        self.load.target_stress().is_some()
    }

    /// Number of degrees of freedom.
    pub fn dofs(&self) -> usize {
        3 * self.reference.len() + if self.has_cell_dofs() { 2 } else { 0 }
    }

    pub fn reference(&self) -> &Packing {
        &self.reference
    }

    /// Local degrees of freedom of a pair: `u_i, theta_i, u_j, theta_j` and, under imposed stress, the
    /// two cell strains.
    fn local_dofs(&self, i: usize, j: usize) -> ([usize; 8], usize) {
        let n = self.reference.len();
        let dofs = [
            3 * i,
            3 * i + 1,
            3 * i + 2,
            3 * j,
            3 * j + 1,
            3 * j + 2,
            3 * n,
            3 * n + 1,
        ];
        (dofs, if self.has_cell_dofs() { 8 } else { 6 })
    }

    /// The pairs of the increment's list, in order: with [`StaticProblem::dofs`] they fix
    /// [`StaticProblem::pattern`], so two problems with the same pairs and unknowns share it.
    pub fn pair_indices(&self) -> Vec<[u32; 2]> {
        self.pairs
            .iter()
            .map(|p| [p.i as u32, p.j as u32])
            .collect()
    }

    /// The (row, column) of every stiffness value that [`StaticProblem::evaluate`] returns, in order:
    /// the full local block of every pair of the list (zeros where a pair is out of range), then the
    /// two external-load entries of the cell. The pattern is fixed for the problem, so a symbolic
    /// factorisation holds for the whole increment whatever contacts open or close.
    pub fn pattern(&self) -> Vec<Pair<usize, usize>> {
        let mut out = Vec::new();
        for pair in &self.pairs {
            let (dofs, local) = self.local_dofs(pair.i, pair.j);
            for &col in &dofs[..local] {
                for &row in &dofs[..local] {
                    out.push(Pair { row, col });
                }
            }
        }
        if self.has_cell_dofs() {
            let n = self.reference.len();
            out.push(Pair {
                row: 3 * n,
                col: 3 * n + 1,
            });
            out.push(Pair {
                row: 3 * n + 1,
                col: 3 * n,
            });
        }
        out
    }

    /// Residual at `q`, with the stiffness `K = -dR/dq` if asked.
    pub fn evaluate(&self, q: &[f64], with_stiffness: bool) -> Evaluation {
        self.evaluate_with(q, with_stiffness, Tangent::Consistent)
    }

    /// Residual at `q`, with the stiffness of the given kind if asked ([`Tangent::Elastic`]: sliding
    /// springs keep their elastic stiffness, not the exact Jacobian).
    pub fn evaluate_with(&self, q: &[f64], with_stiffness: bool, tangent: Tangent) -> Evaluation {
        // Between two factorisations: the loop at its own speed (crate::model::cpu).
        crate::model::cpu::clear_upper_vector_state();
        let n = self.reference.len();
        let cell = self.has_cell_dofs();
        let deformation = self.deformation(q);
        let stretch = deformation.0;
        let mut residual = vec![0.0; self.dofs()];
        let mut stiffness = Vec::new();
        let mut contacts = Vec::new();
        for pair in &self.pairs {
            let (i, j) = (pair.i, pair.j);
            let (w, _, response) = self.pair_at(pair, q, deformation, tangent);
            let (_, local) = self.local_dofs(i, j);
            let Some(r) = response else {
                if with_stiffness {
                    stiffness.extend(std::iter::repeat_n(0.0, local * local));
                }
                continue;
            };
            if let Some(history) = r.history {
                contacts.push(Contact {
                    i: i as u32,
                    j: j as u32,
                    history,
                });
            }
            let f = r.force;
            residual[3 * i] -= f[0];
            residual[3 * i + 1] -= f[1];
            residual[3 * i + 2] += r.torque_i;
            residual[3 * j] += f[0];
            residual[3 * j + 1] += f[1];
            residual[3 * j + 2] += r.torque_j;
            if cell {
                residual[3 * n] += f[0] * w[0];
                residual[3 * n + 1] += f[1] * w[1];
            }
            if !with_stiffness {
                continue;
            }
            let g = local_gradient(&r, w, deformation);
            // dR_local / d(local dofs); K = -dR/dq.
            for (c, gc) in g.iter().enumerate().take(local) {
                let column = [
                    -gc[0],
                    -gc[1],
                    gc[2],
                    gc[0],
                    gc[1],
                    gc[3],
                    // Q_k = F_k w_k.
                    gc[0] * w[0] + f[0] * dw(c, 0),
                    gc[1] * w[1] + f[1] * dw(c, 1),
                ];
                stiffness.extend(column[..local].iter().map(|value| -value));
            }
        }
        if let (true, Some(target)) = (cell, self.load.target_stress()) {
            let area_ref = self.reference.cell.area();
            // External work: Q_k -= sigma_ext A_ref (1 + eps_other).
            residual[3 * n] -= target[0] * area_ref * stretch[1];
            residual[3 * n + 1] -= target[1] * area_ref * stretch[0];
            if with_stiffness {
                stiffness.push(target[0] * area_ref);
                stiffness.push(target[1] * area_ref);
            }
        }
        contacts.sort_by_key(|c| (c.i, c.j));
        Evaluation {
            residual,
            stiffness,
            contacts,
        }
    }

    /// The sparse tangent stiffness `K = -dR/dq` at `q` (duplicates summed).
    pub fn stiffness(&self, q: &[f64]) -> SparseColMat<usize, f64> {
        let e = self.evaluate(q, true);
        let n = self.dofs();
        let triplets: Vec<Triplet<usize, usize, f64>> = self
            .pattern()
            .iter()
            .zip(&e.stiffness)
            .map(|(p, &v)| Triplet::new(p.row, p.col, v))
            .collect();
        SparseColMat::try_new_from_triplets(n, n, &triplets).expect("indices are within the matrix")
    }

    /// The packing at `q`: positions, rotations, cell, and the contact history of the increment.
    pub fn packing_at(&self, q: &[f64]) -> Packing {
        let mut p = self.reference.clone();
        let n = p.len();
        let l_ref = p.cell.lengths;
        for i in 0..n {
            p.position[i][0] += q[3 * i] / l_ref[0];
            p.position[i][1] += q[3 * i + 1] / l_ref[1];
            p.rotation[i] += q[3 * i + 2];
            p.velocity[i] = [0.0; 2];
            p.angular_velocity[i] = 0.0;
        }
        if self.has_cell_dofs() {
            p.cell.lengths = [l_ref[0] * (1.0 + q[3 * n]), l_ref[1] * (1.0 + q[3 * n + 1])];
        } else {
            let s = self.imposed_strain;
            p.cell.lengths = [l_ref[0] * (1.0 + s[0]), l_ref[1] * (1.0 + s[1])];
        }
        p.strain_rate = [0.0; 2];
        p.contacts = self.evaluate(q, false).contacts;
        p
    }
}

/// `dw_k / d(local dof c)`: `+1` for `u_j`, `-1` for `u_i` along `k`.
#[inline]
fn dw(c: usize, k: usize) -> f64 {
    if c == k {
        -1.0
    } else if c == 3 + k {
        1.0
    } else {
        0.0
    }
}

/// `g[c][a] = d(F_x, F_y, T_i, T_j)_a / d(local dof c)` of one pair, by the chain rule through
/// `l = D w + shear w_y e_x` (local dofs `u_i, theta_i, u_j, theta_j, eps_1, eps_2`).
fn local_gradient(
    r: &PairResponse,
    w: [f64; 2],
    (stretch, shear): ([f64; 2], f64),
) -> [[f64; 4]; 8] {
    let jac = r.jacobian;
    let mut g = [[0.0; 4]; 8];
    for a in 0..4 {
        for b in 0..2 {
            // dl / dw: the stretch, and the shear's dl_x / dw_y.
            let dl = jac[a][b] * stretch[b] + if b == 1 { jac[a][0] * shear } else { 0.0 };
            g[b][a] = -dl;
            g[3 + b][a] = dl;
            g[6 + b][a] = jac[a][b] * w[b];
        }
        g[2][a] = jac[a][2];
        g[5][a] = jac[a][3];
    }
    g
}
