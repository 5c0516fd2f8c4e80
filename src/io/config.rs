//! Run configuration: TOML files read with serde into the parameter structs of the layers that use
//! them (each documents its keys with their units and defaults and validates them beside its code),
//! with errors that name the key (docs/MODEL.md gives the defaults; docs/reference.md lists the keys).
//!
//! Overrides `--set section.key=value` are applied to the TOML document before it is read, so they are
//! checked exactly like the file.

use crate::dynamics::DynamicsParams;
pub use crate::equilibrium::{EquilibriumConfig, Solver};
pub use crate::model::law::LawConfig;
use crate::model::params::{at_least_one, check, InvalidParameter};
pub use crate::protocol::aggregation::AggregationConfig;
pub use crate::protocol::gas::GasConfig;
pub use crate::protocol::ProtocolConfig;
use crate::statics::equilibrator::StaticParams;
use crate::statics::fire::FireParams;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A configuration error: the file or key, and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The cause is in the message (and not chained as a source, which would print it twice).
    #[error("cannot read config file {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("config key `{key}`: expected {expected}, got {got}")]
    Value {
        key: String,
        expected: String,
        got: String,
    },
    #[error("--set `{0}`: expected section.key=value (for example law.mu_r=0)")]
    Override(String),
}

/// A deserialisation message with the Rust type names of the expected values said in words
/// (`expected usize` becomes `expected a whole number >= 0`).
fn plain_type_names(message: &str) -> String {
    [
        ("expected usize", "expected a whole number >= 0"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected u128", "expected a whole number >= 0"),
        ("expected f64", "expected a number"),
        ("expected a boolean", "expected true or false"),
    ]
    .iter()
    .fold(message.to_string(), |m, (rust, plain)| {
        m.replace(rust, plain)
    })
}

/// Sample size and seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SampleConfig {
    /// Number of disks `N`.
    pub n: usize,
    /// Number of independent samples, run in parallel as the cores allow (sample `k` uses RNG stream `k`;
    /// its files are the same bits as when it runs alone).
    pub samples: usize,
    /// Seed of the run's random numbers.
    pub seed: u64,
}

impl SampleConfig {
    /// Check every value (keys relative to `[sample]`).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        check("n", self.n as f64, "an integer >= 2", |x| x >= 2.0)?;
        at_least_one("samples", self.samples as f64)
    }
}

impl Default for SampleConfig {
    fn default() -> Self {
        SampleConfig {
            n: 400,
            samples: 1,
            seed: 1,
        }
    }
}

/// A whole run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub sample: SampleConfig,
    pub law: LawConfig,
    pub gas: GasConfig,
    pub aggregation: AggregationConfig,
    pub dynamics: DynamicsParams,
    pub equilibrium: EquilibriumConfig,
    pub fire: FireParams,
    pub statics: StaticParams,
    pub protocol: ProtocolConfig,
}

/// The built-in quick scenario: a few hundred disks, rolling resistance on, the whole ramp to 13.3.
pub const QUICK: &str = include_str!("../../configs/quick.toml");

impl Config {
    /// The keys (as `section.key`) whose values differ between `self` and `other`, in the order of the
    /// sections and keys of `self`, leaving out those in `ignore`.
    pub fn differing_keys(&self, other: &Config, ignore: &[&str]) -> Vec<String> {
        let (ta, tb) = (self.as_table(), other.as_table());
        let empty = toml::Table::new();
        let mut out = Vec::new();
        for (section, va) in &ta {
            let sa = va.as_table().unwrap_or(&empty);
            let sb = tb.get(section).and_then(|v| v.as_table()).unwrap_or(&empty);
            for key in sa.keys().chain(sb.keys().filter(|k| !sa.contains_key(*k))) {
                let name = format!("{section}.{key}");
                if sa.get(key) != sb.get(key) && !ignore.contains(&name.as_str()) {
                    out.push(name);
                }
            }
        }
        out
    }

    /// The value of `section.key`, as TOML text (`(unset)` for a key it does not have).
    pub fn value_of(&self, name: &str) -> String {
        self.value(name).map_or("(unset)".into(), |v| v.to_string())
    }

    /// The value of `section.key`, if the config has that key.
    fn value(&self, name: &str) -> Option<toml::Value> {
        let (section, key) = name.split_once('.').unwrap_or((name, ""));
        self.as_table()
            .get(section)
            .and_then(|v| v.as_table())
            .and_then(|t| t.get(key))
            .cloned()
    }

