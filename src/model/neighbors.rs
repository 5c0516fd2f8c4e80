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
use super::forces::{BlockPairs, Partition};
use super::law::{ContactHistory, LawParams};
use super::packing::{Contact, Packing};
use std::ops::Range;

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
    /// The blocks of disks the force loop works in ([`Partition`]), and where each block's pairs start:
    /// block `b` owns the pairs `block_start[b]..block_start[b + 1]` (those whose `i` is one of its disks).
    pub partition: Partition,
    pub block_start: Vec<usize>,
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

    /// Where each block of [`NeighborList::partition`] has its pairs start (the pairs are sorted by `i`).
    fn find_block_starts(&mut self) {
        self.block_start.clear();
        for b in 0..self.partition.blocks {
            let first = self.partition.disks_of(b).start as u32;
            self.block_start
                .push(self.pairs.partition_point(|&[i, _]| i < first));
        }
        self.block_start.push(self.pairs.len());
    }

    /// Each block's stretch of the list, with its history, block after block.
    pub fn block_pairs(&mut self) -> Vec<BlockPairs<'_>> {
        let mut out = Vec::with_capacity(self.partition.blocks);
        let (mut pairs, mut shift, mut dashpot) =
            (&self.pairs[..], &self.shift[..], &self.dashpot[..]);
        let mut in_contact = &mut self.in_contact[..];
        let mut tangential = &mut self.tangential_force[..];
        let mut rolling = &mut self.rolling_moment[..];
        for w in self.block_start.windows(2) {
            let len = w[1] - w[0];
            let (p, rest) = pairs.split_at(len);
            pairs = rest;
            let (s, rest) = shift.split_at(len);
            shift = rest;
            let (d, rest) = dashpot.split_at(len);
            dashpot = rest;
            let (c, rest) = std::mem::take(&mut in_contact).split_at_mut(len);
            in_contact = rest;
            let (t, rest) = std::mem::take(&mut tangential).split_at_mut(len);
            tangential = rest;
            let rolling_len = len.min(rolling.len());
            let (r, rest) = std::mem::take(&mut rolling).split_at_mut(rolling_len);
            rolling = rest;
            out.push(BlockPairs {
                pairs: p,
                shift: s,
                dashpot: d,
                in_contact: c,
                tangential_force: t,
                rolling_moment: r,
            });
        }
        out
    }

    /// Must the list be rebuilt before the next force evaluation (the safe rule of the module docs)?
    pub fn needs_rebuild(&self, packing: &Packing) -> bool {
        if self.reference_position.len() != packing.len() {
            return true;
        }
        let l = packing.cell.lengths;
        self.rebuild_due(self.largest_displacement2(0, &packing.position, l), l)
    }

    /// The largest squared displacement since the last build, in the metric of a cell of edges
    /// `lengths`, of the disks `first..first + position.len()` at reduced positions `position`.
    pub fn largest_displacement2(
        &self,
        first: usize,
        position: &[[f64; 2]],
        lengths: [f64; 2],
    ) -> f64 {
        let mut max_disp2: f64 = 0.0;
        for (s, s0) in position.iter().zip(&self.reference_position[first..]) {
            let dx = lengths[0] * (s[0] - s0[0]);
            let dy = lengths[1] * (s[1] - s0[1]);
            max_disp2 = max_disp2.max(dx * dx + dy * dy);
        }
        max_disp2
    }

    /// The safe rule (module docs) for disks whose largest squared displacement is
    /// `largest_displacement2`, in a cell of edges `lengths`.
    pub fn rebuild_due(&self, largest_displacement2: f64, lengths: [f64; 2]) -> bool {
        let strain = (0..2)
            .map(|k| (lengths[k] / self.reference_lengths[k] - 1.0).abs())
            .fold(0.0, f64::max);
        2.0 * largest_displacement2.sqrt() + strain * (self.largest_cutoff + self.skin) >= self.skin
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
        let extra = range + self.skin;
        let bins = Bins::new(&cell, &packing.position, &grains.radius, extra);
        self.partition = Partition::of(packing.len());
        let partition = self.partition;
        let rolling = self.rolling;
        // Each block's pairs with their carried history; the blocks' pairs follow each other in the
        // sorted order, so the list is the same whether they are found one after the other or at once.
        let part = |b: usize, out: &mut ListPart| {
            let disks = partition.disks_of(b);
            let (first, last) = (disks.start as u32, disks.end as u32);
            let from = history.partition_point(|c| c.i < first);
            let to = history.partition_point(|c| c.i < last);
            out.fill(
                &bins,
                disks,
                packing,
                law,
                extra,
                &history[from..to],
                rolling,
            );
        };
        let mut whole = ListPart {
            pairs: std::mem::take(&mut self.pairs),
            shift: std::mem::take(&mut self.shift),
            dashpot: std::mem::take(&mut self.dashpot),
            in_contact: std::mem::take(&mut self.in_contact),
            tangential_force: std::mem::take(&mut self.tangential_force),
            rolling_moment: std::mem::take(&mut self.rolling_moment),
        };
        if partition.blocks > 1 && super::threads::sample_threads() > 1 {
            use rayon::prelude::*;
            let parts: Vec<ListPart> = (0..partition.blocks)
                .into_par_iter()
                .map(|b| {
                    let mut out = ListPart::default();
                    part(b, &mut out);
                    out
                })
                .collect();
            whole.clear();
            for p in &parts {
                whole.append(p);
            }
        } else {
            whole.clear();
            for b in 0..partition.blocks {
                part(b, &mut whole);
            }
        }
        self.pairs = whole.pairs;
        self.shift = whole.shift;
        self.dashpot = whole.dashpot;
        self.in_contact = whole.in_contact;
        self.tangential_force = whole.tangential_force;
        self.rolling_moment = whole.rolling_moment;
        self.reference_position.clear();
        self.reference_position.extend_from_slice(&packing.position);
        self.reference_lengths = cell.lengths;
        self.largest_cutoff = 2.0 * radius_max + range;
        self.find_block_starts();
        self.rebuilds += 1;
        Ok(())
    }
}

