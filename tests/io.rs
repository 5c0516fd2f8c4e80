//! Bad input exits with a message naming the key or file; snapshots round-trip exactly.

use cohpack::io::config::Config;
use cohpack::io::snapshot;
use cohpack::model::LawParams;
use cohpack::protocol::gas;
use std::process::Command;

fn config_error(text: &str, overrides: &[&str]) -> String {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Config::from_toml(text, "test.toml", &overrides)
        .expect_err("must be rejected")
        .to_string()
}

#[test]
fn the_shipped_configs_are_valid() {
    for name in ["quick", "fig3-rr", "fig3-norr", "fig3-rr05"] {
        let path = format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let c = Config::from_file(std::path::Path::new(&path), &[]).unwrap();
        assert!(c.sample.n >= 100, "{name}");
    }
    let quick = Config::quick(&[]).unwrap();
    assert!(
        quick.law.mu_r > 0.0,
        "the quick scenario has rolling resistance"
    );
}

#[test]
fn malformed_toml_names_the_file_and_the_line() {
    let e = config_error("[law]\nmu = 0.5\nk_n = \n", &[]);
    assert!(e.contains("test.toml") && e.contains("line 3"), "{e}");
}

#[test]
fn an_unknown_key_is_named() {
    let e = config_error("[law]\nmu_rr = 0.5\n", &[]);
    assert!(e.contains("mu_rr"), "{e}");
    let e = config_error("[lw]\nmu = 0.5\n", &[]);
    assert!(e.contains("lw"), "{e}");
}

#[test]
fn out_of_range_and_non_finite_values_are_named() {
    let e = config_error("[law]\nmu = -1\n", &[]);
    assert!(e.contains("law.mu") && e.contains(">= 0"), "{e}");
    let e = config_error("[law]\nk_n = nan\n", &[]);
    assert!(e.contains("law.k_n") && e.contains("NaN"), "{e}");
    let e = config_error("[dynamics]\ntime_step_factor = inf\n", &[]);
    assert!(e.contains("dynamics.time_step_factor"), "{e}");
    let e = config_error("[sample]\nn = 1\n", &[]);
    assert!(e.contains("sample.n"), "{e}");
    let e = config_error("[sample]\nn = -5\n", &[]);
    assert!(e.contains("sample") || e.contains("n"), "{e}");
    let e = config_error("[gas]\nsolid_fraction = 0.9\n", &[]);
    assert!(e.contains("gas.solid_fraction"), "{e}");
}

#[test]
fn overrides_are_checked_like_the_file() {
    let c = Config::from_toml("", "test.toml", &["law.mu_r=0".to_string()]).unwrap();
    assert_eq!(c.law.mu_r, 0.0);
    let c = Config::from_toml("", "test.toml", &["sample.n=64".to_string()]).unwrap();
    assert_eq!(c.sample.n, 64);
    let e = config_error("", &["law.mu=-2"]);
    assert!(e.contains("law.mu"), "{e}");
    let e = config_error("", &["law.nonsense=2"]);
    assert!(e.contains("nonsense"), "{e}");
    let e = config_error("", &["mu=2"]);
    assert!(e.contains("--set"), "{e}");
}

fn small_packing() -> cohpack::model::Packing {
    let law = LawParams::paper(0.005);
    let mut rng = rand_pcg::Pcg64::new(9, 0);
    let mut p = gas::granular_gas(50, 0.36, 0.05, law.range(), &mut rng).unwrap();
    p.contacts.push(cohpack::model::Contact {
        i: 2,
        j: 7,
        history: cohpack::model::law::ContactHistory {
            tangential_force: 0.1 + 1e-17,
            rolling_moment: -1.0 / 3.0,
        },
    });
    p.rotation[3] = std::f64::consts::PI / 7.0;
    p
}

#[test]
fn a_snapshot_round_trips_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.json");
    let p = small_packing();
    snapshot::save(&path, &p).unwrap();
    let q = snapshot::load(&path).unwrap();
    assert_eq!(p, q);
    let xyz = snapshot::extended_xyz(&p, &[("p_star", "0.01".into())]);
    assert!(xyz.starts_with("50\nLattice="));
    assert!(xyz.contains("Radius:R:1") && xyz.contains("pbc=\"T T F\""));
    assert_eq!(xyz.lines().count(), 52);
}

