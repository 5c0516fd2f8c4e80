//! The static route to equilibrium: energy minimisation on the same interaction law.
//!
//! - [`assemble`]: the residual and the exact sparse tangent stiffness of a load increment (incremental
//!   friction);
//! - [`newton`]: damped Newton (Levenberg-Marquardt) on one increment;
//! - [`linear`]: the linear solve of a Newton step (L D L^T of the symmetric part, GMRES, LU fallback);
//! - [`moduli`]: the elastic moduli of the cell, condensed from the tangent, and a strain probe;
//! - [`fire`]: FIRE 2.0 relaxation as an equilibrator;
//! - [`equilibrator`]: the static equilibrator, Newton with a relaxation where Newton stalls, every state
//!   checked for stability (`--solver static`);
//! - [`stability`]: the spectrum of the symmetric tangent, dense (small N) and sparse (any N).
//! - [`limit`]: the limit load of the frozen contact network (a linear program, clarabel) and the Rumpf
//!   estimate of the tensile strength.

pub mod assemble;
pub mod equilibrator;
pub mod fire;
pub mod limit;
pub mod linear;
pub mod moduli;
pub mod newton;
pub mod stability;
