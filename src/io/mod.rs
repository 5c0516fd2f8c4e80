//! Input and output formats: configs, run directories, snapshots (restartable JSON, extended XYZ), CSV
//! tables, plots and figures.

pub mod config;
pub mod figures;
pub mod plot;
pub mod rundir;
pub mod snapshot;
pub mod table;
