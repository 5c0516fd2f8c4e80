//! The `moduli` command: the elastic moduli of every saved state of a run, or of every sample of an
//! ensemble ([`crate::statics::moduli`]: the cell's stiffness with the disks relaxed, the Schur
//! complement of the tangent, beside the affine value; both branches of the contacts at their caps).
//!
//! Each state is first refined by Newton at its `P*` to `--refine` (a precise equilibrium: the
//! moduli are derivatives at an equilibrium), then condensed; with `--probe` each is also checked by
//! the strain probe (`+-delta` on each axis, Newton to the refine tolerance). Writes `DIR/moduli.csv`
//! and the figure `DIR/moduli.svg/.png` (the relaxed and affine bulk moduli, `C11`, `C22` and `C66`
//! against `P*` in log-log, loading and unloading states apart). `C66` is the fixed cell's under a
//! simple shear of its periodic images, condensed the same way; `--probe` checks it by the static
//! shear probe (the images sheared by `+-delta`).

use crate::commands::RunDir;
use crate::io::figures::{Curve, Plot, Style};
use crate::io::rundir::{is_ensemble, load_state, sample_dirs, RunError, RunRecord};
use crate::io::table::write_csv;
use crate::model::Load;
use crate::statics::assemble::StaticProblem;
use crate::statics::moduli::{
    bulk, cell_moduli, dynamic_probe_moduli, probe_moduli, probe_shear_modulus, Branch, CellModuli,
};
use crate::statics::newton::{solve_increment, NewtonOutcome, NewtonParams};
use anyhow::Context;
use std::path::Path;
use std::time::Instant;

/// Elastic moduli of every saved state (condensed tangent, affine value, both branches of the contacts
/// at their caps): writes RUN_DIR/moduli.csv and moduli.svg/.png (for an ensemble, each sample's).
#[derive(clap::Args)]
pub struct ModuliArgs {
    #[command(flatten)]
    pub run: RunDir,
    /// Refine each state by Newton at its P* to this relative tolerance first (0: as saved).
    #[arg(long, default_value_t = 1e-10)]
    pub refine: f64,
    /// Check each state with the strain probes (+-delta on each axis and in shear, Newton, stress
    /// difference).
    #[arg(long)]
    pub probe: bool,
    /// Strain of the probe (an unloaded state has contacts at the kink of the law, zero overlap, within
    /// strains of 1e-7: the probe's linear range is smaller there).
    #[arg(long, default_value_t = 1e-8)]
    pub delta: f64,
    /// Also check each state with the dynamic probe: the strain +-DELTA reached at a constant rate over
    /// one T0 by the DEM, the fixed cell then equilibrated to --dynamic-tolerance (slow: minutes a
    /// state at N = 1400).
    #[arg(long, value_name = "DELTA")]
    pub dynamic_probe: Option<f64>,
    /// Equilibrium criterion of the dynamic probe (largest net force relative to F0). With a probe
    /// of 1e-7 the N = 1400 states reach 1e-8 in about a minute each.
    #[arg(long, default_value_t = 1e-8)]
    pub dynamic_tolerance: f64,
    /// Longest relaxation of the dynamic probe, in T0, for each of its four strains.
    #[arg(long, default_value_t = 500.0)]
    pub dynamic_time: f64,
    /// Only these states (indices of states.csv, comma-separated); default every state.
    #[arg(long, value_delimiter = ',')]
    pub states: Vec<usize>,
}

/// Columns of `moduli.csv` (the relaxed moduli on the loading branch first; units of `F0/a`).
pub const MODULI_COLUMNS: [&str; 30] = [
    "index",
    "stage",
    "p_star",
    "solid_fraction",
    "z",
    "c11",
    "c22",
    "c12",
    "c21",
    "bulk",
    "c66",
    "shear",
    "c11_affine",
    "c22_affine",
    "c12_affine",
    "bulk_affine",
    "c66_affine",
    "c11_elastic",
    "c22_elastic",
    "c12_elastic",
    "bulk_elastic",
    "c66_elastic",
    "probe_misfit",
    "c66_probe_misfit",
    "dynamic_probe_misfit",
    "refined_residual",
    "floppy_modes",
    "stability",
    "refined",
    "wall_s",
];

