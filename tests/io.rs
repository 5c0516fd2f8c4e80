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
fn the_unset_optional_keys_are_listed() {
    let config = Config::from_toml("", "test.toml", &[]).unwrap();
    let keys: Vec<&str> = config.unset_keys().iter().map(|(k, _)| *k).collect();
    assert_eq!(
        keys,
        [
            "aggregation.time_step_factor",
            "statics.relaxation_drag",
            "protocol.unload_to"
        ]
    );
    let set = Config::from_toml("", "test.toml", &["statics.relaxation_drag=0.1".into()]).unwrap();
    assert_eq!(set.unset_keys().len(), 2);
    assert_eq!(set.statics.relaxation_drag, Some(0.1));
}

#[test]
fn a_negative_count_is_refused_in_words() {
    let e = config_error("", &["sample.n=-5"]);
    assert!(
        e.contains("sample.n") && e.contains("a whole number >= 0"),
        "{e}"
    );
    assert!(!e.contains("usize"), "{e}");
}

#[test]
fn the_shipped_configs_are_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut shipped = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let c =
                Config::from_file(&path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(c.sample.n >= 100, "{}", path.display());
            shipped += 1;
        }
    }
    assert!(
        shipped >= 6,
        "only {shipped} configs found in {}",
        dir.display()
    );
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
    let e = config_error("[aggregation]\ntime_step_factor = 0\n", &[]);
    assert!(
        e.contains("aggregation.time_step_factor") && e.contains("> 0"),
        "{e}"
    );
    let e = config_error("[aggregation]\nlargest_cluster_fraction = 1.5\n", &[]);
    assert!(
        e.contains("aggregation.largest_cluster_fraction") && e.contains("(0, 1]"),
        "{e}"
    );
    let e = config_error("[sample]\nn = 1\n", &[]);
    assert!(e.contains("sample.n"), "{e}");
    let e = config_error("[sample]\nn = -5\n", &[]);
    assert!(e.contains("sample") || e.contains("n"), "{e}");
    let e = config_error("[gas]\nsolid_fraction = 0.9\n", &[]);
    assert!(e.contains("gas.solid_fraction"), "{e}");
    let e = config_error("[statics]\nrelaxation_cell_mass_below = -1\n", &[]);
    assert!(
        e.contains("statics.relaxation_cell_mass_below") && e.contains(">= 0"),
        "{e}"
    );
    let e = config_error("[statics]\nrelaxation_masses = \"heavy\"\n", &[]);
    assert!(
        e.contains("statics.relaxation_masses") && e.contains("uniform"),
        "{e}"
    );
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
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert!(stderr.contains("/nonexistent/c.toml"), "{stderr}");
    // Its cause is said once, not repeated as a chained cause.
    assert!(!stderr.contains("Caused by"), "{stderr}");
    // A directory that is not a run is said to be one.
    let status = Command::new(env!("CARGO_BIN_EXE_cohpack"))
        .args(["analyze", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!status.status.success());
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert!(stderr.contains("not a run directory"), "{stderr}");
}

