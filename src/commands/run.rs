//! The `run` command: gas, aggregation, assembly, consolidation and unloading for one sample or an
//! ensemble, with its files ([`crate::io::rundir`]), checkpoints and progress (the protocols themselves
//! live in [`crate::protocol`]); and the equilibrators a config names.
//!
//! A resumed run gives the same bits as an uninterrupted one: each stage and each aggregation chunk starts
//! from the saved state alone.

use crate::commands::{run_options, ArgHelp, ConfigSource, Output, Quiet, Resume};
use crate::dynamics::DynamicEquilibrator;
use crate::equilibrium::{Equilibrator, EquilibriumReport, Monitor, Progress, SolverError};
use crate::io::config::{Config, ConfigError, Solver};
use crate::io::rundir::{
    create_dir, lock_run_dir, read_checkpoint, sample_dir, write_aggregation, write_checkpoint,
    write_states, Checkpoint, ClusterRecord, Phase, RunError, StateRow,
};
use crate::io::snapshot::{self, SnapshotData};
use crate::model::{LawParams, Load, Packing};
use crate::protocol::aggregation::{aggregate_chunk, BathChunk, ChunkOutcome};
use crate::protocol::{gas, plan, PlannedState};
use crate::statics::equilibrator::{StabilityCheck, StaticEquilibrator};
use crate::statics::fire::FireEquilibrator;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Run the protocol of a config: gas, aggregation, assembly, consolidation (and unloading).
/// Without CONFIG it runs the built-in quick scenario.
#[derive(clap::Args)]
#[command(
    arg_help("config", "A TOML config (see configs/ and README.md for the keys)"),
    arg_help("out", "Output directory"),
    arg_help("set", "Override a config key: --set section.key=value (repeatable)"),
    arg_help("resume", "Continue the run in --out from its last checkpoint"),
    arg_help("quiet", "No progress lines")
)]
pub struct RunArgs {
    #[command(flatten)]
    pub output: Output,
    #[command(flatten)]
    pub config: ConfigSource,
    #[command(flatten)]
    pub resume: Resume,
    /// The equilibrator: dynamic (the DEM ramp), static (Newton with relaxation fallback) or fire
    /// (FIRE 2.0); same as --set equilibrium.solver=...
    #[arg(long)]
    pub solver: Option<String>,
    #[command(flatten)]
    pub quiet: Quiet,
    /// Run sample K of the ensemble alone, into OUT/sample-K (the same bits as in the whole
    /// ensemble run; join the jobs with `cohpack merge`).
    #[arg(long, value_name = "K")]
    pub sample: Option<usize>,
    /// Start after the aggregation, from the aggregate of another run (its `aggregated.json`, or
    /// the sample directory holding it) instead of drawing and aggregating the gas: variants of
    /// the assembly and consolidation then start from the same aggregate. Only with one sample
    /// (`sample.samples = 1` or `--sample K`).
    #[arg(long, value_name = "PATH", conflicts_with = "resume")]
    pub from_aggregate: Option<PathBuf>,
    /// Stop after the aggregation (gas and aggregate only, `aggregated.json`): the structure of the
    /// aggregates before any pressure. `--resume` without it goes on to the states.
    #[arg(long, conflicts_with = "from_aggregate")]
    pub aggregate_only: bool,
}

/// `cohpack run`: the whole ensemble, or one sample of it (`--sample K`), optionally from the
/// aggregate of another run (`--from-aggregate`); prints a line per sample.
pub fn execute(args: RunArgs) -> anyhow::Result<()> {
    let RunArgs {
        output: Output { out },
        config: mut config_source,
        resume,
        solver,
        quiet,
        sample,
        from_aggregate,
        aggregate_only,
    } = args;
    if let Some(solver) = solver {
        config_source
            .set
            .push(format!("equilibrium.solver=\"{solver}\""));
    }
    let config = config_source.load()?;
    let mut options = run_options(&resume, &quiet);
    options.aggregate_only = aggregate_only;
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
            sample_dir(&out, k)
        } else {
            out.clone()
        };
        start_from_aggregate(&config, &dir, source)
            .with_context(|| format!("start {} from {}", dir.display(), source.display()))?;
        options.resume = true;
    }
    if let Some(k) = sample {
        let s = run_one_sample(&config, k, &out, &options)
            .with_context(|| format!("run sample {k} into {}", out.display()))?;
        print_summary(&[s]);
        return Ok(());
    }
    let summaries =
        run(&config, &out, &options).with_context(|| format!("run into {}", out.display()))?;
    print_summary(&summaries);
    Ok(())
}

