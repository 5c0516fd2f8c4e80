//! The `bench-scaling` command, the scaling report of the criterion benchmarks (`benches/scaling.rs`):
//! how each cost grows with `N`.
//!
//! The bench measures every cost of [`COSTS`] at the sizes of [`SIZES`] (the N = 1400 equilibrium state
//! tiled 1x1, 2x2, 4x4 and 8x8), or at the smaller sizes a cost lists where the largest are prohibitive
//! on a small machine, under the criterion group [`GROUP`] with the ids `<cost>/<N>`. This module reads
//! what criterion wrote, `<criterion dir>/scaling/<cost>/<N>/new/estimates.json` (the slope estimate of
//! a linear sampling run, else the mean of a flat one, in nanoseconds, with its 95 % confidence
//! interval), fits `t = c N^p` by least squares on `(ln N, ln t)`, and writes `scaling.md` (the tables),
//! `scaling.csv` (one row per measurement) and `scaling.svg` / `scaling.png` (log-log plot).
//!
//! The uncertainty of the exponent combines, in quadrature, the scatter of the points about the fitted
//! line (the standard error of an ordinary least-squares slope, defined from three points on) and the
//! confidence intervals of the times themselves, carried through the slope's formula
//! (`var p = sum (x_i - x_mean)^2 s_i^2 / Sxx^2`, `s_i` the half-width of `ln t_i`'s interval / 1.96).
//! Nothing here times anything: the numbers are criterion's.

use crate::io::figures::{Curve, Plot, Style};
use crate::io::snapshot::write_atomic;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Scaling report of the criterion bench `cargo bench --bench scaling`: reads
/// CRITERION/scaling/<cost>/<N>/new/estimates.json, fits cost = c N^p, writes OUT.md, OUT.csv,
/// OUT.svg and OUT.png.
#[derive(clap::Args)]
pub struct BenchScalingArgs {
    /// Criterion's output directory.
    #[arg(long, default_value = "target/criterion")]
    pub criterion: PathBuf,
    /// Stem of the report files.
    #[arg(long, short, default_value = "validation/scaling")]
    pub out: PathBuf,
    /// How loaded the machine was while the bench ran, written into the report's header.
    #[arg(
        long,
        default_value = "shared with other jobs (other builds and runs were going on)"
    )]
    pub conditions: String,
}

/// `cohpack bench-scaling`: read the estimates, write the report and print its tables.
pub fn execute(args: BenchScalingArgs) -> anyhow::Result<()> {
    let scalings = collect(&args.criterion)?;
    let header = scaling_header(&args.conditions, &args.out);
    write_report(&scalings, &args.out, &header)?;
    print!("{}", markdown(&scalings, ""));
    println!("wrote {}.{{md,csv,svg,png}}", args.out.display());
    Ok(())
}

/// The header of `validation/scaling.md`: what measured it, on what.
fn scaling_header(conditions: &str, stem: &Path) -> String {
    let name = stem
        .file_name()
        .map_or("scaling".into(), |n| n.to_string_lossy().to_string());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!(
        "# Cost against N (scaling bench)\n\n\
         Measured by `RAYON_NUM_THREADS=1 cargo bench --bench scaling`, report by \
         `cohpack bench-scaling` (this file, {name}.csv, {name}.svg/.png).\n\n\
         Machine: {cpu}, {cores} cores, {conditions}. Virtual machines' times are noisy, by \
         up to tens of per cent, and the exponents' errors combine the scatter about \
         the fit with criterion's 95 % intervals (src/commands/bench_scaling.rs). Criterion settings are short \
         (10 samples, 3 s of measurement). States: benches/data/rr-p1.json.gz (N = 1400, P* = 1, \
         mu_R = 0.005 a) tiled 1x1, 2x2, 4x4, 8x8.\n"
    )
}

/// The criterion group of the scaling bench.
pub const GROUP: &str = "scaling";

/// The sizes of the scaling bench: the N = 1400 states tiled 1x1, 2x2, 4x4, 8x8.
pub const SIZES: [usize; 4] = [1400, 5600, 22400, 89600];

/// Dynamics steps per measured call of the `dynamics-step` cost.
pub const STEP_BATCH: u64 = 20;

