//! Structure and forces of a packing (docs/MODEL.md sections 5 and 8): solid fraction, coordination number
//! with and without rattlers, statistics of the normal forces, and the mean-normal-force identity.
//!
//! # Pair forces
//! [`interacting_pairs`] rebuilds the force of every interacting pair from the state alone, with the
//! law of docs/MODEL.md section 4 as the force loop applies it: a pair is a *contact* when its gap `h <= 0`
//! (normal force `F_e + F_a + F_v`, tangential force and rolling moment from the contact history stored
//! in the packing) and a *distant attractive pair* when `0 < h < D0` (adhesion only). Nothing is
//! advanced: the history is read as stored.
//!
//! # Rattlers
//! A contact is *force-bearing* when its force `|F_N n + F_T t|` or its rolling moment `|Gamma| / a`
//! exceeds the threshold `f_v` below. A disk is a *rattler* when, after the iterative removal of the
//! rattlers found before it, it keeps fewer than `min_contacts` force-bearing contacts; the disks that
//! remain (the `min_contacts`-core of the graph of force-bearing contacts, unique whatever the order of
//! removal) form the backbone. The default is `min_contacts = 2`, because in this model a disk with a
//! single contact can only be in equilibrium if that contact carries no force at all (a dangling disk
//! sits at `h0 = -F0/K_N`, where `F_N = 0`), whereas a disk with two contacts transmits a force along
//! the line of its two contact points: with friction, adhesion (tension) and rolling resistance, chains
//! of two-coordinated disks carry load in these loose packings. For frictionless disks, or when one
//! insists on rigidity against every load (frictional disks without rolling resistance in a
//! cohesionless packing), `min_contacts = 3` is the classical choice; it is a parameter.
//! `z = 2 N_c / N` counts all contacts and disks; `z*` (without rattlers) is `2 N_c* / N*`, with `N*` the
//! backbone's disks and `N_c*` the force-bearing contacts between them.
//!
//! # Vanishing and tensile forces
//! The threshold is `f_v = vanishing_force F1`, with `F1 = max(F0, a |P|)` the force scale of the
//! equilibrium criterion of docs/MODEL.md section 5 and `vanishing_force = 1e-3` by default: ten times the
//! criterion's tolerance `1e-4 F1` on the net force of a disk, which bounds the force a contact can
//! carry to no purpose (the force on a dangling disk is its residual). A contact is *tensile* when
//! `F_N < -f_v`, *vanishing* when `|F_N| <= f_v`, *compressive* when `F_N > f_v`. The histogram is that
//! of `F_N / <F_N>` over contacts (its sign follows that of `<F_N>`).
//!
//! # Mobilised contacts
//! [`mobilisation`] counts the contacts at their Coulomb cap (`|F_T| = mu F_e`, sliding) and at their
//! rolling cap (`|Gamma| = mu_R F_e`), to a relative `1e-9` of the cap: the return mapping of the law
//! leaves a sliding contact's spring exactly on its cap. A contact with `F_e = 0` (at or beyond
//! `h = 0`) has a zero cap and counts as neither.
//!
//! # The mean-normal-force identity (docs/MODEL.md section 5)
//! The trace of `sigma = (1/A) sum_c F (x) l` (the kinetic part vanishes at equilibrium) is
//! `2 P = (1/A) sum_c F.l = (1/A) sum_c F_N |l|`, because `F_T t` is orthogonal to `l`. With
//! `|l| = R_i + R_j + h ~ R_i + R_j` (`|h| ~ 1e-5 a`) and normal forces uncorrelated with the sizes of the
//! disks they join, `sum_c F_N |l| ~ N_c <F_N> 2 <R>`, with `N_c = z N / 2` and `<R>` the mean radius of
//! the disks at the ends of a contact, taken as that of all disks. With `Phi = N pi <R^2> / A`:
//! `P = z Phi <R> <F_N> / (2 pi <R^2>)`, i.e. `<F_N> = 2 pi <R^2> P / (z Phi <R>)`. For diameters
//! uniform in `[a/2, a]`, `R` is uniform in `[a/4, a/2]`: `<R> = 3a/8` and
//! `<R^2> = (4/a) int_{a/4}^{a/2} R^2 dR = 7a^2/48`, whence `<F_N> = 7 pi a P / (9 z Phi)`.
//! [`mean_force_identity`] measures the left side and both right sides (with the moments of the uniform
//! law and with those of the sample's radii). What the identity neglects is reported beside it: the
//! mean branch length over contacts against `2 <R>` (large disks have more contacts, so `<|l|>` exceeds
//! `2 <R>` by 1-2 %), the correlation of forces with branch lengths (the prediction with the measured
//! `<|l|>`: large disks also carry larger forces, by up to 3 %), the part of `P` carried by distant
//! attractive pairs and the kinetic stress (`pressure` against `contact_pressure`). On the equilibrated
//! packings of this model (N = 1400, P* = 0.01 and 1, with and without rolling resistance) the identity
//! overestimates `<F_N>` by 3 to 5 %.