#[test]
fn bad_snapshots_are_reported_with_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_packing();
    let path = dir.path().join("s.json");
    snapshot::save(&path, &p).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    // Truncated.
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    let e = snapshot::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("s.json") && e.contains("not a cohpack snapshot"),
        "{e}"
    );
    // Inconsistent lengths.
    let mut data = snapshot::SnapshotData::from_packing(&p);
    data.rotation.pop();
    std::fs::write(&path, serde_json::to_vec(&data).unwrap()).unwrap();
    let e = snapshot::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("rotation") && e.contains("49 entries for 50 disks"),
        "{e}"
    );
    // A contact out of range.
    let mut data = snapshot::SnapshotData::from_packing(&p);
    data.contacts.push((3, 99, 0.0, 0.0));
    std::fs::write(&path, serde_json::to_vec(&data).unwrap()).unwrap();
    let e = snapshot::load(&path).unwrap_err().to_string();
    assert!(e.contains("contact") && e.contains("99"), "{e}");
    // Missing file.
    let e = snapshot::load(&dir.path().join("none.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.json"), "{e}");
}

#[test]
fn the_binary_exits_non_zero_naming_the_key_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "[law]\nzeta = -0.5\n").unwrap();
    let out = dir.path().join("run");
    let status = Command::new(env!("CARGO_BIN_EXE_cohpack"))
        .args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!status.status.success());
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert!(stderr.contains("law.zeta"), "{stderr}");
    assert!(!out.exists(), "nothing is written for a bad config");
    // An unreadable config file is named.
    let status = Command::new(env!("CARGO_BIN_EXE_cohpack"))
        .args(["run", "/nonexistent/c.toml", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!status.status.success());
    assert!(String::from_utf8_lossy(&status.stderr).contains("/nonexistent/c.toml"));
}

#[test]
fn a_summary_sets_runs_beside_the_reference_and_draws_the_curves() {
    use cohpack::io::report::{summarize, Reference, ReferencePhi};
    use cohpack::run::{RunRecord, StateRow};
    let row = |index: usize, p: f64, phi: f64| StateRow {
        index,
        stage: if index == 0 {
            "assembly"
        } else {
            "consolidation"
        }
        .into(),
        p_star: p,
        pressure: p,
        solid_fraction: phi,
        z: 3.0,
        contacts: 10,
        max_force_residual: 1e-5,
        max_moment_residual: 1e-6,
        max_stress_residual: 1e-7,
        force_scale: 1.0,
        equilibrium: index != 2,
        steps: 100,
        sim_time: 1.0,
        wall_s: 2.0,
        cell_aspect: 1.0,
        stability: None,
        counts: Default::default(),
    };
    let mut config = Config::default();
    config.law.mu_r = 0.25;
    let record = RunRecord {
        config,
        rows: vec![row(0, 0.01, 0.5), row(1, 0.02, 0.55), row(2, 0.04, 0.6)],
        aggregation_wall_s: 5.0,
    };
    let reference = Reference {
        source: "a test".into(),
        assembly_solid_fraction: vec![ReferencePhi {
            mu_r: 0.25,
            phi: 0.49,
            error: 0.01,
        }],
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let md = summarize(
        &[("run-a".to_string(), record)],
        Some(&reference),
        &dir.path().join("report.md"),
        &dir.path().join("curves"),
    )
    .unwrap();
    assert!(
        md.contains("| run-a | 400 | 0.25 | 0.5000 | 0.490 ± 0.010 | +0.0100 (+1.0 σ)"),
        "{md}"
    );
    assert!(md.contains("2 / 3"), "{md}");
    assert!(md.contains("law.mu_r = 0.25"), "{md}");
    assert!(md.contains("(not in eq.)"), "{md}");
    for ext in ["svg", "png"] {
        let size = std::fs::metadata(dir.path().join(format!("curves.{ext}")))
            .unwrap()
            .len();
        assert!(size > 10_000, "curves.{ext} is {size} bytes");
    }
    let svg = std::fs::read_to_string(dir.path().join("curves.svg")).unwrap();
    assert!(svg.contains("1 / Phi"), "axis label drawn");
}
