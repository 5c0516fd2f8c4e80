//! Neighbour search: a Verlet list built with cell lists, following the deforming periodic cell.
//!
//! The list holds every pair `i < j` whose distance is below `R_i + R_j + range + skin`, where `range` is
//! the interaction range beyond contact (`D0` with adhesion), with the periodic image fixed at build time
//! (`ds = s_j - s_i + shift`, positions are wrapped only at a rebuild). Building is O(N): disks are
//! binned in reduced coordinates into bins at least one list radius wide, and each disk looks at its
//! 3x3 block of bins. Pairs are sorted by `(i, j)`, so the order in which forces are summed depends on
//! the configuration only, never on when the list was last rebuilt.
//!
//! Safe rebuild rule. Between rebuilds a pair's distance changes by at most `|dr_i| + |dr_j|` from the
//! non-affine displacements (measured in the current cell metric) plus `eps |l|` from the cell strain
//! `eps = max_k |L_k / L_k^ref - 1|`. A pair outside the list can thus enter the interaction range only if
//! `2 max_i |dr_i| + eps (r_c + skin) >= skin`, with `r_c = 2 R_max + range`: the list is rebuilt before.
//!
//! The list also stores the contact history (tangential force, rolling moment) aligned with its pairs,
//! so the force loop reads and writes it without a search; it is carried over at every rebuild by
//! merging the sorted pair lists. Without rolling resistance no rolling moment is stored.

use super::cell::Cell;
use super::law::{ContactHistory, LawParams};
use super::packing::{Contact, Packing};

/// The Verlet list with the contact history of its pairs.
#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    /// Pairs `[i, j]`, `i < j`, sorted.
    pub pairs: Vec<[u32; 2]>,
    /// Periodic image of each pair in reduced coordinates.
    pub shift: Vec<[f64; 2]>,
    /// Dashpot coefficient `alpha_N` of each pair.
    pub dashpot: Vec<f64>,
    /// Is the pair a closed contact carrying history?
    pub in_contact: Vec<bool>,
    /// Tangential spring force of each pair (zero when open).
    pub tangential_force: Vec<f64>,
    /// Rolling moment of each pair (empty without rolling resistance).
    pub rolling_moment: Vec<f64>,
    /// Skin added to the interaction range (units of `a`).
    pub skin: f64,
    /// The pairs of each disk, for the parallel force loop's gather: disk `p`'s entries are
    /// `incidence[incidence_start[p]..incidence_start[p + 1]]`, each `2 k + side` (`side` 0 when `p` is
    /// the pair's `i`, 1 when it is its `j`), in increasing `k`: the order of the sequential sum.
    pub incidence_start: Vec<u32>,
    pub incidence: Vec<u32>,
    reference_position: Vec<[f64; 2]>,
    reference_lengths: [f64; 2],
    largest_cutoff: f64,
    /// Number of rebuilds so far.
    pub rebuilds: u64,
    rolling: bool,
}

/// Why a neighbour list cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NeighborError {
    #[error(
        "cell edge {edge:.4} is shorter than twice the neighbour-list radius {radius:.4}: \
         disks would see two images of each other (use more disks or a larger cell)"
    )]
    CellTooSmall { edge: f64, radius: f64 },
}

impl NeighborList {
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// Build the list for the packing (wrapping its positions into `[0,1)`), taking the contact history
    /// from the packing's contact list.
    pub fn build(&mut self, packing: &mut Packing, law: &LawParams) -> Result<(), NeighborError> {
        self.rolling = law.has_rolling();
        let history = std::mem::take(&mut packing.contacts);
        let result = self.build_with_history(packing, law, &history);
        packing.contacts = history;
        result
    }

    /// Rebuild the list, carrying the history of its own pairs over.
    pub fn rebuild(&mut self, packing: &mut Packing, law: &LawParams) -> Result<(), NeighborError> {
        let history = self.contacts();
        self.build_with_history(packing, law, &history)
    }

