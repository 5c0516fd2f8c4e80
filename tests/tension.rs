//! Isotropic tension tests (`protocol::tensile_test`, the `tension` command): the analytic strength of a
//! bonded triangular crystal by the stepwise test with both equilibrators and by the smooth stretch, and
//! the command on a tiny consolidation run (finite, positive strengths below Rumpf; the CSV columns).

use cohpack::dynamics::{DynamicEquilibrator, DynamicsParams};
use cohpack::equilibrium::Silent;
use cohpack::io::config::Config;
use cohpack::model::{LawParams, Packing};
use cohpack::protocol::tensile_test::{
    smooth_tension, stepwise_tension, GuardedDynamic, SmoothParams, StepwiseParams,
};
use cohpack::statics::equilibrator::{StabilityCheck, StaticEquilibrator};

const SQRT3: f64 = 1.732_050_807_568_877_2;

mod common;
use common::triangular_crystal;

/// The bonded crystal at rest: every bond at `h0 = -F0/K_N`, where `F_N = 0`.
fn bonded_crystal(law: &LawParams) -> Packing {
    triangular_crystal(6, 6, 1.0 + law.rest_gap())
}

fn static_equilibrator(law: LawParams, budget: f64) -> StaticEquilibrator {
    let c = Config::default();
    StaticEquilibrator {
        law,
        params: c.statics,
        dynamics: c.dynamics,
        fire: c.fire,
        stability: Some(StabilityCheck {
            tolerance: c.equilibrium.stability_tolerance,
            modes: c.equilibrium.stability_modes,
        }),
        tolerance: c.equilibrium.tolerance,
        check_interval: c.equilibrium.check_interval,
        max_time: budget,
        strain_guard: None,
        tangents: Default::default(),
    }
}

fn dynamic_equilibrator(law: LawParams, budget: f64, max_strain: f64) -> GuardedDynamic {
    let c = Config::default();
    GuardedDynamic {
        inner: DynamicEquilibrator {
            law,
            params: c.dynamics,
            tolerance: c.equilibrium.tolerance,
            check_interval: c.equilibrium.check_interval,
            max_time: budget,
        },
        max_strain,
    }
}

/// With every bond at `-F0` (at `h = 0`, `d = a`) the crystal carries `sqrt(3) F0 / a`; beyond, the
/// adhesive branch softens and no equilibrium exists.
#[test]
fn stepwise_tension_of_a_bonded_crystal_finds_its_analytic_strength_with_both_equilibrators() {
    for mu_r in [0.0, 0.005] {
        let law = LawParams::paper(mu_r);
        let crystal = bonded_crystal(&law);
        let params = StepwiseParams {
            first: 0.05,
            growth: 10f64.powf(0.25),
            precision: 1e-3,
            max_strain: 0.01,
            require_stable: true,
            ..StepwiseParams::default()
        };
        let mut eq = static_equilibrator(law, 20.0);
        let r = stepwise_tension(&mut eq, None, &crystal, &params, &mut Silent, &mut |_| {});
        let lost = r.lost_at.expect("the crystal breaks");
        assert!(
            r.strength <= SQRT3 * (1.0 + 1e-6) && r.strength >= SQRT3 * (1.0 - 1e-3),
            "mu_R = {mu_r}: static strength {} (lost at {lost}), steps {:?}",
            r.strength,
            r.steps
        );
        assert!(lost > SQRT3 * (1.0 - 1e-6) && lost - r.strength <= 1e-3 * lost);
        // The strain at the strength: from h0 to (nearly) h = 0.
        assert!(r.strain_at_strength > 0.0 && r.strain_at_strength < 1.1e-5);
        // The dynamic route, without the stability check.
        let params = StepwiseParams {
            require_stable: false,
            ..params
        };
        let mut eq = dynamic_equilibrator(law, 50.0, params.max_strain);
        let r = stepwise_tension(&mut eq, None, &crystal, &params, &mut Silent, &mut |_| {});
        assert!(
            r.strength <= SQRT3 * (1.0 + 1e-6) && r.strength >= SQRT3 * (1.0 - 1e-3),
            "mu_R = {mu_r}: dynamic strength {}, steps {:?}",
            r.strength,
            r.steps
        );
    }
}