#[test]
fn a_summary_sets_runs_beside_the_reference_and_draws_the_curves() {
    use cohpack::commands::summary::{summarize, Reference, ReferencePhi};
    use cohpack::io::rundir::{RunRecord, StateRow};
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
        max_strain_rate: 0.0,
        mean_strain_rate: 0.0,
        sliding_fraction: 0.0,
        rolling_fraction: None,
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

#[test]
fn a_disk_larger_than_half_the_cell_is_refused_with_the_disk_named() {
    let mut data = snapshot::SnapshotData::from_packing(&small_packing());
    data.cell_lengths = [3.0, 30.0];
    data.radius[4] = 0.8;
    let e = data.into_packing("big.json").unwrap_err().to_string();
    assert!(
        e.contains("big.json") && e.contains("disk 4") && e.contains("half the cell"),
        "{e}"
    );
}

/// The restart format carries everything the next step depends on: continuing from a snapshot written
/// and read back gives the same bits as continuing from the packing in memory, for the dynamics and for
/// the static solver; the extended XYZ frame holds the exact real positions and radii.
#[test]
fn a_snapshot_read_back_continues_with_the_same_bits_as_the_packing_in_memory() {
    use cohpack::dynamics::{DynamicEquilibrator, DynamicsParams};
    use cohpack::equilibrium::{Equilibrator, Silent};
    use cohpack::model::Load;
    use cohpack::statics::assemble::StaticProblem;
    use cohpack::statics::newton::{relative_residual, solve_increment, NewtonParams};
    let law = LawParams::paper(0.005);
    let mut rng = rand_pcg::Pcg64::new(5, 0);
    let mut p = gas::granular_gas(40, 0.36, 0.05, law.range(), &mut rng).unwrap();
    let dynamics = |max_time| DynamicEquilibrator {
        law,
        params: DynamicsParams::default(),
        tolerance: 1e-4,
        check_interval: 200,
        max_time,
    };
    let load = Load::Isotropic { pressure: 0.01 };
    dynamics(30.0)
        .equilibrate(&mut p, load, &mut Silent)
        .unwrap();
    assert!(p.contacts.len() > 5, "{} contacts", p.contacts.len());
    assert!(p.contacts.iter().any(|c| c.history.tangential_force != 0.0));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mid.json");
    snapshot::save(&path, &p).unwrap();
    let read_back = snapshot::load(&path).unwrap();
    let bits = |p: &cohpack::model::Packing| {
        serde_json::to_string(&snapshot::SnapshotData::from_packing(p)).unwrap()
    };
    assert_eq!(bits(&p), bits(&read_back));
    // The next state, from memory and from the file.
    let next = Load::Isotropic { pressure: 0.0133 };
    let (mut a, mut b) = (p.clone(), read_back.clone());
    let ra = dynamics(10.0)
        .equilibrate(&mut a, next, &mut Silent)
        .unwrap();
    let rb = dynamics(10.0)
        .equilibrate(&mut b, next, &mut Silent)
        .unwrap();
    assert!(ra.steps > 0);
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(ra.pressure.to_bits(), rb.pressure.to_bits());
    // The static residual and one Newton increment.
    let (sa, sb) = (
        StaticProblem::new(law, next, &p, 0.05),
        StaticProblem::new(law, next, &read_back, 0.05),
    );
    let zero = vec![0.0; sa.dofs()];
    assert_eq!(
        relative_residual(&sa, &zero).to_bits(),
        relative_residual(&sb, &zero).to_bits()
    );
    let params = NewtonParams {
        max_iterations: 5,
        ..Default::default()
    };
    let ((qa, na), (qb, nb)) = (
        solve_increment(&sa, 1e-10, &params),
        solve_increment(&sb, 1e-10, &params),
    );
    assert!(na.iterations > 0);
    assert_eq!(na, nb);
    assert!(qa.iter().zip(&qb).all(|(x, y)| x.to_bits() == y.to_bits()));
    // The XYZ frame: real positions (wrapped) and radii, exactly.
    let xyz = snapshot::extended_xyz(&p, &[]);
    for (i, line) in xyz.lines().skip(2).enumerate() {
        let v: Vec<f64> = line
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect();
        let s = p.position[i];
        let r = p.cell.to_real([
            cohpack::model::cell::wrap_unit(s[0]),
            cohpack::model::cell::wrap_unit(s[1]),
        ]);
        assert_eq!(
            [v[0].to_bits(), v[1].to_bits()],
            [r[0].to_bits(), r[1].to_bits()]
        );
        assert_eq!(v[3].to_bits(), p.grains.radius[i].to_bits());
    }
}

/// A checkpoint cut short, or one that does not belong to the run's config, stops a resume with the
/// file named; nothing is overwritten.
#[test]
fn a_corrupted_or_foreign_checkpoint_stops_a_resume_with_the_file_named() {
    use cohpack::commands::run::{run_sample, RunOptions};
    let dir = tempfile::tempdir().unwrap();
    let config = Config::from_toml(
        "",
        "small",
        &[
            "sample.n=16".into(),
            "sample.seed=4".into(),
            "protocol.final_pressure=0.01".into(),
        ],
    )
    .unwrap();
    let quiet = RunOptions {
        resume: false,
        progress: false,
        aggregate_only: false,
    };
    run_sample(&config, 0, dir.path(), &quiet).unwrap();
    let resume = RunOptions {
        resume: true,
        progress: false,
        aggregate_only: false,
    };
    let checkpoint = dir.path().join("checkpoint.json");
    let good = std::fs::read(&checkpoint).unwrap();
    // Truncated.
    std::fs::write(&checkpoint, &good[..good.len() / 3]).unwrap();
    let e = run_sample(&config, 0, dir.path(), &resume)
        .unwrap_err()
        .to_string();
    assert!(e.contains("checkpoint.json") && e.contains("EOF"), "{e}");
    // A consistent packing of another size: the config and the checkpoint disagree.
    let mut value: serde_json::Value = serde_json::from_slice(&good).unwrap();
    let packing = &mut value["packing"];
    for key in [
        "radius",
        "position",
        "rotation",
        "velocity",
        "angular_velocity",
    ] {
        packing[key].as_array_mut().unwrap().pop();
    }
    packing["contacts"] = serde_json::json!([]);
    std::fs::write(&checkpoint, serde_json::to_vec(&value).unwrap()).unwrap();
    let e = run_sample(&config, 0, dir.path(), &resume)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("checkpoint.json") && e.contains("15 disks") && e.contains("sample.n = 16"),
        "{e}"
    );
    // A state file cut short is named when it is read.
    let state = dir.path().join("states/state-000.json");
    let text = std::fs::read(&state).unwrap();
    std::fs::write(&state, &text[..text.len() - 10]).unwrap();
    let e = cohpack::io::rundir::load_state(dir.path(), 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("state-000.json"), "{e}");
}