use crate::model::law::{adhesive_normal_force, contact_force, LawParams, PairIncrement};
use crate::model::neighbors::candidate_pairs;
use crate::model::{Load, Packing};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Why a structure analysis cannot be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StructureError {
    #[error("the packing has no contacts: {0} is undefined")]
    NoContacts(&'static str),
    #[error(
        "the mean normal force {mean:e} vanishes: F_N / <F_N> is undefined (use a histogram of F_N)"
    )]
    VanishingMeanForce { mean: f64 },
    #[error("bad histogram: {0}")]
    BadHistogram(String),
    #[error("the packing holds no disks")]
    Empty,
}

/// Parameters of the structure analysis (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StructureParams {
    /// A disk with fewer force-bearing contacts than this (after removing the other rattlers) is a
    /// rattler; 2 by default.
    pub min_contacts: usize,
    /// Threshold of a vanishing force, in units of `F1 = max(F0, a |P|)`; `1e-3` by default.
    pub vanishing_force: f64,
    /// Range of the histogram of `F_N / <F_N>` and its number of bins (`[-5, 10]`, 60 bins).
    pub histogram_range: [f64; 2],
    pub histogram_bins: usize,
}

impl Default for StructureParams {
    fn default() -> Self {
        StructureParams {
            min_contacts: 2,
            vanishing_force: 1e-3,
            histogram_range: [-5.0, 10.0],
            histogram_bins: 60,
        }
    }
}

/// One interacting pair `i < j` with its forces (those exerted by `i` on `j`, docs/MODEL.md section 4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InteractingPair {
    pub i: u32,
    pub j: u32,
    /// Minimum-image branch vector `l = r_j - r_i` (units of `a`).
    pub branch: [f64; 2],
    /// Gap `h` (negative: overlap).
    pub gap: f64,
    pub normal_force: f64,
    pub tangential_force: f64,
    pub rolling_moment: f64,
}

impl InteractingPair {
    /// A closed contact (`h <= 0`), as opposed to a distant attractive pair.
    pub fn in_contact(&self) -> bool {
        self.gap <= 0.0
    }

    /// `|F_N n + F_T t|`.
    pub fn force_magnitude(&self) -> f64 {
        self.normal_force.hypot(self.tangential_force)
    }

    /// `|l|`.
    pub fn distance(&self) -> f64 {
        self.branch[0].hypot(self.branch[1])
    }
}