/// FIRE iterations per measured call of the `fire-iteration` cost (the set-up, one neighbour build and
/// one force evaluation, is shared out over them).
pub const FIRE_ITERATIONS: u64 = 20;

/// One measured cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cost {
    /// Criterion function id (`scaling/<id>/<N>`).
    pub id: &'static str,
    /// What is timed, for the report.
    pub what: &'static str,
    /// Operations per measured call (the report gives the time per operation).
    pub per_call: u64,
    /// The sizes measured.
    pub sizes: &'static [usize],
    /// Why the largest sizes are left out, if they are.
    pub cap: Option<&'static str>,
}

/// The costs of the scaling bench, in the order of the report.
pub const COSTS: &[Cost] = &[
    Cost {
        id: "force-full",
        what: "force kernel, full model (rolling resistance and adhesion), one evaluation",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "force-rolling-off",
        what: "force kernel, rolling resistance compiled out (mu_R = 0), same state",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "force-adhesion-off",
        what: "force kernel, adhesion compiled out (F0 = 0), same state",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "force-random-order",
        what: "force kernel, full model, the same state with its disks numbered at random (as a run without the spatial renumbering of `Packing::spatial_order`; the tiled states are in tile order)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "dynamics-step",
        what: "whole dynamics step under the barostat (kicks, drift, Verlet check and rebuild, force loop, cell), `STEP_BATCH` steps per call",
        per_call: STEP_BATCH,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "neighbour-rebuild",
        what: "Verlet list rebuild (cell lists, history carried over)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "stiffness-assembly",
        what: "residual and sparse tangent stiffness values (statics::assemble)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "factorisation",
        what: "numeric sparse LU of the disks' tangent block, symbolic part reused (the LU fallback)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "ldlt-factorisation",
        what: "numeric L D L^T of the symmetric part of the disks' block, values refilled, symbolic part reused (as Newton now)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "newton-setup",
        what: "the symbolic analyses of an increment: pattern, disk-graph AMD, symbolic Cholesky",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "newton-iteration",
        what: "one damped-Newton iteration of a fresh increment (P* 1 -> 1.33), set-up included: L D L^T + GMRES",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "newton-iteration-reused",
        what: "the same iteration of an increment on the last one's pair list: symbolic analyses kept (statics::linear::TangentCache)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "newton-iteration-lu",
        what: "the same iteration with the sparse LU of the true tangent (`LinearSolver::Lu`)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "moduli",
        what: "the relaxed and affine moduli of one state on both branches (statics::moduli::cell_moduli twice)",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "fire-iteration",
        what: "one FIRE 2.0 iteration (mean over 20 per call, set-up included)",
        per_call: FIRE_ITERATIONS,
        sizes: &SIZES,
        cap: None,
    },
    Cost {
        id: "limit-lp",
        what: "limit-load LP, isotropic tension (network, assembly, clarabel)",
        per_call: 1,
        sizes: &[1400, 2800, 5600],
        cap: Some(
            "capped at N = 5600 (2800 = the state tiled 2x1 added), not measured beyond: at the \
             fitted p a solve at N = 22400 would take tens of seconds, 10 samples several minutes on \
             2 shared cores",
        ),
    },
    Cost {
        id: "intensity",
        what: "scattering intensity I(k) up to k = 4 pi / a, FFT route",
        per_call: 1,
        sizes: &SIZES,
        cap: None,
    },
];

/// Why a report cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not a criterion estimates.json: {message}")]
    Malformed { path: String, message: String },
    #[error(
        "no measurement of the scaling bench under {0}: run `cargo bench --bench scaling` first"
    )]
    Empty(String),
    #[error("cannot write {path}: {message}")]
    Write { path: String, message: String },
}

/// A time with its 95 % confidence interval (seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub seconds: f64,
    pub lower: f64,
    pub upper: f64,
    /// `slope` (linear sampling) or `mean` (flat sampling).
    pub statistic: &'static str,
}

impl Estimate {
    /// The same estimate divided by `k` (time per operation of a call of `k` operations).
    pub fn per(&self, k: f64) -> Estimate {
        Estimate {
            seconds: self.seconds / k,
            lower: self.lower / k,
            upper: self.upper / k,
            statistic: self.statistic,
        }
    }
}

