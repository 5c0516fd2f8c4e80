//! Limit load of a frozen contact network: the largest load that contact forces within the strength of
//! the contacts can balance, as a linear program solved with `clarabel`; and the Rumpf estimate of the
//! isotropic tensile strength (docs/MODEL.md sections 4, 5, 7.6 and 8).
//!
//! A state's tensile strength `P_T*` (docs/MODEL.md section 7.6) is measured by a tension test. The frozen
//! network gives an estimate without dynamics: keep the geometry (branch vectors, gaps) fixed and ask for
//! the largest load for which a set of forces exists that balances every disk and respects every
//! contact's strength (the static approach of limit analysis, with the caps of docs/MODEL.md section 4 as the
//! strength criterion). Elasticity, history and the current forces play no part.
//!
//! # The network
//! Read from the geometry as the law reads it: a pair with gap `h <= 0` is a contact, a pair with
//! `0 < h < D0` an attractive pair (adhesion only). The packing's contact list (the springs' history) is not
//! needed. `l` is the minimum-image branch vector from `i` to `j`, `d = |l|`, `n = l/d`, `t = (-n_y, n_x)`.
//!
//! # The linear program
//! Units `a = F0 = 1`; sign conventions of the law (forces exerted by `i` on `j`, `F_N > 0` repulsive,
//! stress compression positive). Unknowns:
//! - for every contact `c`: the normal force `N_c`, the tangential force `T_c` (only when `mu > 0`) and the
//!   rolling moment `G_c` (only when `mu_R > 0`: a scene without rolling resistance has no rolling unknown);
//! - for every attractive pair `p`: the normal force `N_p`;
//! - the load factor `lambda`.
//!
//! The load is a stress path `sigma = sigma_fixed + lambda Delta` ([`LimitLoad::stress_path`]): isotropic
//! tension `Delta = -I`, uniaxial tension along a unit vector `e` `Delta = -e e^T`, isotropic compression
//! `Delta = +I` (all with `sigma_fixed = 0`, so `lambda` is the tension or compression, a positive number
//! in units of `F0/a`: `lambda = P_T*` for isotropic tension), or any proportional path.
//!
//! ```text
//! maximise   lambda
//! subject to
//!   force balance of disk i:   sum_{pairs (k,i)} (N n + T t) - sum_{pairs (i,k)} (N n + T t) = 0      (2 rows)
//!   moment balance of disk i:  sum_{(k,i)} (-R_i T + G) + sum_{(i,k)} (-R_i T - G)             = 0      (1 row)
//!   average stress:            sum_pairs d [N n n^T + T (t n^T + n t^T)/2]_ab
//!                                - A lambda Delta_ab = A sigma_fixed,ab,    ab = 11, 22, 12          (3 rows)
//!   contacts:                  mu (N_c + F0) - T_c >= 0,   mu (N_c + F0) + T_c >= 0
//!                              mu_R (N_c + F0) - G_c >= 0, mu_R (N_c + F0) + G_c >= 0
//!                              (N_c + F0 >= 0 is implied by these; it is a row of its own only when
//!                              mu = mu_R = 0)
//!   attractive pairs:          N_p + F0 (1 - h_p/D0) >= 0
//! ```
//! In clarabel's form `min q^T x` with `A x + s = b`, `s` in the cone: `P = 0`, `q = -e_lambda`, the
//! equalities in a `ZeroConeT`, the inequalities in a `NonnegativeConeT`. The matrix is assembled column by
//! column (one column per unknown, rows sorted), directly in CSC form. Every entry is of order one
//! (direction cosines, radii, `mu`, `d`) except the load factor's `A Delta`: clarabel's equilibration
//! (Ruiz scaling, on by default) balances that one column.
//!
//! The compressive side is not capped: a frozen network that can carry some isotropic compression with
//! all normal forces repulsive can carry any multiple of it (a crystal), and the program is then reported
//! [`LimitOutcome::Unbounded`] (clarabel's dual infeasibility). Attractive pairs, likewise, may carry any
//! compression (they would close under it). The loose equilibrium states of `benches/data/` do have a
//! finite compressive limit: their networks have collapse mechanisms.
//!
//! What the number means. This is the static approach of rigid-plastic limit analysis on the frozen
//! geometry, with the caps as the strength criterion. Its dual is the kinematic approach: a collapse
//! mechanism whose contacts open, slide or roll with the flow associated with the caps (sliding and
//! rolling with dilatancy). Real Coulomb friction is not associated, and by Radenkovic's first theorem
//! the associated limit load bounds the non-associated one from above; rearrangements and elastic
//! softening also act before collapse. So the LP value is an upper estimate of what a tension test
//! (docs/MODEL.md section 7.6) measures on the same state. On the states of `benches/data/` it lies far below
//! the Rumpf estimate (0.0089 against 0.56 at `P_c* = 0.01`, 0.285 against 0.92 at `P_c* = 1`, with
//! `mu_R/a = 0.005`).
//!
//! # The antisymmetric part of the stress
//! With `F = N n + T t` and `l = d n`, `F (x) l = d (N n n^T + T t n^T)`; `t n^T` is not symmetric:
//! `sigma_21 - sigma_12 = (1/A) sum_c d_c T_c`. Only the three symmetric components are prescribed. The
//! antisymmetric part is left free, and it is small: the moment balances, summed over the disks, give
//! `sum_c (R_i + R_j) T_c = 0` (the rolling moments cancel pair by pair), hence
//! `sigma_21 - sigma_12 = (1/A) sum_c (d_c - R_i - R_j) T_c = (1/A) sum_c h_c T_c`, of relative order
//! `|h|/a ~ F0/(K_N a) = 1e-5`. It would vanish exactly if the stress were written with the lever arms of
//! the law (contact points at `R_i n` and `-R_j n`) instead of the branch vectors; it is the overlap, not an
//! unbalanced torque. Prescribing it to be zero as well would add the spurious constraint
//! `sum h T = 0`. The report gives the full stress tensor of the optimal forces.
//!
//! # Redundant balance rows
//! Summed over the disks of a connected part of the network, the force balances vanish identically (every
//! pair enters twice with opposite signs): each connected part has two redundant rows. They are removed by
//! construction: in every connected part the force rows of its lowest-numbered disk are dropped (they
//! follow from the others), and the rows of a disk without a pair (a moment row without a tangential or
//! rolling unknown) are not written. Further dependencies remain where the network has mechanisms (floppy
//! modes: chains, rattlers with one or two contacts, loose parts at low coordination): their right-hand
//! sides are consistent (zero), and clarabel's static regularisation copes once it is raised from its
//! default `1e-8` to `1e-7` ([`STATIC_REGULARIZATION`]). Measured on the four N = 1400 states of
//! `benches/data/` under three loads each: with the default, 8 of the 12 programs stalled near a relative
//! gap of `1e-6` and ended `AlmostSolved` (11 of 12 with the two global rows kept as well); with `1e-7` all
//! 12 end `Solved`, at the same load factor within `1e-6` relative. The tests on chains, a bonded pair and
//! random networks cover the rank-deficient cases.
//!
//! # Bounds and estimates
//! The trace of the stress involves the normal forces only, `sigma_11 + sigma_22 = (1/A) sum d N` (since
//! `t . n = 0`). With `N >= -s` (`s = F0` for a contact, `F0 (1 - h/D0)` for an attractive pair), an
//! isotropic tension `lambda` (`sigma = -lambda I`) obeys the exact bound
//! `lambda <= (1/(2A)) sum_pairs s d` ([`LimitNetwork::isotropic_tension_bound`]), and a uniaxial tension
//! twice that. The Rumpf estimate ([`rumpf_tensile_strength`]) is the mean-field version of the same bound
//! over contacts only, see its docs.

