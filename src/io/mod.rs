//! Input and output: configs, snapshots (restartable JSON, extended XYZ), CSV tables, plots, reports.

pub mod config;
pub mod figures;
pub mod plot;
pub mod report;
pub mod snapshot;
pub mod table;