/// Every pair within the interaction range, sorted by `(i, j)`, with the forces of the law (see the
/// module docs).
pub fn interacting_pairs(law: &LawParams, packing: &Packing) -> Vec<InteractingPair> {
    let cell = packing.cell;
    let wrapped: Vec<[f64; 2]> = packing
        .position
        .iter()
        .map(|s| {
            [
                crate::model::cell::wrap_unit(s[0]),
                crate::model::cell::wrap_unit(s[1]),
            ]
        })
        .collect();
    let g = &packing.grains;
    let pairs = candidate_pairs(&cell, &wrapped, &g.radius, law.range());
    let [e0, e1] = packing.strain_rate;
    let mut out = Vec::with_capacity(pairs.len());
    for ([i, j], shift) in pairs {
        let (iu, ju) = (i as usize, j as usize);
        let (si, sj) = (wrapped[iu], wrapped[ju]);
        let l = cell.to_real([sj[0] - si[0] + shift[0], sj[1] - si[1] + shift[1]]);
        let d = l[0].hypot(l[1]);
        let gap = d - g.radius[iu] - g.radius[ju];
        if gap > 0.0 && gap >= law.range() {
            continue;
        }
        let n = [l[0] / d, l[1] / d];
        let (normal_force, tangential_force, rolling_moment) = if gap > 0.0 {
            (adhesive_normal_force(law, gap), 0.0, 0.0)
        } else {
            let (vi, vj) = (packing.velocity[iu], packing.velocity[ju]);
            let gap_rate = (vj[0] - vi[0] + e0 * l[0]) * n[0] + (vj[1] - vi[1] + e1 * l[1]) * n[1];
            let (mi, mj) = (g.mass[iu], g.mass[ju]);
            let dashpot = law.dashpot(mi * mj / (mi + mj));
            let mut history = packing
                .contacts
                .binary_search_by_key(&(i, j), |c| (c.i, c.j))
                .map(|k| packing.contacts[k].history)
                .unwrap_or_default();
            // The law itself, with no spring increment: the forces the force loop gives this state.
            let increment = PairIncrement {
                gap_rate,
                tangential_displacement: 0.0,
                relative_rotation: 0.0,
            };
            let f = match (law.has_rolling(), law.has_adhesion()) {
                (true, true) => {
                    contact_force::<true, true>(law, gap, &increment, dashpot, &mut history)
                }
                (true, false) => {
                    contact_force::<true, false>(law, gap, &increment, dashpot, &mut history)
                }
                (false, true) => {
                    contact_force::<false, true>(law, gap, &increment, dashpot, &mut history)
                }
                (false, false) => {
                    contact_force::<false, false>(law, gap, &increment, dashpot, &mut history)
                }
            };
            (f.normal_force, f.tangential_force, f.rolling_moment)
        };
        out.push(InteractingPair {
            i,
            j,
            branch: l,
            gap,
            normal_force,
            tangential_force,
            rolling_moment,
        });
    }
    out
}

/// The pressure `P = (1/2A) [sum_pairs F_N |l| + sum_i m_i |v_i|^2]` (docs/MODEL.md section 5), and the part
/// of it carried by the closed contacts.
pub fn pair_pressure(packing: &Packing, pairs: &[InteractingPair]) -> (f64, f64) {
    let inv = 0.5 / packing.cell.area();
    let contact: f64 = pairs
        .iter()
        .filter(|p| p.in_contact())
        .map(|p| p.normal_force * p.distance())
        .sum();
    let distant: f64 = pairs
        .iter()
        .filter(|p| !p.in_contact())
        .map(|p| p.normal_force * p.distance())
        .sum();
    let kinetic: f64 = packing
        .velocity
        .iter()
        .zip(&packing.grains.mass)
        .map(|(v, m)| m * (v[0] * v[0] + v[1] * v[1]))
        .sum();
    ((contact + distant + kinetic) * inv, contact * inv)
}

/// The vanishing-force threshold `f_v = vanishing_force max(F0, a |P|)` (module docs).
pub fn vanishing_threshold(params: &StructureParams, pressure: f64) -> f64 {
    params.vanishing_force * Load::Isotropic { pressure }.force_scale()
}