/// A Brownian aggregation needs its bath's temperature and friction, and a ballistic one takes no bath key:
/// both refused with the key named.
#[test]
fn the_bath_keys_are_required_by_a_brownian_aggregation_and_refused_by_a_ballistic_one() {
    let e = config_error(
        "",
        &["aggregation.kind=brownian", "aggregation.friction=10"],
    );
    assert!(
        e.contains("aggregation.bath_temperature") && e.contains("brownian"),
        "{e}"
    );
    let e = config_error(
        "",
        &[
            "aggregation.kind=brownian",
            "aggregation.bath_temperature=0.1",
        ],
    );
    assert!(e.contains("aggregation.friction"), "{e}");
    let e = config_error("", &["aggregation.friction=10"]);
    assert!(
        e.contains("aggregation.friction") && e.contains("brownian"),
        "{e}"
    );
    let e = config_error("", &["aggregation.bath_noise=uniform"]);
    assert!(
        e.contains("aggregation.bath_noise") && e.contains("brownian"),
        "{e}"
    );
    let e = config_error(
        "",
        &[
            "aggregation.kind=brownian",
            "aggregation.bath_temperature=0.1",
            "aggregation.friction=10",
            "aggregation.bath_noise=flat",
        ],
    );
    assert!(e.contains("bath_noise"), "{e}");
    for noise in ["gaussian", "uniform"] {
        let ok = Config::from_toml(
            "",
            "test.toml",
            &[
                "aggregation.kind=brownian".into(),
                "aggregation.bath_temperature=0.1".into(),
                "aggregation.friction=10".into(),
                format!("aggregation.bath_noise={noise}"),
            ],
        );
        assert!(ok.is_ok(), "{:?}", ok.err());
    }
}

/// A CSV row with more cells than the header (a label with a comma in it, unquoted) is refused with
/// its line named, by the reader and by `plot`, instead of its cells landing in the wrong columns; the
/// program's own tables quote such a cell and read it back whole.
#[test]
fn a_ragged_csv_row_is_refused_and_a_comma_in_a_cell_is_quoted() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("table.csv");
    std::fs::write(
        &csv,
        "setting,time,clusters\n\nrr,50,1061\nrr, N = 10976,100,424\n",
    )
    .unwrap();
    let e = cohpack::io::table::read_csv(&csv).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
    assert!(
        e.to_string()
            .contains("line 4 has 4 cells where the header has 3"),
        "{e}"
    );
    let out = dir.path().join("figure");
    let e = cohpack::io::plot::plot_table(&csv, "time", "clusters", Some("setting"), "", &out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("table.csv") && e.contains("line 4"), "{e}");
    assert!(!out.with_extension("svg").exists());
    // Written by the program, a cell with a comma (or a quote) is quoted and reads back whole; the
    // other cells are written as they are.
    let rows = vec![
        vec!["rr".to_string(), "50".to_string(), "1061".to_string()],
        vec![
            "ballistic, mu_R/a = 0.005".to_string(),
            "100".to_string(),
            "a \"b\"".to_string(),
        ],
    ];
    cohpack::io::table::write_csv(&csv, &["setting", "time", "clusters"], &rows).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        text,
        "setting,time,clusters\nrr,50,1061\n\"ballistic, mu_R/a = 0.005\",100,\"a \"\"b\"\"\"\n"
    );
    let (header, read) = cohpack::io::table::read_csv(&csv).unwrap();
    assert_eq!(
        (header, read),
        (
            vec!["setting".into(), "time".into(), "clusters".into()],
            rows
        )
    );
    cohpack::io::plot::plot_table(&csv, "time", "clusters", Some("setting"), "", &out).unwrap();
    assert!(out.with_extension("svg").exists());
}
