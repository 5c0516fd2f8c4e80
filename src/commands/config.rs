//! The `config` command: print a config with every key (the built-in quick scenario, or a config file),
//! `--set` overrides applied, and what each unset key means.

use crate::commands::ConfigSource;

/// Print a config (the built-in quick scenario, or CONFIG with --set applied) with every key.
#[derive(clap::Args)]
pub struct ConfigArgs {
    #[command(flatten)]
    pub config: ConfigSource,
}

/// `cohpack config`: the config as TOML, then a comment line per unset key.
pub fn execute(args: ConfigArgs) -> anyhow::Result<()> {
    let config = args.config.load()?;
    print!("{}", config.to_toml());
    for (key, meaning) in config.unset_keys() {
        println!("# {key} is unset: {meaning}");
    }
    Ok(())
}
