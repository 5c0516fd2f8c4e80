//! A packing: the whole mechanical state of a sample, as plain serialisable data.
//!
//! Positions are reduced coordinates (docs/MODEL.md section 3), velocities are peculiar velocities (relative to
//! the affine field `dL/dt s`), the cell carries its strain rate `dL_k/dt / L_k`, and the contact list
//! carries the history of every closed contact (docs/MODEL.md section 4). Solvers keep their own caches
//! (neighbour lists, matrices) and write the history back here when they hand the state over.

use super::cell::{wrap_unit, Cell};
use super::grains::Grains;
use super::law::ContactHistory;

/// A closed contact `i < j` and its history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub i: u32,
    pub j: u32,
    pub history: ContactHistory,
}

impl Contact {
    /// The contact of disks `a` and `b` with `history` as seen from `a` to `b`, stored with `i < j`:
    /// when `a > b` the frame flips, so `Gamma -> -Gamma` while `F_T` keeps its value.
    fn ordered(a: u32, b: u32, mut history: ContactHistory) -> Contact {
        if a < b {
            Contact {
                i: a,
                j: b,
                history,
            }
        } else {
            history.rolling_moment = -history.rolling_moment;
            Contact {
                i: b,
                j: a,
                history,
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Packing {
    pub cell: Cell,
    pub grains: Grains,
    /// Reduced positions `s_i` (in `[0,1)` after [`Packing::wrap`]).
    pub position: Vec<[f64; 2]>,
    /// Rotations `theta_i`.
    pub rotation: Vec<f64>,
    /// Peculiar velocities `v_i`.
    pub velocity: Vec<[f64; 2]>,
    /// Angular velocities `omega_i`.
    pub angular_velocity: Vec<f64>,
    /// Cell strain rates `dL_k/dt / L_k`.
    pub strain_rate: [f64; 2],
    /// Closed contacts with their history, sorted by `(i, j)`.
    pub contacts: Vec<Contact>,
    /// Physical time (units of `T0`).
    pub time: f64,
}

impl Packing {
    /// A packing at rest with no contact history.
    pub fn at_rest(cell: Cell, grains: Grains, position: Vec<[f64; 2]>) -> Self {
        let n = grains.len();
        assert_eq!(position.len(), n);
        Packing {
            cell,
            grains,
            position,
            rotation: vec![0.0; n],
            velocity: vec![[0.0; 2]; n],
            angular_velocity: vec![0.0; n],
            strain_rate: [0.0; 2],
            contacts: Vec::new(),
            time: 0.0,
        }
    }

    /// Disks of radius `radius` on a triangular lattice of `nx` by `ny` sites with the given spacing
    /// (`ny` even for a periodic lattice), at rest: the hand-checkable scene of tests and stress cases.
    pub fn triangular_crystal(nx: usize, ny: usize, spacing: f64, radius: f64) -> Self {
        let position = (0..nx * ny)
            .map(|k| {
                let (row, col) = (k / nx, k % nx);
                [
                    (col as f64 + 0.5 * (row % 2) as f64) / nx as f64,
                    (row as f64 + 0.5) / ny as f64,
                ]
            })
            .collect();
        let cell = Cell {
            lengths: [nx as f64 * spacing, ny as f64 * spacing * 3f64.sqrt() / 2.0],
        };
        Packing::at_rest(cell, Grains::from_radii(vec![radius; nx * ny]), position)
    }

    /// This packing at rest in its cell widened by `strip` along x (the disks keep their real
    /// positions), with free disks of the given radii in the middle of the strip, spread evenly along y:
    /// rattlers and zero modes of known number, for tests and stress cases.
    pub fn with_free_disks(&self, strip: f64, radii: &[f64]) -> Packing {
        let l = self.cell.lengths[0];
        let mut cell = self.cell;
        cell.lengths[0] += strip;
        let mut position: Vec<[f64; 2]> = self
            .position
            .iter()
            .map(|s| [s[0] * (l / cell.lengths[0]), s[1]])
            .collect();
        let mut radius = self.grains.radius.clone();
        for (k, &r) in radii.iter().enumerate() {
            position.push([
                (l + 0.5 * strip) / cell.lengths[0],
                (k as f64 + 0.5) / radii.len() as f64,
            ]);
            radius.push(r);
        }
        Packing::at_rest(cell, Grains::from_radii(radius), position)
    }

    pub fn len(&self) -> usize {
        self.grains.len()
    }

    pub fn is_empty(&self) -> bool {
        self.grains.is_empty()
    }

    /// Solid fraction `Phi = sum pi R^2 / A`.
    pub fn solid_fraction(&self) -> f64 {
        self.grains.total_area() / self.cell.area()
    }

    /// Coordination number `z = 2 N_c / N` over all disks.
    pub fn coordination(&self) -> f64 {
        2.0 * self.contacts.len() as f64 / self.len() as f64
    }

    /// Wrap the reduced positions into `[0, 1)`.
    pub fn wrap(&mut self) {
        for s in &mut self.position {
            s[0] = wrap_unit(s[0]);
            s[1] = wrap_unit(s[1]);
        }
    }

    /// Real position of disk `i`.
    pub fn real_position(&self, i: usize) -> [f64; 2] {
        self.cell.to_real(self.position[i])
    }

    /// Total kinetic energy, translational (peculiar) and rotational.
    pub fn kinetic_energy(&self) -> f64 {
        let g = &self.grains;
        (0..self.len())
            .map(|i| {
                let v = self.velocity[i];
                0.5 * g.mass[i] * (v[0] * v[0] + v[1] * v[1])
                    + 0.5 * g.inertia[i] * self.angular_velocity[i] * self.angular_velocity[i]
            })
            .sum()
    }

    /// Total momentum of the peculiar velocities.
    pub fn momentum(&self) -> [f64; 2] {
        let mut p = [0.0; 2];
        for (v, m) in self.velocity.iter().zip(&self.grains.mass) {
            p[0] += m * v[0];
            p[1] += m * v[1];
        }
        p
    }

    /// The periodic packing repeated `nx` by `ny` times: the same state (forces, equilibrium, contact
    /// history) in a cell `nx L1` by `ny L2`. Contacts across the original cell's boundary join the
    /// neighbouring copy; a contact whose disks swap order gets `Gamma -> -Gamma` (the frame flips, `F_T`
    /// keeps its value).
    pub fn tiled(&self, nx: usize, ny: usize) -> Packing {
        let n = self.len();
        let tiles = nx * ny;
        let tile = |a: usize, b: usize| b * nx + a;
        let mut out = Packing {
            cell: Cell {
                lengths: [
                    self.cell.lengths[0] * nx as f64,
                    self.cell.lengths[1] * ny as f64,
                ],
            },
            grains: Grains::from_radii(self.grains.radius.repeat(tiles)),
            position: Vec::with_capacity(n * tiles),
            rotation: self.rotation.repeat(tiles),
            velocity: self.velocity.repeat(tiles),
            angular_velocity: self.angular_velocity.repeat(tiles),
            strain_rate: self.strain_rate,
            contacts: Vec::with_capacity(self.contacts.len() * tiles),
            time: self.time,
        };
        for b in 0..ny {
            for a in 0..nx {
                for s in &self.position {
                    let s = [wrap_unit(s[0]), wrap_unit(s[1])];
                    out.position
                        .push([(s[0] + a as f64) / nx as f64, (s[1] + b as f64) / ny as f64]);
                }
            }
        }
        for b in 0..ny {
            for a in 0..nx {
                for c in &self.contacts {
                    let (si, sj) = (self.position[c.i as usize], self.position[c.j as usize]);
                    let (si, sj) = (
                        [wrap_unit(si[0]), wrap_unit(si[1])],
                        [wrap_unit(sj[0]), wrap_unit(sj[1])],
                    );
                    let image = [
                        -(sj[0] - si[0]).round() as isize,
                        -(sj[1] - si[1]).round() as isize,
                    ];
                    let aj = (a as isize + image[0]).rem_euclid(nx as isize) as usize;
                    let bj = (b as isize + image[1]).rem_euclid(ny as isize) as usize;
                    let i = (tile(a, b) * n) as u32 + c.i;
                    let j = (tile(aj, bj) * n) as u32 + c.j;
                    out.contacts.push(Contact::ordered(i, j, c.history));
                }
            }
        }
        out.contacts.sort_by_key(|c| (c.i, c.j));
        out
    }

    /// The same packing with its disks renumbered: new disk `k` is old disk `order[k]` (a permutation
    /// of `0..N`). Every per-disk array is permuted, the contacts are relabelled and sorted again; a
    /// contact whose disks swap order gets `Gamma -> -Gamma` (the frame flips, `F_T` keeps its value),
    /// as in [`Packing::tiled`]. Forces, stresses and equilibrium are those of the original, disk by disk.
    pub fn permuted(&self, order: &[usize]) -> Packing {
        let n = self.len();
        assert_eq!(order.len(), n, "a permutation of the {n} disks");
        let mut new_index = vec![u32::MAX; n];
        for (k, &old) in order.iter().enumerate() {
            assert_eq!(
                new_index[old],
                u32::MAX,
                "disk {old} appears twice in the order"
            );
            new_index[old] = k as u32;
        }
        let pick = |v: &[f64]| -> Vec<f64> { order.iter().map(|&o| v[o]).collect() };
        let g = &self.grains;
        let mut contacts: Vec<Contact> = self
            .contacts
            .iter()
            .map(|c| Contact::ordered(new_index[c.i as usize], new_index[c.j as usize], c.history))
            .collect();
        contacts.sort_by_key(|c| (c.i, c.j));
        Packing {
            cell: self.cell,
            grains: Grains {
                radius: pick(&g.radius),
                mass: pick(&g.mass),
                inertia: pick(&g.inertia),
                inv_mass: pick(&g.inv_mass),
                inv_inertia: pick(&g.inv_inertia),
            },
            position: order.iter().map(|&o| self.position[o]).collect(),
            rotation: pick(&self.rotation),
            velocity: order.iter().map(|&o| self.velocity[o]).collect(),
            angular_velocity: pick(&self.angular_velocity),
            strain_rate: self.strain_rate,
            contacts,
            time: self.time,
        }
    }

    /// A spatial order of the disks: by the Morton (Z-order) index of the bin, about one largest
    /// diameter wide, that holds the centre (ties keep the present order). Disks near each other in
    /// the cell get near indices, so the force loop reads their data from the same cache lines: at
    /// N = 89600 a randomly numbered packing costs about 2 times more per force evaluation
    /// (`force-random-order` against `force-full` in `benches/scaling.rs`).
    pub fn spatial_order(&self) -> Vec<usize> {
        let width = 2.0 * self.grains.max_radius();
        let bins = |k: usize| ((self.cell.lengths[k] / width).floor() as u64).clamp(1, 1 << 31);
        let (bx, by) = (bins(0), bins(1));
        let key = |s: [f64; 2]| {
            let x = ((wrap_unit(s[0]) * bx as f64) as u64).min(bx - 1);
            let y = ((wrap_unit(s[1]) * by as f64) as u64).min(by - 1);
            (0..32).fold(0u64, |m, b| {
                m | ((x >> b) & 1) << (2 * b) | ((y >> b) & 1) << (2 * b + 1)
            })
        };
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by_key(|&i| key(self.position[i]));
        order
    }

    /// The packing renumbered in its [`Packing::spatial_order`].
    pub fn spatially_ordered(&self) -> Packing {
        self.permuted(&self.spatial_order())
    }

    /// Are all state variables finite?
    pub fn is_finite(&self) -> bool {
        self.cell.lengths.iter().all(|x| x.is_finite() && *x > 0.0)
            && self.strain_rate.iter().all(|x| x.is_finite())
            && self.position.iter().flatten().all(|x| x.is_finite())
            && self.velocity.iter().flatten().all(|x| x.is_finite())
            && self.rotation.iter().all(|x| x.is_finite())
            && self.angular_velocity.iter().all(|x| x.is_finite())
            && self.contacts.iter().all(|c| {
                c.history.tangential_force.is_finite() && c.history.rolling_moment.is_finite()
            })
    }
}
