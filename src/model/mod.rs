//! What a packing is: cell, grains, the interaction law, the state, neighbour search, the force loop and
//! the stress (docs/MODEL.md sections 1 to 5).

pub mod cell;
pub mod clusters;
pub mod cpu;
pub mod forces;
pub mod grains;
pub mod law;
pub mod neighbors;
pub mod packing;
pub mod params;
pub mod stress;
pub mod threads;

pub use cell::Cell;
pub use grains::Grains;
pub use law::LawParams;
pub use packing::{Contact, Packing};
pub use stress::{Load, Residuals};
