//! The `cohpack` command line: parse it ([`cohpack::commands::Cli`], one command per file of
//! `src/commands/`), stop cleanly on an interrupt where the command writes a resumable directory, and
//! run the command.

use clap::Parser;
use cohpack::commands::{stop_cleanly_on_interrupt, Cli};

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if let Some(out) = cli.command.resumable_out() {
        stop_cleanly_on_interrupt(out)?;
    }
    cli.command.execute()
}