    /// Write the list's contact history back into the packing.
    pub fn store_history(&self, packing: &mut Packing) {
        packing.contacts = self.contacts();
    }

    /// The closed contacts of the list with their history, sorted.
    pub fn contacts(&self) -> Vec<Contact> {
        (0..self.pairs.len())
            .filter(|&k| self.in_contact[k])
            .map(|k| Contact {
                i: self.pairs[k][0],
                j: self.pairs[k][1],
                history: ContactHistory {
                    tangential_force: self.tangential_force[k],
                    rolling_moment: if self.rolling {
                        self.rolling_moment[k]
                    } else {
                        0.0
                    },
                },
            })
            .collect()
    }

    /// Number of closed contacts.
    pub fn contact_count(&self) -> usize {
        self.in_contact.iter().filter(|c| **c).count()
    }

    /// The per-disk pair lists (see [`NeighborList::incidence`]), by counting sort.
    fn build_incidence(&mut self, n: usize) {
        let start = &mut self.incidence_start;
        start.clear();
        start.resize(n + 1, 0);
        for &[i, j] in &self.pairs {
            start[i as usize + 1] += 1;
            start[j as usize + 1] += 1;
        }
        for p in 0..n {
            start[p + 1] += start[p];
        }
        let mut next: Vec<u32> = start[..n].to_vec();
        self.incidence.clear();
        self.incidence.resize(2 * self.pairs.len(), 0);
        for (k, &[i, j]) in self.pairs.iter().enumerate() {
            for (side, p) in [(0, i), (1, j)] {
                let slot = &mut next[p as usize];
                self.incidence[*slot as usize] = 2 * k as u32 + side;
                *slot += 1;
            }
        }
    }

    /// Must the list be rebuilt before the next force evaluation (the safe rule of the module docs)?
    pub fn needs_rebuild(&self, packing: &Packing) -> bool {
        if self.reference_position.len() != packing.len() {
            return true;
        }
        let l = packing.cell.lengths;
        let mut max_disp2: f64 = 0.0;
        for (s, s0) in packing.position.iter().zip(&self.reference_position) {
            let dx = l[0] * (s[0] - s0[0]);
            let dy = l[1] * (s[1] - s0[1]);
            max_disp2 = max_disp2.max(dx * dx + dy * dy);
        }
        let strain = (0..2)
            .map(|k| (l[k] / self.reference_lengths[k] - 1.0).abs())
            .fold(0.0, f64::max);
        2.0 * max_disp2.sqrt() + strain * (self.largest_cutoff + self.skin) >= self.skin
    }

    fn build_with_history(
        &mut self,
        packing: &mut Packing,
        law: &LawParams,
        history: &[Contact],
    ) -> Result<(), NeighborError> {
        packing.wrap();
        let range = law.range();
        let grains = &packing.grains;
        let cell = packing.cell;
        let radius_max = grains.max_radius();
        let list_radius = 2.0 * radius_max + range + self.skin;
        for &edge in &cell.lengths {
            if edge < 2.0 * list_radius {
                return Err(NeighborError::CellTooSmall {
                    edge,
                    radius: list_radius,
                });
            }
        }
        let pairs = candidate_pairs(&cell, &packing.position, &grains.radius, range + self.skin);

        // Carry the history over: both lists are sorted by (i, j).
        let n_pairs = pairs.len();
        self.pairs.clear();
        self.shift.clear();
        self.dashpot.clear();
        self.in_contact.clear();
        self.tangential_force.clear();
        self.rolling_moment.clear();
        let mut old = history.iter().peekable();
        for (pair, shift) in pairs {
            let [i, j] = pair;
            let mut hist = None;
            while let Some(c) = old.peek() {
                if (c.i, c.j) < (i, j) {
                    old.next();
                } else {
                    if (c.i, c.j) == (i, j) {
                        hist = Some(c.history);
                    }
                    break;
                }
            }
            let (mi, mj) = (grains.mass[i as usize], grains.mass[j as usize]);
            self.pairs.push(pair);
            self.shift.push(shift);
            self.dashpot.push(law.dashpot(mi * mj / (mi + mj)));
            self.in_contact.push(hist.is_some());
            let h = hist.unwrap_or_default();
            self.tangential_force.push(h.tangential_force);
            if self.rolling {
                self.rolling_moment.push(h.rolling_moment);
            }
        }
        debug_assert_eq!(self.pairs.len(), n_pairs);
        self.reference_position.clear();
        self.reference_position.extend_from_slice(&packing.position);
        self.reference_lengths = cell.lengths;
        self.largest_cutoff = 2.0 * radius_max + range;
        self.build_incidence(packing.len());
        self.rebuilds += 1;
        Ok(())
    }
}

