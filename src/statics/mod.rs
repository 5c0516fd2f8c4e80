//! The static route to equilibrium: energy minimisation on the same interaction law (issue 3).
//!
//! So far: [`assemble`], the residual and the exact sparse tangent stiffness of a load increment.

pub mod assemble;