use crate::model::neighbors::candidate_pairs;
use crate::model::{LawParams, Packing};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::Serialize;

/// A symmetric stress `[sigma_11, sigma_22, sigma_12]` (units of `F0/a`, compression positive).
pub type SymmetricStress = [f64; 3];

/// The load whose limit is sought.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LimitLoad {
    /// `sigma = -lambda I`: `lambda` is the isotropic tensile strength `P_T*`.
    IsotropicTension,
    /// `sigma = -lambda e e^T` with `e` the direction made a unit vector: the uniaxial tensile strength
    /// (no lateral stress, no shear).
    UniaxialTension { direction: [f64; 2] },
    /// `sigma = +lambda I`: the largest isotropic pressure (often unbounded for a frozen network).
    IsotropicCompression,
    /// `sigma = fixed + lambda increment`, `lambda` free in sign: a dead load plus a proportional one
    /// (a tension test under lateral confinement, say). Infeasible when the network cannot carry `fixed`
    /// together with any multiple of `increment`.
    Proportional {
        fixed: SymmetricStress,
        increment: SymmetricStress,
    },
}

impl LimitLoad {
    /// The stress path `(sigma_fixed, Delta)` with `sigma = sigma_fixed + lambda Delta`.
    pub fn stress_path(&self) -> Result<(SymmetricStress, SymmetricStress), LimitError> {
        match *self {
            LimitLoad::IsotropicTension => Ok(([0.0; 3], [-1.0, -1.0, 0.0])),
            LimitLoad::IsotropicCompression => Ok(([0.0; 3], [1.0, 1.0, 0.0])),
            LimitLoad::UniaxialTension { direction: [x, y] } => {
                let norm = x.hypot(y);
                if !(norm.is_finite() && norm > 0.0) {
                    return Err(LimitError::BadDirection { direction: [x, y] });
                }
                let (ex, ey) = (x / norm, y / norm);
                Ok(([0.0; 3], [-ex * ex, -ey * ey, -ex * ey]))
            }
            LimitLoad::Proportional { fixed, increment } => {
                if fixed.iter().chain(&increment).any(|v| !v.is_finite())
                    || increment.iter().all(|v| *v == 0.0)
                {
                    return Err(LimitError::BadStressPath { fixed, increment });
                }
                Ok((fixed, increment))
            }
        }
    }
}