/// The rattlers: disks left with fewer than `min_contacts` of the given (force-bearing) contacts after
/// the iterative removal of the others, i.e. the complement of the `min_contacts`-core of the graph.
pub fn find_rattlers(disks: usize, bonds: &[[u32; 2]], min_contacts: usize) -> Vec<bool> {
    let mut degree = vec![0usize; disks];
    for b in bonds {
        degree[b[0] as usize] += 1;
        degree[b[1] as usize] += 1;
    }
    // Adjacency in compressed rows.
    let mut start = vec![0usize; disks + 1];
    for (i, d) in degree.iter().enumerate() {
        start[i + 1] = start[i] + d;
    }
    let mut fill = start.clone();
    let mut neighbour = vec![0u32; start[disks]];
    for b in bonds {
        for (a, c) in [(b[0], b[1]), (b[1], b[0])] {
            neighbour[fill[a as usize]] = c;
            fill[a as usize] += 1;
        }
    }
    let mut rattler = vec![false; disks];
    let mut stack: Vec<usize> = (0..disks).filter(|&i| degree[i] < min_contacts).collect();
    for &i in &stack {
        rattler[i] = true;
    }
    while let Some(i) = stack.pop() {
        for &j in &neighbour[start[i]..start[i + 1]] {
            let j = j as usize;
            if !rattler[j] {
                degree[j] -= 1;
                if degree[j] < min_contacts {
                    rattler[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    rattler
}

/// Coordination numbers with and without rattlers (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Coordination {
    pub disks: usize,
    /// Closed contacts `N_c`.
    pub contacts: usize,
    /// `z = 2 N_c / N`.
    pub coordination: f64,
    pub force_bearing_contacts: usize,
    pub min_contacts: usize,
    pub rattlers: usize,
    pub rattler_fraction: f64,
    /// Force-bearing contacts between backbone disks, `N_c*`.
    pub backbone_contacts: usize,
    /// `z* = 2 N_c* / N*` (zero if every disk is a rattler).
    pub coordination_without_rattlers: f64,
}

/// Count contacts, rattlers and the backbone; `threshold` is `f_v`.
pub fn coordination(
    disks: usize,
    pairs: &[InteractingPair],
    min_contacts: usize,
    threshold: f64,
) -> Coordination {
    let contacts: Vec<&InteractingPair> = pairs.iter().filter(|p| p.in_contact()).collect();
    let bonds: Vec<[u32; 2]> = contacts
        .iter()
        .filter(|p| p.force_magnitude() > threshold || p.rolling_moment.abs() > threshold)
        .map(|p| [p.i, p.j])
        .collect();
    let rattler = find_rattlers(disks, &bonds, min_contacts);
    let rattlers = rattler.iter().filter(|r| **r).count();
    let backbone_contacts = bonds
        .iter()
        .filter(|b| !rattler[b[0] as usize] && !rattler[b[1] as usize])
        .count();
    let backbone = disks - rattlers;
    Coordination {
        disks,
        contacts: contacts.len(),
        coordination: 2.0 * contacts.len() as f64 / disks as f64,
        force_bearing_contacts: bonds.len(),
        min_contacts,
        rattlers,
        rattler_fraction: rattlers as f64 / disks as f64,
        backbone_contacts,
        coordination_without_rattlers: if backbone > 0 {
            2.0 * backbone_contacts as f64 / backbone as f64
        } else {
            0.0
        },
    }
}

/// A histogram over `[lo, hi)` in equal bins, with the counts outside and a density normalised by the
/// number of all values (inside and out).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// Bin edges, `bins + 1` of them.
    pub edges: Vec<f64>,
    pub counts: Vec<usize>,
    /// `counts / (total width)`: an estimate of the probability density.
    pub density: Vec<f64>,
    pub below: usize,
    pub above: usize,
}

/// Histogram of `values` over `[lo, hi)` (`hi` itself goes into the last bin).
pub fn histogram(
    values: &[f64],
    lo: f64,
    hi: f64,
    bins: usize,
) -> Result<Histogram, StructureError> {
    if bins == 0 || !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(StructureError::BadHistogram(format!(
            "range [{lo}, {hi}] with {bins} bins (expected lo < hi, bins >= 1)"
        )));
    }
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    let (mut below, mut above) = (0, 0);
    for &v in values {
        if v < lo {
            below += 1;
        } else if v > hi {
            above += 1;
        } else {
            counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
        }
    }
    let total = values.len().max(1) as f64;
    Ok(Histogram {
        edges: (0..=bins).map(|b| lo + b as f64 * width).collect(),
        density: counts.iter().map(|&c| c as f64 / (total * width)).collect(),
        counts,
        below,
        above,
    })
}

/// Statistics of the normal forces of the closed contacts (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceStatistics {
    pub contacts: usize,
    /// `<F_N>` and the standard deviation of `F_N` (units of `F0`).
    pub mean_normal_force: f64,
    pub normal_force_std: f64,
    /// The threshold `f_v` (units of `F0`).
    pub vanishing_threshold: f64,
    /// Fractions of contacts with `F_N < -f_v`, `|F_N| <= f_v`, `F_N > f_v` (they sum to one).
    pub tensile_fraction: f64,
    pub vanishing_fraction: f64,
    pub compressive_fraction: f64,
    /// Distant attractive pairs (`0 < h < D0`) and their mean normal force.
    pub distant_pairs: usize,
    pub distant_mean_normal_force: f64,
    /// Histogram of `F_N / <F_N>`.
    pub histogram: Histogram,
}

/// Force statistics of the pairs, with the histogram of `F_N / <F_N>` over `range` in `bins` bins.
pub fn force_statistics(
    pairs: &[InteractingPair],
    threshold: f64,
    range: [f64; 2],
    bins: usize,
) -> Result<ForceStatistics, StructureError> {
    let forces: Vec<f64> = pairs
        .iter()
        .filter(|p| p.in_contact())
        .map(|p| p.normal_force)
        .collect();
    if forces.is_empty() {
        return Err(StructureError::NoContacts("the force distribution"));
    }
    let n = forces.len() as f64;
    let mean = forces.iter().sum::<f64>() / n;
    let var = forces.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / n;
    if mean.abs() <= f64::MIN_POSITIVE {
        return Err(StructureError::VanishingMeanForce { mean });
    }
    let tensile = forces.iter().filter(|&&f| f < -threshold).count();
    let compressive = forces.iter().filter(|&&f| f > threshold).count();
    let vanishing = forces.len() - tensile - compressive;
    let distant: Vec<f64> = pairs
        .iter()
        .filter(|p| !p.in_contact())
        .map(|p| p.normal_force)
        .collect();
    let reduced: Vec<f64> = forces.iter().map(|f| f / mean).collect();
    Ok(ForceStatistics {
        contacts: forces.len(),
        mean_normal_force: mean,
        normal_force_std: var.sqrt(),
        vanishing_threshold: threshold,
        tensile_fraction: tensile as f64 / n,
        vanishing_fraction: vanishing as f64 / n,
        compressive_fraction: compressive as f64 / n,
        distant_pairs: distant.len(),
        distant_mean_normal_force: if distant.is_empty() {
            0.0
        } else {
            distant.iter().sum::<f64>() / distant.len() as f64
        },
        histogram: histogram(&reduced, range[0], range[1], bins)?,
    })
}

/// Fractions of the closed contacts at their caps (module docs, "Mobilised contacts").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mobilisation {
    /// Closed contacts counted.
    pub contacts: usize,
    /// Fraction at the Coulomb cap `|F_T| = mu F_e`.
    pub sliding: f64,
    /// Fraction at the rolling cap `|Gamma| = mu_R F_e`; `None` for a law without rolling resistance.
    pub rolling: Option<f64>,
}

