//! The initial granular gas (docs/MODEL.md section 7.1).
//!
//! `N` disks, diameters uniform in `[a/2, a]`, placed without overlap (every gap at least `D0`, so no pair
//! starts inside the adhesion range) by random sequential addition at solid fraction `Phi_I` in a square
//! cell. Velocities are Maxwellian with equipartition: each component of `v_i` is normal with variance
//! `V0^2 m / (2 m_i)`, so a disk of diameter `a` has mean quadratic velocity `V0`; the total momentum is
//! then removed, and the disks are renumbered in their spatial order ([`Packing::spatial_order`], for the
//! force loop's memory access; placement went largest first). `V0 = (V0/V*) V*` with `V* = sqrt(2 F0 D0 / m)`, the relative speed at which two disks
//! of diameter `a` escape the adhesion well. Angular velocities start at zero.

use crate::model::params::{check, non_negative, InvalidParameter};
use crate::model::{Cell, Grains, LawParams, Packing};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// The escape velocity `V* = sqrt(2 F0 D0 / m)` (for the adhesive scene of the law).
pub fn escape_velocity(law: &LawParams) -> f64 {
    (2.0 * law.adhesion_force.max(1.0) * law.adhesion_range).sqrt()
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GasError {
    #[error("could not place disk {disk} of {n} without overlap at solid fraction {solid_fraction} after {attempts} attempts")]
    Crowded {
        disk: usize,
        n: usize,
        solid_fraction: f64,
        attempts: usize,
    },
}

/// Create the gas. `min_gap` is the smallest gap allowed between disks.
pub fn granular_gas<R: Rng>(
    n: usize,
    solid_fraction: f64,
    mean_quadratic_velocity: f64,
    min_gap: f64,
    rng: &mut R,
) -> Result<Packing, GasError> {
    let grains = Grains::sample(n, rng);
    let edge = (grains.total_area() / solid_fraction).sqrt();
    let cell = Cell::square(edge);
    let position = place_without_overlap(&cell, &grains.radius, min_gap, solid_fraction, rng)?;
    let mut packing = Packing::at_rest(cell, grains, position);
    let g = &packing.grains;
    for i in 0..n {
        let sigma = mean_quadratic_velocity * (0.5 / g.mass[i]).sqrt();
        let normal = Normal::new(0.0, sigma).expect("finite, non-negative standard deviation");
        packing.velocity[i] = [normal.sample(rng), normal.sample(rng)];
    }
    let total_mass = g.total_mass();
    let p = packing.momentum();
    for v in &mut packing.velocity {
        v[0] -= p[0] / total_mass;
        v[1] -= p[1] / total_mass;
    }
    Ok(packing.spatially_ordered())
}

/// Random sequential addition on a grid of bins (disks in the given order).
fn place_without_overlap<R: Rng>(
    cell: &Cell,
    radius: &[f64],
    min_gap: f64,
    solid_fraction: f64,
    rng: &mut R,
) -> Result<Vec<[f64; 2]>, GasError> {
    const ATTEMPTS: usize = 100_000;
    let n = radius.len();
    let radius_max = radius.iter().cloned().fold(0.0, f64::max);
    let width = 2.0 * radius_max + min_gap;
    let bins = [
        ((cell.lengths[0] / width).floor() as usize).max(1),
        ((cell.lengths[1] / width).floor() as usize).max(1),
    ];
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); bins[0] * bins[1]];
    let bin_of = |s: [f64; 2]| {
        [
            ((s[0] * bins[0] as f64) as usize).min(bins[0] - 1),
            ((s[1] * bins[1] as f64) as usize).min(bins[1] - 1),
        ]
    };
    let mut position: Vec<[f64; 2]> = Vec::with_capacity(n);
    for i in 0..n {
        let mut placed = false;
        for _ in 0..ATTEMPTS {
            let s = [rng.random::<f64>(), rng.random::<f64>()];
            let [bx, by] = bin_of(s);
            let mut free = true;
            'search: for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let x = (bx as isize + dx).rem_euclid(bins[0] as isize) as usize;
                    let y = (by as isize + dy).rem_euclid(bins[1] as isize) as usize;
                    for &j in &grid[y * bins[0] + x] {
                        let l = cell.branch(s, position[j]);
                        let reach = radius[i] + radius[j] + min_gap;
                        if l[0] * l[0] + l[1] * l[1] < reach * reach {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
            if free {
                grid[by * bins[0] + bx].push(i);
                position.push(s);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(GasError::Crowded {
                disk: i,
                n,
                solid_fraction,
                attempts: ATTEMPTS,
            });
        }
    }
    Ok(position)
}

/// The initial gas (docs/MODEL.md section 7.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GasConfig {
    /// Solid fraction `Phi_I` of the gas.
    pub solid_fraction: f64,
    /// `V0 / V*`, the mean quadratic velocity of a disk of diameter `a` over `V* = sqrt(2 F0 D0 / m)`.
    pub v0_over_vstar: f64,
}

impl Default for GasConfig {
    fn default() -> Self {
        GasConfig {
            solid_fraction: 0.36,
            v0_over_vstar: 1.0,
        }
    }
}

impl GasConfig {
    /// Check every value (keys relative to `[gas]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        check(
            "solid_fraction",
            self.solid_fraction,
            "a number in (0, 0.5]",
            |x| x > 0.0 && x <= 0.5,
        )?;
        non_negative("v0_over_vstar", self.v0_over_vstar)
    }
}
