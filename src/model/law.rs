//! The interaction law of one pair of disks (docs/MODEL.md section 4).
//!
//! Sign conventions (stated once, used everywhere):
//! - `n` points from disk `i` to disk `j`, `t = (-n_y, n_x)`;
//! - the gap is `h = |l| - R_i - R_j` (negative = overlap);
//! - forces are those exerted by `i` on `j`: `F = F_N n + F_T t`, `F_N > 0` repulsive;
//! - the tangential force gives the torque `-R_i F_T` on `i` and `-R_j F_T` on `j`; the rolling moment
//!   `Gamma` acts as `+Gamma` on `j` and `-Gamma` on `i`.
//!
//! The normal force is `F_N = F_e + F_a + F_v` with
//! `F_e = K_N max(-h, 0)` (elastic repulsion), `F_a` the linear adhesion over the range `D0`
//! (`-F0` in contact, `-F0 (1 - h/D0)` for `0 < h < D0`) and `F_v = -alpha_N dh/dt` the viscous damping,
//! `alpha_N = 2 zeta sqrt(m_ij K_N)`, present in contact only. The elastic-adhesive part derives from the
//! C1 potential [`normal_potential`].
//!
//! The tangential force and the rolling moment are history variables of a contact (`h <= 0`): elastic
//! springs integrated incrementally (`dF_T = -K_T du_T`, `dGamma = -K_R d(theta_j - theta_i)`) and
//! capped by Coulomb on the ELASTIC normal force, `|F_T| <= mu F_e`, `|Gamma| <= mu_R F_e`.
//! They are created (at zero) when the gap closes and dropped when it opens.
//!
//! The kernels here are pure functions of plain numbers: both the dynamic ramp and the static solver call
//! them, so the physics exists once.

use crate::model::params::{check, non_negative, positive, InvalidParameter};
use serde::{Deserialize, Serialize};

/// Parameters of the interaction law, in the units of docs/MODEL.md section 1 (`a = F0 = m = 1`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LawParams {
    /// Normal stiffness `K_N` (units of `F0/a`).
    pub normal_stiffness: f64,
    /// Tangential stiffness `K_T` (units of `F0/a`).
    pub tangential_stiffness: f64,
    /// Rolling stiffness `K_R` (units of `F0 a`).
    pub rolling_stiffness: f64,
    /// Friction coefficient `mu`.
    pub friction: f64,
    /// Rolling-resistance length `mu_R` (units of `a`); zero switches rolling resistance off.
    pub rolling_friction: f64,
    /// Maximum adhesive force (units of `F0`); 1 with adhesion, 0 for a cohesionless scene.
    pub adhesion_force: f64,
    /// Range of the adhesion `D0` (units of `a`).
    pub adhesion_range: f64,
    /// Damping ratio `zeta` of the normal dashpot.
    pub damping_ratio: f64,
}

impl LawParams {
    /// Table 1 of the paper, with rolling resistance `mu_R / a = 0.005`.
    pub fn paper(rolling_friction: f64) -> Self {
        let normal_stiffness = 1e5;
        LawParams {
            normal_stiffness,
            tangential_stiffness: normal_stiffness,
            rolling_stiffness: 1e-4 * normal_stiffness,
            friction: 0.5,
            rolling_friction,
            adhesion_force: 1.0,
            adhesion_range: 1e-3,
            damping_ratio: 0.5,
        }
    }

    /// Does the scene have rolling resistance (a rolling spring per contact)?
    pub fn has_rolling(&self) -> bool {
        self.rolling_friction > 0.0
    }

    /// Does the scene have adhesion?
    pub fn has_adhesion(&self) -> bool {
        self.adhesion_force > 0.0
    }

    /// Interaction range beyond contact: `D0` with adhesion, 0 without.
    pub fn range(&self) -> f64 {
        if self.has_adhesion() {
            self.adhesion_range
        } else {
            0.0
        }
    }