/// A stretch of the list being built: the pairs of some disks with their history.
#[derive(Default)]
struct ListPart {
    pairs: Vec<[u32; 2]>,
    shift: Vec<[f64; 2]>,
    dashpot: Vec<f64>,
    in_contact: Vec<bool>,
    tangential_force: Vec<f64>,
    rolling_moment: Vec<f64>,
}

impl ListPart {
    fn clear(&mut self) {
        self.pairs.clear();
        self.shift.clear();
        self.dashpot.clear();
        self.in_contact.clear();
        self.tangential_force.clear();
        self.rolling_moment.clear();
    }

    fn append(&mut self, other: &ListPart) {
        self.pairs.extend_from_slice(&other.pairs);
        self.shift.extend_from_slice(&other.shift);
        self.dashpot.extend_from_slice(&other.dashpot);
        self.in_contact.extend_from_slice(&other.in_contact);
        self.tangential_force
            .extend_from_slice(&other.tangential_force);
        self.rolling_moment.extend_from_slice(&other.rolling_moment);
    }

    /// Append the pairs `[i, j]` of the disks `i` in `disks` (in order), each with the history of the
    /// same pair in `history` (sorted; the contacts of these disks) or none.
    #[allow(clippy::too_many_arguments)]
    fn fill(
        &mut self,
        bins: &Bins,
        disks: Range<usize>,
        packing: &Packing,
        law: &LawParams,
        extra: f64,
        history: &[Contact],
        rolling: bool,
    ) {
        let first = self.pairs.len();
        bins.pairs_of(
            disks,
            &packing.cell,
            &packing.position,
            &packing.grains.radius,
            extra,
            &mut self.pairs,
            &mut self.shift,
        );
        // Carry the history over: both lists are sorted by (i, j).
        let mass = &packing.grains.mass;
        let mut old = history.iter().peekable();
        for &[i, j] in &self.pairs[first..] {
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
            let (mi, mj) = (mass[i as usize], mass[j as usize]);
            self.dashpot.push(law.dashpot(mi * mj / (mi + mj)));
            self.in_contact.push(hist.is_some());
            let h = hist.unwrap_or_default();
            self.tangential_force.push(h.tangential_force);
            if rolling {
                self.rolling_moment.push(h.rolling_moment);
            }
        }
    }
}

/// The disks sorted into square-ish bins at least one list radius wide (a counting sort), or, in a
/// cell too small for three bins a side, every pair looked at.
struct Bins {
    /// Bins along each edge; `None` for the all-pairs search.
    bins: Option<[usize; 2]>,
    start: Vec<usize>,
    members: Vec<usize>,
    disk_bin: Vec<usize>,
}

impl Bins {
    fn new(cell: &Cell, position: &[[f64; 2]], radius: &[f64], extra: f64) -> Self {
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
        if bins[0] < 3 || bins[1] < 3 {
            return Bins {
                bins: None,
                start: Vec::new(),
                members: Vec::new(),
                disk_bin: Vec::new(),
            };
        }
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
        Bins {
            bins: Some(bins),
            start,
            members,
            disk_bin,
        }
    }

    /// Append every pair `[i, j]`, `i` in `disks`, `j > i`, with `|l| < R_i + R_j + extra`, sorted,
    /// and its periodic image shift.
    #[allow(clippy::too_many_arguments)]
    fn pairs_of(
        &self,
        disks: Range<usize>,
        cell: &Cell,
        position: &[[f64; 2]],
        radius: &[f64],
        extra: f64,
        pairs: &mut Vec<[u32; 2]>,
        shifts: &mut Vec<[f64; 2]>,
    ) {
        let mut close = |i: usize, j: usize| {
            let si = position[i];
            let sj = position[j];
            let shift = [-(sj[0] - si[0]).round(), -(sj[1] - si[1]).round()];
            let l = cell.to_real([sj[0] - si[0] + shift[0], sj[1] - si[1] + shift[1]]);
            let reach = radius[i] + radius[j] + extra;
            if l[0] * l[0] + l[1] * l[1] < reach * reach {
                pairs.push([i as u32, j as u32]);
                shifts.push(shift);
            }
        };
        let Some(bins) = self.bins else {
            for i in disks {
                for j in i + 1..position.len() {
                    close(i, j);
                }
            }
            return;
        };
        let mut neighbours: Vec<usize> = Vec::with_capacity(64);
        for i in disks {
            let b = self.disk_bin[i];
            let (bx, by) = ((b % bins[0]) as isize, (b / bins[0]) as isize);
            neighbours.clear();
            for dy in -1..=1isize {
                let y = (by + dy).rem_euclid(bins[1] as isize) as usize;
                for dx in -1..=1isize {
                    let x = (bx + dx).rem_euclid(bins[0] as isize) as usize;
                    let nb = y * bins[0] + x;
                    neighbours.extend(
                        self.members[self.start[nb]..self.start[nb + 1]]
                            .iter()
                            .filter(|&&j| j > i),
                    );
                }
            }
            neighbours.sort_unstable();
            for &j in &neighbours {
                close(i, j);
            }
        }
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
    let bins = Bins::new(cell, position, radius, extra);
    let (mut pairs, mut shifts) = (Vec::new(), Vec::new());
    bins.pairs_of(
        0..position.len(),
        cell,
        position,
        radius,
        extra,
        &mut pairs,
        &mut shifts,
    );
    pairs.into_iter().zip(shifts).collect()
}