/// Why a limit load could not be set up (a program that was solved, found infeasible or unbounded, or
/// where clarabel failed, is a [`LimitReport`] with its [`LimitOutcome`] instead).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitError {
    #[error(
        "the packing has a non-finite position or a non-positive cell edge: no network to load"
    )]
    NonFinitePacking,
    #[error(
        "cell edge {edge:.4} is shorter than twice the interaction reach {reach:.4}: \
         a disk could interact with two images of another"
    )]
    CellTooSmall { edge: f64, reach: f64 },
    #[error("disks {i} and {j} have the same centre: their contact has no normal")]
    CoincidentDisks { i: u32, j: u32 },
    #[error(
        "the direction of a uniaxial tension must be a finite non-zero vector, got {direction:?}"
    )]
    BadDirection { direction: [f64; 2] },
    #[error(
        "a proportional stress path needs finite components and a non-zero increment, \
         got fixed {fixed:?}, increment {increment:?}"
    )]
    BadStressPath {
        fixed: SymmetricStress,
        increment: SymmetricStress,
    },
    #[error("law parameter {name} = {value} is out of range for a limit load ({expected})")]
    BadLaw {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("clarabel rejected the limit-load program: {0}")]
    SolverSetup(String),
}

/// What kind of pair of the frozen network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PairKind {
    /// Closed contact (`h <= 0`): normal force, tangential force, rolling moment.
    Contact,
    /// Attractive pair (`0 < h < D0`): normal force only.
    Attractive,
}

/// One pair of the frozen network.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct NetworkPair {
    pub i: u32,
    pub j: u32,
    pub kind: PairKind,
    /// Gap `h` (units of `a`).
    pub gap: f64,
    /// Minimum-image branch vector `l = r_j - r_i`.
    pub branch: [f64; 2],
    /// Radii `[R_i, R_j]`, the lever arms of the tangential force.
    pub radii: [f64; 2],
    /// The largest pull the pair can exert: `F_N >= -tensile_strength` (`F0` in contact,
    /// `F0 (1 - h/D0)` in the attractive range).
    pub tensile_strength: f64,
}

/// The frozen contact network of a packing: its pairs, sorted by `(i, j)`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LimitNetwork {
    pub pairs: Vec<NetworkPair>,
    /// Closed contacts among the pairs.
    pub contacts: usize,
    /// Attractive pairs among the pairs.
    pub attractive_pairs: usize,
    /// Number of disks.
    pub disks: usize,
    /// Cell area `A`.
    pub area: f64,
}

impl LimitNetwork {
    /// The network of a packing under a law: contacts (`h <= 0`) and attractive pairs (`0 < h < D0`).
    pub fn from_packing(packing: &Packing, law: &LawParams) -> Result<Self, LimitError> {
        check_law(law)?;
        if !(packing
            .cell
            .lengths
            .iter()
            .all(|l| l.is_finite() && *l > 0.0)
            && packing.position.iter().flatten().all(|s| s.is_finite())
            && packing
                .grains
                .radius
                .iter()
                .all(|r| r.is_finite() && *r > 0.0))
        {
            return Err(LimitError::NonFinitePacking);
        }
        let range = law.range();
        let reach = 2.0 * packing.grains.max_radius() + range;
        for &edge in &packing.cell.lengths {
            if edge < 2.0 * reach {
                return Err(LimitError::CellTooSmall { edge, reach });
            }
        }
        let position: Vec<[f64; 2]> = packing
            .position
            .iter()
            .map(|s| {
                use crate::model::cell::wrap_unit;
                [wrap_unit(s[0]), wrap_unit(s[1])]
            })
            .collect();
        let radius = &packing.grains.radius;
        let cell = packing.cell;
        let mut pairs = Vec::new();
        let (mut contacts, mut attractive_pairs) = (0, 0);
        for ([i, j], shift) in candidate_pairs(&cell, &position, radius, range) {
            let (si, sj) = (position[i as usize], position[j as usize]);
            let branch = cell.to_real([sj[0] - si[0] + shift[0], sj[1] - si[1] + shift[1]]);
            let radii = [radius[i as usize], radius[j as usize]];
            let distance = branch[0].hypot(branch[1]);
            if distance <= 1e-12 * (radii[0] + radii[1]) {
                return Err(LimitError::CoincidentDisks { i, j });
            }
            let gap = distance - radii[0] - radii[1];
            let (kind, tensile_strength) = if gap <= 0.0 {
                contacts += 1;
                (PairKind::Contact, law.adhesion_force)
            } else if gap < range {
                attractive_pairs += 1;
                (
                    PairKind::Attractive,
                    law.adhesion_force * (1.0 - gap / law.adhesion_range),
                )
            } else {
                continue;
            };
            pairs.push(NetworkPair {
                i,
                j,
                kind,
                gap,
                branch,
                radii,
                tensile_strength,
            });
        }
        Ok(LimitNetwork {
            pairs,
            contacts,
            attractive_pairs,
            disks: packing.len(),
            area: cell.area(),
        })
    }

