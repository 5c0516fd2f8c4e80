//! Whole protocols on small N: the run driver end to end, determinism across thread counts, resume.

use cohpack::commands::refine::refine_states;
use cohpack::commands::run::{run, run_sample, RunOptions};
use cohpack::commands::unload::run_unloading;
use cohpack::io::config::Config;
use cohpack::io::rundir::STATE_COLUMNS;
use cohpack::io::table::read_csv;
use cohpack::protocol::{plan, ramp, Stage};
use std::path::Path;

mod common;
use common::QUIET;

fn small_config(extra: &[&str]) -> Config {
    common::small_config(80, extra)
}

fn files_equal(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(x == y, "{} and {} differ", a.display(), b.display());
}

#[test]
fn the_paper_ramp_has_26_states_from_0_01_to_13_3() {
    let p = ramp(0.01, 13.3, 8.0);
    assert_eq!(p.len(), 26);
    assert!((p[25] - 13.335).abs() < 1e-3);
    let states = plan(0.01, 13.3, 8.0, Some(0.01));
    assert_eq!(states.len(), 26 + 25);
    assert_eq!(states[0].stage, Stage::Assembly);
    assert_eq!(states[26].stage, Stage::Unloading);
    assert!((states[50].pressure - 0.01).abs() < 1e-12);
}

#[test]
fn a_small_run_reaches_equilibrium_at_every_state_and_compacts() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(&["protocol.unload_to=0.0178"]);
    let summary = run(&config, dir.path(), &QUIET).unwrap().remove(0);
    let rows = &summary.rows;
    assert_eq!(rows.len(), 6 + 3);
    for r in rows {
        assert!(r.equilibrium, "state {} not in equilibrium: {r:?}", r.index);
        assert!((r.pressure - r.p_star).abs() <= 1e-4 * r.force_scale);
        assert!(r.max_force_residual < 1e-4 * r.force_scale);
    }
    // Consolidation compacts; unloading keeps Phi nearly constant.
    assert!(rows[5].solid_fraction > rows[0].solid_fraction);
    for r in &rows[6..] {
        assert_eq!(r.stage, "unloading");
        assert!(
            (r.solid_fraction - rows[5].solid_fraction).abs() < 0.01,
            "{r:?}"
        );
    }
    // The files: the table with its columns, a snapshot and an XYZ per state.
    let (header, table) = read_csv(&dir.path().join("states.csv")).unwrap();
    assert_eq!(header, STATE_COLUMNS.to_vec());
    assert_eq!(table.len(), rows.len());
    for k in 0..rows.len() {
        assert!(dir
            .path()
            .join(format!("states/state-{k:03}.json"))
            .exists());
        assert!(dir.path().join(format!("states/state-{k:03}.xyz")).exists());
    }
    // A second run into the same directory is refused, not overwritten.
    let again = run(&config, dir.path(), &QUIET).unwrap_err().to_string();
    assert!(again.contains("--resume"), "{again}");
    // Every saved state lies next to an exact equilibrium: Newton refines it to 1e-10 F1 in a few
    // iterations without changing Phi.
    let refined = refine_states(dir.path(), 1e-10).unwrap();
    assert_eq!(refined.len(), rows.len());
    for r in &refined {
        assert_eq!(r.outcome, "converged", "{r:?}");
        assert!(r.residual_after < 1e-10 && r.iterations <= 6, "{r:?}");
        assert!(
            (r.solid_fraction_after - r.solid_fraction_before).abs() < 1e-5,
            "{r:?}"
        );
    }
    assert!(dir.path().join("refined.csv").exists());
    // The moduli of every state: refined, condensed, checked by the strain probe, and stiffer as the
    // packing consolidates.
    let args = cohpack::commands::moduli::ModuliArgs {
        run: cohpack::commands::RunDir {
            run: dir.path().to_path_buf(),
        },
        refine: 1e-10,
        probe: true,
        delta: 1e-7,
        dynamic_probe: None,
        dynamic_tolerance: 1e-8,
        dynamic_time: 500.0,
        states: Vec::new(),
    };
    let moduli = cohpack::commands::moduli::state_moduli(dir.path(), &args).unwrap();
    assert_eq!(moduli.len(), rows.len());
    let bulk = |k: usize| cohpack::statics::moduli::bulk(&moduli[k].loading.relaxed);
    for m in &moduli {
        assert!(m.refined, "{m:?}");
        assert!(m.probe_misfit.unwrap() < 1e-3, "{m:?}");
        assert!(m.c66_probe_misfit.unwrap() < 1e-3, "{m:?}");
        let (relaxed, affine) = (
            cohpack::statics::moduli::bulk(&m.loading.relaxed),
            cohpack::statics::moduli::bulk(&m.loading.affine),
        );
        assert!(relaxed > 0.0 && relaxed < affine, "{m:?}");
    }
    assert!(bulk(5) > bulk(0), "{} {}", bulk(5), bulk(0));
    cohpack::commands::moduli::write_moduli(dir.path(), &moduli).unwrap();
    let (header, table) = read_csv(&dir.path().join("moduli.csv")).unwrap();
    assert_eq!(header, cohpack::commands::moduli::MODULI_COLUMNS.to_vec());
    assert_eq!(table.len(), rows.len());
    assert!(
        table.iter().all(|row| row.len() == header.len()),
        "{table:?}"
    );
    // Unloading from any saved state: state 3 (P* = 0.0237) down to 0.01 keeps Phi nearly constant.
    let unload = tempfile::tempdir().unwrap();
    let u = run_unloading(dir.path(), 3, 0.01, None, &[], unload.path(), &QUIET).unwrap();
    assert_eq!(u.rows.len(), 3);
    for r in &u.rows {
        assert!(
            r.equilibrium && r.stage == "unloading" && r.p_star < rows[3].p_star,
            "{r:?}"
        );
        assert!(
            (r.solid_fraction - rows[3].solid_fraction).abs() < 0.01,
            "{r:?}"
        );
    }
    let e = run_unloading(
        dir.path(),
        3,
        0.5,
        None,
        &[],
        tempfile::tempdir().unwrap().path(),
        &QUIET,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--to"), "{e}");
}