    /// Equilibrium gap of a bonded pair under no load, `h0 = -F0/K_N`.
    pub fn rest_gap(&self) -> f64 {
        -self.adhesion_force / self.normal_stiffness
    }

    /// Dashpot coefficient `alpha_N = 2 zeta sqrt(m_ij K_N)` for the reduced mass `m_ij`.
    pub fn dashpot(&self, reduced_mass: f64) -> f64 {
        2.0 * self.damping_ratio * (reduced_mass * self.normal_stiffness).sqrt()
    }
}

/// Elastic repulsion `F_e = K_N max(-h, 0)`.
#[inline(always)]
pub fn elastic_normal_force(p: &LawParams, gap: f64) -> f64 {
    p.normal_stiffness * (-gap).max(0.0)
}

/// Adhesion `F_a(h)`: `-F0` in contact, linear decay to zero over `D0`, zero beyond.
#[inline(always)]
pub fn adhesive_normal_force(p: &LawParams, gap: f64) -> f64 {
    if gap <= 0.0 {
        -p.adhesion_force
    } else if gap < p.adhesion_range {
        -p.adhesion_force * (1.0 - gap / p.adhesion_range)
    } else {
        0.0
    }
}

/// Potential of the elastic-adhesive normal force, `F_e + F_a = -dV/dh`:
/// `V = K_N h^2/2 + F0 h - F0 D0/2` for `h <= 0`, `-F0 (D0 - h)^2 / (2 D0)` for `0 < h < D0`, 0 beyond.
pub fn normal_potential(p: &LawParams, gap: f64) -> f64 {
    let f0 = p.adhesion_force;
    let d0 = p.adhesion_range;
    if gap <= 0.0 {
        0.5 * p.normal_stiffness * gap * gap + f0 * gap - 0.5 * f0 * d0
    } else if gap < d0 {
        -f0 * (d0 - gap) * (d0 - gap) / (2.0 * d0)
    } else {
        0.0
    }
}

/// History of a contact: the tangential spring force and the rolling moment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    pub tangential_force: f64,
    pub rolling_moment: f64,
}

/// Relative motion of a pair over one increment (a time step, or a static load increment).
#[derive(Clone, Copy, Debug, Default)]
pub struct PairIncrement {
    /// Rate of change of the gap `dh/dt` (used by the dashpot only).
    pub gap_rate: f64,
    /// Relative tangential displacement of the contact points `du_T`.
    pub tangential_displacement: f64,
    /// Relative rotation `d(theta_j - theta_i)`.
    pub relative_rotation: f64,
}

/// Forces of a pair: the normal force and the contact's tangential force and rolling moment.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairForce {
    pub normal_force: f64,
    pub tangential_force: f64,
    pub rolling_moment: f64,
}

/// Normal force of a pair out of contact (`h > 0`): adhesion only.
#[inline(always)]
pub fn distant_normal_force(p: &LawParams, gap: f64) -> f64 {
    debug_assert!(gap > 0.0);
    if gap < p.adhesion_range {
        -p.adhesion_force * (1.0 - gap / p.adhesion_range)
    } else {
        0.0
    }
}