    /// Coordination number of the closed contacts, `z = 2 N_c / N` (every disk counted, rattlers too;
    /// zero without disks).
    pub fn coordination(&self) -> f64 {
        if self.disks == 0 {
            return 0.0;
        }
        2.0 * self.contacts as f64 / self.disks as f64
    }

    /// The exact upper bound of the isotropic tension from the trace of the stress,
    /// `(1/(2A)) sum_pairs s |l|` with `s` the tensile strength of each pair (module docs). A uniaxial
    /// tension is bounded by twice this.
    pub fn isotropic_tension_bound(&self) -> f64 {
        let sum: f64 = self
            .pairs
            .iter()
            .map(|p| p.tensile_strength * p.branch[0].hypot(p.branch[1]))
            .sum();
        sum / (2.0 * self.area)
    }

    /// Solve the limit-load program of this network under `load` (module docs).
    pub fn limit_load(&self, law: &LawParams, load: LimitLoad) -> Result<LimitReport, LimitError> {
        check_law(law)?;
        let (fixed, increment) = load.stress_path()?;
        let program = LimitProgram::assemble(self, law, fixed, increment);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_threads(1)
            .static_regularization_constant(STATIC_REGULARIZATION)
            .build()
            .map_err(|e| LimitError::SolverSetup(e.to_string()))?;
        let p = CscMatrix::<f64>::zeros((program.columns, program.columns));
        let mut q = vec![0.0; program.columns];
        q[program.columns - 1] = -1.0;
        let a = CscMatrix::new(
            program.equalities + program.inequalities,
            program.columns,
            program.colptr,
            program.rowval,
            program.nzval,
        );
        let cones = [
            SupportedConeT::ZeroConeT(program.equalities),
            SupportedConeT::NonnegativeConeT(program.inequalities),
        ];
        let mut solver = DefaultSolver::new(&p, &q, &a, &program.b, &cones, settings)
            .map_err(|e| LimitError::SolverSetup(e.to_string()))?;
        solver.solve();
        let solution = &solver.solution;
        let (outcome, reduced_accuracy) = match solution.status {
            SolverStatus::Solved => (LimitOutcome::Solved, false),
            SolverStatus::AlmostSolved => (LimitOutcome::Solved, true),
            SolverStatus::PrimalInfeasible => (LimitOutcome::Infeasible, false),
            SolverStatus::AlmostPrimalInfeasible => (LimitOutcome::Infeasible, true),
            SolverStatus::DualInfeasible => (LimitOutcome::Unbounded, false),
            SolverStatus::AlmostDualInfeasible => (LimitOutcome::Unbounded, true),
            status => (
                LimitOutcome::SolverFailure {
                    status: format!("{status:?}"),
                },
                false,
            ),
        };
        let mut report = LimitReport {
            load,
            outcome,
            reduced_accuracy,
            load_factor: None,
            forces: Vec::new(),
            stress: None,
            balance_residual: None,
            iterations: solution.iterations,
            solve_time: solution.solve_time,
            variables: program.columns,
            equalities: program.equalities,
            inequalities: program.inequalities,
            dropped_balance_rows: program.dropped_rows,
            contacts: self.contacts,
            attractive_pairs: self.attractive_pairs,
            friction: law.friction,
            rolling_friction: law.rolling_friction,
            adhesion_force: law.adhesion_force,
        };
        let x = &solution.x;
        if report.outcome == LimitOutcome::Solved && x.iter().all(|v| v.is_finite()) {
            report.load_factor = Some(x[program.columns - 1]);
            report.forces = self
                .pairs
                .iter()
                .zip(&program.pair_columns)
                .map(|(pair, cols)| PairLimitForce {
                    i: pair.i,
                    j: pair.j,
                    kind: pair.kind,
                    gap: pair.gap,
                    tensile_strength: pair.tensile_strength,
                    normal_force: x[cols.normal],
                    tangential_force: cols.tangential.map_or(0.0, |c| x[c]),
                    rolling_moment: cols.rolling.map_or(0.0, |c| x[c]),
                })
                .collect();
            let (stress, residual) = self.stress_and_balance(&report.forces);
            report.stress = Some(stress);
            report.balance_residual = Some(residual);
        } else if report.outcome == LimitOutcome::Solved {
            report.outcome = LimitOutcome::SolverFailure {
                status: "Solved with a non-finite solution".to_string(),
            };
        }
        Ok(report)
    }

