//! `cohpack`: 2D assemblies of cohesive disks in a periodic cell under controlled stress.
//!
//! See `README.md` for the user's view and `docs/ARCHITECTURE.md` for the design.

pub mod analysis;
pub mod benchreport;
pub mod crossval;
pub mod dynamics;
pub mod ensemble;
pub mod io;
pub mod model;
pub mod peers;
pub mod protocol;
pub mod run;
pub mod statics;
pub mod strength;
pub mod stress;
pub mod tradeoff;