/// Update the history of a contact (`h <= 0`) over one increment and return its forces.
///
/// The springs are advanced by the increment and returned onto the Coulomb and rolling caps
/// (`|F_T| <= mu F_e`, `|Gamma| <= mu_R F_e`). `ROLLING = false` skips the rolling spring entirely
/// (the scene has `mu_R = 0`); `ADHESION = false` skips the adhesive term.
#[inline(always)]
pub fn contact_force<const ROLLING: bool, const ADHESION: bool>(
    p: &LawParams,
    gap: f64,
    increment: &PairIncrement,
    dashpot: f64,
    history: &mut ContactHistory,
) -> PairForce {
    let elastic = p.normal_stiffness * (-gap).max(0.0);
    let adhesive = if ADHESION { -p.adhesion_force } else { 0.0 };
    let normal_force = elastic + adhesive - dashpot * increment.gap_rate;

    let coulomb = p.friction * elastic;
    let trial =
        history.tangential_force - p.tangential_stiffness * increment.tangential_displacement;
    let tangential_force = trial.clamp(-coulomb, coulomb);
    history.tangential_force = tangential_force;

    let rolling_moment = if ROLLING {
        let cap = p.rolling_friction * elastic;
        let trial = history.rolling_moment - p.rolling_stiffness * increment.relative_rotation;
        let moment = trial.clamp(-cap, cap);
        history.rolling_moment = moment;
        moment
    } else {
        0.0
    };

    PairForce {
        normal_force,
        tangential_force,
        rolling_moment,
    }
}

/// Response of a pair to a finite increment from a reference state (the static solver's view of the law).
///
/// The increment is measured from the last converged state: the branch vector goes from `l_ref` to `l`,
/// the rotations change by `dtheta_i`, `dtheta_j`, and the springs start from `history_ref` (zero for a
/// contact closed during the increment). The relative tangential displacement of the increment is
/// `du_T = (l - l_ref) . t - R_i dtheta_i - R_j dtheta_j` with `t` the current tangent, the springs are
/// advanced by [`contact_force`] (the same return mapping as the dynamics), and `jacobian` holds the exact
/// derivatives of `(F_x, F_y, T_i, T_j)` with respect to `(l_x, l_y, theta_i, theta_j)`: the elastic,
/// sliding (`F_T = ± mu F_e`) and rolling-at-threshold branches, the attractive range (negative
/// stiffness `F0/D0`), and the rotation of the frame with `l`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairResponse {
    pub gap: f64,
    /// Force on `j` (by `i`); `-force` acts on `i`.
    pub force: [f64; 2],
    pub torque_i: f64,
    pub torque_j: f64,
    /// The contact's history after the increment (`None` if the pair is open).
    pub history: Option<ContactHistory>,
    /// `d(F_x, F_y, T_i, T_j) / d(l_x, l_y, theta_i, theta_j)`.
    pub jacobian: [[f64; 4]; 4],
}

/// Which derivative of the tangential force and the rolling moment a [`PairResponse`] carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tangent {
    /// The exact derivative of the return mapping (the cap's slope where the spring slides).
    Consistent,
    /// The elastic springs' stiffness everywhere, sliding or not: not the Jacobian where a spring
    /// slides, but never singular there (the "initial stiffness" of incremental plasticity).
    Elastic,
}