/// One line per finished sample: its states, `Phi` after the first, its wall times.
pub fn print_summary(summaries: &[SampleSummary]) {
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

/// What a finished sample reports.
#[derive(Clone, Debug)]
pub struct SampleSummary {
    pub dir: PathBuf,
    pub rows: Vec<StateRow>,
    pub aggregation_wall_s: f64,
    pub wall_s: f64,
}

/// Output options of a run.
pub struct RunOptions {
    pub resume: bool,
    /// Print progress lines to stderr.
    pub progress: bool,
    /// Stop once the aggregation is over (`aggregated.json` written), before the first state; a later
    /// run without it resumes from there.
    pub aggregate_only: bool,
}

/// Run every sample of the config into `out` (`out` itself for one sample, `out/sample-K` for more).
/// Several samples run in parallel (rayon, as many at a time as the pool has threads, each sample on
/// one thread: `model::threads`); each sample only
/// depends on the config and its index `K` (RNG stream `K` of the run's seed), so its files are the
/// same bits as when it runs alone ([`run_one_sample`], `cohpack run --sample K`). Progress lines of a
/// sample are prefixed with `[sample K]`.
pub fn run(
    config: &Config,
    out: &Path,
    options: &RunOptions,
) -> Result<Vec<SampleSummary>, RunError> {
    use rayon::prelude::*;
    let samples = config.sample.samples;
    if samples == 1 {
        return Ok(vec![run_sample(config, 0, out, options)?]);
    }
    (0..samples)
        .into_par_iter()
        .map(|k| {
            crate::model::threads::with_sample_threads(1, || {
                run_sample_prefixed(config, k, &sample_dir(out, k), options, sample_prefix(k))
            })
        })
        .collect()
}

fn sample_prefix(k: usize) -> String {
    format!("[sample {k}] ")
}

/// Run (or resume) sample `k` of the config alone into `out/sample-K` (the directory it has in the whole
/// ensemble run into `out`): the same bits as in the ensemble, so that an ensemble can be spread over
/// jobs (`cohpack run --sample K`) and joined by [`crate::commands::merge::merge`].
pub fn run_one_sample(
    config: &Config,
    k: usize,
    out: &Path,
    options: &RunOptions,
) -> Result<SampleSummary, RunError> {
    if k >= config.sample.samples {
        return Err(RunError::Config(ConfigError::Value {
            key: "--sample".into(),
            expected: format!(
                "a sample index below sample.samples = {}",
                config.sample.samples
            ),
            got: k.to_string(),
        }));
    }
    if config.sample.samples == 1 {
        return run_sample(config, 0, out, options);
    }
    run_sample_prefixed(config, k, &sample_dir(out, k), options, sample_prefix(k))
}

/// The initial gas of sample `k` (RNG stream `k` of the seed), refused with the key named when its cell is
/// too small for the neighbour list (a disk would see two images of a neighbour): the cell edge must be at
/// least `2 (2 R_max + range + skin)`.
pub fn initial_gas(config: &Config, k: usize) -> Result<Packing, RunError> {
    let law = config.law.params();
    let mut rng = rand_pcg::Pcg64::new(config.sample.seed as u128, k as u128);
    let v0 = config.gas.v0_over_vstar * gas::escape_velocity(&law);
    let packing = gas::granular_gas(
        config.sample.n,
        config.gas.solid_fraction,
        v0,
        law.range(),
        &mut rng,
    )?;
    let needed = 2.0 * (2.0 * packing.grains.max_radius() + law.range() + config.dynamics.skin);
    let edge = packing.cell.lengths[0].min(packing.cell.lengths[1]);
    if edge < needed {
        return Err(RunError::Config(ConfigError::Value {
            key: "sample.n".into(),
            expected: format!(
                "enough disks for a cell edge of at least 2 (2 R_max + D0 + dynamics.skin) = {needed:.3} a \
                 at gas.solid_fraction = {} (these {} disks give {edge:.3} a; a smaller cell would let a \
                 disk see two images of a neighbour)",
                config.gas.solid_fraction, config.sample.n
            ),
            got: config.sample.n.to_string(),
        }));
    }
    Ok(packing)
}

/// Prepare `dir` to run the states of `config` from the aggregate of another run (`source`: an
/// `aggregated.json`, or a directory holding one): the config, a copy of the aggregate and a checkpoint
/// at the end of the aggregation, which a resumed run continues from. The aggregate must have the
/// config's `sample.n` disks; which gas and aggregation made it is the source run's (its config is
/// beside it), and `aggregate-source.txt` names it. Refused where `dir` already holds a run.
pub fn start_from_aggregate(config: &Config, dir: &Path, source: &Path) -> Result<(), RunError> {
    let file = if source.is_dir() {
        source.join("aggregated.json")
    } else {
        source.to_path_buf()
    };
    let packing = snapshot::load(&file)?;
    if packing.len() != config.sample.n {
        return Err(RunError::Input {
            path: file.display().to_string(),
            message: format!(
                "the aggregate holds {} disks but the config has sample.n = {}",
                packing.len(),
                config.sample.n
            ),
        });
    }
    let checkpoint_path = dir.join("checkpoint.json");
    if checkpoint_path.exists() {
        return Err(RunError::Exists {
            dir: dir.display().to_string(),
        });
    }
    create_dir(&dir.join("states"))?;
    snapshot::write_atomic(&dir.join("config.toml"), config.to_toml().as_bytes())?;
    snapshot::save(&dir.join("aggregated.json"), &packing)?;
    snapshot::save_xyz(&dir.join("aggregated.xyz"), &packing, &[])?;
    let origin = std::fs::canonicalize(&file).unwrap_or(file);
    snapshot::write_atomic(
        &dir.join("aggregate-source.txt"),
        format!("{}\n", origin.display()).as_bytes(),
    )?;
    write_checkpoint(
        &checkpoint_path,
        &Checkpoint::before_the_states(&packing, None),
    )
}

/// Run (or resume) sample `k` into `dir`.
pub fn run_sample(
    config: &Config,
    k: usize,
    dir: &Path,
    options: &RunOptions,
) -> Result<SampleSummary, RunError> {
    run_sample_prefixed(config, k, dir, options, String::new())
}

fn run_sample_prefixed(
    config: &Config,
    k: usize,
    dir: &Path,
    options: &RunOptions,
    prefix: String,
) -> Result<SampleSummary, RunError> {
    let start = Instant::now();
    let checkpoint_path = dir.join("checkpoint.json");
    // A fresh run draws its gas first, so that a sample too small for its cell is refused before any
    // file is written.
    let fresh_gas = if checkpoint_path.exists() {
        None
    } else {
        Some(initial_gas(config, k)?)
    };
    create_dir(&dir.join("states"))?;
    let _held = lock_run_dir(dir)?;
    let mut log = ConsoleMonitor::new(options.progress, config.sample.n);
    log.prefix = prefix;
    let checkpoint = match fresh_gas {
        Some(gas) => fresh_checkpoint(config, dir, &gas)?,
        None => resumed_checkpoint(config, dir, options, &log)?,
    };
    let mut packing = checkpoint_packing(config, &checkpoint, &checkpoint_path)?;
    let mut sample = SampleRun {
        config,
        sample: k,
        law: config.law.params(),
        dir,
        checkpoint_path,
        checkpoint,
        log,
    };
    if sample.checkpoint.phase == Phase::Aggregation {
        sample.aggregate(&mut packing)?;
    }
    if !options.aggregate_only {
        sample.equilibrate_states(&mut packing)?;
    }
    write_states(dir, &sample.checkpoint.rows)?;
    Ok(SampleSummary {
        dir: dir.to_path_buf(),
        rows: sample.checkpoint.rows,
        aggregation_wall_s: sample.checkpoint.aggregation_wall_s,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// The checkpoint of a fresh run from the gas `packing`, with the config and `gas.xyz` written into
/// `dir`.
fn fresh_checkpoint(
    config: &Config,
    dir: &Path,
    packing: &Packing,
) -> Result<Checkpoint, RunError> {
    snapshot::write_atomic(&dir.join("config.toml"), config.to_toml().as_bytes())?;
    snapshot::save_xyz(&dir.join("gas.xyz"), packing, &[])?;
    Ok(Checkpoint {
        format: "cohpack-checkpoint".into(),
        phase: Phase::Aggregation,
        aggregation_steps: 0,
        aggregation_wall_s: 0.0,
        rows: Vec::new(),
        packing: SnapshotData::from_packing(packing),
        plan: None,
        aggregation: Vec::new(),
    })
}

/// The checkpoint of the run in `dir`, to be continued with `config` (refused without
/// `options.resume`, or where `config` may not continue the stored one, [`check_resumable`]). The
/// temporary files of an interrupted write are removed, and `config` replaces the stored one.
fn resumed_checkpoint(
    config: &Config,
    dir: &Path,
    options: &RunOptions,
    log: &ConsoleMonitor,
) -> Result<Checkpoint, RunError> {
    if !options.resume {
        return Err(RunError::Exists {
            dir: dir.display().to_string(),
        });
    }
    let config_path = dir.join("config.toml");
    let stored = Config::from_file(&config_path, &[])?;
    let cp = read_checkpoint(&dir.join("checkpoint.json"))?;
    // A run killed in the middle of an atomic write leaves its temporary file behind.
    snapshot::remove_stale_temporaries(dir)?;
    snapshot::remove_stale_temporaries(&dir.join("states"))?;
    check_resumable(&stored, config, &cp, dir)?;
    if stored != *config {
        snapshot::write_atomic(&config_path, config.to_toml().as_bytes())?;
    }
    log.line(&format!("resuming {} from {:?}", dir.display(), cp.phase));
    Ok(cp)
}

/// The packing of a checkpoint, refused where it does not have the config's `sample.n` disks.
fn checkpoint_packing(
    config: &Config,
    checkpoint: &Checkpoint,
    checkpoint_path: &Path,
) -> Result<Packing, RunError> {
    let origin = checkpoint_path.display().to_string();
    let packing = checkpoint.packing.clone().into_packing(&origin)?;
    if packing.len() != config.sample.n {
        return Err(RunError::Input {
            path: origin,
            message: format!(
                "it holds {} disks but the config has sample.n = {}: the checkpoint and the config \
                 do not belong to the same run",
                packing.len(),
                config.sample.n
            ),
        });
    }
    Ok(packing)
}

/// A sample on its way: its config, its directory, the checkpoint written after every chunk of
/// aggregation and every state, and its progress lines.
struct SampleRun<'a> {
    config: &'a Config,
    /// The sample's index in its ensemble (its RNG stream).
    sample: usize,
    law: LawParams,
    dir: &'a Path,
    checkpoint_path: PathBuf,
    checkpoint: Checkpoint,
    log: ConsoleMonitor,
}

impl SampleRun<'_> {
    /// Aggregate `packing` chunk by chunk (a checkpoint after each) until the stage is over; then
    /// `aggregated.json/.xyz`. Refused past `aggregation.max_time`.
    fn aggregate(&mut self, packing: &mut Packing) -> Result<(), RunError> {
        let config = self.config;
        let a = &config.aggregation;
        let params = a.dynamics(&config.dynamics);
        let dt = params.time_step(&self.law, &packing.grains);
        let bath = a.bath(&self.law, dt, config.sample.seed, self.sample as u64);
        if let Some(bath) = &bath {
            bath.validate(dt).map_err(|e| {
                RunError::Config(ConfigError::Value {
                    key: format!("aggregation.{}", e.key),
                    expected: e.expected,
                    got: e.got,
                })
            })?;
        }
        self.log.stage("aggregation".into(), None);
        loop {
            let t0 = Instant::now();
            let outcome = aggregate_chunk(
                &self.law,
                &params,
                packing,
                a.checkpoint_interval,
                a.cluster_check(),
                0.0,
                bath.map(|bath| BathChunk {
                    bath,
                    steps_before: self.checkpoint.aggregation_steps,
                }),
                &mut self.log,
            )
            .map_err(|e| {
                stopped(
                    SolverError::from(e),
                    &self.checkpoint_path,
                    &self.checkpoint,
                )
            })?;
            self.checkpoint.aggregation_steps += outcome.steps;
            self.checkpoint.aggregation_wall_s += t0.elapsed().as_secs_f64();
            self.checkpoint.aggregation.push(ClusterRecord {
                time: packing.time,
                clusters: outcome.clusters.count,
                largest_fraction: outcome.clusters.largest as f64 / packing.len() as f64,
                mass_radius: outcome.mass_radius,
                steps: self.checkpoint.aggregation_steps,
            });
            write_aggregation(self.dir, &self.checkpoint.aggregation)?;
            if outcome.done {
                self.checkpoint.phase = Phase::States { done: 0 };
                snapshot::save(&self.dir.join("aggregated.json"), packing)?;
                snapshot::save_xyz(&self.dir.join("aggregated.xyz"), packing, &[])?;
            }
            self.checkpoint.packing = SnapshotData::from_packing(packing);
            write_checkpoint(&self.checkpoint_path, &self.checkpoint)?;
            if outcome.done {
                self.log_aggregation_done(&outcome, packing);
                return Ok(());
            }
            if packing.time >= a.max_time {
                return Err(RunError::Aggregation {
                    clusters: outcome.clusters.count,
                    time: packing.time,
                    checkpoint: self.checkpoint_path.display().to_string(),
                });
            }
        }
    }

    fn log_aggregation_done(&self, outcome: &ChunkOutcome, packing: &Packing) {
        let c = outcome.clusters;
        let clusters = if c.count == 1 {
            "one cluster".to_string()
        } else {
            format!(
                "{} clusters, the largest {} of {} disks",
                c.count,
                c.largest,
                packing.len()
            )
        };
        self.log.line(&format!(
            "aggregation done: {clusters} at t = {:.1} T0, Phi = {:.4}, {:.1} s",
            packing.time,
            packing.solid_fraction(),
            self.checkpoint.aggregation_wall_s
        ));
    }

    /// Bring `packing` to every state of the plan not done yet (the checkpoint's plan, else the
    /// config's), saving each.
    fn equilibrate_states(&mut self, packing: &mut Packing) -> Result<(), RunError> {
        let config = self.config;
        let p = &config.protocol;
        let states: Vec<PlannedState> = self.checkpoint.plan.clone().unwrap_or_else(|| {
            plan(
                p.assembly_pressure,
                p.final_pressure,
                p.steps_per_decade,
                p.unload_to,
            )
        });
        let Phase::States { done } = self.checkpoint.phase else {
            unreachable!("aggregation has ended")
        };
        let stability_check = StabilityCheck {
            tolerance: config.equilibrium.stability_tolerance,
            modes: config.equilibrium.stability_modes,
        };
        let mut equilibrator = equilibrator(config, config.equilibrium.solver);
        for (index, planned) in states.iter().enumerate().skip(done) {
            self.log.stage(
                format!("{} {}/{}", planned.stage.name(), index + 1, states.len()),
                Some(planned.pressure),
            );
            let t0 = Instant::now();
            let load = Load::Isotropic {
                pressure: planned.pressure,
            };
            let mut report = equilibrator
                .equilibrate(packing, load, &mut self.log)
                .map_err(|e| stopped(e, &self.checkpoint_path, &self.checkpoint))?;
            if report.stability.is_none() && config.equilibrium.stability_check {
                let st = stability_check.run(&self.law, packing, load);
                report.stability = Some(crate::statics::equilibrator::summary(&st));
            }
            let row = self.state_row(index, planned, &report, packing, t0);
            self.log_state(planned, &row, &report);
            self.save_state(index, planned, packing, row)?;
        }
        Ok(())
    }

    /// The row of `states.csv` of state `index`, reached by `report` in the time since `t0`.
    fn state_row(
        &self,
        index: usize,
        planned: &PlannedState,
        report: &EquilibriumReport,
        packing: &Packing,
        t0: Instant,
    ) -> StateRow {
        let law = &self.law;
        let mobilised = crate::analysis::structure::mobilisation(
            law,
            &crate::analysis::structure::interacting_pairs(law, packing),
        );
        StateRow {
            index,
            stage: planned.stage.name().to_string(),
            p_star: planned.pressure,
            pressure: report.pressure,
            solid_fraction: packing.solid_fraction(),
            z: 2.0 * report.contacts as f64 / packing.len() as f64,
            contacts: report.contacts,
            max_force_residual: report.residuals.max_force,
            max_moment_residual: report.residuals.max_moment,
            max_stress_residual: report.residuals.max_stress,
            force_scale: report.residuals.force_scale,
            equilibrium: report.equilibrium,
            steps: report.steps,
            sim_time: report.simulated_time,
            wall_s: t0.elapsed().as_secs_f64(),
            cell_aspect: packing.cell.lengths[0] / packing.cell.lengths[1],
            stability: report.stability,
            counts: report.counts,
            max_strain_rate: report.strain_rate.max,
            mean_strain_rate: report.strain_rate.mean(),
            sliding_fraction: mobilised.sliding,
            rolling_fraction: mobilised.rolling,
        }
    }

    fn log_state(&self, planned: &PlannedState, row: &StateRow, report: &EquilibriumReport) {
        self.log.line(&format!(
            "{} P* = {:.4}: Phi = {:.4}, z = {:.3}, largest eps_dot {:.2e}/T0, residual {:.2e} F1, {}, {:.1} T0, {:.1} s",
            planned.stage.name(),
            planned.pressure,
            row.solid_fraction,
            row.z,
            row.max_strain_rate,
            report.residuals.relative(),
            if row.equilibrium {
                "equilibrium"
            } else {
                "NOT in equilibrium"
            },
            row.sim_time,
            row.wall_s
        ));
    }

    /// Save state `index` (`states/state-NNN.json/.xyz`), its row in `states.csv` and the checkpoint
    /// after it.
    fn save_state(
        &mut self,
        index: usize,
        planned: &PlannedState,
        packing: &Packing,
        row: StateRow,
    ) -> Result<(), RunError> {
        let dir = self.dir;
        let comment = [
            ("p_star", format!("{}", planned.pressure)),
            ("stage", planned.stage.name().to_string()),
        ];
        snapshot::save(&dir.join(format!("states/state-{index:03}.json")), packing)?;
        snapshot::save_xyz(
            &dir.join(format!("states/state-{index:03}.xyz")),
            packing,
            &comment,
        )?;
        self.checkpoint.rows.push(row);
        write_states(dir, &self.checkpoint.rows)?;
        self.checkpoint.phase = Phase::States { done: index + 1 };
        self.checkpoint.packing = SnapshotData::from_packing(packing);
        write_checkpoint(&self.checkpoint_path, &self.checkpoint)?;
        self.log.state_done();
        Ok(())
    }
}

/// The error of a run stopped by a solver failure, saying what was kept.
fn stopped(error: SolverError, checkpoint_path: &Path, checkpoint: &Checkpoint) -> RunError {
    let kept = if checkpoint_path.exists() {
        format!(
            "the last good state (t = {:.3} T0, {} states done) is kept in {}",
            checkpoint.packing.time,
            checkpoint.rows.len(),
            checkpoint_path.display()
        )
    } else {
        "no checkpoint had been written yet (it failed in the first aggregation chunk)".to_string()
    };
    RunError::Stopped { error, kept }
}

/// A run may be resumed with a config that differs from the stored one only in the end of its loading
/// programme (`protocol.final_pressure`, `protocol.unload_to`), and only while the states already done are
/// the first states of the new plan: that extends a ramp, or adds an unloading ramp, to a finished run.
/// While it is still aggregating, the end of the aggregation may change too (`aggregation.max_time`,
/// `aggregation.largest_cluster_fraction`): the trajectory so far is the same under either.
fn check_resumable(
    stored: &Config,
    config: &Config,
    cp: &Checkpoint,
    dir: &Path,
) -> Result<(), RunError> {
    let mut comparable = config.clone();
    comparable.protocol.final_pressure = stored.protocol.final_pressure;
    comparable.protocol.unload_to = stored.protocol.unload_to;
    if cp.phase == Phase::Aggregation {
        comparable.aggregation.max_time = stored.aggregation.max_time;
        comparable.aggregation.largest_cluster_fraction =
            stored.aggregation.largest_cluster_fraction;
    }
    let mismatch = |key: String, hint: String| RunError::ConfigMismatch {
        dir: dir.display().to_string(),
        key,
        hint,
    };
    let changed = |key: String| {
        let hint = format!(
            ": {} when started, {} now; `--set {}` continues it as started",
            stored.value_of(&key),
            config.value_of(&key),
            stored.override_of(&key)
        );
        mismatch(key, hint)
    };
    if let Some(key) = stored.differing_keys(&comparable, &[]).into_iter().next() {
        return Err(changed(key));
    }
    if cp.plan.is_some() {
        // A run with its own plan (unloading from a saved state) resumes with its config unchanged.
        return match stored.differing_keys(config, &[]).into_iter().next() {
            Some(key) => Err(changed(key)),
            None => Ok(()),
        };
    }
    let p = &config.protocol;
    let new_plan = plan(
        p.assembly_pressure,
        p.final_pressure,
        p.steps_per_decade,
        p.unload_to,
    );
    let prefix_holds = cp.rows.len() <= new_plan.len()
        && cp.rows.iter().zip(&new_plan).all(|(row, planned)| {
            row.stage == planned.stage.name() && row.p_star == planned.pressure
        });
    if !prefix_holds {
        let key = if stored.protocol.final_pressure != config.protocol.final_pressure {
            "protocol.final_pressure"
        } else {
            "protocol.unload_to"
        };
        return Err(mismatch(
            key.to_string(),
            ": the states already done are not the start of the new plan".into(),
        ));
    }
    Ok(())
}

/// Progress lines on stderr: stage, P*, simulated time, residual, rate, ETA, at most every 2 s.
struct ConsoleMonitor {
    enabled: bool,
    /// Put before every line (`[sample K] ` when samples run in parallel).
    prefix: String,
    n: usize,
    stage: String,
    pressure: Option<f64>,
    stage_start: Instant,
    last: Instant,
    run_start: Instant,
    /// States finished by this process, and their wall time, the assembly apart: it is one long
    /// collapse, not a guide to the consolidation steps.
    states_done: usize,
    states_wall: f64,
    assembly_wall: Option<f64>,
    previous_steps: u64,
    recent_steps: u64,
}

impl ConsoleMonitor {
    fn new(enabled: bool, n: usize) -> Self {
        let now = Instant::now();
        ConsoleMonitor {
            enabled,
            prefix: String::new(),
            n,
            stage: String::new(),
            pressure: None,
            stage_start: now,
            last: now,
            run_start: now,
            states_done: 0,
            states_wall: 0.0,
            assembly_wall: None,
            previous_steps: 0,
            recent_steps: 0,
        }
    }

    fn line(&self, text: &str) {
        if self.enabled {
            eprintln!(
                "{}[{:>7.1} s] {text}",
                self.prefix,
                self.run_start.elapsed().as_secs_f64()
            );
        }
    }

    fn stage(&mut self, stage: String, pressure: Option<f64>) {
        self.stage = stage;
        self.pressure = pressure;
        self.stage_start = Instant::now();
    }

    fn state_done(&mut self) {
        let wall = self.stage_start.elapsed().as_secs_f64();
        if self.stage.starts_with("assembly") {
            self.assembly_wall = Some(wall);
        } else {
            self.states_done += 1;
            self.states_wall += wall;
        }
    }

    /// The time left: the states after the current one (`k/total` in the stage's name, counted from
    /// 1) at the mean wall time of the states finished so far, plus what the current one has left.
    fn eta(&self, wall: f64) -> Option<f64> {
        let (_, position) = self.stage.rsplit_once(' ')?;
        let (k, total) = position.split_once('/')?;
        let (k, total) = (k.parse::<usize>().ok()?, total.parse::<usize>().ok()?);
        let mean = if self.states_done > 0 {
            self.states_wall / self.states_done as f64
        } else {
            self.assembly_wall?
        };
        Some((total.saturating_sub(k) as f64 * mean + (mean - wall).max(0.0)).max(0.0))
    }
}

impl Monitor for ConsoleMonitor {
    fn update(&mut self, p: &Progress) {
        // Steps since the last update (a new solver call starts counting from zero again).
        self.recent_steps += if p.steps >= self.previous_steps {
            p.steps - self.previous_steps
        } else {
            p.steps
        };
        self.previous_steps = p.steps;
        let interval = self.last.elapsed().as_secs_f64();
        if !self.enabled || interval < 2.0 {
            return;
        }
        self.last = Instant::now();
        let wall = self.stage_start.elapsed().as_secs_f64().max(1e-9);
        let steps_per_s = self.recent_steps as f64 / interval;
        self.recent_steps = 0;
        let mut text = self.stage.clone();
        if let Some(pr) = self.pressure {
            text += &format!(" P* = {pr:.4}");
        }
        // Solvers without a physical time (FIRE) report iterations instead.
        let clock = if p.time > 0.0 {
            format!("t = {:.1} T0", p.time)
        } else {
            format!("iteration {}", p.steps)
        };
        text += &format!(
            ": {clock}, {:.3e} steps/s ({:.2e} particle-steps/s at N = {})",
            steps_per_s,
            steps_per_s * self.n as f64,
            self.n
        );
        if let Some(c) = p.clusters {
            text += &format!(
                ", {} clusters (largest {:.2} %)",
                c.count,
                100.0 * c.largest as f64 / self.n as f64
            );
        }
        if p.relative_residual.is_finite() {
            text += &format!(", residual {:.2e} F1", p.relative_residual);
        }
        if let Some(left) = self.eta(wall) {
            text += &format!(", ETA {left:.0} s");
        }
        self.line(&text);
    }
}

/// The equilibrator `solver` configured by `config` (`equilibrium`, `[dynamics]`, `[fire]`,
/// `[statics]`).
pub fn equilibrator(config: &Config, solver: Solver) -> Box<dyn Equilibrator> {
    match solver {
        Solver::Dynamic => Box::new(dynamic_equilibrator(config)),
        Solver::Fire => Box::new(FireEquilibrator {
            law: config.law.params(),
            params: config.fire,
            dynamics: config.dynamics,
            tolerance: config.equilibrium.tolerance,
            check_interval: config.equilibrium.check_interval,
        }),
        Solver::Static => Box::new(static_equilibrator(config)),
    }
}

/// The dynamic equilibrator of a run's config (`equilibrium` and `[dynamics]` keys).
pub fn dynamic_equilibrator(config: &Config) -> DynamicEquilibrator {
    let e = &config.equilibrium;
    DynamicEquilibrator {
        law: config.law.params(),
        params: config.dynamics,
        tolerance: e.tolerance,
        check_interval: e.check_interval,
        max_time: e.max_time,
    }
}

/// The static equilibrator of a run's config (`equilibrium`, `[dynamics]`, `[fire]` and `[statics]`
/// keys).
pub fn static_equilibrator(config: &Config) -> StaticEquilibrator {
    let e = &config.equilibrium;
    StaticEquilibrator {
        law: config.law.params(),
        params: config.statics,
        dynamics: config.dynamics,
        fire: config.fire,
        stability: e.stability_check.then_some(StabilityCheck {
            tolerance: e.stability_tolerance,
            modes: e.stability_modes,
        }),
        tolerance: e.tolerance,
        check_interval: e.check_interval,
        max_time: e.max_time,
        strain_guard: None,
        tangents: Default::default(),
    }
}

/// Start a run of the states `plan` from `packing` into `out` (no gas, no aggregation), with `config`.
/// A run in `out` already is refused unless `options.resume`, and then continued.
pub fn run_plan(
    config: &Config,
    packing: &Packing,
    plan: Vec<PlannedState>,
    out: &Path,
    options: &RunOptions,
) -> Result<SampleSummary, RunError> {
    if out.join("checkpoint.json").exists() {
        if !options.resume {
            return Err(RunError::Exists {
                dir: out.display().to_string(),
            });
        }
        return resume_plan(config, out, options);
    }
    create_dir(&out.join("states"))?;
    snapshot::write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    write_checkpoint(
        &out.join("checkpoint.json"),
        &Checkpoint::before_the_states(packing, Some(plan)),
    )?;
    resume_plan(config, out, options)
}

/// Continue the run of a plan in `out` (as [`run_plan`] started it).
pub fn resume_plan(
    config: &Config,
    out: &Path,
    options: &RunOptions,
) -> Result<SampleSummary, RunError> {
    run_sample(
        config,
        0,
        out,
        &RunOptions {
            resume: true,
            progress: options.progress,
            aggregate_only: false,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::ConsoleMonitor;

    #[test]
    fn the_eta_counts_the_states_left_in_the_plan_and_leaves_the_assembly_out() {
        let mut m = ConsoleMonitor::new(false, 10);
        m.stage("assembly 1/26".into(), Some(0.01));
        assert_eq!(m.eta(1.0), None, "no state done: no estimate");
        m.assembly_wall = Some(800.0);
        m.stage("consolidation 2/26".into(), Some(0.0133));
        // Only the assembly is done: its wall time is the estimate.
        assert_eq!(m.eta(100.0), Some(24.0 * 800.0 + 700.0));
        // Resumed at state 23 of 26 with two states of 100 s done by this process.
        m.states_done = 2;
        m.states_wall = 200.0;
        m.stage("consolidation 23/26".into(), Some(5.6));
        assert_eq!(m.eta(30.0), Some(3.0 * 100.0 + 70.0));
        assert_eq!(
            m.eta(500.0),
            Some(300.0),
            "a long state adds nothing of its own"
        );
    }
}
