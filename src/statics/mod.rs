//! The static route to equilibrium: energy minimisation on the same interaction law (issue 3).
//!
//! So far: [`assemble`], the residual and the exact sparse tangent stiffness of a load increment,
//! [`fire`], FIRE 2.0 relaxation as an equilibrator, [`newton`], damped Newton on one increment (a first
//! version: converges on smooth scenes, stalls on plastic steps), and [`stability`], the dense stability
//! check.

pub mod assemble;
pub mod equilibrator;
pub mod fire;
pub mod newton;
pub mod stability;
