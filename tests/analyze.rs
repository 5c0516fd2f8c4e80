//! `cohpack analyze`, ensembles and the validation report on tiny runs (N = 60, P* from 0.01 to 0.0422):
//! the tables with their columns and keys, the figures, parallel samples against samples run alone,
//! merge, the averaging of curves, and the Table 2 report.

use cohpack::analysis::ensemble::{average_at_equal_pressure, CurvePoint};
use cohpack::commands::analyze::{
    analyze, AnalyzeOptions, CONSOLIDATION_COLUMNS, SCATTERING_COLUMNS, STRUCTURE_COLUMNS,
};
use cohpack::commands::crossval::DeltaOverRamp;
use cohpack::commands::merge::merge;
use cohpack::commands::run::{run, run_one_sample};
use cohpack::commands::summary::Reference;
use cohpack::commands::table2::validation_report;
use cohpack::io::config::Config;
use cohpack::io::rundir::STATE_COLUMNS;
use cohpack::io::table::read_csv;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod common;
use common::QUIET;

fn tiny_config(extra: &[&str]) -> Config {
    common::small_config(60, extra)
}

/// The runs every test reads (made once): an ensemble of 2 samples run in parallel (`ensemble/`), the
/// same two samples run alone (`alone-K/sample-K`), and one sample without rolling resistance
/// (`norr/`).
struct Runs {
    _root: tempfile::TempDir,
    ensemble: PathBuf,
    alone: [PathBuf; 2],
    norr: PathBuf,
}

fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let root = tempfile::tempdir().unwrap();
        let config = tiny_config(&["sample.samples=2"]);
        let ensemble = root.path().join("ensemble");
        let alone = [root.path().join("alone-0"), root.path().join("alone-1")];
        let norr = root.path().join("norr");
        rayon::scope(|s| {
            s.spawn(|_| {
                let summaries = run(&config, &ensemble, &QUIET).unwrap();
                assert_eq!(summaries.len(), 2);
            });
            for (k, dir) in alone.iter().enumerate() {
                let config = &config;
                s.spawn(move |_| {
                    run_one_sample(config, k, dir, &QUIET).unwrap();
                });
            }
            s.spawn(|_| {
                run(&tiny_config(&["law.mu_r=0"]), &norr, &QUIET).unwrap();
            });
        });
        Runs {
            _root: root,
            ensemble,
            alone,
            norr,
        }
    })
}

/// `states.csv` without the wall-time column.
fn states_without_wall_time(dir: &Path) -> Vec<Vec<String>> {
    let (header, rows) = read_csv(&dir.join("states.csv")).unwrap();
    assert_eq!(header, STATE_COLUMNS.to_vec());
    let wall = header.iter().position(|h| h == "wall_s").unwrap();
    rows.into_iter()
        .map(|mut r| {
            r.remove(wall);
            r
        })
        .collect()
}

fn assert_figure(stem: &Path) {
    for ext in ["svg", "png"] {
        let path = PathBuf::from(format!("{}.{ext}", stem.display()));
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(bytes.len() > 1000, "{} is nearly empty", path.display());
        if ext == "png" {
            assert_eq!(&bytes[1..4], b"PNG", "{}", path.display());
        } else {
            assert!(String::from_utf8_lossy(&bytes).contains("<svg"));
        }
    }
}

