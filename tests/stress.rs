//! The quick stress suite (`cohpack stress --quick`): every case ends in its expected named outcome,
//! blown-up runs keep their last good state, and no file a case leaves holds a non-finite number.

use cohpack::commands::stress_test::{run_suite, scan_for_non_finite, CaseOutcome, STRESS_COLUMNS};
use cohpack::io::rundir::RunRecord;
use cohpack::io::table::read_csv;

#[test]
fn every_quick_stress_case_ends_in_its_expected_outcome_and_writes_no_nan() {
    let dir = tempfile::tempdir().unwrap();
    let results = run_suite(true, dir.path(), |_| {}).unwrap();
    let unexpected: Vec<_> = results.iter().filter(|r| !r.as_expected).collect();
    assert!(unexpected.is_empty(), "{unexpected:#?}");
    // Every group of the matrix is there.
    for group in [
        "stiffness",
        "rolling",
        "pressure",
        "size",
        "touching",
        "floppy",
        "time-step",
        "statics",
    ] {
        assert!(results.iter().any(|r| r.group == group), "{group}");
    }
    // The tables.
    let (header, rows) = read_csv(&dir.path().join("stress.csv")).unwrap();
    assert_eq!(header, STRESS_COLUMNS.to_vec());
    assert_eq!(rows.len(), results.len());
    assert!(rows.iter().all(|row| row.len() == STRESS_COLUMNS.len()));
    let md = std::fs::read_to_string(dir.path().join("stress.md")).unwrap();
    assert!(md.contains("cohpack stress --quick --out DIR"), "{md}");
    assert!(
        md.contains("| time-step | time_step_factor-5 |") && md.contains("**blow-up-detected**"),
        "{md}"
    );
    // Blown-up runs stop with the message and keep what was finished: the checkpoint (when one was
    // written) and states.csv agree on the states done, each of them has its snapshot, and nothing
    // in the directory is non-finite.
    for r in results
        .iter()
        .filter(|r| r.outcome == CaseOutcome::BlowUpDetected)
    {
        assert!(
            r.detail.contains("blew up") && r.detail.contains("time_step_factor"),
            "{r:?}"
        );
        let case = dir.path().join("cases").join(&r.name);
        scan_for_non_finite(&case).unwrap();
        if r.states > 0 {
            assert!(r.detail.contains("checkpoint.json"), "{r:?}");
            let record = RunRecord::load(&case).unwrap();
            let (_, table) = read_csv(&case.join("states.csv")).unwrap();
            assert_eq!(table.len(), record.rows.len());
            for k in 0..record.rows.len() {
                assert!(case.join(format!("states/state-{k:03}.json")).exists());
            }
            assert!(!case
                .join(format!("states/state-{:03}.json", record.rows.len()))
                .exists());
        }
    }
    assert!(
        results
            .iter()
            .any(|r| r.outcome == CaseOutcome::BlowUpDetected && r.states > 0),
        "one blow-up happens after some states are done"
    );
    // The smallest sample is refused with the key named.
    let n2 = results.iter().find(|r| r.name == "n-2").unwrap();
    assert!(n2.detail.contains("sample.n"), "{n2:?}");
    assert!(!dir.path().join("cases/n-2").exists(), "nothing written");
}

#[test]
fn the_non_finite_scan_catches_nan_in_tables_and_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("states.csv"), "a,b\n1,2.5e0\n").unwrap();
    scan_for_non_finite(dir.path()).unwrap();
    std::fs::write(dir.path().join("states.csv"), "a,b\n1,NaN\n").unwrap();
    let e = scan_for_non_finite(dir.path()).unwrap_err();
    assert!(e.contains("states.csv") && e.contains("NaN"), "{e}");
    std::fs::remove_file(dir.path().join("states.csv")).unwrap();
    std::fs::create_dir(dir.path().join("states")).unwrap();
    std::fs::write(
        dir.path().join("states/state-000.xyz"),
        "1\nTime=0\nD 0 -inf 0\n",
    )
    .unwrap();
    assert!(scan_for_non_finite(dir.path()).is_err());
    std::fs::remove_file(dir.path().join("states/state-000.xyz")).unwrap();
    // serde_json writes a NaN as null: the snapshot reader refuses it.
    let p = cohpack::model::Packing::at_rest(
        cohpack::model::Cell::square(10.0),
        cohpack::model::Grains::from_radii(vec![0.5]),
        vec![[0.5, 0.5]],
    );
    let mut data = cohpack::io::snapshot::SnapshotData::from_packing(&p);
    data.velocity[0][1] = f64::NAN;
    std::fs::write(
        dir.path().join("states/state-000.json"),
        serde_json::to_vec(&data).unwrap(),
    )
    .unwrap();
    let e = scan_for_non_finite(dir.path()).unwrap_err();
    assert!(e.contains("state-000.json"), "{e}");
}