/// Parse criterion's `estimates.json` (nanoseconds): the slope if there is one, else the mean.
pub fn parse_estimate(json: &str, origin: &str) -> Result<Estimate, ReportError> {
    let bad = |message: String| ReportError::Malformed {
        path: origin.to_string(),
        message,
    };
    let v: Value = serde_json::from_str(json).map_err(|e| bad(e.to_string()))?;
    let (statistic, e) = match v.get("slope") {
        Some(s) if !s.is_null() => ("slope", s),
        _ => (
            "mean",
            v.get("mean")
                .ok_or_else(|| bad("neither `slope` nor `mean`".into()))?,
        ),
    };
    let number = |x: Option<&Value>, what: &str| {
        x.and_then(Value::as_f64)
            .filter(|x| x.is_finite() && *x > 0.0)
            .ok_or_else(|| {
                bad(format!(
                    "{statistic}.{what} is missing or not a positive number"
                ))
            })
    };
    let ci = e.get("confidence_interval");
    Ok(Estimate {
        seconds: 1e-9 * number(e.get("point_estimate"), "point_estimate")?,
        lower: 1e-9 * number(ci.and_then(|c| c.get("lower_bound")), "lower_bound")?,
        upper: 1e-9 * number(ci.and_then(|c| c.get("upper_bound")), "upper_bound")?,
        statistic,
    })
}

/// Read one `estimates.json`.
pub fn read_estimate(path: &Path) -> Result<Estimate, ReportError> {
    let origin = path.display().to_string();
    let json = std::fs::read_to_string(path).map_err(|source| ReportError::Read {
        path: origin.clone(),
        source,
    })?;
    parse_estimate(&json, &origin)
}

/// A power law `t = c N^p` fitted in log-log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PowerFit {
    pub prefactor: f64,
    pub exponent: f64,
    /// Standard error of the exponent (module docs); `None` when it cannot be estimated (two points
    /// with no interval).
    pub exponent_error: Option<f64>,
    pub points: usize,
}

impl PowerFit {
    pub fn at(&self, n: f64) -> f64 {
        self.prefactor * n.powf(self.exponent)
    }
}

/// Least-squares fit of `ln t = ln c + p ln N` to `(N, t)` points; each point may carry the half-width
/// `sigma` of its `ln t` (standard deviation), carried into the exponent's error (module docs). `None`
/// with fewer than two distinct `N` or a non-positive value.
pub fn fit_power_law(points: &[(f64, f64, f64)]) -> Option<PowerFit> {
    if points
        .iter()
        .any(|&(n, t, s)| !(n > 0.0 && t > 0.0 && n.is_finite() && t.is_finite() && s >= 0.0))
    {
        return None;
    }
    let m = points.len();
    let x: Vec<f64> = points.iter().map(|p| p.0.ln()).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1.ln()).collect();
    let (xm, ym) = (
        x.iter().sum::<f64>() / m as f64,
        y.iter().sum::<f64>() / m as f64,
    );
    let sxx: f64 = x.iter().map(|x| (x - xm).powi(2)).sum();
    if m < 2 || sxx <= 1e-12 {
        return None;
    }
    let sxy: f64 = x.iter().zip(&y).map(|(x, y)| (x - xm) * (y - ym)).sum();
    let p = sxy / sxx;
    let b = ym - p * xm;
    let scatter = (m > 2).then(|| {
        let ssr: f64 = x.iter().zip(&y).map(|(x, y)| (y - b - p * x).powi(2)).sum();
        ssr / (m as f64 - 2.0) / sxx
    });
    let measured: f64 = x
        .iter()
        .zip(points)
        .map(|(x, q)| (x - xm).powi(2) * q.2 * q.2)
        .sum::<f64>()
        / (sxx * sxx);
    let exponent_error = match scatter {
        Some(v) => Some((v + measured).sqrt()),
        None if measured > 0.0 => Some(measured.sqrt()),
        None => None,
    };
    Some(PowerFit {
        prefactor: b.exp(),
        exponent: p,
        exponent_error,
        points: m,
    })
}