#[test]
fn parallel_samples_equal_samples_run_alone_and_merge_joins_them() {
    let r = runs();
    for k in 0..2 {
        let parallel = states_without_wall_time(&r.ensemble.join(format!("sample-{k}")));
        let alone = states_without_wall_time(&r.alone[k].join(format!("sample-{k}")));
        assert_eq!(parallel.len(), 6);
        assert_eq!(parallel, alone, "sample {k}");
        for i in 0..6 {
            let name = format!("sample-{k}/states/state-{i:03}.json");
            assert!(
                std::fs::read(r.ensemble.join(&name)).unwrap()
                    == std::fs::read(r.alone[k].join(&name)).unwrap(),
                "{name} differs"
            );
        }
    }
    // The two samples are different samples.
    assert_ne!(
        states_without_wall_time(&r.ensemble.join("sample-0")),
        states_without_wall_time(&r.ensemble.join("sample-1"))
    );
    // An index beyond sample.samples is refused.
    let dir = tempfile::tempdir().unwrap();
    let e = run_one_sample(&tiny_config(&["sample.samples=2"]), 2, dir.path(), &QUIET)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--sample"), "{e}");

    // Merge the jobs: the samples keep their names; merging twice is refused.
    let out = dir.path().join("merged");
    let merged = merge(&r.alone, &out, &[]).unwrap();
    assert_eq!(
        merged
            .iter()
            .map(|m| (m.sample, m.index))
            .collect::<Vec<_>>(),
        vec![(0, 0), (1, 1)]
    );
    for k in 0..2 {
        let dir = out.join(format!("sample-{k}"));
        assert_eq!(
            std::fs::read(dir.join("states.csv")).unwrap(),
            std::fs::read(r.alone[k].join(format!("sample-{k}/states.csv"))).unwrap()
        );
    }
    assert!(out.join("merge.json").exists());
    let e = merge(&r.alone, &out, &[]).unwrap_err().to_string();
    assert!(e.contains("already exists"), "{e}");
    // Samples of another size (only config.toml and checkpoint.json are read) are renumbered.
    let other = dir.path().join("other-size");
    std::fs::create_dir_all(&other).unwrap();
    let source = r.alone[1].join("sample-1");
    std::fs::copy(
        source.join("checkpoint.json"),
        other.join("checkpoint.json"),
    )
    .unwrap();
    let text = std::fs::read_to_string(source.join("config.toml")).unwrap();
    assert!(text.contains("n = 60\n"));
    std::fs::write(
        other.join("config.toml"),
        text.replace("n = 60\n", "n = 61\n"),
    )
    .unwrap();
    let mixed = merge(&[r.alone[1].clone(), other], &dir.path().join("mixed"), &[]).unwrap();
    assert_eq!(
        mixed
            .iter()
            .map(|m| (m.sample, m.index, m.n))
            .collect::<Vec<_>>(),
        vec![(0, 1, 60), (1, 0, 61)]
    );
    assert!(dir.path().join("mixed/sample-1/checkpoint.json").exists());
    // A sample with other physics is refused, with the key named.
    let e = merge(
        &[r.alone[0].clone(), r.norr.clone()],
        &dir.path().join("bad"),
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("law.mu_r") && e.contains("--allow"), "{e}");
    // Unless the key is allowed: then each sample's value that differs from the first is recorded.
    let allowed = merge(
        &[r.alone[0].clone(), r.norr.clone()],
        &dir.path().join("allowed"),
        &["law.mu_r".to_string()],
    )
    .unwrap();
    assert!(allowed[0].differs.is_empty(), "{allowed:?}");
    assert!(
        allowed[1..]
            .iter()
            .all(|m| m.differs == vec!["law.mu_r = 0.0".to_string()]),
        "{allowed:?}"
    );
    let record = std::fs::read_to_string(dir.path().join("allowed/merge.json")).unwrap();
    assert!(record.contains("law.mu_r = 0.0"), "{record}");
}

