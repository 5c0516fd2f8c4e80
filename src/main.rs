//! The `cohpack` command line: subcommands map one-to-one onto the library's pieces.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use cohpack::commands::run::{run, run_unloading, RunOptions, SampleSummary};
use cohpack::commands::summary::{summarize, Reference};
use cohpack::io::config::Config;
use cohpack::io::rundir::RunRecord;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "cohpack",
    version,
    about = "2D cohesive granular packings: aggregation, consolidation, equilibrium"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the protocol of a config: gas, aggregation, assembly, consolidation (and unloading).
    /// Without CONFIG it runs the built-in quick scenario.
    Run {
        /// A TOML config (see configs/ and README.md for the keys).
        config: Option<PathBuf>,
        /// Output directory.
        #[arg(long, short)]
        out: PathBuf,
        /// Override a config key: --set section.key=value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Continue the run in --out from its last checkpoint.
        #[arg(long)]
        resume: bool,
        /// The equilibrator: dynamic (the DEM ramp), static (Newton with relaxation fallback) or fire
        /// (FIRE 2.0); same as --set equilibrium.solver=...
        #[arg(long)]
        solver: Option<String>,
        /// No progress lines.
        #[arg(long, short)]
        quiet: bool,
        /// Run sample K of the ensemble alone, into OUT/sample-K (the same bits as in the whole
        /// ensemble run; join the jobs with `cohpack merge`).
        #[arg(long, value_name = "K")]
        sample: Option<usize>,
        /// Start after the aggregation, from the aggregate of another run (its `aggregated.json`, or
        /// the sample directory holding it) instead of drawing and aggregating the gas: variants of
        /// the assembly and consolidation then start from the same aggregate. Only with one sample
        /// (`sample.samples = 1` or `--sample K`).
        #[arg(long, value_name = "PATH", conflicts_with = "resume")]
        from_aggregate: Option<PathBuf>,
    },
    /// Run time against error: the consolidation ramp with several solvers and tolerances from one
    /// assembled state, each compared with a tightly converged static reference (DIR/tradeoff.csv), and
    /// the residual against wall time of one pressure step (DIR/step-trace.csv).
    Tradeoff {
        /// A TOML config (default: the built-in quick scenario).
        config: Option<PathBuf>,
        #[arg(long, short)]
        out: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// A variant SOLVER:TOLERANCE[:RATE] (repeatable; default: three strain-rate caps and two
        /// tolerances of the dynamic ramp, three tolerances of the static solver).
        #[arg(long = "variant", value_name = "SOLVER:TOL[:RATE]")]
        variants: Vec<String>,
        /// Tolerance of the static reference.
        #[arg(long, default_value_t = 1e-8)]
        reference_tolerance: f64,
        /// Last pressure of the ramp (default: protocol.final_pressure).
        #[arg(long)]
        until: Option<f64>,
        /// Trace the step from the reference state nearest this P* (0: no trace).
        #[arg(long, default_value_t = 1.0)]
        trace_from: f64,
        /// Simulated time (T0) the dynamic ramp and FIRE spend at most on the traced step.
        #[arg(long, default_value_t = 300.0)]
        trace_budget: f64,
        #[arg(long)]
        resume: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Analyse a finished run or ensemble: structure, scattering, fits and figures into RUN_DIR/analysis/.
    Analyze {
        /// A run directory, or an ensemble directory (sample-K/ subdirectories).
        run: PathBuf,
        /// Pressure window of the regime-II fit (Eq. 1): MIN,MAX.
        #[arg(long, value_name = "MIN,MAX", default_value = "0.02,0.2")]
        eq1_window: String,
        /// Tables only, no figures.
        #[arg(long)]
        no_figures: bool,
    },
    /// Join sample directories (ensembles run apart, e.g. with --sample K) into one ensemble directory.
    Merge {
        /// Ensemble or run directories to join.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The ensemble directory to write.
        #[arg(long, short)]
        out: PathBuf,
        /// A config key (`section.key`) that may differ between the samples besides sample.n, samples and
        /// seed (repeatable); each sample's value is printed and kept in merge.json.
        #[arg(long, value_name = "KEY")]
        allow: Vec<String>,
    },
    /// Validation report: analyse runs or ensembles and set Phi after assembly and the Eq. 3 fit
    /// parameters beside the reference values (e.g. validation/paper.toml, Table 2).
    Table2 {
        /// Run or ensemble directories (each analysed into its analysis/).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// The Markdown report to write (e.g. validation/table2.md).
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        reference: PathBuf,
        /// Label of each run (default: the directory name).
        #[arg(long = "label")]
        labels: Vec<String>,
        #[arg(long, value_name = "MIN,MAX", default_value = "0.02,0.2")]
        eq1_window: String,
    },
    /// Unload a saved state of a run: decrease P* step by step (the run's steps per decade) down to --to.
    Unload {
        /// The run directory holding the state.
        run: PathBuf,
        /// Index of the state to start from (the `index` column of states.csv).
        #[arg(long)]
        state: usize,
        /// Last pressure P* of the unloading ramp.
        #[arg(long)]
        to: f64,
        /// Output directory of the unloading run.
        #[arg(long, short)]
        out: PathBuf,
        /// Continue an unloading run in --out.
        #[arg(long)]
        resume: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Stability of every equilibrium state of a run (the lowest eigenvalues of the symmetric tangent
    /// stiffness: dense up to --max-dofs unknowns, sparse above): writes RUN_DIR/stability.csv.
    Stability {
        run: PathBuf,
        /// Relative tolerance for zero modes.
        #[arg(long, default_value_t = 1e-9)]
        tol: f64,
        /// Dense eigenvalues (every one, O(n^3)) up to this many degrees of freedom; sparse (inertia test
        /// and shift-invert Lanczos for the lowest ones) beyond.
        #[arg(long, default_value_t = 5000)]
        max_dofs: usize,
    },
    /// Cross-validate the equilibrators: assemble one sample (dynamics), run the consolidation ramp from
    /// it with the dynamic and the static solver, re-check every dynamic state statically; writes
    /// DIR/crossval.csv and DIR/crossval.svg/.png (and the three runs under DIR).
    Crossval {
        /// A TOML config (none: the built-in quick scenario).
        config: Option<PathBuf>,
        #[arg(long, short)]
        out: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Continue an interrupted cross-validation in --out.
        #[arg(long)]
        resume: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Refine every state of a run with damped Newton to a tight tolerance (precise equilibrium):
    /// writes states/state-NNN-refined.json and RUN_DIR/refined.csv.
    Refine {
        run: PathBuf,
        /// Relative tolerance of the refined states (residuals below tol F1).
        #[arg(long, default_value_t = 1e-10)]
        tol: f64,
    },
    /// Draw two columns of a CSV table against each other (x on a log scale), one series per value of
    /// a third column: writes OUT.svg and OUT.png (e.g. validation/barostat.csv).
    Plot {
        /// The CSV table.
        csv: PathBuf,
        /// Column of the x axis (positive values; log scale).
        #[arg(long)]
        x: String,
        /// Column of the y axis.
        #[arg(long)]
        y: String,
        /// Column whose values name the series (default: one series).
        #[arg(long)]
        series: Option<String>,
        /// Title of the figure.
        #[arg(long, default_value = "")]
        title: String,
        /// Output stem: OUT.svg and OUT.png.
        #[arg(long, short)]
        out: PathBuf,
    },
    /// Summarise finished runs: Markdown report (with reference values from a file) and the curves figure.
    Summary {
        /// Run directories (as written by `cohpack run`).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// The Markdown report to write.
        #[arg(long)]
        out: PathBuf,
        /// Reference values (e.g. validation/paper.toml).
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Label of each run (default: the directory name), in the order of the runs.
        #[arg(long = "label")]
        labels: Vec<String>,
    },
    /// Draw the tension figure of several finished `tension` outputs together (e.g. with and without
    /// rolling resistance): reads DIR/tension.csv of each, writes OUT.svg and OUT.png.
    TensionFigure {
        /// Output directories of `cohpack tension` (each with its tension.csv).
        dirs: Vec<PathBuf>,
        /// The figure's path without extension.
        #[arg(long, short)]
        out: PathBuf,
        /// A label per directory, in order (default: the directory names).
        #[arg(long = "label")]
        labels: Vec<String>,
    },
    /// Tensile strength of the states of consolidation runs: unload each chosen state to a small P*,
    /// then the stepwise tension test (dynamic and static equilibrators), the smooth stretch, the limit
    /// load of the frozen network (LP) and the Rumpf estimate; writes DIR/tension.csv (one run; with
    /// several, DIR/<run>/tension.csv each) and the figure DIR/tension.svg/.png.
    Tension {
        /// Run directories (as written by `cohpack run`).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long, short)]
        out: PathBuf,
        /// State indices, comma-separated (default: the assembly state and one per decade).
        #[arg(long, value_delimiter = ',')]
        states: Option<Vec<usize>>,
        /// Unload each state to this P* first (default: the run's assembly pressure).
        #[arg(long)]
        unload_to: Option<f64>,
        /// Equilibrator of the unloading ramp: static or dynamic.
        #[arg(long, default_value = "static")]
        unload_solver: String,
        /// Skip the stepwise test with the dynamic equilibrator (the slowest).
        #[arg(long)]
        no_stepwise_dynamic: bool,
        /// Skip the stepwise test with the static equilibrator.
        #[arg(long)]
        no_stepwise_static: bool,
        /// Skip the smooth stretch.
        #[arg(long)]
        no_smooth: bool,
        /// Skip the limit-load LP.
        #[arg(long)]
        no_lp: bool,
        /// Simulated time (T0) the dynamic equilibrator spends at most on one tension step.
        #[arg(long, default_value_t = 200.0)]
        dynamic_budget: f64,
        /// Relaxation time (T0) the static equilibrator spends at most on one tension step.
        #[arg(long, default_value_t = 100.0)]
        static_budget: f64,
        /// First tension of the stepwise sequence, as a fraction of the Rumpf estimate.
        #[arg(long, default_value_t = 0.005)]
        first_fraction: f64,
        /// Ratio of two successive tensions of the stepwise sequence.
        #[arg(long, default_value_t = 1.778_279_410_038_922_8)]
        growth: f64,
        /// Relative precision of the bisection (t_lost - t_sustained <= precision t_lost).
        #[arg(long, default_value_t = 0.01)]
        precision: f64,
        /// Runaway threshold: linear cell strain from the unloaded state.
        #[arg(long, default_value_t = 0.05)]
        max_strain: f64,
        /// Strain rate of the smooth stretch (1/T0).
        #[arg(long, default_value_t = 1e-4)]
        rate: f64,
        #[arg(long, short)]
        quiet: bool,
    },
    /// The stress suite: the program on extreme parameters and scenes (stiffness, rolling resistance,
    /// P* from 1e-4 to 1e3, N from 2 to 1e5, touching disks, floppy chains, time steps past the stability
    /// limit, singular and indefinite static problems), each case ending in a named outcome; writes
    /// DIR/stress.csv and DIR/stress.md (run directories under DIR/cases/). Exits non-zero when a case
    /// does not end as expected.
    Stress {
        /// Only the small cases (seconds).
        #[arg(long)]
        quick: bool,
        #[arg(long, short)]
        out: PathBuf,
    },
    /// Print a config (the built-in quick scenario, or CONFIG with --set applied) with every key.
    Config {
        config: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Scaling report of the criterion bench `cargo bench --bench scaling`: reads
    /// CRITERION/scaling/<cost>/<N>/new/estimates.json, fits cost = c N^p, writes OUT.md, OUT.csv,
    /// OUT.svg and OUT.png.
    BenchScaling {
        /// Criterion's output directory.
        #[arg(long, default_value = "target/criterion")]
        criterion: PathBuf,
        /// Stem of the report files.
        #[arg(long, short, default_value = "validation/scaling")]
        out: PathBuf,
        /// How loaded the machine was while the bench ran, written into the report's header.
        #[arg(
            long,
            default_value = "shared with other jobs (other builds and runs were going on)"
        )]
        conditions: String,
    },
    /// The peer comparison's cohpack side (validation/peers/run.sh): write the scene (STATE tiled
    /// TILES x TILES, no adhesion, at rest, no history) as a LAMMPS data file and input into OUT, then
    /// time cohpack's dynamics on it and on the full model for STEPS steps (one `cohpack ...` line each).
    Peers {
        /// A JSON snapshot (e.g. benches/data/rr-p1.json.gz, decompressed).
        #[arg(long)]
        state: PathBuf,
        #[arg(long, default_value_t = 2)]
        tiles: usize,
        #[arg(long, default_value_t = 5000)]
        steps: u64,
        #[arg(long, short)]
        out: PathBuf,
        /// Pressure P* of the cohesionless compression that makes the scene dense (src/peers.rs).
        #[arg(long, default_value_t = 10.0)]
        pressure: f64,
        /// Largest number of steps of that compression.
        #[arg(long, default_value_t = 400_000)]
        prepare_steps: u64,
        /// Rolling-resistance length mu_R of the scene (0: no rolling spring in either code).
        #[arg(long, default_value_t = 0.005)]
        rolling_friction: f64,
        /// Damping ratio zeta of the scene's normal dashpot (0: none in either code).
        #[arg(long, default_value_t = 0.5)]
        damping_ratio: f64,
        /// Take the scene from this snapshot (OUT/scene.json of an earlier call) instead of making it.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Write the LAMMPS files (and OUT/scene.json) only.
        #[arg(long)]
        export_only: bool,
    },
}

fn load_config(config: &Option<PathBuf>, set: &[String]) -> Result<Config> {
    Ok(match config {
        Some(path) => Config::from_file(path, set)?,
        None => Config::quick(set)?,
    })
}

fn analyze_options(
    eq1_window: &str,
    figures: bool,
) -> Result<cohpack::commands::analyze::AnalyzeOptions> {
    let parts: Vec<f64> = eq1_window
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--eq1-window `{eq1_window}`: expected MIN,MAX"))?;
    let [min, max] = parts[..] else {
        anyhow::bail!("--eq1-window `{eq1_window}`: expected two numbers MIN,MAX");
    };
    Ok(cohpack::commands::analyze::AnalyzeOptions {
        eq1_window: cohpack::analysis::fit::PressureWindow::new(min, max),
        figures,
        ..Default::default()
    })
}

fn print_analysis(a: &cohpack::commands::analyze::Analysis) {
    let fit = match &a.fits.eq3 {
        Ok(f) => format!(
            "Eq. 3: lambda = {:.3} ± {:.3}, Phi_max = {:.4} ± {:.4}, alpha = {:.2} ± {:.2}, P1* = {:.3} ± {:.3}",
            f.lambda, f.lambda_err, f.phi_max, f.phi_max_err, f.alpha, f.alpha_err, f.p1, f.p1_err
        ),
        Err(e) => format!("Eq. 3 not fitted: {e}"),
    };
    println!(
        "{}: {} sample(s), {} loading states, Phi after P* = {:.4}: {:.4}; {fit}; tables and figures in {}",
        a.dir.display(),
        a.samples,
        a.curve.p_star.len(),
        a.curve.p_star.first().copied().unwrap_or(f64::NAN),
        a.curve.solid_fraction.first().copied().unwrap_or(f64::NAN),
        a.dir.join("analysis").display()
    );
}

fn print_summary(summaries: &[SampleSummary]) {
    for s in summaries {
        let failed = s.rows.iter().filter(|r| !r.equilibrium).count();
        let first = s.rows.first();
        println!(
            "{}: {} states ({} not in equilibrium), Phi after P* = {:.4}: {:.4}, aggregation {:.1} s, total {:.1} s",
            s.dir.display(),
            s.rows.len(),
            failed,
            first.map_or(f64::NAN, |r| r.p_star),
            first.map_or(f64::NAN, |r| r.solid_fraction),
            s.aggregation_wall_s,
            s.wall_s
        );
    }
}

/// Stop at SIGINT or SIGTERM with a message instead of dying silently. Every file is written atomically
/// and the checkpoint after every finished piece of work, so the run directory is resumable whenever
/// the signal comes; the state in progress is redone by `--resume`.
fn stop_cleanly_on_interrupt(out: &std::path::Path) -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .context("install the SIGINT/SIGTERM handler")?;
    let out = out.display().to_string();
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let name = if signal == SIGINT {
                "SIGINT"
            } else {
                "SIGTERM"
            };
            eprintln!(
                "interrupted ({name}): {out} holds every file finished so far; resume with --resume"
            );
            std::process::exit(130);
        }
    });
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match &cli.command {
        Command::Run { out, .. } | Command::Unload { out, .. } | Command::Crossval { out, .. } => {
            stop_cleanly_on_interrupt(out)?
        }
        _ => {}
    }
    match cli.command {
        Command::Run {
            config,
            out,
            mut set,
            resume,
            solver,
            quiet,
            sample,
            from_aggregate,
        } => {
            if let Some(solver) = solver {
                set.push(format!("equilibrium.solver=\"{solver}\""));
            }
            let config = load_config(&config, &set)?;
            let mut options = RunOptions {
                resume,
                progress: !quiet,
            };
            if let Some(source) = &from_aggregate {
                if sample.is_none() && config.sample.samples > 1 {
                    anyhow::bail!(
                        "--from-aggregate starts one sample: pass --sample K (the config has \
                         sample.samples = {})",
                        config.sample.samples
                    );
                }
                let k = sample.unwrap_or(0);
                let dir = if config.sample.samples > 1 {
                    cohpack::io::rundir::sample_dir(&out, k)
                } else {
                    out.clone()
                };
                cohpack::commands::run::start_from_aggregate(&config, &dir, source).with_context(
                    || format!("start {} from {}", dir.display(), source.display()),
                )?;
                options.resume = true;
            }
            if let Some(k) = sample {
                let s = cohpack::commands::run::run_one_sample(&config, k, &out, &options)
                    .with_context(|| format!("run sample {k} into {}", out.display()))?;
                print_summary(&[s]);
                return Ok(());
            }
            let summaries = run(&config, &out, &options)
                .with_context(|| format!("run into {}", out.display()))?;
            print_summary(&summaries);
        }
        Command::Unload {
            run,
            state,
            to,
            out,
            resume,
            quiet,
        } => {
            let s = run_unloading(
                &run,
                state,
                to,
                &out,
                &RunOptions {
                    resume,
                    progress: !quiet,
                },
            )
            .with_context(|| {
                format!(
                    "unload state {state} of {} into {}",
                    run.display(),
                    out.display()
                )
            })?;
            print_summary(&[s]);
        }
        Command::Crossval {
            config,
            out,
            set,
            resume,
            quiet,
        } => {
            let config = load_config(&config, &set)?;
            let rows = cohpack::commands::crossval::crossval(
                &config,
                &out,
                &RunOptions {
                    resume,
                    progress: !quiet,
                },
            )
            .with_context(|| format!("cross-validation into {}", out.display()))?;
            let worst = rows.iter().map(|r| r.delta_phi().abs()).fold(0.0, f64::max);
            let wall = |f: fn(&cohpack::commands::crossval::CrossRow) -> f64| {
                rows.iter().skip(1).map(f).sum::<f64>()
            };
            let (wd, ws) = (wall(|r| r.dynamic.wall_s), wall(|r| r.stat.wall_s));
            println!(
                "{}: {} states, largest |Phi_static - Phi_dynamic| = {worst:.4}; consolidation wall time dynamic {wd:.1} s, static {ws:.1} s (x{:.2})",
                out.join("crossval.csv").display(),
                rows.len(),
                wd / ws
            );
        }
        Command::Tradeoff {
            config,
            out,
            set,
            variants,
            reference_tolerance,
            until,
            trace_from,
            trace_budget,
            resume,
            quiet,
        } => {
            use cohpack::commands::tradeoff::{
                default_variants, tradeoff, TradeoffOptions, Variant,
            };
            let config = load_config(&config, &set)?;
            let variants = if variants.is_empty() {
                default_variants(&config)
            } else {
                variants
                    .iter()
                    .map(|v| Variant::parse(v, config.dynamics.max_strain_rate))
                    .collect::<Result<Vec<_>, String>>()
                    .map_err(anyhow::Error::msg)?
            };
            let options = TradeoffOptions {
                variants,
                reference_tolerance,
                until,
                trace_from: (trace_from > 0.0).then_some(trace_from),
                trace_budget,
            };
            let rows = tradeoff(
                &config,
                &out,
                &options,
                &RunOptions {
                    resume,
                    progress: !quiet,
                },
            )
            .with_context(|| format!("run-time against error into {}", out.display()))?;
            for r in &rows {
                println!(
                    "{:<32} wall {:>9.1} s  max |dPhi| {:.4}  rms {:.4}  ({}/{} in equilibrium)",
                    r.variant.name(),
                    r.wall_s,
                    r.max_abs_dphi,
                    r.rms_dphi,
                    r.equilibria,
                    r.states
                );
            }
        }
        Command::Refine { run, tol } => {
            for r in cohpack::commands::run::refine_states(&run, tol)? {
                println!(
                    "state {:>3} P* = {:.4}: {} in {} iterations, residual {:.2e} -> {:.2e} F1, Phi {:.6} -> {:.6}, largest move {:.2e} a, {:.2} s",
                    r.index,
                    r.p_star,
                    r.outcome,
                    r.iterations,
                    r.residual_before,
                    r.residual_after,
                    r.solid_fraction_before,
                    r.solid_fraction_after,
                    r.largest_displacement,
                    r.wall_s
                );
            }
        }
        Command::Stability { run, tol, max_dofs } => {
            let record = RunRecord::load(&run)?;
            let dofs = 3 * record.config.sample.n + 2;
            let law = record.config.law.params();
            let mut rows = Vec::new();
            for row in &record.rows {
                let packing = cohpack::io::rundir::load_state(&run, row.index)?;
                let load = cohpack::model::Load::Isotropic {
                    pressure: row.p_star,
                };
                let r = if dofs <= max_dofs {
                    cohpack::statics::stability::dense_stability(&law, &packing, load, tol, 3)
                } else {
                    cohpack::statics::stability::sparse_stability(&law, &packing, load, tol, 6)
                };
                println!(
                    "state {:>3} P* = {:.4}: {:?}, {} negative, {} zero modes, lowest {:.3e}",
                    row.index, row.p_star, r.verdict, r.negative_modes, r.floppy_modes, r.lowest[0]
                );
                rows.push(vec![
                    row.index.to_string(),
                    row.stage.clone(),
                    format!("{:.6}", row.p_star),
                    format!("{:?}", r.verdict).to_lowercase(),
                    r.negative_modes.to_string(),
                    r.floppy_modes.to_string(),
                    format!("{:.6e}", r.lowest[0]),
                    format!("{:.6e}", r.largest),
                ]);
            }
            cohpack::io::table::write_csv(
                &run.join("stability.csv"),
                &[
                    "index",
                    "stage",
                    "p_star",
                    "verdict",
                    "negative_modes",
                    "floppy_modes",
                    "lowest_eigenvalue",
                    "largest_eigenvalue",
                ],
                &rows,
            )?;
        }
        Command::Plot {
            csv,
            x,
            y,
            series,
            title,
            out,
        } => {
            cohpack::io::plot::plot_table(&csv, &x, &y, series.as_deref(), &title, &out)?;
            println!("wrote {}.svg and .png", out.display());
        }
        Command::Summary {
            runs,
            out,
            reference,
            labels,
        } => {
            let mut records = Vec::new();
            for (k, dir) in runs.iter().enumerate() {
                let label = labels.get(k).cloned().unwrap_or_else(|| {
                    dir.file_name().map_or(dir.display().to_string(), |n| {
                        n.to_string_lossy().to_string()
                    })
                });
                records.push((label, RunRecord::load(dir)?));
            }
            let reference = reference.map(|p| Reference::from_file(&p)).transpose()?;
            let figure = out.with_extension("").with_file_name(format!(
                "{}-curves",
                out.file_stem()
                    .map_or("report".into(), |s| s.to_string_lossy().to_string())
            ));
            if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("create {}", parent.display()))?;
            }
            let md = summarize(&records, reference.as_ref(), &out, &figure)?;
            print!("{md}");
        }
        Command::Analyze {
            run,
            eq1_window,
            no_figures,
        } => {
            let options = analyze_options(&eq1_window, !no_figures)?;
            let a = cohpack::commands::analyze::analyze(&run, &options)
                .with_context(|| format!("analyze {}", run.display()))?;
            print_analysis(&a);
        }
        Command::Merge { dirs, out, allow } => {
            let merged = cohpack::commands::merge::merge(&dirs, &out, &allow)
                .with_context(|| format!("merge into {}", out.display()))?;
            for m in &merged {
                let differs = if m.differs.is_empty() {
                    String::new()
                } else {
                    format!(", with {}", m.differs.join(", "))
                };
                println!(
                    "{}: sample-{} (N = {}, seed {}, stream {}{differs}) from {}",
                    out.display(),
                    m.sample,
                    m.n,
                    m.seed,
                    m.index,
                    m.source
                );
            }
        }
        Command::Table2 {
            runs,
            out,
            reference,
            labels,
            eq1_window,
        } => {
            let options = analyze_options(&eq1_window, true)?;
            let reference = Reference::from_file(&reference)?;
            let mut analyses = Vec::new();
            for (k, dir) in runs.iter().enumerate() {
                let label = labels.get(k).cloned().unwrap_or_else(|| {
                    dir.file_name().map_or(dir.display().to_string(), |n| {
                        n.to_string_lossy().to_string()
                    })
                });
                let a = cohpack::commands::analyze::analyze(dir, &options)
                    .with_context(|| format!("analyze {}", dir.display()))?;
                print_analysis(&a);
                analyses.push((label, a));
            }
            let md = cohpack::commands::analyze::validation_report(&analyses, &reference);
            cohpack::io::snapshot::write_atomic(&out, md.as_bytes())?;
            print!("{md}");
        }
        Command::TensionFigure { dirs, out, labels } => {
            let mut runs = Vec::new();
            for (k, dir) in dirs.iter().enumerate() {
                let rows = cohpack::commands::tension::read_tension_csv(&dir.join("tension.csv"))?;
                let label = labels.get(k).cloned().unwrap_or_else(|| {
                    dir.file_name()
                        .map_or(format!("run {k}"), |n| n.to_string_lossy().to_string())
                });
                runs.push((label, rows));
            }
            cohpack::commands::tension::tension_figure(&out, &runs)?;
            println!(
                "{} and .png: {} runs",
                out.with_extension("svg").display(),
                runs.len()
            );
        }
        Command::Tension {
            runs,
            out,
            states,
            unload_to,
            unload_solver,
            no_stepwise_dynamic,
            no_stepwise_static,
            no_smooth,
            no_lp,
            dynamic_budget,
            static_budget,
            first_fraction,
            growth,
            precision,
            max_strain,
            rate,
            quiet,
        } => {
            let unload_solver = match unload_solver.as_str() {
                "static" => cohpack::io::config::Solver::Static,
                "dynamic" => cohpack::io::config::Solver::Dynamic,
                other => {
                    anyhow::bail!("--unload-solver: expected static or dynamic, got `{other}`")
                }
            };
            let positive = [
                ("--dynamic-budget", dynamic_budget),
                ("--static-budget", static_budget),
                ("--first-fraction", first_fraction),
                ("--precision", precision),
                ("--max-strain", max_strain),
                ("--rate", rate),
            ];
            for (name, value) in positive {
                if !(value.is_finite() && value > 0.0) {
                    anyhow::bail!("{name}: expected a finite number > 0, got {value}");
                }
            }
            if !(growth.is_finite() && growth > 1.0) {
                anyhow::bail!("--growth: expected a finite number > 1, got {growth}");
            }
            let defaults = cohpack::commands::tension::TensionOptions::default();
            let options = cohpack::commands::tension::TensionOptions {
                states,
                unload_to,
                unload_solver,
                stepwise_dynamic: !no_stepwise_dynamic,
                stepwise_static: !no_stepwise_static,
                smooth: !no_smooth,
                lp: !no_lp,
                first_fraction,
                stepwise: cohpack::protocol::tensile_test::StepwiseParams {
                    growth,
                    precision,
                    max_strain,
                    ..defaults.stepwise
                },
                dynamic_budget,
                static_budget,
                smooth_params: cohpack::protocol::tensile_test::SmoothParams {
                    rate,
                    ..defaults.smooth_params
                },
                progress: !quiet,
            };
            for (csv, rows) in cohpack::commands::tension::tension_command(&runs, &out, &options)
                .with_context(|| format!("tension tests into {}", out.display()))?
            {
                println!("{}: {} states", csv.display(), rows.len());
                for r in rows {
                    let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.5}"));
                    println!(
                        "  state {:>3} P_c* = {:.4}: Phi = {:.4}, z = {:.3}, P_T* stepwise dynamic {}, static {}, smooth {} (strain {}), LP {}, Rumpf {:.4}",
                        r.index,
                        r.p_c,
                        r.solid_fraction,
                        r.z,
                        f(r.pt_stepwise_dynamic),
                        f(r.pt_stepwise_static),
                        f(r.pt_smooth),
                        r.peak_strain.map_or("-".to_string(), |x| format!("{x:.2e}")),
                        f(r.pt_lp),
                        r.rumpf
                    );
                }
            }
        }
        Command::Stress { quick, out } => {
            let results = cohpack::commands::stress_test::run_suite(quick, &out, |r| {
                println!(
                    "{:<10} {:<32} {:<20} {}{} ({:.2} s)",
                    r.group,
                    r.name,
                    r.outcome.name(),
                    if r.as_expected {
                        ""
                    } else {
                        "UNEXPECTED, expected "
                    },
                    if r.as_expected {
                        ""
                    } else {
                        r.expected.as_str()
                    },
                    r.wall_s
                );
            })
            .with_context(|| format!("stress suite into {}", out.display()))?;
            let unexpected: Vec<&str> = results
                .iter()
                .filter(|r| !r.as_expected)
                .map(|r| r.name.as_str())
                .collect();
            println!(
                "{}: {} cases",
                out.join("stress.md").display(),
                results.len()
            );
            if !unexpected.is_empty() {
                anyhow::bail!(
                    "{} stress case(s) did not end as expected: {}",
                    unexpected.len(),
                    unexpected.join(", ")
                );
            }
        }
        Command::Config { config, set } => {
            let config = load_config(&config, &set)?;
            print!("{}", config.to_toml());
            for (key, meaning) in config.unset_keys() {
                println!("# {key} is unset: {meaning}");
            }
        }
        Command::BenchScaling {
            criterion,
            out,
            conditions,
        } => {
            let scalings = cohpack::commands::bench_scaling::collect(&criterion)?;
            let header = scaling_header(&conditions);
            cohpack::commands::bench_scaling::write_report(&scalings, &out, &header)?;
            print!(
                "{}",
                cohpack::commands::bench_scaling::markdown(&scalings, "")
            );
            println!("wrote {}.{{md,csv,svg,png}}", out.display());
        }
        Command::Peers {
            state,
            tiles,
            steps,
            out,
            pressure,
            prepare_steps,
            rolling_friction,
            damping_ratio,
            scene,
            export_only,
        } => {
            let options = PeerOptions {
                tiles,
                steps,
                pressure,
                prepare_steps,
                rolling_friction,
                damping_ratio,
                scene,
                export_only,
            };
            peers(&state, &out, &options)?
        }
    }
    Ok(())
}