    /// The stress tensor `[xx, xy, yx, yy]` of a set of pair forces (aligned with the pairs) and the
    /// largest net force or moment on a disk.
    pub fn stress_and_balance(&self, forces: &[PairLimitForce]) -> ([f64; 4], f64) {
        let mut virial = [0.0; 4];
        let mut net = vec![[0.0f64; 3]; self.disks];
        for (pair, f) in self.pairs.iter().zip(forces) {
            let l = pair.branch;
            let d = l[0].hypot(l[1]);
            let n = [l[0] / d, l[1] / d];
            let t = [-n[1], n[0]];
            let force = [
                f.normal_force * n[0] + f.tangential_force * t[0],
                f.normal_force * n[1] + f.tangential_force * t[1],
            ];
            virial[0] += force[0] * l[0];
            virial[1] += force[0] * l[1];
            virial[2] += force[1] * l[0];
            virial[3] += force[1] * l[1];
            let (i, j) = (pair.i as usize, pair.j as usize);
            net[i][0] -= force[0];
            net[i][1] -= force[1];
            net[i][2] -= pair.radii[0] * f.tangential_force + f.rolling_moment;
            net[j][0] += force[0];
            net[j][1] += force[1];
            net[j][2] += f.rolling_moment - pair.radii[1] * f.tangential_force;
        }
        let residual = net
            .iter()
            .map(|r| r[0].hypot(r[1]).max(r[2].abs()))
            .fold(0.0, f64::max);
        (virial.map(|v| v / self.area), residual)
    }
}

/// The limit load of a packing's frozen network (see the module docs): [`LimitNetwork::from_packing`]
/// then [`LimitNetwork::limit_load`].
pub fn limit_load(
    packing: &Packing,
    law: &LawParams,
    load: LimitLoad,
) -> Result<LimitReport, LimitError> {
    LimitNetwork::from_packing(packing, law)?.limit_load(law, load)
}

/// How the program ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitOutcome {
    /// An optimal load factor and forces were found.
    Solved,
    /// No forces carry the load path at any load factor (only possible with a dead load).
    Infeasible,
    /// The load factor has no upper bound (compression on a network without a cap on `F_N`).
    Unbounded,
    /// clarabel stopped without an answer; its status.
    SolverFailure { status: String },
}

/// The optimal force of one pair.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PairLimitForce {
    pub i: u32,
    pub j: u32,
    pub kind: PairKind,
    pub gap: f64,
    pub tensile_strength: f64,
    pub normal_force: f64,
    /// Zero for attractive pairs and without friction.
    pub tangential_force: f64,
    /// Zero for attractive pairs and without rolling resistance.
    pub rolling_moment: f64,
}

/// Which caps a pair's optimal force reaches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Mobilisation {
    /// `F_N = -tensile_strength`: the bond is at its tensile strength (the friction and rolling caps, zero
    /// there, are then reached trivially and not counted).
    pub tensile: bool,
    /// `|F_T| = mu (F_N + F0)` with `F_N` above its tensile cap: sliding.
    pub sliding: bool,
    /// `|Gamma| = mu_R (F_N + F0)` with `F_N` above its tensile cap: rolling.
    pub rolling: bool,
}

/// Numbers of pairs at each cap.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CapCounts {
    pub tensile: usize,
    pub sliding: usize,
    pub rolling: usize,
}