/// The measurements of one cost and their fit.
#[derive(Clone, Debug)]
pub struct CostScaling {
    pub cost: Cost,
    /// `(N, time per operation)` of the sizes found.
    pub measured: Vec<(usize, Estimate)>,
    /// Sizes of the cost's list with no estimates.json.
    pub missing: Vec<usize>,
    pub fit: Option<PowerFit>,
}

/// `ln t`'s standard deviation from a 95 % interval.
fn log_sigma(e: &Estimate) -> f64 {
    (e.upper.ln() - e.lower.ln()).abs() / (2.0 * 1.96)
}

/// Read every cost of [`COSTS`] from `criterion_dir` (usually `target/criterion`) and fit it.
pub fn collect(criterion_dir: &Path) -> Result<Vec<CostScaling>, ReportError> {
    let mut out = Vec::new();
    for cost in COSTS {
        let mut measured = Vec::new();
        let mut missing = Vec::new();
        for &n in cost.sizes {
            let path = estimates_path(criterion_dir, cost.id, n);
            if path.exists() {
                measured.push((n, read_estimate(&path)?.per(cost.per_call as f64)));
            } else {
                missing.push(n);
            }
        }
        let points: Vec<(f64, f64, f64)> = measured
            .iter()
            .map(|(n, e)| (*n as f64, e.seconds, log_sigma(e)))
            .collect();
        let fit = fit_power_law(&points);
        out.push(CostScaling {
            cost: *cost,
            measured,
            missing,
            fit,
        });
    }
    if out.iter().all(|c| c.measured.is_empty()) {
        return Err(ReportError::Empty(criterion_dir.display().to_string()));
    }
    Ok(out)
}

/// Where criterion writes the estimates of `scaling/<id>/<n>`.
pub fn estimates_path(criterion_dir: &Path, id: &str, n: usize) -> PathBuf {
    criterion_dir
        .join(GROUP)
        .join(id)
        .join(n.to_string())
        .join("new")
        .join("estimates.json")
}

/// A time in engineering units.
pub fn format_time(s: f64) -> String {
    if s >= 1.0 {
        format!("{s:.3} s")
    } else if s >= 1e-3 {
        format!("{:.3} ms", s * 1e3)
    } else if s >= 1e-6 {
        format!("{:.3} us", s * 1e6)
    } else {
        format!("{:.2} ns", s * 1e9)
    }
}

fn format_exponent(fit: &Option<PowerFit>) -> String {
    match fit {
        Some(f) => match f.exponent_error {
            Some(e) => format!("{:.3} ± {:.3}", f.exponent, e),
            None => format!("{:.3} (no error: 2 points)", f.exponent),
        },
        None => "not fitted (fewer than 2 sizes)".into(),
    }
}

/// The Markdown report (`header` goes first: command, machine, caveats).
pub fn markdown(scalings: &[CostScaling], header: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{header}");
    let _ = writeln!(s, "## Exponents: cost = c N^p\n");
    let _ = writeln!(s, "| cost | sizes measured | p ± err | c (s) | note |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in scalings {
        let sizes: Vec<String> = c.measured.iter().map(|(n, _)| n.to_string()).collect();
        let mut note = c.cost.cap.unwrap_or("").to_string();
        if !c.missing.is_empty() {
            let m: Vec<String> = c.missing.iter().map(|n| n.to_string()).collect();
            if !note.is_empty() {
                note.push_str("; ");
            }
            let _ = write!(note, "not measured at N = {}", m.join(", "));
        }
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            c.cost.id,
            sizes.join(", "),
            format_exponent(&c.fit),
            c.fit.map_or("-".into(), |f| format!("{:.3e}", f.prefactor)),
            note
        );
    }
    s.push_str(&skipping_table(scalings));
    let _ = writeln!(s, "\n## Times\n");
    let _ = writeln!(
        s,
        "Time per operation (criterion's {{slope | mean}} estimate, 95 % interval), and per particle \
         (time / N); particles per second = N / time.\n"
    );
    let _ = writeln!(
        s,
        "| cost | N | time | 95 % interval | per particle | particles/s | statistic |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for c in scalings {
        for (n, e) in &c.measured {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} – {} | {} | {:.3e} | {} |",
                c.cost.id,
                n,
                format_time(e.seconds),
                format_time(e.lower),
                format_time(e.upper),
                format_time(e.seconds / *n as f64),
                *n as f64 / e.seconds,
                e.statistic
            );
        }
    }
    let _ = writeln!(s, "\n## What each cost times\n");
    for c in scalings {
        let _ = writeln!(s, "- `{}`: {}", c.cost.id, c.cost.what);
    }
    s
}