/// Beyond the strength the static equilibrator's relaxation stretches the cell without end: with a
/// strain guard it stops just past the guard, long before its budget, and the state is not in
/// equilibrium.
#[test]
fn the_static_strain_guard_ends_a_runaway_relaxation_at_the_guard() {
    use cohpack::equilibrium::Equilibrator;
    use cohpack::model::Load;
    let law = LawParams::paper(0.0);
    let crystal = bonded_crystal(&law);
    let load = Load::Isotropic {
        pressure: -1.5 * SQRT3,
    };
    let guard = 0.01;
    let budget = 400.0;
    let mut eq = StaticEquilibrator {
        strain_guard: Some(guard),
        ..static_equilibrator(law, budget)
    };
    let mut p = crystal.clone();
    let r = eq.equilibrate(&mut p, load, &mut Silent).unwrap();
    let strain = p.cell.linear_strain(crystal.cell.lengths);
    println!(
        "guarded: strain {strain:.4e} after {:.1} T0",
        r.simulated_time
    );
    assert!(!r.equilibrium);
    assert!(strain > guard && strain < 3.0 * guard, "strain {strain}");
    assert!(r.simulated_time < 0.5 * budget, "{} T0", r.simulated_time);
    // Unguarded, the same relaxation runs for its whole budget and stretches farther.
    let mut free = static_equilibrator(law, budget);
    let mut q = crystal.clone();
    let r = free.equilibrate(&mut q, load, &mut Silent).unwrap();
    assert!(!r.equilibrium && r.simulated_time >= budget);
    assert!(q.cell.linear_strain(crystal.cell.lengths) > 3.0 * guard);
}

#[test]
fn a_smooth_stretch_of_the_bonded_crystal_peaks_at_its_strength() {
    let law = LawParams::paper(0.005);
    let crystal = bonded_crystal(&law);
    let mut peaks = Vec::new();
    for rate in [1e-4, 1e-5] {
        let params = SmoothParams {
            rate,
            record_strain: 1e-7,
            confirm_strain: 1e-4,
            ..SmoothParams::default()
        };
        let r = smooth_tension(
            law,
            DynamicsParams::default(),
            &crystal,
            &params,
            &mut Silent,
        )
        .unwrap();
        assert!(r.fell, "rate {rate}: {:?}", r.curve.last());
        println!(
            "rate {rate:e}: peak {:.5} at strain {:.3e}, {} points",
            r.peak_tension,
            r.peak_strain,
            r.curve.len()
        );
        peaks.push((r.peak_tension, r.peak_strain));
    }
    // The viscous normal force adds about alpha_N eps_dot a per bond (2 % at 1e-4 / T0).
    assert!((peaks[0].0 / SQRT3 - 1.0).abs() < 0.03, "{peaks:?}");
    assert!((peaks[1].0 / SQRT3 - 1.0).abs() < 0.005, "{peaks:?}");
    for (_, strain) in &peaks {
        assert!(*strain > 0.5e-5 && *strain < 2e-5, "{peaks:?}");
    }
}

/// A tiny consolidation run (N = 80, two states a decade apart) and the command over its states.
#[test]
fn the_tension_command_writes_finite_positive_strengths_below_rumpf_and_the_figure() {
    use cohpack::commands::tension::{tension_command, TensionOptions, TENSION_COLUMNS};
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let config = Config::from_toml(
        "",
        "tiny",
        &[
            "sample.n=60".to_string(),
            "sample.seed=4".to_string(),
            "protocol.final_pressure=0.1".to_string(),
            "protocol.steps_per_decade=1".to_string(),
            "equilibrium.max_time=2000".to_string(),
        ],
    )
    .unwrap();
    let options = cohpack::commands::run::RunOptions {
        resume: false,
        progress: false,
        aggregate_only: false,
    };
    cohpack::commands::run::run(&config, &run_dir, &options).unwrap();
    let out = dir.path().join("tension");
    let defaults = TensionOptions::default();
    let topts = TensionOptions {
        states: Some(vec![1]),
        dynamic_budget: TENSION_DYNAMIC_BUDGET,
        static_budget: TENSION_STATIC_BUDGET,
        stepwise: StepwiseParams {
            precision: 0.05,
            ..defaults.stepwise
        },
        stepwise_static: TENSION_STATIC,
        progress: false,
        ..defaults
    };
    let results = tension_command(std::slice::from_ref(&run_dir), &out, &topts).unwrap();
    let rows = &results[0].1;
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    println!("{r:?}");
    assert!((r.p_c - 0.1).abs() < 1e-9);
    let mut estimates = vec![r.pt_stepwise_dynamic, r.pt_smooth, r.pt_lp];
    if TENSION_STATIC {
        estimates.push(r.pt_stepwise_static);
    }
    for x in estimates {
        let x = x.expect("computed");
        assert!(x.is_finite() && x > 0.0 && x < r.rumpf, "{r:?}");
    }
    assert!(r.peak_strain.unwrap() > 0.0);
    // The table: exact columns, one row, no NaN.
    let (header, cells) = cohpack::io::table::read_csv(&out.join("tension.csv")).unwrap();
    assert_eq!(header, TENSION_COLUMNS);
    assert_eq!(cells.len(), 1);
    assert!(cells[0].iter().all(|c| !c.to_lowercase().contains("nan")));
    // Read back (for `cohpack tension-figure`): the same strengths to the table's 7 digits.
    let back = cohpack::commands::tension::read_tension_csv(&out.join("tension.csv")).unwrap();
    assert_eq!(back.len(), 1);
    let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * a.abs().max(1e-12),
        (a, b) => a.is_none() && b.is_none(),
    };
    assert!(close(back[0].pt_lp, r.pt_lp) && close(back[0].pt_smooth, r.pt_smooth));
    assert!(close(Some(back[0].rumpf), Some(r.rumpf)));
    let header_only = dir.path().join("bad.csv");
    std::fs::write(&header_only, "p_c,phi\n1,2\n").unwrap();
    let err = cohpack::commands::tension::read_tension_csv(&header_only).unwrap_err();
    assert!(err.to_string().contains("expected the columns"), "{err}");
    assert!(out.join("tension.svg").exists() && out.join("tension.png").exists());
    assert!(out.join("state-001-smooth.csv").exists());
    assert!(out.join("state-001-stepwise.csv").exists());
}