/// The answer of one limit-load program.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LimitReport {
    pub load: LimitLoad,
    pub outcome: LimitOutcome,
    /// clarabel's "almost" statuses (reduced tolerances).
    pub reduced_accuracy: bool,
    /// The optimal `lambda` of `sigma = sigma_fixed + lambda Delta` (units of `F0/a`): for the tension and
    /// compression loads, the strength as a positive number, `P_T* = a lambda / F0`. `None` unless solved.
    pub load_factor: Option<f64>,
    /// Optimal forces, aligned with the network's pairs; empty unless solved.
    pub forces: Vec<PairLimitForce>,
    /// Stress `[xx, xy, yx, yy]` of the optimal forces, antisymmetric part included.
    pub stress: Option<[f64; 4]>,
    /// Largest net force or moment on a disk under the optimal forces (the LP's balance residual).
    pub balance_residual: Option<f64>,
    /// Interior-point iterations.
    pub iterations: u32,
    /// clarabel's solve time (s), setup and factorisations included.
    pub solve_time: f64,
    /// Unknowns of the program.
    pub variables: usize,
    /// Equality rows (balances and stress).
    pub equalities: usize,
    /// Inequality rows.
    pub inequalities: usize,
    /// Balance rows left out as redundant or empty (module docs).
    pub dropped_balance_rows: usize,
    pub contacts: usize,
    pub attractive_pairs: usize,
    /// `mu`, `mu_R` and `F0` of the law the caps were taken from.
    pub friction: f64,
    pub rolling_friction: f64,
    pub adhesion_force: f64,
}

impl LimitReport {
    /// Which caps pair `k`'s optimal force reaches, each within a slack `tol` (units of `F0`, `F0 a` for
    /// the rolling moment). `None` when the program was not solved.
    pub fn mobilisation(&self, k: usize, tol: f64) -> Option<Mobilisation> {
        let f = self.forces.get(k)?;
        let tensile = f.normal_force + f.tensile_strength <= tol;
        if f.kind == PairKind::Attractive || tensile {
            return Some(Mobilisation {
                tensile,
                ..Default::default()
            });
        }
        let elastic = f.normal_force + self.adhesion_force;
        Some(Mobilisation {
            tensile,
            sliding: self.friction > 0.0
                && self.friction * elastic - f.tangential_force.abs() <= tol,
            rolling: self.rolling_friction > 0.0
                && self.rolling_friction * elastic - f.rolling_moment.abs() <= tol,
        })
    }

    /// How many pairs reach each cap (see [`LimitReport::mobilisation`]).
    pub fn cap_counts(&self, tol: f64) -> CapCounts {
        let mut counts = CapCounts::default();
        for k in 0..self.forces.len() {
            if let Some(m) = self.mobilisation(k, tol) {
                counts.tensile += m.tensile as usize;
                counts.sliding += m.sliding as usize;
                counts.rolling += m.rolling as usize;
            }
        }
        counts
    }
}

/// The Rumpf estimate of the isotropic tensile strength, `P_T* = 9 z Phi / (7 pi)` (docs/MODEL.md section 8).
///
/// The half trace of the stress is `P = (1/(2A)) sum_c d_c F_N,c`. In mean field (`d` and `F_N`
/// uncorrelated, `<d> = 2 <R>`) and with `N_c = z N / 2`, `N/A = Phi / (pi <R^2>)`:
/// `P = z Phi <R> <F_N> / (2 pi <R^2>)`. For diameters uniform in `[a/2, a]`, `<R> = 3a/8` and
/// `<R^2> = 7a^2/48`, so `<F_N> = 7 pi a P / (9 z Phi)` (docs/MODEL.md section 5). Every contact pulling at
/// its strength, `<F_N> = -F0`, gives `P = -9 z Phi F0 / (7 pi a)`: a tension `9 z Phi F0 / (7 pi a)`,
/// reported positive. `z` counts the closed contacts over all disks (rattlers included), as `N` and
/// `Phi` do.
pub fn rumpf_tensile_strength(coordination: f64, solid_fraction: f64) -> f64 {
    9.0 * coordination * solid_fraction / (7.0 * std::f64::consts::PI)
}

/// [`rumpf_tensile_strength`] of a packing, with its closed contacts (the contact list) and solid fraction.
pub fn rumpf_estimate(packing: &Packing) -> f64 {
    rumpf_tensile_strength(packing.coordination(), packing.solid_fraction())
}

fn check_law(law: &LawParams) -> Result<(), LimitError> {
    let checks = [
        ("friction", law.friction, "finite and >= 0"),
        ("rolling_friction", law.rolling_friction, "finite and >= 0"),
        ("adhesion_force", law.adhesion_force, "finite and >= 0"),
    ];
    for (name, value, expected) in checks {
        if !(value.is_finite() && value >= 0.0) {
            return Err(LimitError::BadLaw {
                name,
                value,
                expected,
            });
        }
    }
    if law.has_adhesion() && !(law.adhesion_range.is_finite() && law.adhesion_range > 0.0) {
        return Err(LimitError::BadLaw {
            name: "adhesion_range",
            value: law.adhesion_range,
            expected: "finite and > 0 with adhesion",
        });
    }
    Ok(())
}

/// clarabel's static KKT regularisation, ten times its default: the mechanisms of loose networks leave
/// dependent balance rows (see the module docs for the measurements).
pub const STATIC_REGULARIZATION: f64 = 1e-7;

/// A row left out of the program.
const NONE: usize = usize::MAX;