/// The moduli of one state.
#[derive(Clone, Debug)]
pub struct StateModuli {
    pub index: usize,
    pub stage: String,
    pub p_star: f64,
    pub solid_fraction: f64,
    pub z: f64,
    pub loading: CellModuli,
    pub elastic: CellModuli,
    /// Largest `|C_probe - C|` over the four entries, relative to the largest `|C|` (NaN: a probe's
    /// Newton did not converge).
    pub probe_misfit: Option<f64>,
    /// `|C66_probe - C66| / |C66|` by the shear probe.
    pub c66_probe_misfit: Option<f64>,
    /// The same for the dynamic probe.
    pub dynamic_probe_misfit: Option<f64>,
    pub refined: bool,
    pub refined_residual: f64,
    pub floppy_modes: Option<usize>,
    pub stability: Option<String>,
    pub wall_s: f64,
}

impl StateModuli {
    fn cells(&self) -> Vec<String> {
        let e = |x: f64| format!("{x:.6e}");
        let (c, a, el) = (
            &self.loading.relaxed,
            &self.loading.affine,
            &self.elastic.relaxed,
        );
        vec![
            self.index.to_string(),
            self.stage.clone(),
            format!("{:.6}", self.p_star),
            format!("{:.6}", self.solid_fraction),
            format!("{:.4}", self.z),
            e(c[0][0]),
            e(c[1][1]),
            e(c[0][1]),
            e(c[1][0]),
            e(bulk(c)),
            e(self.loading.c66),
            e(isotropic_shear(c, self.loading.c66)),
            e(a[0][0]),
            e(a[1][1]),
            e(a[0][1]),
            e(bulk(a)),
            e(self.loading.c66_affine),
            e(el[0][0]),
            e(el[1][1]),
            e(el[0][1]),
            e(bulk(el)),
            e(self.elastic.c66),
            self.probe_misfit
                .map_or(String::new(), |m| format!("{m:.3e}")),
            self.c66_probe_misfit
                .map_or(String::new(), |m| format!("{m:.3e}")),
            self.dynamic_probe_misfit
                .map_or(String::new(), |m| format!("{m:.3e}")),
            format!("{:.3e}", self.refined_residual),
            self.floppy_modes.map_or(String::new(), |f| f.to_string()),
            self.stability.clone().unwrap_or_default(),
            self.refined.to_string(),
            format!("{:.3}", self.wall_s),
        ]
    }
}

/// The isotropic shear modulus of a 2D modulus matrix and its `C66`:
/// `((C11 + C22) / 2 - (C12 + C21) / 2) / 4 + C66 / 2` (the mean of the pure-shear stiffnesses over
/// the directions; `mu` itself for an isotropic medium).
pub fn isotropic_shear(c: &[[f64; 2]; 2], c66: f64) -> f64 {
    0.25 * (0.5 * (c[0][0] + c[1][1]) - 0.5 * (c[0][1] + c[1][0])) + 0.5 * c66
}

