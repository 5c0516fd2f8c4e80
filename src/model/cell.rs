//! The periodic rectangular cell (docs/MODEL.md section 3).
//!
//! Positions are kept in reduced coordinates `s` with `r = diag(L1, L2) s`; the cell's edge lengths change
//! independently under the barostat. The branch vector of a pair is its minimum image. A general 2x2 cell
//! matrix (for shear) would replace `lengths` by a matrix and `to_real` by a matrix product.

use serde::{Deserialize, Serialize};

/// A rectangular periodic cell with edge lengths `L1`, `L2` (units of `a`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub lengths: [f64; 2],
}

impl Cell {
    pub fn square(edge: f64) -> Self {
        Cell {
            lengths: [edge, edge],
        }
    }

    /// Area `A = L1 L2`.
    pub fn area(&self) -> f64 {
        self.lengths[0] * self.lengths[1]
    }

    /// Linear strain `max_k |ln(L_k / L_k^ref)|` of this cell from one of edge lengths `reference`.
    pub fn linear_strain(&self, reference: [f64; 2]) -> f64 {
        (0..2)
            .map(|k| (self.lengths[k] / reference[k]).ln().abs())
            .fold(0.0, f64::max)
    }

    /// Real coordinates of a reduced vector.
    #[inline(always)]
    pub fn to_real(&self, s: [f64; 2]) -> [f64; 2] {
        [self.lengths[0] * s[0], self.lengths[1] * s[1]]
    }

    /// Minimum-image branch vector `l = r_j - r_i + shift` from reduced positions.
    #[inline]
    pub fn branch(&self, si: [f64; 2], sj: [f64; 2]) -> [f64; 2] {
        let mut ds = [sj[0] - si[0], sj[1] - si[1]];
        for c in &mut ds {
            *c -= c.round();
        }
        self.to_real(ds)
    }
}

/// Wrap a reduced coordinate into `[0, 1)`.
#[inline]
pub fn wrap_unit(x: f64) -> f64 {
    let w = x - x.floor();
    // x.floor() can round a tiny negative x to w == 1.0 exactly.
    if w >= 1.0 {
        0.0
    } else {
        w
    }
}