/// Columns of one pair's unknowns.
#[derive(Clone, Copy, Debug)]
struct PairColumns {
    normal: usize,
    tangential: Option<usize>,
    rolling: Option<usize>,
}

/// The assembled program in clarabel's form (`A` in CSC).
struct LimitProgram {
    columns: usize,
    equalities: usize,
    inequalities: usize,
    dropped_rows: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    b: Vec<f64>,
    pair_columns: Vec<PairColumns>,
}

impl LimitProgram {
    fn assemble(
        network: &LimitNetwork,
        law: &LawParams,
        fixed: SymmetricStress,
        increment: SymmetricStress,
    ) -> Self {
        let caps = Caps::of(law);
        let rows = BalanceRows::of(network, caps.tangential || caps.rolling);
        let stress_row = rows.count;
        let equalities = rows.count + 3;
        let inequalities: usize = network.pairs.iter().map(|p| caps.rows_of(p.kind)).sum();
        let mut b = vec![0.0; equalities + inequalities];
        for (k, fix) in fixed.iter().enumerate() {
            b[stress_row + k] = network.area * fix;
        }

        let unknowns_per_contact = 1 + caps.tangential as usize + caps.rolling as usize;
        let mut matrix = ColumnMatrix::with_capacity(
            network.pairs.len() * unknowns_per_contact + 2,
            network.pairs.len() * 12 + 3,
        );
        let mut pair_columns = Vec::with_capacity(network.pairs.len());
        let mut inequality_row = equalities;
        for p in &network.pairs {
            pair_columns.push(matrix.pair(p, &caps, &rows, inequality_row, &mut b));
            inequality_row += caps.rows_of(p.kind);
        }
        debug_assert_eq!(inequality_row, equalities + inequalities);

        // The load factor: sum d [...] - A lambda Delta = A sigma_fixed.
        for (k, inc) in increment.iter().enumerate() {
            matrix.push(stress_row + k, -network.area * inc);
        }
        matrix.end_column();

        LimitProgram {
            columns: matrix.columns,
            equalities,
            inequalities,
            dropped_rows: 3 * network.disks - rows.count,
            colptr: matrix.colptr,
            rowval: matrix.rowval,
            nzval: matrix.nzval,
            b,
            pair_columns,
        }
    }
}

/// Which caps the law has: Coulomb's (`mu > 0`), the rolling one, and the normal cap, which a contact
/// gets only where it has neither of the others (it then holds by its normal force alone).
struct Caps {
    tangential: bool,
    rolling: bool,
    mu: f64,
    mu_r: f64,
    f0: f64,
}

impl Caps {
    fn of(law: &LawParams) -> Self {
        Caps {
            tangential: law.friction > 0.0,
            rolling: law.has_rolling(),
            mu: law.friction,
            mu_r: law.rolling_friction,
            f0: law.adhesion_force,
        }
    }

    fn normal_row_in_contact(&self) -> bool {
        !self.tangential && !self.rolling
    }

    /// Inequality rows of one pair: `[coulomb+, coulomb-, rolling+, rolling-, normal]`, those it has.
    fn rows_of(&self, kind: PairKind) -> usize {
        match kind {
            PairKind::Attractive => 1,
            PairKind::Contact => {
                2 * self.tangential as usize
                    + 2 * self.rolling as usize
                    + self.normal_row_in_contact() as usize
            }
        }
    }
}

/// The balance rows written: union-find over the pairs gives the connected parts; a disk with a pair
/// has two force rows unless it is the root (lowest index) of its part, and a moment row where it has a
/// tangential or rolling unknown. `NONE` marks a row left out.
struct BalanceRows {
    force: Vec<usize>,
    moment: Vec<usize>,
    count: usize,
}

impl BalanceRows {
    fn of(network: &LimitNetwork, moments: bool) -> Self {
        let n = network.disks;
        let mut parent: Vec<usize> = (0..n).collect();
        fn root(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                parent[x] = parent[parent[x]];
                x = parent[x];
            }
            x
        }
        let mut has_pair = vec![false; n];
        let mut has_moment = vec![false; n];
        for p in &network.pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            has_pair[i] = true;
            has_pair[j] = true;
            if p.kind == PairKind::Contact && moments {
                has_moment[i] = true;
                has_moment[j] = true;
            }
            let (a, b) = (root(&mut parent, i), root(&mut parent, j));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
        let mut force = vec![NONE; n];
        let mut moment = vec![NONE; n];
        let mut row = 0;
        for i in 0..n {
            if has_pair[i] && (root(&mut parent, i) != i) {
                force[i] = row;
                row += 2;
            }
            if has_moment[i] {
                moment[i] = row;
                row += 1;
            }
        }
        BalanceRows {
            force,
            moment,
            count: row,
        }
    }
}