#[test]
fn averaging_two_known_curves_gives_mean_spread_and_standard_error() {
    let point = |stage: &str, p: f64, v: f64| CurvePoint {
        stage: stage.into(),
        p_star: p,
        values: vec![v, 2.0 * v],
    };
    let a = vec![
        point("assembly", 0.01, 0.50),
        point("consolidation", 0.02, 0.60),
        point("consolidation", 0.04, 0.70),
    ];
    // The same pressures up to rounding; one point more; a NaN to skip.
    let mut b = vec![
        point("assembly", 0.01 * (1.0 + 1e-12), 0.54),
        point("consolidation", 0.02, 0.64),
        point("consolidation", 0.04, 0.74),
        point("unloading", 0.02, 0.75),
    ];
    b[2].values[1] = f64::NAN;
    let avg = average_at_equal_pressure(&[a, b]);
    assert_eq!(avg.len(), 4);
    let expect = [0.52, 0.62, 0.72];
    for (g, e) in avg.iter().zip(expect) {
        assert!((g.mean[0] - e).abs() < 1e-12);
        // std of {e - 0.02, e + 0.02} is 0.02 sqrt(2); standard error 0.02.
        assert!((g.std[0] - 0.02 * 2f64.sqrt()).abs() < 1e-12);
        assert!((g.err[0] - 0.02).abs() < 1e-12);
        assert_eq!(g.count[0], 2);
    }
    assert!((avg[0].mean[1] - 1.04).abs() < 1e-12);
    // The NaN is left out of the mean; one value has no spread.
    assert_eq!(avg[2].count[1], 1);
    assert!((avg[2].mean[1] - 1.40).abs() < 1e-12);
    assert!(avg[2].std[1].is_nan() && avg[2].err[1].is_nan());
    // Unloading at P* = 0.02 is a point of its own.
    assert_eq!(avg[3].stage, "unloading");
    assert_eq!(avg[3].count[0], 1);
    assert!((avg[3].mean[0] - 0.75).abs() < 1e-12);
}

#[test]
fn the_solvers_difference_over_a_ramp_has_its_mean_error_spread_and_sign_count() {
    // Four states: mean 0.001, deviations -0.003, 0.001, 0.003, -0.001 -> variance 20e-6 / 3.
    let d = DeltaOverRamp::of(&[-0.002, 0.002, 0.004, 0.0]);
    let std = (20e-6f64 / 3.0).sqrt();
    assert!((d.spread.mean - 0.001).abs() < 1e-15);
    assert!((d.spread.std - std).abs() < 1e-15);
    assert!((d.spread.err - std / 2.0).abs() < 1e-15);
    assert_eq!((d.spread.count, d.positive), (4, 2));
    assert!((d.largest - 0.004).abs() < 1e-15);
    // One state: a mean and no spread.
    let one = DeltaOverRamp::of(&[-0.003]);
    assert!((one.spread.mean + 0.003).abs() < 1e-15 && one.spread.std.is_nan());
    assert_eq!((one.positive, one.largest), (0, 0.003));
}

fn check_fits_json(path: &Path) -> serde_json::Value {
    let fits: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    for (eq, keys) in [
        ("eq1", &["p0", "phi_0", "lambda"][..]),
        (
            "eq3",
            &["p0", "phi_0", "lambda", "phi_max", "alpha", "p1"][..],
        ),
    ] {
        let obj = fits[eq].as_object().unwrap_or_else(|| panic!("{eq}"));
        for k in keys {
            assert!(obj.contains_key(*k), "{eq}.{k}");
            assert!(obj.contains_key(&format!("{k}_err")), "{eq}.{k}_err");
        }
    }
    fits
}