const TENSION_DYNAMIC_BUDGET: f64 = 50.0;
const TENSION_STATIC_BUDGET: f64 = 30.0;
const TENSION_STATIC: bool = true;

/// The N = 1400 equilibrium of `benches/data/rr-p1.json.gz` (`P* = 1`, `mu_R/a = 0.005`), unloaded to
/// `P* = 0.01`: every estimate, printed (slow: `cargo test --test tension -- --ignored --nocapture`;
/// `COHPACK_TENSION_SKIP=dynamic,static,smooth` skips methods).
#[test]
#[ignore]
fn strengths_of_a_real_state() {
    use cohpack::protocol::tensile_test::unload;
    use cohpack::statics::equilibrator::summary;
    use cohpack::statics::limit::{limit_load, rumpf_estimate, LimitLoad};
    use std::io::Read;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/data/rr-p1.json.gz");
    let mut json = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap())
        .read_to_end(&mut json)
        .unwrap();
    let data: cohpack::io::snapshot::SnapshotData = serde_json::from_slice(&json).unwrap();
    let mut packing = data.into_packing("rr-p1").unwrap();
    let skip = std::env::var("COHPACK_TENSION_SKIP").unwrap_or_default();
    let law = LawParams::paper(0.005);
    let t0 = std::time::Instant::now();
    let mut eq = static_equilibrator(law, 5000.0);
    // One unloading step (nearly elastic; each static state is checked for stability, which costs
    // most of the time at N = 1400): COHPACK_TENSION_UNLOAD_STEPS per decade (default 0.25: one step).
    let per_decade: f64 = std::env::var("COHPACK_TENSION_UNLOAD_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.25);
    let reports = unload(&mut eq, &mut packing, 1.0, 0.01, per_decade, &mut Silent).unwrap();
    println!(
        "unloaded in {} steps ({} in equilibrium), Phi {:.4}, z {:.3}, {:.1} s",
        reports.len(),
        reports.iter().filter(|r| r.equilibrium).count(),
        packing.solid_fraction(),
        packing.coordination(),
        t0.elapsed().as_secs_f64()
    );
    let rumpf = rumpf_estimate(&packing);
    let lp = limit_load(&packing, &law, LimitLoad::IsotropicTension)
        .unwrap()
        .load_factor;
    println!("Rumpf {rumpf:.4}, LP {lp:?}");
    if !skip.contains("smooth") {
        let t = std::time::Instant::now();
        let r = smooth_tension(
            law,
            DynamicsParams::default(),
            &packing,
            &SmoothParams::default(),
            &mut Silent,
        )
        .unwrap();
        println!(
            "smooth: peak {:.5} at strain {:.3e} (fell {}), {:.1} s",
            r.peak_tension,
            r.peak_strain,
            r.fell,
            t.elapsed().as_secs_f64()
        );
    }
    let params = StepwiseParams {
        first: 0.005 * rumpf,
        ..StepwiseParams::default()
    };
    let mut print = |s: &cohpack::protocol::tensile_test::TensionStep| {
        println!(
            "  t = {:.5}{}: {} (strain {:.2e}, {:.1} T0)",
            s.tension,
            if s.bisection { " (bisection)" } else { "" },
            s.loss
                .as_ref()
                .map_or("sustained".into(), |l| l.to_string()),
            s.strain,
            s.simulated_time
        )
    };
    if !skip.contains("static") {
        let t = std::time::Instant::now();
        let check = StabilityCheck {
            tolerance: 1e-9,
            modes: 6,
        };
        let check = move |p: &Packing, load| summary(&check.run(&law, p, load));
        let mut eq = static_equilibrator(law, 100.0);
        let params = StepwiseParams {
            require_stable: true,
            ..params
        };
        let r = stepwise_tension(
            &mut eq,
            Some(&check),
            &packing,
            &params,
            &mut Silent,
            &mut print,
        );
        println!(
            "stepwise static: {:.5} (lost at {:?}), {:.1} s",
            r.strength,
            r.lost_at,
            t.elapsed().as_secs_f64()
        );
    }
    if !skip.contains("dynamic") {
        let t = std::time::Instant::now();
        let mut eq = dynamic_equilibrator(law, 200.0, params.max_strain);
        let r = stepwise_tension(&mut eq, None, &packing, &params, &mut Silent, &mut print);
        println!(
            "stepwise dynamic: {:.5} (lost at {:?}), {:.1} s",
            r.strength,
            r.lost_at,
            t.elapsed().as_secs_f64()
        );
    }
}

