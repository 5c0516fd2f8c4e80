//! Analyses that read states (MODEL.md section 8): the structure and forces of a packing
//! ([`structure`]: solid fraction, coordination with and without rattlers, force statistics, the
//! mean-normal-force identity of MODEL.md section 5), the scattering intensity with its fractal dimension
//! and blob size ([`scattering`]), the fits of the consolidation curve by Eqs. 1-3 ([`fit`]), and the analysis of a whole run or
//! ensemble with its tables, figures and validation report ([`report`], `cohpack analyze`).
//!
//! Analyses never change a packing; they return plain serialisable results.

pub mod fit;
pub mod report;
pub mod scattering;
pub mod structure;