#[test]
fn the_same_seed_gives_the_same_bits_with_one_and_two_threads() {
    let config = small_config(&["protocol.final_pressure=0.0178"]);
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    for (threads, dir) in [1, 2].iter().zip(&dirs) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(*threads)
            .build()
            .unwrap();
        pool.install(|| run(&config, dir.path(), &QUIET).unwrap());
    }
    for k in 0..3 {
        let name = format!("states/state-{k:03}.json");
        files_equal(&dirs[0].path().join(&name), &dirs[1].path().join(&name));
    }
    files_equal(
        &dirs[0].path().join("aggregated.json"),
        &dirs[1].path().join("aggregated.json"),
    );
}

#[test]
fn a_resumed_run_gives_the_same_bits_as_an_uninterrupted_one() {
    let full = tempfile::tempdir().unwrap();
    let config = small_config(&[]);
    run_sample(&config, 0, full.path(), &QUIET).unwrap();
    // Stop after two states, then resume with the whole ramp.
    let parts = tempfile::tempdir().unwrap();
    let short = small_config(&["protocol.final_pressure=0.0133"]);
    run_sample(&short, 0, parts.path(), &QUIET).unwrap();
    let resume = RunOptions {
        resume: true,
        progress: false,
        aggregate_only: false,
    };
    let resumed = run_sample(&config, 0, parts.path(), &resume).unwrap();
    assert_eq!(resumed.rows.len(), 6);
    for k in 0..6 {
        let name = format!("states/state-{k:03}.json");
        files_equal(&full.path().join(&name), &parts.path().join(&name));
    }
    // Stop after the aggregation, then resume to the states: the same bits again.
    let aggregate = tempfile::tempdir().unwrap();
    let only = RunOptions {
        resume: false,
        progress: false,
        aggregate_only: true,
    };
    let aggregated = run_sample(&config, 0, aggregate.path(), &only).unwrap();
    assert!(aggregated.rows.is_empty());
    assert!(aggregate.path().join("aggregated.json").exists());
    assert!(!aggregate.path().join("states/state-000.json").exists());
    run_sample(&config, 0, aggregate.path(), &resume).unwrap();
    // The record of the aggregation is the same whether it stopped there or not, and not empty.
    files_equal(
        &full.path().join("aggregation.csv"),
        &aggregate.path().join("aggregation.csv"),
    );
    let (header, rows) =
        cohpack::io::table::read_csv(&full.path().join("aggregation.csv")).unwrap();
    assert_eq!(header, cohpack::io::rundir::AGGREGATION_COLUMNS);
    assert!(!rows.is_empty());
    for k in 0..6 {
        let name = format!("states/state-{k:03}.json");
        files_equal(&full.path().join(&name), &aggregate.path().join(&name));
    }
    // Changing the physics on resume is refused with the key named.
    let other = small_config(&["law.mu=0.3"]);
    let e = run_sample(&other, 0, parts.path(), &resume)
        .unwrap_err()
        .to_string();
    assert!(e.contains("law.mu"), "{e}");
    // ... with the value it was started with and the override that continues it so.
    let started = format!("`--set law.mu={}`", config.value_of("law.mu"));
    assert!(e.contains(&started) && e.contains("0.3 now"), "{e}");
    let other = small_config(&["statics.relaxation_masses=uniform"]);
    let e = run_sample(&other, 0, parts.path(), &resume)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`--set statics.relaxation_masses=physical`"),
        "{e}"
    );
}

