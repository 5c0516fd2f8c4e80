//! Interruption: the real binary killed at many moments (SIGKILL and SIGINT) and resumed with
//! `--resume` until done gives the same bits as an uninterrupted run; a write that fails (a file-size
//! limit standing in for a full disk) stops the run with the file named and leaves every earlier file
//! whole.

use cohpack::io::table::read_csv;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const CONFIG: &str = "[sample]\nn = 24\nseed = 4\n\n[protocol]\nfinal_pressure = 0.0422\n\n\
                      [equilibrium]\nmax_time = 2000.0\n";

fn binary() -> &'static str {
    env!("CARGO_BIN_EXE_cohpack")
}

fn write_config(dir: &Path) -> PathBuf {
    let path = dir.join("small.toml");
    std::fs::write(&path, CONFIG).unwrap();
    path
}

fn run_args(config: &Path, out: &Path) -> Vec<String> {
    vec![
        "run".into(),
        config.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
        "--resume".into(),
    ]
}

/// Every file of a run directory (relative paths), but the checkpoint (it holds wall times).
fn result_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for sub in ["", "states"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if e.path().is_file() && name != "checkpoint.json" {
                out.push(Path::new(sub).join(name));
            }
        }
    }
    out.sort();
    out
}

/// `states.csv` without its wall-time column.
fn states_without_wall_time(dir: &Path) -> Vec<Vec<String>> {
    let (header, rows) = read_csv(&dir.join("states.csv")).unwrap();
    let wall = header.iter().position(|h| h == "wall_s").unwrap();
    let mut rows = rows;
    for row in &mut rows {
        row.remove(wall);
    }
    rows
}

fn same_results(reference: &Path, dir: &Path) {
    let files = result_files(reference);
    assert_eq!(files, result_files(dir), "the same files");
    for f in &files {
        if f == Path::new("states.csv") {
            assert_eq!(
                states_without_wall_time(reference),
                states_without_wall_time(dir)
            );
        } else {
            let (a, b) = (
                std::fs::read(reference.join(f)).unwrap(),
                std::fs::read(dir.join(f)).unwrap(),
            );
            assert!(a == b, "{} differs", f.display());
        }
    }
}

fn send(signal: &str, pid: u32) {
    let _ = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status();
}

#[test]
fn a_run_killed_at_any_moment_resumes_to_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path());
    let reference = tmp.path().join("reference");
    let t0 = Instant::now();
    let status = Command::new(binary())
        .args(run_args(&config, &reference))
        .status()
        .unwrap();
    assert!(status.success());
    let full = t0.elapsed();
    assert_eq!(states_without_wall_time(&reference).len(), 6);

    // Kill after delays spread over the uninterrupted run's duration, alternating SIGKILL and
    // SIGINT, resuming each time, until a run finishes by itself.
    let dir = tmp.path().join("interrupted");
    let mut kills = 0;
    let mut clean_stops = 0;
    let mut fractions = [0.02, 0.1, 0.25, 0.05, 0.4, 0.15, 0.6, 0.3, 0.8]
        .iter()
        .cycle();
    for attempt in 0..60 {
        let mut child = Command::new(binary())
            .args(run_args(&config, &dir))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Later attempts wait longer, so that the run always ends.
        let delay = full.mul_f64(fractions.next().unwrap() * (1.0 + attempt as f64 / 10.0));
        std::thread::sleep(delay);
        if child.try_wait().unwrap().is_none() {
            if attempt % 2 == 0 {
                child.kill().unwrap();
            } else {
                send("-INT", child.id());
            }
            let output = child.wait_with_output().unwrap();
            if !output.status.success() {
                kills += 1;
                // SIGINT (once the handler is installed) stops with the message and status 130.
                if output.status.code() == Some(130) {
                    let stderr = String::from_utf8_lossy(&output.stderr);
                    assert!(
                        stderr.contains("interrupted (SIGINT)") && stderr.contains("--resume"),
                        "{stderr}"
                    );
                    clean_stops += 1;
                }
                continue;
            }
        } else {
            assert!(child.wait().unwrap().success());
        }
        break;
    }
    assert!(kills >= 3, "only {kills} kills landed before the run ended");
    assert!(clean_stops >= 1, "no SIGINT ended in the clean stop");
    // The interrupted directory ends complete (a last resume finds nothing left to do).
    let status = Command::new(binary())
        .args(run_args(&config, &dir))
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    same_results(&reference, &dir);
    let leftovers: Vec<_> = result_files(&dir)
        .into_iter()
        .filter(|f| f.to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_write_that_fails_is_reported_with_the_file_and_earlier_files_stay_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path());
    let reference = tmp.path().join("reference");
    assert!(Command::new(binary())
        .args(run_args(&config, &reference))
        .status()
        .unwrap()
        .success());
    // The checkpoint grows with every state: a file-size limit just under its final size lets the
    // first states through and makes a later checkpoint write fail (EFBIG, as on a full disk).
    let final_size = std::fs::metadata(reference.join("checkpoint.json"))
        .unwrap()
        .len();
    let limit_kib = final_size / 1024;
    let first_state = std::fs::metadata(reference.join("states/state-000.json"))
        .unwrap()
        .len();
    assert!(first_state < limit_kib * 1024 && final_size > limit_kib * 1024);
    let dir = tmp.path().join("limited");
    let script = format!(
        "trap '' XFSZ; ulimit -f {limit_kib}; exec '{}' {}",
        binary(),
        run_args(&config, &dir)
            .iter()
            .map(|a| format!("'{a}'"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let output = Command::new("bash").args(["-c", &script]).output().unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("cannot write") && stderr.contains("checkpoint.json"),
        "{stderr}"
    );
    assert!(stderr.contains("File too large"), "{stderr}");
    // No file under its final name is half written: every snapshot and the checkpoint read back.
    let record = cohpack::io::rundir::RunRecord::load(&dir).unwrap();
    assert!(!record.rows.is_empty() && record.rows.len() < 6);
    for f in result_files(&dir) {
        if f.extension().is_some_and(|e| e == "json") {
            cohpack::io::snapshot::load(&dir.join(&f)).unwrap();
        }
        assert!(!f.to_string_lossy().contains(".tmp-"), "{}", f.display());
    }
    // Without the limit the run resumes and ends with the same bits.
    assert!(Command::new(binary())
        .args(run_args(&config, &dir))
        .status()
        .unwrap()
        .success());
    same_results(&reference, &dir);
}
