//! Analyses that read states (docs/MODEL.md section 8): the structure and forces of a packing
//! ([`structure`]: solid fraction, coordination with and without rattlers, force statistics, the
//! mean-normal-force identity of docs/MODEL.md section 5), the scattering intensity with its fractal
//! dimension and blob size ([`scattering`]), the fits of the consolidation curve by Eqs. 1-3 ([`fit`])
//! and the average of an ensemble's curves at equal pressure ([`ensemble`]), and the mass-radius
//! dimension of the clusters of an aggregating gas ([`aggregates`]). The `analyze` command
//! (`crate::commands::analyze`) runs them over a run directory.
//!
//! Analyses never change a packing; they return plain serialisable results.

pub mod aggregates;
pub mod ensemble;
pub mod fit;
pub mod scattering;
pub mod structure;
