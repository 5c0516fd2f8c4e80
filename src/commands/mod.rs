//! The commands of the `cohpack` command line, one per file, on top of every other layer: each reads
//! its inputs, drives the library and writes its outputs.
//!
//! Each file holds its command's arguments (a `clap::Args` struct whose doc comments are the help
//! text) and its `execute`, which runs the command and prints what it reports. This file holds the
//! command line itself ([`Cli`], [`Command`]), the options several commands share (declared once here
//! and flattened into the commands' arguments; a command gives a shared option its own help text with
//! [`ArgHelp::arg_help`]), and the interrupt handler of the commands that write resumable
//! directories.

pub mod analyze;
pub mod bench_scaling;
pub mod config;
pub mod crossval;
pub mod fractal;
pub mod merge;
pub mod moduli;
pub mod peers;
pub mod plot;
pub mod refine;
pub mod run;
pub mod stability;
pub mod stress_test;
pub mod summary;
pub mod table2;
pub mod tension;
pub mod tradeoff;
pub mod unload;

use crate::io::config::Config;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The command line of `cohpack`.
#[derive(clap::Parser)]
#[command(
    name = "cohpack",
    version,
    about = "2D cohesive granular packings: aggregation, consolidation, equilibrium"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands, in the order `cohpack --help` lists them; each one's help text is the doc comment
/// of its arguments.
#[derive(clap::Subcommand)]
pub enum Command {
    Run(run::RunArgs),
    Tradeoff(tradeoff::TradeoffArgs),
    Analyze(analyze::AnalyzeArgs),
    Fractal(fractal::FractalArgs),
    Merge(merge::MergeArgs),
    Table2(table2::Table2Args),
    Unload(unload::UnloadArgs),
    Stability(stability::StabilityArgs),
    Crossval(crossval::CrossvalArgs),
    Refine(refine::RefineArgs),
    Moduli(moduli::ModuliArgs),
    Plot(plot::PlotArgs),
    Summary(summary::SummaryArgs),
    TensionFigure(tension::TensionFigureArgs),
    Tension(tension::TensionArgs),
    Stress(stress_test::StressArgs),
    Config(config::ConfigArgs),
    BenchScaling(bench_scaling::BenchScalingArgs),
    Peers(peers::PeersArgs),
}

impl Command {
    /// The output directory of a command that writes a resumable run directory (`run`, `unload`,
    /// `crossval`), which [`stop_cleanly_on_interrupt`] names.
    pub fn resumable_out(&self) -> Option<&Path> {
        match self {
            Command::Run(a) => Some(&a.output.out),
            Command::Unload(a) => Some(&a.output.out),
            Command::Crossval(a) => Some(&a.output.out),
            _ => None,
        }
    }

    /// Run the command.
    pub fn execute(self) -> Result<()> {
        match self {
            Command::Run(a) => run::execute(a),
            Command::Tradeoff(a) => tradeoff::execute(a),
            Command::Analyze(a) => analyze::execute(a),
            Command::Fractal(a) => fractal::execute(a),
            Command::Merge(a) => merge::execute(a),
            Command::Table2(a) => table2::execute(a),
            Command::Unload(a) => unload::execute(a),
            Command::Stability(a) => stability::execute(a),
            Command::Crossval(a) => crossval::execute(a),
            Command::Refine(a) => refine::execute(a),
            Command::Moduli(a) => moduli::execute(a),
            Command::Plot(a) => plot::execute(a),
            Command::Summary(a) => summary::execute(a),
            Command::TensionFigure(a) => tension::execute_figure(a),
            Command::Tension(a) => tension::execute(a),
            Command::Stress(a) => stress_test::execute(a),
            Command::Config(a) => config::execute(a),
            Command::BenchScaling(a) => bench_scaling::execute(a),
            Command::Peers(a) => peers::execute(a),
        }
    }
}