/// The constraint matrix in compressed sparse columns, filled one column at a time.
struct ColumnMatrix {
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    columns: usize,
}

impl ColumnMatrix {
    fn with_capacity(columns: usize, entries: usize) -> Self {
        let mut colptr = Vec::with_capacity(columns);
        colptr.push(0);
        ColumnMatrix {
            colptr,
            rowval: Vec::with_capacity(entries),
            nzval: Vec::with_capacity(entries),
            columns: 0,
        }
    }

    /// One entry of the current column; rows left out (`NONE`) and exact zeros are skipped.
    fn push(&mut self, r: usize, v: f64) {
        if r != NONE && v != 0.0 {
            self.rowval.push(r);
            self.nzval.push(v);
        }
    }

    /// Close the current column; its index.
    fn end_column(&mut self) -> usize {
        self.columns += 1;
        self.colptr.push(self.rowval.len());
        self.columns - 1
    }

    /// The columns of one pair (normal force, then its tangential force and rolling moment where the
    /// law has them), its inequality rows starting at `first_row`, their right-hand sides into `b`.
    fn pair(
        &mut self,
        p: &NetworkPair,
        caps: &Caps,
        rows: &BalanceRows,
        first_row: usize,
        b: &mut [f64],
    ) -> PairColumns {
        let (i, j) = (p.i as usize, p.j as usize);
        let l = p.branch;
        let d = l[0].hypot(l[1]);
        let nv = [l[0] / d, l[1] / d];
        let tv = [-nv[1], nv[0]];
        let (fi, fj) = (rows.force[i], rows.force[j]);
        let plus1 = |r: usize| if r == NONE { NONE } else { r + 1 };
        let contact = p.kind == PairKind::Contact;
        let coulomb = if contact && caps.tangential {
            first_row
        } else {
            NONE
        };
        let rolling_cap = if contact && caps.rolling {
            first_row + 2 * caps.tangential as usize
        } else {
            NONE
        };
        let normal_cap = if !contact || caps.normal_row_in_contact() {
            first_row
        } else {
            NONE
        };

        // Normal force: F = N n on j, -N n on i.
        self.push(fi, -nv[0]);
        self.push(plus1(fi), -nv[1]);
        self.push(fj, nv[0]);
        self.push(plus1(fj), nv[1]);
        let stress_row = rows.count;
        self.push(stress_row, d * nv[0] * nv[0]);
        self.push(stress_row + 1, d * nv[1] * nv[1]);
        self.push(stress_row + 2, d * nv[0] * nv[1]);
        if coulomb != NONE {
            self.push(coulomb, -caps.mu);
            self.push(coulomb + 1, -caps.mu);
            b[coulomb] = caps.mu * caps.f0;
            b[coulomb + 1] = caps.mu * caps.f0;
        }
        if rolling_cap != NONE {
            self.push(rolling_cap, -caps.mu_r);
            self.push(rolling_cap + 1, -caps.mu_r);
            b[rolling_cap] = caps.mu_r * caps.f0;
            b[rolling_cap + 1] = caps.mu_r * caps.f0;
        }
        if normal_cap != NONE {
            self.push(normal_cap, -1.0);
            b[normal_cap] = p.tensile_strength;
        }
        let normal = self.end_column();

        // Tangential force: F = T t on j, torque -R_i T on i and -R_j T on j.
        let tangential = (coulomb != NONE).then(|| {
            let (mi, mj) = (rows.moment[i], rows.moment[j]);
            self.push(fi, -tv[0]);
            self.push(plus1(fi), -tv[1]);
            self.push(mi, -p.radii[0]);
            self.push(fj, tv[0]);
            self.push(plus1(fj), tv[1]);
            self.push(mj, -p.radii[1]);
            // d [t n^T]: 11 = t_x n_x, 22 = t_y n_y, sym 12 = (t_x n_y + t_y n_x) / 2.
            self.push(stress_row, d * tv[0] * nv[0]);
            self.push(stress_row + 1, d * tv[1] * nv[1]);
            self.push(stress_row + 2, 0.5 * d * (tv[0] * nv[1] + tv[1] * nv[0]));
            self.push(coulomb, 1.0);
            self.push(coulomb + 1, -1.0);
            self.end_column()
        });

        // Rolling moment: +Gamma on j, -Gamma on i.
        let rolling = (rolling_cap != NONE).then(|| {
            self.push(rows.moment[i], -1.0);
            self.push(rows.moment[j], 1.0);
            self.push(rolling_cap, 1.0);
            self.push(rolling_cap + 1, -1.0);
            self.end_column()
        });
        PairColumns {
            normal,
            tangential,
            rolling,
        }
    }
}
