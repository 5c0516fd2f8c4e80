//! The commands of the `cohpack` command line, one per file, on top of every other layer: each reads
//! its inputs, drives the library and writes its outputs.

pub mod analyze;
pub mod bench_scaling;
pub mod crossval;
pub mod merge;
pub mod peers;
pub mod run;
pub mod stress_test;
pub mod summary;
pub mod tension;
pub mod tradeoff;