/// A run directory another process is writing is refused, and nothing is written into it; once the
/// other run lets go, the run goes on there.
#[test]
fn a_run_directory_in_use_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let other_run = std::fs::File::create(dir.path().join(".lock")).unwrap();
    other_run.try_lock().unwrap();
    let config = small_config(&[]);
    let only = RunOptions {
        resume: false,
        progress: false,
        aggregate_only: true,
    };
    let e = run_sample(&config, 0, dir.path(), &only)
        .unwrap_err()
        .to_string();
    assert!(e.contains("in use by another cohpack process"), "{e}");
    assert!(!dir.path().join("checkpoint.json").exists());
    assert!(!dir.path().join("config.toml").exists());
    drop(other_run);
    run_sample(&config, 0, dir.path(), &only).unwrap();
    assert!(dir.path().join("aggregated.json").exists());
}

/// `fractal` on the aggregates of an ensemble run with `aggregate_only`: one row per file, the fits
/// those of `analyze`'s rule, the mean over the files that have one, the tables and the figure written.
#[test]
fn fractal_gives_each_aggregate_its_dimension_and_the_mean() {
    use cohpack::commands::analyze::{fractal_fit, AnalyzeOptions};
    use cohpack::commands::fractal::{fractal, FRACTAL_COLUMNS};
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("runs");
    let only = RunOptions {
        resume: false,
        progress: false,
        aggregate_only: true,
    };
    run(
        &common::small_config(400, &["sample.samples=2"]),
        &runs,
        &only,
    )
    .unwrap();
    let out = dir.path().join("df");
    let (files, mean) = fractal(&[runs.join("sample-0"), runs.join("sample-1")], &out).unwrap();
    assert_eq!(files.len(), 2);
    let options = AnalyzeOptions::default();
    let mut fitted = Vec::new();
    for f in &files {
        assert_eq!(f.n, 400);
        assert!(f.file.ends_with("aggregated.json"));
        assert_eq!(fractal_fit(&f.spectrum, &options.fractal), f.fit);
        if let Some(fit) = f.fit {
            let d = fit.power_law.fractal_dimension;
            assert!(d > 1.0 && d < 2.0, "{d}");
            fitted.push(d);
        }
    }
    assert_eq!(mean.files, fitted.len());
    if !fitted.is_empty() {
        let m = fitted.iter().sum::<f64>() / fitted.len() as f64;
        assert!((mean.d_f - m).abs() < 1e-12);
    }
    let (header, table) = read_csv(&out.with_extension("csv")).unwrap();
    assert_eq!(header, FRACTAL_COLUMNS.to_vec());
    assert_eq!(table.len(), 2);
    let (_, shells) = read_csv(&dir.path().join("df-spectra.csv")).unwrap();
    assert_eq!(
        shells.len(),
        files.iter().map(|f| f.spectrum.shells.len()).sum::<usize>()
    );
    assert!(dir.path().join("df.png").exists() && dir.path().join("df.svg").exists());
}

