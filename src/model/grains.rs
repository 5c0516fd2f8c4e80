//! Grains: disk radii, masses and moments of inertia (docs/MODEL.md section 2).
//!
//! Diameters are uniform in `[a/2, a]`; a disk of diameter `d` has mass `m (d/a)^2` and moment of inertia
//! `m_i d^2 / 8` (a disk, not a sphere). Units: `a = m = 1`.

use rand::{Rng, RngExt};

/// Per-disk constant properties, stored as parallel arrays for the force loop.
#[derive(Clone, Debug, PartialEq)]
pub struct Grains {
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inertia: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
}

impl Grains {
    /// Disks from their radii.
    pub fn from_radii(radius: Vec<f64>) -> Self {
        let mass: Vec<f64> = radius.iter().map(|r| 4.0 * r * r).collect();
        let inertia: Vec<f64> = radius
            .iter()
            .zip(&mass)
            .map(|(r, m)| 0.5 * m * r * r)
            .collect();
        Grains {
            inv_mass: mass.iter().map(|m| 1.0 / m).collect(),
            inv_inertia: inertia.iter().map(|i| 1.0 / i).collect(),
            radius,
            mass,
            inertia,
        }
    }

    /// `n` disks with diameters drawn uniformly in `[1/2, 1]`, sorted largest first (the gas is easier
    /// to place that way; the order carries no physics).
    pub fn sample<R: Rng>(n: usize, rng: &mut R) -> Self {
        let mut radius: Vec<f64> = (0..n).map(|_| 0.5 * rng.random_range(0.5..=1.0)).collect();
        radius.sort_by(|a, b| b.total_cmp(a));
        Self::from_radii(radius)
    }

    pub fn len(&self) -> usize {
        self.radius.len()
    }

    pub fn is_empty(&self) -> bool {
        self.radius.is_empty()
    }

    /// Total area of the disks, `sum pi R^2`.
    pub fn total_area(&self) -> f64 {
        self.radius
            .iter()
            .map(|r| std::f64::consts::PI * r * r)
            .sum()
    }

    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Mean disk mass (the unit of `dynamics.cell_mass`); 0 for no disks.
    pub fn mean_mass(&self) -> f64 {
        self.total_mass() / self.len().max(1) as f64
    }

    pub fn max_radius(&self) -> f64 {
        self.radius.iter().cloned().fold(0.0, f64::max)
    }

    pub fn min_radius(&self) -> f64 {
        self.radius.iter().cloned().fold(f64::INFINITY, f64::min)
    }
}