/// `tension-figure --ensemble`: the mean and standard error over the samples' tables at each `P_c*`,
/// a method missing from one sample counting in no mean, written to OUT.csv beside the figure; a
/// directory without sample tables is refused by name.
#[test]
fn the_ensemble_strength_is_the_mean_and_standard_error_over_the_samples() {
    use cohpack::commands::tension::{execute_figure, TensionFigureArgs, TENSION_COLUMNS};
    let dir = tempfile::tempdir().unwrap();
    let ensemble = dir.path().join("ballistic");
    let header = TENSION_COLUMNS.join(",");
    // Two samples, two states each; sample b has no LP at P_c* = 1.
    let tables = [
        (
            "sample-a",
            "0.010000,0.50,2.6,,0.06,0.08,0.010,0.5,0.05\n1.000000,0.72,3.1,,0.24,0.23,0.28,0.9,",
        ),
        (
            "sample-b",
            "0.010000,0.54,2.8,,0.08,0.10,0.014,0.7,0.03\n1.000000,0.74,3.3,,0.26,0.25,,1.1,",
        ),
    ];
    for (name, rows) in tables {
        std::fs::create_dir_all(ensemble.join(name)).unwrap();
        std::fs::write(
            ensemble.join(name).join("tension.csv"),
            format!("{header}\n{rows}\n"),
        )
        .unwrap();
    }
    let out = dir.path().join("strength");
    let args = |dirs: Vec<std::path::PathBuf>| TensionFigureArgs {
        dirs,
        ensemble: true,
        output: cohpack::commands::Output { out: out.clone() },
        labels: cohpack::commands::Labels {
            labels: vec!["ballistic".into()],
        },
    };
    execute_figure(args(vec![ensemble.clone()])).unwrap();
    let (head, cells) = cohpack::io::table::read_csv(&out.with_extension("csv")).unwrap();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let value = |row: usize, name: &str| cells[row][col(name)].parse::<f64>().ok();
    assert_eq!(cells.len(), 2);
    assert_eq!(cells[0][col("ensemble")], "ballistic");
    assert_eq!(value(0, "samples"), Some(2.0));
    // Mean and standard error of two values x, y: (x + y) / 2 and |x - y| / 2.
    let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-9;
    assert!(close(value(0, "solid_fraction"), 0.52) && close(value(0, "solid_fraction_err"), 0.02));
    assert!(close(value(0, "pt_stepwise_static"), 0.07));
    assert!(close(value(0, "pt_stepwise_static_err"), 0.01));
    assert!(close(value(1, "z"), 3.2) && close(value(1, "z_err"), 0.1));
    // One sample with an LP at P_c* = 1: its value, no error; no sample with a dynamic test: empty.
    assert!(close(value(1, "pt_lp"), 0.28));
    assert_eq!(value(1, "pt_lp_err"), None);
    assert_eq!(value(0, "pt_stepwise_dynamic"), None);
    assert!(out.with_extension("svg").exists() && out.with_extension("png").exists());
    // A run directory is not an ensemble.
    let err = execute_figure(args(vec![ensemble.join("sample-a")])).unwrap_err();
    assert!(
        err.to_string().contains("sample-a") && err.to_string().contains("*/tension.csv"),
        "{err}"
    );
}