/// The static response of one pair (see [`PairResponse`]); `None` beyond the interaction range.
pub fn pair_response(
    p: &LawParams,
    l: [f64; 2],
    l_ref: [f64; 2],
    radii: [f64; 2],
    dtheta: [f64; 2],
    history_ref: Option<ContactHistory>,
    tangent: Tangent,
) -> Option<PairResponse> {
    let d = (l[0] * l[0] + l[1] * l[1]).sqrt();
    let gap = d - radii[0] - radii[1];
    if gap >= p.range() {
        return None;
    }
    let n = [l[0] / d, l[1] / d];
    let t = [-n[1], n[0]];
    // d n / d l = t t^T / d and d t / d l = -n t^T / d.
    let dn = |a: usize, b: usize| t[a] * t[b] / d;
    let dt = |a: usize, b: usize| -n[a] * t[b] / d;
    let mut jac = [[0.0; 4]; 4];
    if gap > 0.0 {
        // Attractive range: F = F_a(h) n, dF_a/dh = F0 / D0.
        let fa = distant_normal_force(p, gap);
        let slope = p.adhesion_force / p.adhesion_range;
        for a in 0..2 {
            for b in 0..2 {
                jac[a][b] = slope * n[a] * n[b] + fa * dn(a, b);
            }
        }
        return Some(PairResponse {
            gap,
            force: [fa * n[0], fa * n[1]],
            torque_i: 0.0,
            torque_j: 0.0,
            history: None,
            jacobian: jac,
        });
    }
    let rolling = p.has_rolling();
    let dl = [l[0] - l_ref[0], l[1] - l_ref[1]];
    let increment = PairIncrement {
        gap_rate: 0.0,
        tangential_displacement: dl[0] * t[0] + dl[1] * t[1]
            - radii[0] * dtheta[0]
            - radii[1] * dtheta[1],
        relative_rotation: dtheta[1] - dtheta[0],
    };
    let start = history_ref.unwrap_or_default();
    let mut history = start;
    let f = if p.has_adhesion() {
        if rolling {
            contact_force::<true, true>(p, gap, &increment, 0.0, &mut history)
        } else {
            contact_force::<false, true>(p, gap, &increment, 0.0, &mut history)
        }
    } else if rolling {
        contact_force::<true, false>(p, gap, &increment, 0.0, &mut history)
    } else {
        contact_force::<false, false>(p, gap, &increment, 0.0, &mut history)
    };
    // Derivatives of F_e, du_T with respect to (l_x, l_y, theta_i, theta_j).
    let elastic = elastic_normal_force(p, gap);
    // The contact branch is `h <= 0` (as in the force): at `h = 0` exactly its stiffness is `K_N`, the
    // derivative from the side where the spring acts (with none, Newton would see no stiffness there
    // against the adhesive pull).
    let d_elastic = if gap <= 0.0 {
        [
            -p.normal_stiffness * n[0],
            -p.normal_stiffness * n[1],
            0.0,
            0.0,
        ]
    } else {
        [0.0; 4]
    };
    let dn_along = dl[0] * n[0] + dl[1] * n[1];
    let d_ut = [
        t[0] - dn_along * t[0] / d,
        t[1] - dn_along * t[1] / d,
        -radii[0],
        -radii[1],
    ];
    let trial_t =
        start.tangential_force - p.tangential_stiffness * increment.tangential_displacement;
    // A spring exactly at its cap is on the sliding branch (the tangent if it is loaded further).
    let sliding = tangent == Tangent::Consistent && trial_t.abs() >= p.friction * elastic;
    let d_ft: [f64; 4] = std::array::from_fn(|k| {
        if sliding {
            trial_t.signum() * p.friction * d_elastic[k]
        } else {
            -p.tangential_stiffness * d_ut[k]
        }
    });
    let d_gamma: [f64; 4] = if rolling {
        let trial_r = start.rolling_moment - p.rolling_stiffness * increment.relative_rotation;
        if tangent == Tangent::Consistent && trial_r.abs() >= p.rolling_friction * elastic {
            std::array::from_fn(|k| trial_r.signum() * p.rolling_friction * d_elastic[k])
        } else {
            [0.0, 0.0, p.rolling_stiffness, -p.rolling_stiffness]
        }
    } else {
        [0.0; 4]
    };
    let (fn_, ft) = (f.normal_force, f.tangential_force);
    // F = F_N n + F_T t, with F_N = F_e + F_a (F_a constant in contact).
    for a in 0..2 {
        for k in 0..4 {
            let mut v = n[a] * d_elastic[k] + t[a] * d_ft[k];
            if k < 2 {
                v += fn_ * dn(a, k) + ft * dt(a, k);
            }
            jac[a][k] = v;
        }
    }
    for k in 0..4 {
        jac[2][k] = -radii[0] * d_ft[k] - d_gamma[k];
        jac[3][k] = -radii[1] * d_ft[k] + d_gamma[k];
    }
    Some(PairResponse {
        gap,
        force: [fn_ * n[0] + ft * t[0], fn_ * n[1] + ft * t[1]],
        torque_i: -radii[0] * ft - f.rolling_moment,
        torque_j: -radii[1] * ft + f.rolling_moment,
        history: Some(history),
        jacobian: jac,
    })
}