/// The fractions of the closed contacts among `pairs` that are at their Coulomb and rolling caps under
/// `law` (zero fractions when there is no contact).
pub fn mobilisation(law: &LawParams, pairs: &[InteractingPair]) -> Mobilisation {
    const RELATIVE: f64 = 1e-9;
    let at_cap = |value: f64, cap: f64| cap > 0.0 && value.abs() >= cap * (1.0 - RELATIVE);
    let (mut contacts, mut sliding, mut rolling) = (0usize, 0usize, 0usize);
    for p in pairs.iter().filter(|p| p.in_contact()) {
        contacts += 1;
        let elastic = law.normal_stiffness * (-p.gap).max(0.0);
        sliding += at_cap(p.tangential_force, law.friction * elastic) as usize;
        rolling += at_cap(p.rolling_moment, law.rolling_friction * elastic) as usize;
    }
    let fraction = |k: usize| {
        if contacts > 0 {
            k as f64 / contacts as f64
        } else {
            0.0
        }
    };
    Mobilisation {
        contacts,
        sliding: fraction(sliding),
        rolling: law.has_rolling().then(|| fraction(rolling)),
    }
}

/// Both sides of the mean-normal-force identity (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanForceIdentity {
    /// Left side: `<F_N>` over closed contacts.
    pub mean_normal_force: f64,
    /// `P` of the state (contacts, distant pairs and kinetic stress) and the contacts' part of it.
    pub pressure: f64,
    pub contact_pressure: f64,
    /// `z = 2 N_c / N` (all disks) and `Phi`.
    pub coordination: f64,
    pub solid_fraction: f64,
    /// `7 pi a P / (9 z Phi)`: diameters uniform in `[a/2, a]`.
    pub uniform_law_prediction: f64,
    /// `2 pi <R^2> P / (z Phi <R>)` with the moments of the sample's radii.
    pub sample_moments_prediction: f64,
    /// Mean branch length `<|l|>` over contacts, and twice the mean radius `2 <R>` of all disks that
    /// the identity puts in its place (the first exceeds the second when large disks have more contacts).
    pub mean_branch_length: f64,
    pub twice_mean_radius: f64,
    /// `2 A P_c / (N_c <|l|>)`: `<F_N>` if normal forces were uncorrelated with branch lengths (the one
    /// assumption left once the measured `<|l|>` replaces `2 <R>`).
    pub branch_length_prediction: f64,
}