/// The header of `validation/scaling.md`: what measured it, on what.
fn scaling_header(conditions: &str) -> String {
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
         `cohpack bench-scaling` (this file, scaling.csv, scaling.svg/.png).\n\n\
         Machine: {cpu}, {cores} cores, {conditions}. Virtual machines' times are noisy, by \
         up to tens of per cent, and the exponents' errors combine the scatter about \
         the fit with criterion's 95 % intervals (src/benchreport.rs). Criterion settings are short \
         (10 samples, 3 s of measurement). States: benches/data/rr-p1.json.gz (N = 1400, P* = 1, \
         mu_R = 0.005 a) tiled 1x1, 2x2, 4x4, 8x8.\n"
    )
}

/// Options of `cohpack peers`.
struct PeerOptions {
    tiles: usize,
    steps: u64,
    pressure: f64,
    prepare_steps: u64,
    rolling_friction: f64,
    damping_ratio: f64,
    scene: Option<PathBuf>,
    export_only: bool,
}

/// `cohpack peers` (see src/peers.rs).
fn peers(state: &std::path::Path, out: &std::path::Path, o: &PeerOptions) -> Result<()> {
    use cohpack::commands::peers::*;
    use cohpack::dynamics::DynamicsParams;
    let (tiles, steps) = (o.tiles, o.steps);
    let base = cohpack::io::snapshot::load(state)?;
    let mut law = scene_law();
    law.rolling_friction = o.rolling_friction;
    law.damping_ratio = o.damping_ratio;
    let params = DynamicsParams::default();
    let (scene, prep) = match &o.scene {
        Some(path) => {
            let scene = cohpack::io::snapshot::load(path)?;
            let prep = Preparation {
                steps: 0,
                relative_residual: f64::NAN,
                solid_fraction: scene.solid_fraction(),
                contacts: 0,
            };
            (scene, prep)
        }
        None => {
            let made = jammed_scene(&base, tiles, law, params, o.pressure, 1e-2, o.prepare_steps)?;
            eprintln!(
                "scene: compressed at P* = {} without adhesion for {} steps: residual {:.2e} F1, \
                 Phi = {:.5}, {} contacts",
                o.pressure,
                made.1.steps,
                made.1.relative_residual,
                made.1.solid_fraction,
                made.1.contacts
            );
            made
        }
    };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    cohpack::io::snapshot::save(&out.join("scene.json"), &scene)?;
    let dt = {
        let mut p = scene.clone();
        cohpack::dynamics::Integrator::new(law, params, &mut p)?.dt
    };
    let data = out.join("scene.data");
    std::fs::write(&data, lammps_data(&scene, RADIUS_TYPES))
        .with_context(|| format!("cannot write {}", data.display()))?;
    let input = lammps_input(&scene, &law, &params, dt, steps, "scene.data", RADIUS_TYPES)
        .map_err(anyhow::Error::msg)?;
    let input_path = out.join("in.scene");
    std::fs::write(&input_path, input)
        .with_context(|| format!("cannot write {}", input_path.display()))?;
    println!(
        "scene n={} dt={dt:.10e} steps={steps} total_mass={:.10} phi={:.6} prepare_steps={} \
         prepare_residual={:.3e} files={},{}",
        scene.len(),
        scene.grains.total_mass(),
        prep.solid_fraction,
        prep.steps,
        prep.relative_residual,
        data.display(),
        input_path.display()
    );
    if o.export_only {
        return Ok(());
    }
    let run = time_cohpack("no-adhesion", &scene, law, params, steps)?;
    println!("{}", run.line());
    // The full model on the state itself: adhesion, rolling resistance, the stored contact history.
    let mut full = base.tiled(tiles, tiles);
    full.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
    full.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
    full.strain_rate = [0.0; 2];
    let run = time_cohpack(
        "full-model",
        &full,
        cohpack::model::LawParams::paper(0.005),
        params,
        steps,
    )?;
    println!("{}", run.line());
    Ok(())
}