/// The smallest time scale of the contact law for the given disks: `1/omega_max` with `omega_max` the
/// largest of the normal (`sqrt(K_N/m_ij)`), tangential-rotational
/// (`sqrt(K_T (1/m_i + 1/m_j + R_i^2/I_i + R_j^2/I_j))`) and rolling (`sqrt(K_R (1/I_i + 1/I_j))`)
/// angular frequencies of one contact, each bounded by the extreme disk of its term (for the
/// physical disks of [`crate::model::Grains`] that is a contact between two of the smallest, and the
/// bound is exact).
pub fn stiffest_frequency(p: &LawParams, grains: &crate::model::Grains) -> f64 {
    let min_mass = grains.mass.iter().cloned().fold(f64::INFINITY, f64::min);
    let min_inertia = grains.inertia.iter().cloned().fold(f64::INFINITY, f64::min);
    let arm = grains
        .radius
        .iter()
        .zip(&grains.inertia)
        .map(|(r, i)| 2.0 * r * r / i)
        .fold(0.0, f64::max);
    let normal = (p.normal_stiffness / (0.5 * min_mass)).sqrt();
    let tangential = (p.tangential_stiffness * (2.0 / min_mass + arm)).sqrt();
    let rolling = if p.has_rolling() {
        (p.rolling_stiffness * 2.0 / min_inertia).sqrt()
    } else {
        0.0
    };
    normal.max(tangential).max(rolling)
}

/// The interaction law (docs/MODEL.md section 4, Table 1); units `a = F0 = m = 1`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LawConfig {
    /// Friction coefficient `mu`.
    pub mu: f64,
    /// Normal stiffness `K_N a / F0`.
    pub k_n: f64,
    /// `K_T / K_N`.
    pub k_t_over_k_n: f64,
    /// Adhesion range `D0 / a`.
    pub d0: f64,
    /// `K_R / (K_N a^2)`.
    pub k_r_over_k_n_a2: f64,
    /// Rolling-resistance length `mu_R / a` (0 switches rolling resistance off).
    pub mu_r: f64,
    /// Damping ratio `zeta` of the normal dashpot, `alpha_N = 2 zeta sqrt(m_ij K_N)`.
    pub zeta: f64,
    /// Adhesion on (`F0` attraction) or off (a cohesionless scene).
    pub adhesion: bool,
}

impl Default for LawConfig {
    fn default() -> Self {
        LawConfig {
            mu: 0.5,
            k_n: 1e5,
            k_t_over_k_n: 1.0,
            d0: 1e-3,
            k_r_over_k_n_a2: 1e-4,
            mu_r: 0.005,
            zeta: 0.5,
            adhesion: true,
        }
    }
}

impl LawConfig {
    pub fn params(&self) -> LawParams {
        LawParams {
            normal_stiffness: self.k_n,
            tangential_stiffness: self.k_t_over_k_n * self.k_n,
            rolling_stiffness: self.k_r_over_k_n_a2 * self.k_n,
            friction: self.mu,
            rolling_friction: self.mu_r,
            adhesion_force: if self.adhesion { 1.0 } else { 0.0 },
            adhesion_range: self.d0,
            damping_ratio: self.zeta,
        }
    }
}

impl LawConfig {
    /// Check every value (keys relative to `[law]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        non_negative("mu", self.mu)?;
        positive("k_n", self.k_n)?;
        positive("k_t_over_k_n", self.k_t_over_k_n)?;
        check("d0", self.d0, "a finite number in (0, 0.5)", |x| {
            x > 0.0 && x < 0.5
        })?;
        positive("k_r_over_k_n_a2", self.k_r_over_k_n_a2)?;
        non_negative("mu_r", self.mu_r)?;
        non_negative("zeta", self.zeta)
    }
}
