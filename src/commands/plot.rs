//! The `plot` command: two columns of a CSV table drawn against each other, one series per value of a
//! third column ([`crate::io::plot::plot_table`]).

use crate::commands::{ArgHelp, Output};
use std::path::PathBuf;

/// Draw two columns of a CSV table against each other (x on a log scale), one series per value of
/// a third column: writes OUT.svg and OUT.png (e.g. validation/barostat.csv).
#[derive(clap::Args)]
#[command(arg_help("out", "Output stem: OUT.svg and OUT.png"))]
pub struct PlotArgs {
    /// The CSV table.
    pub csv: PathBuf,
    /// Column of the x axis (positive values; log scale).
    #[arg(long)]
    pub x: String,
    /// Column of the y axis.
    #[arg(long)]
    pub y: String,
    /// Column whose values name the series (default: one series).
    #[arg(long)]
    pub series: Option<String>,
    /// Title of the figure.
    #[arg(long, default_value = "")]
    pub title: String,
    #[command(flatten)]
    pub output: Output,
}

/// `cohpack plot`: draw the figure and say where.
pub fn execute(args: PlotArgs) -> anyhow::Result<()> {
    let out = &args.output.out;
    crate::io::plot::plot_table(
        &args.csv,
        &args.x,
        &args.y,
        args.series.as_deref(),
        &args.title,
        out,
    )?;
    println!("wrote {}.svg and .png", out.display());
    Ok(())
}