#[test]
fn analyze_writes_every_table_and_figure_of_a_run_and_an_ensemble() {
    let r = runs();
    // A copy, so that the other tests read runs without analysis/.
    let dir = tempfile::tempdir().unwrap();
    let merged = dir.path().join("ensemble");
    merge(std::slice::from_ref(&r.ensemble), &merged, &[]).unwrap();
    let a = analyze(&merged, &AnalyzeOptions::default()).unwrap();
    assert_eq!(a.samples, 2);
    assert_eq!(a.curve.p_star.len(), 6);
    for k in 0..2 {
        // Each sample has its own analysis, with the run's columns.
        let out = merged.join(format!("sample-{k}/analysis"));
        let (header, rows) = read_csv(&out.join("structure.csv")).unwrap();
        assert_eq!(header, STRUCTURE_COLUMNS.to_vec());
        assert_eq!(rows.len(), 6);
        for row in &rows {
            let z: f64 = row[4].parse().unwrap();
            let z_nr: f64 = row[5].parse().unwrap();
            let phi: f64 = row[3].parse().unwrap();
            assert!(z > 1.5 && z < 4.0 && z_nr >= 2.0 - 1e-12 && phi > 0.3 && phi < 0.9);
            // d_F is a number in (1, 2) or NaN, never anything else.
            let d: f64 = row[11].parse().unwrap();
            assert!(d.is_nan() || (d > 1.0 && d < 2.0), "{d}");
        }
        let (header, rows) = read_csv(&out.join("scattering.csv")).unwrap();
        assert_eq!(header, SCATTERING_COLUMNS.to_vec());
        assert!(rows.len() > 6 * 10);
        check_fits_json(&out.join("fits.json"));
        assert_figure(&out.join("consolidation"));
    }
    // The ensemble: averaged structure with errors and the sample count, the spectra with the sample.
    let out = merged.join("analysis");
    let (header, rows) = read_csv(&out.join("structure.csv")).unwrap();
    for column in [
        "p_star",
        "solid_fraction",
        "solid_fraction_err",
        "z",
        "z_nonrattler",
        "rattlers",
        "d_f",
        "d_f_err",
        "xi",
        "samples",
    ] {
        assert!(header.iter().any(|h| h == column), "{column}");
    }
    assert_eq!(rows.len(), 6);
    assert!(rows.iter().all(|r| r.last().unwrap() == "2"));
    let (header, _) = read_csv(&out.join("scattering.csv")).unwrap();
    assert_eq!(header[0], "sample");
    assert_eq!(header[1..], SCATTERING_COLUMNS);
    let (header, rows) = read_csv(&out.join("consolidation.csv")).unwrap();
    assert_eq!(header, CONSOLIDATION_COLUMNS.to_vec());
    // The mean of the two samples' first states.
    let first = |k: usize| {
        let (_, rows) = read_csv(&merged.join(format!("sample-{k}/states.csv"))).unwrap();
        rows[0][4].parse::<f64>().unwrap()
    };
    let mean: f64 = rows[0][1].parse().unwrap();
    assert!((mean - 0.5 * (first(0) + first(1))).abs() < 1e-6);
    let fits = check_fits_json(&out.join("fits.json"));
    // Eq. 1 fits the three states in 0.02 <= P* <= 0.2; Phi_0 is the mean assembled state.
    assert_eq!(fits["eq1"]["points"], 3, "{}", fits["eq1"]);
    assert!((fits["eq1"]["phi_0"].as_f64().unwrap() - mean).abs() < 1e-6);
    assert_figure(&out.join("consolidation"));
    assert_figure(&out.join("scattering"));
    for p in ["0.0100", "0.0237", "0.0422"] {
        assert_figure(&out.join(format!("forces-{p}")));
    }

    // The validation report beside the paper's Table 2, for mu_R/a = 0.005 and 0.
    let norr = dir.path().join("norr");
    merge(std::slice::from_ref(&r.norr), &norr, &[]).unwrap();
    let b = analyze(
        &norr.join("sample-0"),
        &AnalyzeOptions {
            figures: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(b.samples, 1);
    let reference =
        Reference::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/paper.toml"))
            .unwrap();
    assert_eq!(reference.consolidation_fit.len(), 2);
    let md = validation_report(&[("rr".into(), a), ("norr".into(), b)], &reference);
    for needle in [
        "| rr | 2 | 60 | 0.005 | program |",
        "| norr | 1 | 60 | 0 | program |",
        "| paper | 0.524 ± 0.008 |",
        "| paper | 0.472 ± 0.008 |",
        "1.08 ± 0.16",
        "0.271 ± 0.033",
    ] {
        assert!(md.contains(needle), "`{needle}` missing from\n{md}");
    }
}

#[test]
fn an_ensemble_of_several_sizes_names_them_all() {
    use cohpack::commands::analyze::sizes_text;
    assert_eq!(sizes_text(&[(1400, 5)]), "1400");
    assert_eq!(
        sizes_text(&[(1400, 5), (5600, 4), (10976, 1)]),
        "5 x 1400 + 4 x 5600 + 1 x 10976"
    );
}
