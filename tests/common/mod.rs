//! What the integration tests share: hand-made packings and small run configurations.
#![allow(dead_code)] // each test file uses a part of it

use cohpack::commands::run::RunOptions;
use cohpack::dynamics::DynamicsParams;
use cohpack::equilibrium::Silent;
use cohpack::io::config::Config;
use cohpack::model::{LawParams, Packing};
use cohpack::protocol::aggregation::{aggregate_chunk, ClusterCheck};
use cohpack::protocol::gas;

/// A gas of `n` disks (solid fraction 0.36, speed 0.05, RNG stream `seed`) after `time` T0 of ballistic
/// aggregation: contacts with tangential and rolling history, attractive pairs.
pub fn aggregating_gas(law: &LawParams, n: usize, seed: u128, time: f64) -> Packing {
    let mut rng = rand_pcg::Pcg64::new(seed, 0);
    let mut p = gas::granular_gas(n, 0.36, 0.05, law.range(), &mut rng).unwrap();
    aggregate_chunk(
        law,
        &DynamicsParams::default(),
        &mut p,
        time,
        ClusterCheck::one_cluster(1.0),
        0.0,
        None,
        &mut Silent,
    )
    .unwrap();
    p
}

/// Disks of radius `radius` on a triangular lattice of `nx` by `ny` sites with the given spacing (`ny`
/// even for a periodic lattice).
pub fn triangular_crystal_of(nx: usize, ny: usize, spacing: f64, radius: f64) -> Packing {
    Packing::triangular_crystal(nx, ny, spacing, radius)
}

/// Equal disks (d = a) on a triangular lattice of `nx` by `ny` sites with the given spacing.
pub fn triangular_crystal(nx: usize, ny: usize, spacing: f64) -> Packing {
    triangular_crystal_of(nx, ny, spacing, 0.5)
}

/// A whole protocol small enough for a test: `n` disks, seed 4, the ramp 0.01 -> 0.0422 (6 states), the
/// cell at the paper's cap `0.05 / T0` with the drag from the start, then the `extra` overrides.
pub fn small_config(n: usize, extra: &[&str]) -> Config {
    let mut overrides: Vec<String> = vec![
        format!("sample.n={n}"),
        "sample.seed=4".into(),
        "protocol.final_pressure=0.0422".into(),
        "equilibrium.max_time=2000".into(),
        // The protocol's mechanics, not the barostat's physics: the cell at the paper's cap and the drag
        // from the start keep each state to seconds (the defaults keep the drag off until the cell has
        // settled).
        "dynamics.max_strain_rate=0.05".into(),
        "dynamics.drag_delay=0".into(),
    ];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    Config::from_toml("", "small", &overrides).unwrap()
}

pub const QUIET: RunOptions = RunOptions {
    resume: false,
    progress: false,
    aggregate_only: false,
};