/// Measure both sides of the identity on a packing whose pairs are given.
pub fn mean_force_identity(
    packing: &Packing,
    pairs: &[InteractingPair],
) -> Result<MeanForceIdentity, StructureError> {
    let n = packing.len();
    if n == 0 {
        return Err(StructureError::Empty);
    }
    let contacts: Vec<&InteractingPair> = pairs.iter().filter(|p| p.in_contact()).collect();
    if contacts.is_empty() {
        return Err(StructureError::NoContacts("the mean normal force"));
    }
    let mean = contacts.iter().map(|p| p.normal_force).sum::<f64>() / contacts.len() as f64;
    let (p, p_contact) = pair_pressure(packing, pairs);
    let z = 2.0 * contacts.len() as f64 / n as f64;
    let phi = packing.solid_fraction();
    let r = &packing.grains.radius;
    let r1 = r.iter().sum::<f64>() / n as f64;
    let r2 = r.iter().map(|x| x * x).sum::<f64>() / n as f64;
    let mean_branch = contacts.iter().map(|c| c.distance()).sum::<f64>() / contacts.len() as f64;
    Ok(MeanForceIdentity {
        mean_normal_force: mean,
        pressure: p,
        contact_pressure: p_contact,
        coordination: z,
        solid_fraction: phi,
        uniform_law_prediction: 7.0 * PI * p / (9.0 * z * phi),
        sample_moments_prediction: 2.0 * PI * r2 * p / (z * phi * r1),
        mean_branch_length: mean_branch,
        twice_mean_radius: 2.0 * r1,
        branch_length_prediction: 2.0 * packing.cell.area() * p_contact
            / (contacts.len() as f64 * mean_branch),
    })
}

/// The structure of one state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StructureReport {
    pub solid_fraction: f64,
    pub pressure: f64,
    pub coordination: Coordination,
    pub forces: ForceStatistics,
    pub identity: MeanForceIdentity,
}

/// Solid fraction, coordination, force statistics and the identity of a packing under a law.
pub fn analyse_structure(
    law: &LawParams,
    packing: &Packing,
    params: &StructureParams,
) -> Result<StructureReport, StructureError> {
    if packing.is_empty() {
        return Err(StructureError::Empty);
    }
    let pairs = interacting_pairs(law, packing);
    let identity = mean_force_identity(packing, &pairs)?;
    let threshold = vanishing_threshold(params, identity.pressure);
    Ok(StructureReport {
        solid_fraction: packing.solid_fraction(),
        pressure: identity.pressure,
        coordination: coordination(packing.len(), &pairs, params.min_contacts, threshold),
        forces: force_statistics(
            &pairs,
            threshold,
            params.histogram_range,
            params.histogram_bins,
        )?,
        identity,
    })
}