/// The force kernel with a piece of physics compiled out beside the full model, size by size: the
/// gain `1 - t_off / t_full` (negative: slower without it).
fn skipping_table(scalings: &[CostScaling]) -> String {
    let find = |id: &str| scalings.iter().find(|c| c.cost.id == id);
    let (Some(full), Some(rolling), Some(adhesion)) = (
        find("force-full"),
        find("force-rolling-off"),
        find("force-adhesion-off"),
    ) else {
        return String::new();
    };
    if rolling.measured.is_empty() && adhesion.measured.is_empty() {
        return String::new();
    }
    let at = |c: &CostScaling, n: usize| c.measured.iter().find(|m| m.0 == n).map(|m| m.1);
    let mut s = String::from(
        "\n## Force kernel: what skipping a piece of physics saves (same state)\n\n\
         | N | full model | rolling off | gain | adhesion off | gain |\n|---|---|---|---|---|---|\n",
    );
    for (n, f) in &full.measured {
        let cell = |other: Option<Estimate>| match other {
            Some(o) => (
                format_time(o.seconds),
                format!("{:+.0} %", 100.0 * (1.0 - o.seconds / f.seconds)),
            ),
            None => ("-".into(), "-".into()),
        };
        let (r, rg) = cell(at(rolling, *n));
        let (a, ag) = cell(at(adhesion, *n));
        let _ = writeln!(
            s,
            "| {n} | {} | {r} | {rg} | {a} | {ag} |",
            format_time(f.seconds)
        );
    }
    s
}

/// One CSV row per measurement.
pub fn csv(scalings: &[CostScaling]) -> String {
    let mut s = String::from(
        "cost,n,seconds,lower,upper,per_particle_seconds,statistic,exponent,exponent_error\n",
    );
    for c in scalings {
        for (n, e) in &c.measured {
            let _ = writeln!(
                s,
                "{},{},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{}",
                c.cost.id,
                n,
                e.seconds,
                e.lower,
                e.upper,
                e.seconds / *n as f64,
                e.statistic,
                c.fit
                    .map_or(String::new(), |f| format!("{:.4}", f.exponent)),
                c.fit
                    .and_then(|f| f.exponent_error)
                    .map_or(String::new(), |x| format!("{x:.4}")),
            );
        }
    }
    s
}