/// The cross-validation: one assembled state, the ramp with both solvers, every state in equilibrium
/// with both, the curves close, the static states checked stable, the table and the figure written.
#[test]
fn crossval_runs_both_solvers_from_one_assembled_state() {
    use cohpack::commands::crossval::{crossval, CROSSVAL_COLUMNS};
    let dir = tempfile::tempdir().unwrap();
    let rows = crossval(&small_config(&[]), dir.path(), &QUIET).unwrap();
    assert_eq!(rows.len(), 6);
    assert_eq!(rows[0].delta_phi(), 0.0);
    for r in &rows {
        assert!(r.dynamic.equilibrium && r.stat.equilibrium, "{r:?}");
        assert!(r.delta_phi().abs() < 0.03, "{r:?}");
        assert!(r.static_residual_of_dynamic < 1e-3, "{r:?}");
        let st = r
            .stat
            .stability
            .expect("the static solver checks every state");
        assert_ne!(st.verdict, cohpack::equilibrium::Verdict::Unstable, "{r:?}");
    }
    assert!(rows[1..]
        .iter()
        .all(|r| r.stat.counts.newton_iterations > 0));
    let (header, table) = read_csv(&dir.path().join("crossval.csv")).unwrap();
    assert_eq!(header, CROSSVAL_COLUMNS.to_vec());
    assert_eq!(table.len(), 6);
    for f in [
        "crossval.svg",
        "crossval.png",
        "static/states.csv",
        "dynamic/states.csv",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    // The static run's table carries the stability and the solver's counts.
    let (header, table) = read_csv(&dir.path().join("static/states.csv")).unwrap();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for row in &table {
        assert!(!row[col("lowest_eigenvalue")].is_empty());
        assert!(row[col("stable")] == "true", "{row:?}");
        assert!(row[col("factorisations")].parse::<u64>().unwrap() > 0);
    }
}

/// `crossval --against` an ensemble made already: each sample's consolidation states, at the run's own
/// `P*`, from its assembled state with the static solver, and the averages over the samples.
#[test]
fn crossval_against_an_ensemble_compares_each_sample_and_averages() {
    use cohpack::commands::crossval::{crossval_against, ENSEMBLE_COLUMNS};
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("runs");
    let config = small_config(&["sample.samples=2", "protocol.final_pressure=0.0178"]);
    run(&config, &runs, &QUIET).unwrap();
    let out = dir.path().join("cv");
    let compared = crossval_against(&runs, &out, &[], &QUIET).unwrap();
    assert_eq!(compared.samples.len(), 2);
    for (k, (sample_out, rows)) in compared.samples.iter().enumerate() {
        assert_eq!(sample_out, &out.join(format!("sample-{k}")));
        let dynamic = cohpack::io::rundir::RunRecord::load(&runs.join(format!("sample-{k}")))
            .unwrap()
            .rows;
        assert_eq!(rows.len(), dynamic.len());
        assert_eq!(rows[0].delta_phi(), 0.0);
        for (r, d) in rows.iter().zip(&dynamic) {
            assert_eq!(r.p_star, d.p_star);
            assert_eq!(r.dynamic.solid_fraction, d.solid_fraction);
            assert!(r.stat.equilibrium, "{r:?}");
            assert!(r.delta_phi().abs() < 0.03, "{r:?}");
        }
        assert!(rows[1..]
            .iter()
            .all(|r| r.stat.counts.newton_iterations > 0));
        assert!(sample_out.join("static/states.csv").exists());
        assert!(sample_out.join("crossval.csv").exists());
    }
    assert_eq!(compared.ensemble.len(), 3);
    for (i, p) in compared.ensemble.iter().enumerate() {
        let deltas: Vec<f64> = compared
            .samples
            .iter()
            .map(|(_, r)| r[i].delta_phi())
            .collect();
        assert_eq!(p.count[2], 2);
        assert!((p.mean[2] - (deltas[0] + deltas[1]) / 2.0).abs() < 1e-15);
        assert!((p.mean[2] - (p.mean[1] - p.mean[0])).abs() < 1e-12);
    }
    let (header, table) = read_csv(&out.join("crossval-ensemble.csv")).unwrap();
    assert_eq!(header, ENSEMBLE_COLUMNS.to_vec());
    assert_eq!(table.len(), 3);
    assert!(out.join("crossval-ensemble.png").exists());

    // Against a run made with the static solver: refused, naming the key.
    let stat = dir.path().join("static-run");
    std::fs::create_dir(&stat).unwrap();
    let sample = runs.join("sample-0");
    std::fs::copy(sample.join("checkpoint.json"), stat.join("checkpoint.json")).unwrap();
    let c = Config::from_file(
        &sample.join("config.toml"),
        &["equilibrium.solver=static".into()],
    )
    .unwrap();
    std::fs::write(stat.join("config.toml"), c.to_toml()).unwrap();
    let err = crossval_against(&stat, &dir.path().join("cv2"), &[], &QUIET).unwrap_err();
    assert!(err.to_string().contains("equilibrium.solver"), "{err}");
}

/// Run time against error: the reference and two variants from one assembled state, each compared
/// state by state; the one-step traces of the three equilibrators reach the reference tolerance.
#[test]
fn tradeoff_compares_variants_with_a_tight_static_reference() {
    use cohpack::commands::tradeoff::{tradeoff, TradeoffOptions, Variant, TRADEOFF_COLUMNS};
    use cohpack::io::config::Solver;
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(&["protocol.final_pressure=0.0178"]);
    let variant = |solver, tolerance| Variant {
        solver,
        tolerance,
        max_strain_rate: 0.05,
    };
    let options = TradeoffOptions {
        variants: vec![
            variant(Solver::Dynamic, 1e-4),
            variant(Solver::Static, 1e-4),
        ],
        reference_tolerance: 1e-7,
        until: None,
        trace_from: Some(0.0133),
        trace_budget: 100.0,
    };
    let rows = tradeoff(&config, dir.path(), &options, &QUIET).unwrap();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        assert_eq!((r.states, r.equilibria), (2, 2), "{r:?}");
        assert!(r.wall_s > 0.0 && r.max_abs_dphi < 0.03, "{r:?}");
        assert!(r.rms_dphi <= r.max_abs_dphi, "{r:?}");
    }
    let (header, table) = read_csv(&dir.path().join("tradeoff.csv")).unwrap();
    assert_eq!(header, TRADEOFF_COLUMNS.to_vec());
    assert_eq!(table[1][0], "static-tol1e-4");
    let (header, trace) = read_csv(&dir.path().join("step-trace.csv")).unwrap();
    assert_eq!(header[0], "method");
    let last_residual = |method: &str| -> f64 {
        let last = trace
            .iter()
            .rfind(|r| r[0] == method)
            .unwrap_or_else(|| panic!("no trace of {method}"));
        last[4].parse().unwrap()
    };
    // Within the budget: FIRE is traced wherever it ends (it stalls near 4e-4 F1 on this step), the
    // dynamic ramp passes the docs/MODEL.md criterion (its tail is slow: about 6e-7 F1 after 100 T0) and
    // Newton reaches the tight tolerance.
    assert!(last_residual("FIRE").is_finite());
    assert!(last_residual("dynamic ramp") < 1e-4);
    assert!(last_residual("static (Newton + relaxation)") < 1e-7);
    for f in ["tradeoff.png", "step-trace.svg", "reference/states.csv"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
}

/// `aggregation.time_step_factor` sets the aggregation's time step alone: the gas advances by
/// `factor / omega_max` per step (every step of the stage is one `dt`), and unset it is the dynamics'.
#[test]
fn the_aggregation_has_its_own_time_step_factor() {
    use cohpack::io::snapshot::SnapshotData;
    use cohpack::model::law::stiffest_frequency;
    for (extra, factor) in [(None, 0.2), (Some("aggregation.time_step_factor=0.4"), 0.4)] {
        let dir = tempfile::tempdir().unwrap();
        let mut sets = vec!["protocol.final_pressure=0.01"];
        sets.extend(extra);
        let config = small_config(&sets);
        assert_eq!(config.dynamics.time_step_factor, 0.2);
        run(&config, dir.path(), &QUIET).unwrap();
        let sample = dir.path();
        let json = std::fs::read(sample.join("aggregated.json")).unwrap();
        let data: SnapshotData = serde_json::from_slice(&json).unwrap();
        let aggregate = data.into_packing("aggregated.json").unwrap();
        let checkpoint: serde_json::Value =
            serde_json::from_slice(&std::fs::read(sample.join("checkpoint.json")).unwrap())
                .unwrap();
        let steps = checkpoint["aggregation_steps"].as_u64().unwrap() as f64;
        let dt = factor / stiffest_frequency(&config.law.params(), &aggregate.grains);
        assert!(
            (steps * dt - aggregate.time).abs() < 1e-9 * aggregate.time,
            "{extra:?}: {steps} steps of {dt:e} against t = {}",
            aggregate.time
        );
    }
}

/// A run that ran out of aggregation time resumes with a later end of the aggregation (here, a largest
/// cluster of half the disks), and the aggregate it writes meets that end; once the aggregation is over,
/// its end can no longer change.
#[test]
fn the_end_of_the_aggregation_may_change_while_it_runs() {
    use cohpack::io::snapshot::SnapshotData;
    use cohpack::model::clusters::find_clusters;
    use cohpack::model::neighbors::NeighborList;
    let dir = tempfile::tempdir().unwrap();
    let base = [
        "protocol.final_pressure=0.01",
        "aggregation.checkpoint_interval=1",
    ];
    let short = small_config(&[&base[..], &["aggregation.max_time=1"]].concat());
    let e = run_sample(&short, 0, dir.path(), &QUIET)
        .unwrap_err()
        .to_string();
    assert!(e.contains("aggregation.max_time"), "{e}");
    let resume = RunOptions {
        resume: true,
        progress: false,
        aggregate_only: false,
    };
    let half = small_config(&[&base[..], &["aggregation.largest_cluster_fraction=0.5"]].concat());
    let done = run_sample(&half, 0, dir.path(), &resume).unwrap();
    assert_eq!(done.rows.len(), 1);
    let json = std::fs::read(dir.path().join("aggregated.json")).unwrap();
    let data: SnapshotData = serde_json::from_slice(&json).unwrap();
    let mut aggregate = data.into_packing("aggregated.json").unwrap();
    assert!(aggregate.time > 1.0, "t = {}", aggregate.time);
    let law = half.law.params();
    let mut list = NeighborList::new(0.1);
    list.build(&mut aggregate, &law).unwrap();
    let c = find_clusters(&aggregate, &list, law.adhesion_range);
    assert!(c.largest >= 40, "{c:?}");
    let stored = std::fs::read_to_string(dir.path().join("config.toml")).unwrap();
    assert!(
        stored.contains("largest_cluster_fraction = 0.5"),
        "{stored}"
    );
    let other = small_config(&[&base[..], &["aggregation.largest_cluster_fraction=0.6"]].concat());
    let e = run_sample(&other, 0, dir.path(), &resume)
        .unwrap_err()
        .to_string();
    assert!(e.contains("aggregation.largest_cluster_fraction"), "{e}");
}

/// A run started from the aggregate of another run gives the states that run gave (the aggregate is
/// the whole state between the two stages), and says where its aggregate came from; a run directory
/// is not overwritten and an aggregate of another size is refused.
#[test]
fn a_run_from_an_aggregate_gives_the_states_of_the_run_that_made_it() {
    use cohpack::commands::run::start_from_aggregate;
    let config = small_config(&["protocol.final_pressure=0.0133"]);
    let first = tempfile::tempdir().unwrap();
    run_sample(&config, 0, first.path(), &QUIET).unwrap();
    let second = tempfile::tempdir().unwrap();
    start_from_aggregate(&config, second.path(), first.path()).unwrap();
    let resume = RunOptions {
        resume: true,
        progress: false,
        aggregate_only: false,
    };
    let rows = run_sample(&config, 0, second.path(), &resume).unwrap().rows;
    assert_eq!(rows.len(), 2);
    for k in 0..2 {
        let name = format!("states/state-{k:03}.json");
        files_equal(&first.path().join(&name), &second.path().join(&name));
    }
    // The same from the command line, with the run's own config file.
    let third = tempfile::tempdir().unwrap();
    let out = third.path().join("run");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_cohpack"))
        .arg("run")
        .arg(first.path().join("config.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--from-aggregate")
        .arg(first.path())
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    files_equal(
        &first.path().join("states/state-001.json"),
        &out.join("states/state-001.json"),
    );
    let source = std::fs::read_to_string(second.path().join("aggregate-source.txt")).unwrap();
    assert!(source.contains("aggregated.json"), "{source}");
    let again = start_from_aggregate(&config, second.path(), first.path())
        .unwrap_err()
        .to_string();
    assert!(again.contains("already holds a run"), "{again}");
    let other = tempfile::tempdir().unwrap();
    let bigger = small_config(&["sample.n=90"]);
    let e = start_from_aggregate(&bigger, other.path(), first.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("sample.n = 90"), "{e}");
}
