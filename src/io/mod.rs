//! Input and output: configs, snapshots (restartable JSON, extended XYZ), CSV tables.

pub mod config;
pub mod snapshot;
pub mod table;