/// All pairs `i < j` with `|l| < R_i + R_j + extra`, sorted, with their periodic image shift.
/// Positions must lie in `[0, 1)`.
pub fn candidate_pairs(
    cell: &Cell,
    position: &[[f64; 2]],
    radius: &[f64],
    extra: f64,
) -> Vec<([u32; 2], [f64; 2])> {
    let n = position.len();
    let radius_max = radius.iter().cloned().fold(0.0, f64::max);
    let bin_width = 2.0 * radius_max + extra;
    // Bins may be wider than `bin_width`, never narrower: a dilute or absurdly large cell (a bad
    // snapshot) gets at most about 4 N bins instead of overflowing the bin count.
    let most = (2.0 * (n.max(1) as f64).sqrt()).ceil() + 3.0;
    let bins = [
        (cell.lengths[0] / bin_width).floor().min(most) as usize,
        (cell.lengths[1] / bin_width).floor().min(most) as usize,
    ];
    let mut out = Vec::with_capacity(4 * n);
    let close = |i: usize, j: usize, out: &mut Vec<([u32; 2], [f64; 2])>| {
        let si = position[i];
        let sj = position[j];
        let shift = [-(sj[0] - si[0]).round(), -(sj[1] - si[1]).round()];
        let l = cell.to_real([sj[0] - si[0] + shift[0], sj[1] - si[1] + shift[1]]);
        let reach = radius[i] + radius[j] + extra;
        if l[0] * l[0] + l[1] * l[1] < reach * reach {
            out.push(([i as u32, j as u32], shift));
        }
    };
    if bins[0] < 3 || bins[1] < 3 {
        for i in 0..n {
            for j in i + 1..n {
                close(i, j, &mut out);
            }
        }
        return out;
    }
    // Counting sort of the disks into bins.
    let bin_of = |s: [f64; 2]| -> usize {
        let bx = ((s[0] * bins[0] as f64) as usize).min(bins[0] - 1);
        let by = ((s[1] * bins[1] as f64) as usize).min(bins[1] - 1);
        by * bins[0] + bx
    };
    let n_bins = bins[0] * bins[1];
    let mut start = vec![0usize; n_bins + 1];
    let disk_bin: Vec<usize> = position.iter().map(|&s| bin_of(s)).collect();
    for &b in &disk_bin {
        start[b + 1] += 1;
    }
    for b in 0..n_bins {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut members = vec![0usize; n];
    for (i, &b) in disk_bin.iter().enumerate() {
        members[fill[b]] = i;
        fill[b] += 1;
    }
    let mut neighbours: Vec<usize> = Vec::with_capacity(64);
    for (i, &b) in disk_bin.iter().enumerate() {
        let (bx, by) = ((b % bins[0]) as isize, (b / bins[0]) as isize);
        neighbours.clear();
        for dy in -1..=1isize {
            let y = (by + dy).rem_euclid(bins[1] as isize) as usize;
            for dx in -1..=1isize {
                let x = (bx + dx).rem_euclid(bins[0] as isize) as usize;
                let nb = y * bins[0] + x;
                neighbours.extend(members[start[nb]..start[nb + 1]].iter().filter(|&&j| j > i));
            }
        }
        neighbours.sort_unstable();
        for &j in &neighbours {
            close(i, j, &mut out);
        }
    }
    out
}
