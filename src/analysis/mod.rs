//! Analyses that read states (MODEL.md section 8): the structure and forces of a packing
//! ([`structure`]: solid fraction, coordination with and without rattlers, force statistics, the
//! mean-normal-force identity of MODEL.md section 5), the scattering intensity with its fractal dimension
//! and blob size ([`scattering`]), and the fits of the consolidation curve by Eqs. 1-3 ([`fit`]).
//!
//! Analyses never change a packing; they return plain serialisable results.

pub mod fit;
pub mod scattering;
pub mod structure;