/// Write `stem.md`, `stem.csv`, `stem.svg`, `stem.png`.
pub fn write_report(
    scalings: &[CostScaling],
    stem: &Path,
    header: &str,
) -> Result<(), ReportError> {
    let with_ext = |ext: &str| {
        let mut name = stem.as_os_str().to_owned();
        name.push(ext);
        PathBuf::from(name)
    };
    let write = |path: PathBuf, text: String| {
        write_atomic(&path, text.as_bytes()).map_err(|e| ReportError::Write {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    };
    write(with_ext(".md"), markdown(scalings, header))?;
    write(with_ext(".csv"), csv(scalings))?;
    let mut curves = Vec::new();
    for (k, c) in scalings.iter().enumerate() {
        if c.measured.is_empty() {
            continue;
        }
        // The palette's last colour (grey) is kept for backgrounds.
        let color = k % 8;
        let label = match c.fit {
            Some(f) => format!("{} (p = {:.2})", c.cost.id, f.exponent),
            None => c.cost.id.to_string(),
        };
        curves.push(Curve {
            label,
            points: c
                .measured
                .iter()
                .map(|(n, e)| (*n as f64, e.seconds))
                .collect(),
            errors: None,
            style: if k < 8 {
                Style::LineMarkers
            } else {
                Style::Markers
            },
            color,
        });
        if let Some(f) = c.fit {
            let (lo, hi) = (
                c.measured[0].0 as f64,
                c.measured[c.measured.len() - 1].0 as f64,
            );
            curves.push(Curve {
                label: String::new(),
                points: vec![(lo, f.at(lo)), (hi, f.at(hi))],
                errors: None,
                style: Style::Dashed,
                color,
            });
        }
    }
    Plot {
        title: "cohpack: cost against N (dashed: fit c N^p)",
        x_label: "N (disks)",
        y_label: "time per operation (s)",
        log_x: true,
        log_y: true,
        curves: &curves,
    }
    .save(stem)
    .map_err(|e| ReportError::Write {
        path: e.path,
        message: e.message,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_an_exact_power_law() {
        let pts: Vec<(f64, f64, f64)> = SIZES
            .iter()
            .map(|&n| (n as f64, 3e-8 * (n as f64).powf(1.25), 0.0))
            .collect();
        let f = fit_power_law(&pts).unwrap();
        assert!((f.exponent - 1.25).abs() < 1e-12);
        assert!((f.prefactor / 3e-8 - 1.0).abs() < 1e-9);
        assert!(f.exponent_error.unwrap() < 1e-9);
        assert!((f.at(1e4) / (3e-8 * 1e5) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn fit_error_matches_the_textbook_slope_error() {
        // ln t = p ln N + b with alternating residuals +-d: SSR = 4 d^2 over 4 points.
        let d: f64 = 0.05;
        let pts: Vec<(f64, f64, f64)> = SIZES
            .iter()
            .enumerate()
            .map(|(k, &n)| {
                let sign: f64 = if k % 3 == 0 { 1.0 } else { -1.0 };
                (n as f64, (n as f64).powi(1) * 1e-7 * (sign * d).exp(), 0.0)
            })
            .collect();
        let f = fit_power_law(&pts).unwrap();
        let x: Vec<f64> = SIZES.iter().map(|&n| (n as f64).ln()).collect();
        let y: Vec<f64> = pts.iter().map(|p| p.1.ln()).collect();
        let xm = x.iter().sum::<f64>() / 4.0;
        let ym = y.iter().sum::<f64>() / 4.0;
        let sxx: f64 = x.iter().map(|x| (x - xm).powi(2)).sum();
        let p = x
            .iter()
            .zip(&y)
            .map(|(x, y)| (x - xm) * (y - ym))
            .sum::<f64>()
            / sxx;
        let ssr: f64 = x
            .iter()
            .zip(&y)
            .map(|(x, y)| (y - ym - p * (x - xm)).powi(2))
            .sum();
        assert!((f.exponent - p).abs() < 1e-12);
        let se = (ssr / 2.0 / sxx).sqrt();
        assert!((f.exponent_error.unwrap() - se).abs() < 1e-12);
    }

    #[test]
    fn two_points_carry_their_intervals_into_the_exponent() {
        let s = 0.1;
        let f = fit_power_law(&[(1000.0, 1.0, s), (4000.0, 4.0, s)]).unwrap();
        assert!((f.exponent - 1.0).abs() < 1e-12);
        // var p = 2 (dx/2)^2 s^2 / (2 (dx/2)^2)^2 = 2 s^2 / dx^2.
        let dx = 4f64.ln();
        assert!((f.exponent_error.unwrap() - (2.0f64).sqrt() * s / dx).abs() < 1e-12);
        assert!(fit_power_law(&[(1000.0, 1.0, 0.0), (4000.0, 4.0, 0.0)])
            .unwrap()
            .exponent_error
            .is_none());
        assert!(fit_power_law(&[(1000.0, 1.0, 0.0)]).is_none());
        assert!(fit_power_law(&[(1000.0, -1.0, 0.0), (2000.0, 1.0, 0.0)]).is_none());
    }

    #[test]
    fn skipping_table_sets_the_variants_beside_the_full_model() {
        let e = |seconds: f64| Estimate {
            seconds,
            lower: seconds,
            upper: seconds,
            statistic: "mean",
        };
        let scaling = |id: &str, t: f64| CostScaling {
            cost: *COSTS.iter().find(|c| c.id == id).unwrap(),
            measured: vec![(1400, e(t))],
            missing: vec![],
            fit: None,
        };
        let s = vec![
            scaling("force-full", 1e-4),
            scaling("force-rolling-off", 0.8e-4),
            scaling("force-adhesion-off", 1.1e-4),
        ];
        let md = markdown(&s, "");
        assert!(md.contains("| 1400 | 100.000 us | 80.000 us | +20 % | 110.000 us | -10 % |"));
    }

    const LINEAR: &str = r#"{"mean":{"confidence_interval":{"confidence_level":0.95,"lower_bound":1050.0,"upper_bound":1150.0},"point_estimate":1100.0,"standard_error":20.0},"median":{"confidence_interval":{"confidence_level":0.95,"lower_bound":1000.0,"upper_bound":1200.0},"point_estimate":1090.0,"standard_error":30.0},"median_abs_dev":{"confidence_interval":{"confidence_level":0.95,"lower_bound":1.0,"upper_bound":5.0},"point_estimate":3.0,"standard_error":1.0},"slope":{"confidence_interval":{"confidence_level":0.95,"lower_bound":990.0,"upper_bound":1010.0},"point_estimate":1000.0,"standard_error":5.0},"std_dev":{"confidence_interval":{"confidence_level":0.95,"lower_bound":10.0,"upper_bound":50.0},"point_estimate":30.0,"standard_error":10.0}}"#;

    #[test]
    fn estimates_prefer_the_slope_then_the_mean() {
        let e = parse_estimate(LINEAR, "fixture").unwrap();
        assert_eq!(e.statistic, "slope");
        assert!((e.seconds - 1e-6).abs() < 1e-18);
        assert!((e.lower - 0.99e-6).abs() < 1e-18 && (e.upper - 1.01e-6).abs() < 1e-18);
        let flat = LINEAR.replace(
            r#""slope":{"confidence_interval":{"confidence_level":0.95,"lower_bound":990.0,"upper_bound":1010.0},"point_estimate":1000.0,"standard_error":5.0}"#,
            r#""slope":null"#,
        );
        let e = parse_estimate(&flat, "fixture").unwrap();
        assert_eq!(e.statistic, "mean");
        assert!((e.seconds - 1.1e-6).abs() < 1e-18);
        let err = parse_estimate("{\"median\":{}}", "bad.json").unwrap_err();
        assert!(err.to_string().contains("bad.json"));
    }

    #[test]
    fn a_report_from_estimates_on_disk() {
        let dir = tempfile::tempdir().unwrap();
        // t = 2e-9 N^1.1 s for the force kernel at all four sizes, nothing else.
        for &n in &SIZES {
            let ns = 2.0 * (n as f64).powf(1.1);
            let json = format!(
                r#"{{"mean":{{"confidence_interval":{{"confidence_level":0.95,"lower_bound":{},"upper_bound":{}}},"point_estimate":{},"standard_error":1.0}},"slope":null}}"#,
                0.99 * ns,
                1.01 * ns,
                ns
            );
            let path = estimates_path(dir.path(), "force-full", n);
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, json).unwrap();
        }
        let s = collect(dir.path()).unwrap();
        let force = &s[0];
        assert_eq!(force.cost.id, "force-full");
        let f = force.fit.unwrap();
        assert!((f.exponent - 1.1).abs() < 1e-9);
        assert!(f.exponent_error.unwrap() < 0.01);
        assert!(s[1].measured.is_empty() && s[1].fit.is_none());
        let stem = dir.path().join("scaling");
        write_report(&s, &stem, "# test\n").unwrap();
        let md = std::fs::read_to_string(dir.path().join("scaling.md")).unwrap();
        assert!(md.contains("| force-full | 1400, 5600, 22400, 89600 | 1.100 ± 0.00"));
        assert!(md.contains("not measured at N = 1400, 5600, 22400, 89600"));
        assert!(!md.contains("what skipping"));
        let csv = std::fs::read_to_string(dir.path().join("scaling.csv")).unwrap();
        assert_eq!(csv.lines().count(), 5);
        assert!(dir.path().join("scaling.svg").exists() && dir.path().join("scaling.png").exists());
        assert!(matches!(
            collect(&dir.path().join("nothing")),
            Err(ReportError::Empty(_))
        ));
    }
}
