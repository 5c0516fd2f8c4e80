//! `cohpack`: 2D assemblies of cohesive disks in a periodic cell under controlled stress.
//!
//! Layers, each using only those below it (`docs/ARCHITECTURE.md`; `tests/layers.rs` checks it):
//! [`model`] at the bottom; [`equilibrium`] (the solvers' contract) and [`analysis`] on it; [`dynamics`],
//! then [`statics`]; [`protocol`]; [`io`] (formats); [`commands`] on top. See `README.md` for the
//! user's view.

pub mod analysis;
pub mod commands;
pub mod dynamics;
pub mod equilibrium;
pub mod io;
pub mod model;
pub mod protocol;
pub mod statics;