/// Stop at SIGINT or SIGTERM with a message instead of dying silently. Every file is written atomically
/// and the checkpoint after every finished piece of work, so the run directory is resumable whenever
/// the signal comes; the state in progress is redone by `--resume`.
pub fn stop_cleanly_on_interrupt(out: &Path) -> Result<()> {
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

/// A command's own help text for a shared option: `#[command(arg_help(ID, TEXT))]` on its arguments
/// (with this trait in scope) sets the help of the argument `ID` where the shared declaration has none
/// or says less. The argument keeps its place (`Command::mut_arg` would move it last, and with it its
/// place in the usage line).
pub trait ArgHelp {
    fn arg_help(self, id: &str, text: &'static str) -> Self;
}

impl ArgHelp for clap::Command {
    fn arg_help(self, id: &str, text: &'static str) -> Self {
        assert!(
            self.get_arguments().any(|a| a.get_id() == id),
            "`{}` has no argument `{id}` to give a help text",
            self.get_name()
        );
        self.mut_args(|a| if a.get_id() == id { a.help(text) } else { a })
    }
}

/// `-o, --out <OUT>`: where a command writes (a directory or a file stem, as its help says).
#[derive(clap::Args)]
pub struct Output {
    #[arg(long, short)]
    pub out: PathBuf,
}

/// `--out <OUT>` (no short form): the Markdown report a command writes.
#[derive(clap::Args)]
pub struct Report {
    #[arg(long)]
    pub out: PathBuf,
}

/// `[CONFIG]` and `--set KEY=VALUE`: the config a command runs (none: the built-in quick scenario).
#[derive(clap::Args)]
pub struct ConfigSource {
    pub config: Option<PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ConfigSource {
    /// The config file with the `--set` overrides applied, or the quick scenario with them.
    pub fn load(&self) -> Result<Config> {
        Ok(match &self.config {
            Some(path) => Config::from_file(path, &self.set)?,
            None => Config::quick(&self.set)?,
        })
    }
}

/// `--resume`: continue the work found in the output directory.
#[derive(clap::Args)]
pub struct Resume {
    #[arg(long)]
    pub resume: bool,
}

/// `-q, --quiet`: no progress lines.
#[derive(clap::Args)]
pub struct Quiet {
    #[arg(long, short)]
    pub quiet: bool,
}

/// The run options of `--resume` and `--quiet`.
pub fn run_options(resume: &Resume, quiet: &Quiet) -> run::RunOptions {
    run::RunOptions {
        resume: resume.resume,
        progress: !quiet.quiet,
        aggregate_only: false,
    }
}

/// `<RUN>`: one run directory to read.
#[derive(clap::Args)]
pub struct RunDir {
    pub run: PathBuf,
}

/// `<RUNS>...`: the run directories to read, at least one.
#[derive(clap::Args)]
pub struct RunDirs {
    /// Run directories (as written by `cohpack run`).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
}

/// `--label LABEL` (repeatable): a label per input directory, in order.
#[derive(clap::Args)]
pub struct Labels {
    #[arg(long = "label")]
    pub labels: Vec<String>,
}

impl Labels {
    /// The label of input `k` (`dir`): the one given, else the directory's name (else its path).
    pub fn of(&self, k: usize, dir: &Path) -> String {
        self.labels.get(k).cloned().unwrap_or_else(|| {
            dir.file_name().map_or(dir.display().to_string(), |n| {
                n.to_string_lossy().to_string()
            })
        })
    }
}

/// `--eq1-window MIN,MAX`: the pressure window of the regime-II fit (Eq. 1).
#[derive(clap::Args)]
pub struct Eq1Window {
    #[arg(long, value_name = "MIN,MAX", default_value = "0.02,0.2")]
    pub eq1_window: String,
}

impl Eq1Window {
    /// The analysis options with this window (and figures or not).
    pub fn analyze_options(&self, figures: bool) -> Result<analyze::AnalyzeOptions> {
        let eq1_window = &self.eq1_window;
        let parts: Vec<f64> = eq1_window
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("--eq1-window `{eq1_window}`: expected MIN,MAX"))?;
        let [min, max] = parts[..] else {
            anyhow::bail!("--eq1-window `{eq1_window}`: expected two numbers MIN,MAX");
        };
        Ok(analyze::AnalyzeOptions {
            eq1_window: crate::analysis::fit::PressureWindow::new(min, max),
            figures,
            ..Default::default()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed() {
        // Builds every subcommand: clap's own checks, and every `arg_help` naming an argument.
        Cli::command().debug_assert();
    }
}
