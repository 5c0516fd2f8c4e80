//! The static route to equilibrium: energy minimisation on the same interaction law (issue 3).
//!
//! So far: [`assemble`], the residual and the exact sparse tangent stiffness of a load increment,
//! [`fire`], FIRE 2.0 relaxation as an equilibrator, [`newton`], damped Newton on one increment (a first
//! version: converges on smooth scenes, stalls on plastic steps), [`stability`], the dense stability
//! check, and [`limit`], the limit load of the frozen contact network (a linear program, clarabel) with
//! the Rumpf estimate of the tensile strength.

pub mod assemble;
pub mod fire;
pub mod limit;
pub mod newton;
pub mod stability;