    /// `section.key=value` as `--set` reads it back to this config's value: a string bare where
    /// `--set` would take it for a string anyway (`statics.relaxation_masses=uniform`), any other value as
    /// TOML text.
    pub fn override_of(&self, name: &str) -> String {
        let text = match self.value(name) {
            Some(toml::Value::String(s)) if parse_override_value(&s).is_none() => s,
            Some(v) => v.to_string(),
            None => "(unset)".into(),
        };
        format!("{name}={text}")
    }

    fn as_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("config serialises")
    }

    /// Read a TOML file, apply `--set` overrides, validate.
    pub fn from_file(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: path.display().to_string(),
            cause,
        })?;
        Self::from_toml(&text, &path.display().to_string(), overrides)
    }

    /// Read TOML text (`origin` names it in errors), apply overrides, validate.
    pub fn from_toml(text: &str, origin: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut doc: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Parse {
                    origin: origin.to_string(),
                    message: e.to_string(),
                })?;
        for o in overrides {
            apply_override(&mut doc, o)?;
        }
        let config: Config = doc
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                origin: origin.to_string(),
                message: plain_type_names(&e.to_string()),
            })?;
        config.validate()?;
        Ok(config)
    }

    /// The built-in quick scenario.
    pub fn quick(overrides: &[String]) -> Result<Self, ConfigError> {
        Self::from_toml(QUICK, "built-in quick scenario", overrides)
    }

    /// The optional keys left unset, each with what its absence means (TOML has no null, so
    /// [`Config::to_toml`] leaves them out; `cohpack config` lists them as comments).
    pub fn unset_keys(&self) -> Vec<(&'static str, &'static str)> {
        let mut keys = Vec::new();
        if self.aggregation.time_step_factor.is_none() {
            keys.push((
                "aggregation.time_step_factor",
                "the dynamics' dynamics.time_step_factor",
            ));
        }
        if self.statics.relaxation_drag.is_none() {
            keys.push(("statics.relaxation_drag", "the ramp's dynamics.drag"));
        }
        if self.protocol.unload_to.is_none() {
            keys.push(("protocol.unload_to", "no unloading after the consolidation"));
        }
        keys
    }

    /// The configuration as TOML (what a run directory records).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }

    /// Check every value: finite, in range (each section's own `validate`, its keys prefixed with the
    /// section's name).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let sections = [
            ("sample", self.sample.validate()),
            ("law", self.law.validate()),
            ("gas", self.gas.validate()),
            ("aggregation", self.aggregation.validate()),
            ("dynamics", self.dynamics.validate()),
            ("equilibrium", self.equilibrium.validate()),
            ("fire", self.fire.validate()),
            ("statics", self.statics.validate()),
            ("protocol", self.protocol.validate()),
        ];
        for (section, checked) in sections {
            checked.map_err(|e| ConfigError::from(e.in_section(section)))?;
        }
        Ok(())
    }
}

impl From<InvalidParameter> for ConfigError {
    fn from(e: InvalidParameter) -> Self {
        ConfigError::Value {
            key: e.key,
            expected: e.expected,
            got: e.got,
        }
    }
}

/// The value of an override read as TOML (`0.5`, `true`, `"x"`); `None` where it is not TOML.
fn parse_override_value(text: &str) -> Option<toml::Value> {
    format!("v = {text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
}

/// Apply `section.key=value` to a TOML document; the value is read as TOML (`0.5`, `true`, `"x"`),
/// falling back to a string.
fn apply_override(doc: &mut toml::Table, text: &str) -> Result<(), ConfigError> {
    let (path, value) = text
        .split_once('=')
        .ok_or_else(|| ConfigError::Override(text.to_string()))?;
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.len() != 2 || keys.iter().any(|k| k.is_empty()) {
        return Err(ConfigError::Override(text.to_string()));
    }
    let value_text = value.trim();
    let parsed = parse_override_value(value_text)
        .unwrap_or_else(|| toml::Value::String(value_text.to_string()));
    let section = doc
        .entry(keys[0].to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    match section {
        toml::Value::Table(t) => {
            t.insert(keys[1].to_string(), parsed);
            Ok(())
        }
        _ => Err(ConfigError::Override(text.to_string())),
    }
}