/// `cohpack moduli`: the moduli of every state of a run (or of each sample of an ensemble).
pub fn execute(args: ModuliArgs) -> anyhow::Result<()> {
    if !(args.refine.is_finite() && args.refine >= 0.0) {
        anyhow::bail!("--refine: expected a tolerance >= 0, got {}", args.refine);
    }
    if !(args.delta.is_finite() && args.delta > 0.0) {
        anyhow::bail!("--delta: expected a strain > 0, got {}", args.delta);
    }
    if let Some(d) = args.dynamic_probe {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!("--dynamic-probe: expected a strain > 0, got {d}");
        }
    }
    if !(args.dynamic_tolerance.is_finite() && args.dynamic_tolerance > 0.0) {
        anyhow::bail!(
            "--dynamic-tolerance: expected a tolerance > 0, got {}",
            args.dynamic_tolerance
        );
    }
    if !(args.dynamic_time.is_finite() && args.dynamic_time > 0.0) {
        anyhow::bail!(
            "--dynamic-time: expected a time > 0 (T0), got {}",
            args.dynamic_time
        );
    }
    let dir = &args.run.run;
    let dirs = if is_ensemble(dir) {
        sample_dirs(dir)?.into_iter().map(|(_, d)| d).collect()
    } else {
        vec![dir.clone()]
    };
    for d in dirs {
        let t0 = Instant::now();
        let states = state_moduli(&d, &args)
            .with_context(|| format!("moduli of the states of {}", d.display()))?;
        for s in &states {
            println!(
                "{} state {:>3} {} P* = {:.4}: Phi = {:.4}, B = {:.4e} (affine {:.4e}, elastic branch {:.4e}) F0/a, C11 = {:.4e}, C22 = {:.4e}, C12 = {:.4e}, C66 = {:.4e}{}{}{}",
                d.display(),
                s.index,
                s.stage,
                s.p_star,
                s.solid_fraction,
                bulk(&s.loading.relaxed),
                bulk(&s.loading.affine),
                bulk(&s.elastic.relaxed),
                s.loading.relaxed[0][0],
                s.loading.relaxed[1][1],
                s.loading.relaxed[0][1],
                s.loading.c66,
                s.probe_misfit
                    .map_or(String::new(), |m| format!(", probe misfit {m:.2e}")),
                s.c66_probe_misfit
                    .map_or(String::new(), |m| format!(", C66 probe misfit {m:.2e}")),
                s.dynamic_probe_misfit
                    .map_or(String::new(), |m| format!(", dynamic probe misfit {m:.2e}"))
            );
        }
        write_moduli(&d, &states)?;
        println!(
            "{}: {} states in {:.1} s",
            d.join("moduli.csv").display(),
            states.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// The moduli of every saved state of the run in `dir` (module docs).
pub fn state_moduli(dir: &Path, args: &ModuliArgs) -> Result<Vec<StateModuli>, RunError> {
    let record = RunRecord::load(dir)?;
    let law = record.config.law.params();
    let fail = |index: usize, message: String| RunError::Input {
        path: dir.join("states").display().to_string(),
        message: format!("state {index}: {message}"),
    };
    let mut out = Vec::new();
    for &k in &args.states {
        if k >= record.rows.len() {
            return Err(RunError::Input {
                path: dir.join("states.csv").display().to_string(),
                message: format!(
                    "--states: there is no state {k} (the run has {})",
                    record.rows.len()
                ),
            });
        }
    }
    let chosen = record
        .rows
        .iter()
        .filter(|r| args.states.is_empty() || args.states.contains(&r.index));
    for row in chosen {
        let t0 = Instant::now();
        let saved = load_state(dir, row.index)?;
        let load = Load::Isotropic {
            pressure: row.p_star,
        };
        let problem = StaticProblem::new(law, load, &saved, 0.05);
        let (packing, refined, refined_residual) = if args.refine > 0.0 {
            let (q, report) = solve_increment(&problem, args.refine, &NewtonParams::default());
            if report.outcome == NewtonOutcome::Converged {
                (problem.packing_at(&q), true, report.relative_residual)
            } else {
                let zero = vec![0.0; problem.dofs()];
                let before = crate::statics::newton::relative_residual(&problem, &zero);
                (saved, false, before)
            }
        } else {
            let zero = vec![0.0; problem.dofs()];
            let before = crate::statics::newton::relative_residual(&problem, &zero);
            (saved, false, before)
        };
        let loading =
            cell_moduli(&law, &packing, Branch::Loading).map_err(|e| fail(row.index, e))?;
        let elastic =
            cell_moduli(&law, &packing, Branch::Elastic).map_err(|e| fail(row.index, e))?;
        let misfit = |probe: Result<[[f64; 2]; 2], String>| match probe {
            Ok(probe) => {
                let c = &loading.relaxed;
                let scale = c.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
                let worst = (0..4)
                    .map(|k| (probe[k / 2][k % 2] - c[k / 2][k % 2]).abs())
                    .fold(0.0, f64::max);
                worst / scale
            }
            Err(_) => f64::NAN,
        };
        let tolerance = if args.refine > 0.0 {
            args.refine
        } else {
            1e-10
        };
        let probe_misfit = args
            .probe
            .then(|| misfit(probe_moduli(&law, &packing, args.delta, tolerance)));
        let c66_probe_misfit = args.probe.then(|| {
            probe_shear_modulus(&law, &packing, args.delta, tolerance)
                .map_or(f64::NAN, |g| (g - loading.c66).abs() / loading.c66.abs())
        });
        let dynamics = record.config.dynamics;
        let dynamic_probe_misfit = args.dynamic_probe.map(|delta| {
            misfit(dynamic_probe_moduli(
                &law,
                &dynamics,
                &packing,
                delta,
                args.dynamic_tolerance,
                args.dynamic_time,
            ))
        });
        out.push(StateModuli {
            index: row.index,
            stage: row.stage.clone(),
            p_star: row.p_star,
            solid_fraction: packing.solid_fraction(),
            z: row.z,
            loading,
            elastic,
            probe_misfit,
            c66_probe_misfit,
            dynamic_probe_misfit,
            refined,
            refined_residual,
            floppy_modes: row.stability.map(|s| s.floppy_modes),
            stability: row
                .stability
                .map(|s| format!("{:?}", s.verdict).to_lowercase()),
            wall_s: t0.elapsed().as_secs_f64(),
        });
    }
    Ok(out)
}

/// Write `DIR/moduli.csv` and the figure `DIR/moduli.svg/.png`.
pub fn write_moduli(dir: &Path, states: &[StateModuli]) -> anyhow::Result<()> {
    let rows: Vec<Vec<String>> = states.iter().map(StateModuli::cells).collect();
    write_csv(&dir.join("moduli.csv"), &MODULI_COLUMNS, &rows)?;
    let mut curves = Vec::new();
    for (stage, dashed) in [("consolidation", false), ("unloading", true)] {
        let of = |f: &dyn Fn(&StateModuli) -> f64| -> Vec<(f64, f64)> {
            states
                .iter()
                .filter(|s| s.stage == stage || (stage == "consolidation" && s.stage == "assembly"))
                .map(|s| (s.p_star, f(s)))
                .filter(|(_, y)| *y > 0.0)
                .collect()
        };
        let style = if dashed {
            Style::Dashed
        } else {
            Style::LineMarkers
        };
        let series = [
            ("B relaxed", of(&|s| bulk(&s.loading.relaxed)), 0),
            ("B affine", of(&|s| bulk(&s.loading.affine)), 1),
            ("C11 relaxed", of(&|s| s.loading.relaxed[0][0]), 2),
            ("C22 relaxed", of(&|s| s.loading.relaxed[1][1]), 3),
            ("C66 relaxed", of(&|s| s.loading.c66), 4),
        ];
        for (label, points, color) in series {
            if !points.is_empty() {
                curves.push(Curve {
                    label: format!("{label}, {stage}"),
                    points,
                    errors: None,
                    style,
                    color,
                });
            }
        }
    }
    Plot {
        title: "Elastic moduli of the cell",
        x_label: "P* = a P / F0",
        y_label: "modulus (F0 / a)",
        log_x: true,
        log_y: true,
        curves: &curves,
    }
    .save(&dir.join("moduli"))?;
    Ok(())
}
