//! Run configuration: TOML files read with serde, every key documented with its unit and default,
//! validated with errors that name the key (MODEL.md gives the defaults; README.md lists the keys).
//!
//! Overrides `--set section.key=value` are applied to the TOML document before it is read, so they are
//! checked exactly like the file.

use crate::dynamics::DynamicsParams;
use crate::model::LawParams;
use crate::protocol::aggregation::ClusterCheck;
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
    /// Number of independent samples (run one after the other; sample `k` uses RNG stream `k`).
    pub samples: usize,
    /// Seed of the run's random numbers.
    pub seed: u64,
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

/// The interaction law (MODEL.md section 4, Table 1); units `a = F0 = m = 1`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LawConfig {
    /// Friction coefficient `mu`.
    pub mu: f64,
    /// Normal stiffness `K_N a / F0`.
    pub k_n: f64,
    /// `K_T / K_N`.
    pub k_t_over_k_n: f64,
    /// Adhesion range `D0 / a`.
    pub d0: f64,
    /// `K_R / (K_N a^2)`.
    pub k_r_over_k_n_a2: f64,
    /// Rolling-resistance length `mu_R / a` (0 switches rolling resistance off).
    pub mu_r: f64,
    /// Damping ratio `zeta` of the normal dashpot, `alpha_N = 2 zeta sqrt(m_ij K_N)`.
    pub zeta: f64,
    /// Adhesion on (`F0` attraction) or off (a cohesionless scene).
    pub adhesion: bool,
}

impl Default for LawConfig {
    fn default() -> Self {
        LawConfig {
            mu: 0.5,
            k_n: 1e5,
            k_t_over_k_n: 1.0,
            d0: 1e-3,
            k_r_over_k_n_a2: 1e-4,
            mu_r: 0.005,
            zeta: 0.5,
            adhesion: true,
        }
    }
}

impl LawConfig {
    pub fn params(&self) -> LawParams {
        LawParams {
            normal_stiffness: self.k_n,
            tangential_stiffness: self.k_t_over_k_n * self.k_n,
            rolling_stiffness: self.k_r_over_k_n_a2 * self.k_n,
            friction: self.mu,
            rolling_friction: self.mu_r,
            adhesion_force: if self.adhesion { 1.0 } else { 0.0 },
            adhesion_range: self.d0,
            damping_ratio: self.zeta,
        }
    }
}

/// The initial gas (MODEL.md section 7.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GasConfig {
    /// Solid fraction `Phi_I` of the gas.
    pub solid_fraction: f64,
    /// `V0 / V*`, the mean quadratic velocity of a disk of diameter `a` over `V* = sqrt(2 F0 D0 / m)`.
    pub v0_over_vstar: f64,
}

impl Default for GasConfig {
    fn default() -> Self {
        GasConfig {
            solid_fraction: 0.36,
            v0_over_vstar: 1.0,
        }
    }
}

/// Ballistic aggregation (MODEL.md section 7.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AggregationConfig {
    /// Give up if more than one cluster remains after this simulated time (T0).
    pub max_time: f64,
    /// Simulated time between two cluster counts (T0).
    pub check_interval: f64,
    /// Simulated time between two checkpoints of the aggregating gas (T0).
    pub checkpoint_interval: f64,
    /// `dt omega_max` of the aggregation; unset, the dynamics' `dynamics.time_step_factor`. The gas has
    /// few contacts per disk, far from the stability limit of a dense packing (validation/README.md,
    /// "The aggregation's time step").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_step_factor: Option<f64>,
    /// The stage ends once the largest cluster holds at least this fraction of the disks. 1, the default, is
    /// MODEL.md's one cluster; below 1 the last small clusters, which wander slowly in the pores of a
    /// network that already spans the cell, are left where they are (validation/README.md, "Ending
    /// the aggregation before the last small clusters join").
    pub largest_cluster_fraction: f64,
}

impl AggregationConfig {
    /// When the stage counts its clusters and when it ends.
    pub fn cluster_check(&self) -> ClusterCheck {
        ClusterCheck {
            interval: self.check_interval,
            largest_fraction: self.largest_cluster_fraction,
        }
    }

    /// The dynamics of the aggregation: `dynamics` with this stage's time step factor.
    pub fn dynamics(&self, dynamics: &DynamicsParams) -> DynamicsParams {
        DynamicsParams {
            time_step_factor: self.time_step_factor.unwrap_or(dynamics.time_step_factor),
            ..*dynamics
        }
    }
}

impl Default for AggregationConfig {
    fn default() -> Self {
        AggregationConfig {
            max_time: 20000.0,
            check_interval: 1.0,
            checkpoint_interval: 50.0,
            time_step_factor: None,
            largest_cluster_fraction: 1.0,
        }
    }
}

/// The equilibrium criterion and how long to look for it (MODEL.md section 5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EquilibriumConfig {
    /// Relative tolerance of the criterion (forces below `tol F1`, moments below `tol F1 a`, stress within
    /// `tol F1 / a`).
    pub tolerance: f64,
    /// Time steps between two checks of the criterion.
    pub check_interval: u64,
    /// Longest simulated time spent on one state (T0); the state is recorded with `equilibrium = false`
    /// if the criterion is not met by then (dynamic solver; FIRE stops at `fire.max_iterations`).
    pub max_time: f64,
    /// Which equilibrator brings each state to equilibrium.
    pub solver: Solver,
    /// Check the stability of every state (lowest eigenvalues of the symmetric tangent stiffness,
    /// `statics::stability`); the static solver always does.
    pub stability_check: bool,
    /// Eigenvalues within `stability_tolerance lambda_max` of zero count as floppy modes.
    pub stability_tolerance: f64,
    /// How many of the lowest eigenvalues are computed.
    pub stability_modes: usize,
}

/// The equilibrators a run can use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// The dynamic ramp (DEM with the barostat and the drag).
    #[default]
    Dynamic,
    /// FIRE 2.0 relaxation (statics).
    Fire,
    /// Damped Newton on the sparse stiffness, with a relaxation where Newton stalls (statics).
    Static,
}

impl Default for EquilibriumConfig {
    fn default() -> Self {
        EquilibriumConfig {
            tolerance: 1e-4,
            check_interval: 200,
            max_time: 5000.0,
            solver: Solver::Dynamic,
            stability_check: true,
            stability_tolerance: 1e-9,
            stability_modes: 6,
        }
    }
}

/// The loading programme (MODEL.md sections 7.3 to 7.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolConfig {
    /// Assembly pressure `P*` (the initial state).
    pub assembly_pressure: f64,
    /// Last pressure of the consolidation ramp `P*`.
    pub final_pressure: f64,
    /// Pressure steps per decade (8: a factor `10^(1/8)` per step).
    pub steps_per_decade: f64,
    /// If set, unload from the last consolidated state down to this `P*`.
    pub unload_to: Option<f64>,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        ProtocolConfig {
            assembly_pressure: 0.01,
            final_pressure: 13.3,
            steps_per_decade: 8.0,
            unload_to: None,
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
        let (section, key) = name.split_once('.').unwrap_or((name, ""));
        self.as_table()
            .get(section)
            .and_then(|v| v.as_table())
            .and_then(|t| t.get(key))
            .map_or("(unset)".into(), |v| v.to_string())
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

    /// Check every value: finite, in range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let s = &self.sample;
        check("sample.n", s.n as f64, "an integer >= 2", |x| x >= 2.0)?;
        check("sample.samples", s.samples as f64, "an integer >= 1", |x| {
            x >= 1.0
        })?;
        let l = &self.law;
        check("law.mu", l.mu, "a finite number >= 0", |x| x >= 0.0)?;
        check("law.k_n", l.k_n, "a finite number > 0", |x| x > 0.0)?;
        check(
            "law.k_t_over_k_n",
            l.k_t_over_k_n,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check("law.d0", l.d0, "a finite number in (0, 0.5)", |x| {
            x > 0.0 && x < 0.5
        })?;
        check(
            "law.k_r_over_k_n_a2",
            l.k_r_over_k_n_a2,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check("law.mu_r", l.mu_r, "a finite number >= 0", |x| x >= 0.0)?;
        check("law.zeta", l.zeta, "a finite number >= 0", |x| x >= 0.0)?;
        let g = &self.gas;
        check(
            "gas.solid_fraction",
            g.solid_fraction,
            "a number in (0, 0.5]",
            |x| x > 0.0 && x <= 0.5,
        )?;
        check(
            "gas.v0_over_vstar",
            g.v0_over_vstar,
            "a finite number >= 0",
            |x| x >= 0.0,
        )?;
        let a = &self.aggregation;
        check(
            "aggregation.max_time",
            a.max_time,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check(
            "aggregation.check_interval",
            a.check_interval,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check(
            "aggregation.checkpoint_interval",
            a.checkpoint_interval,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        if let Some(factor) = a.time_step_factor {
            check(
                "aggregation.time_step_factor",
                factor,
                "a finite number > 0",
                |x| x > 0.0,
            )?;
        }
        check(
            "aggregation.largest_cluster_fraction",
            a.largest_cluster_fraction,
            "a number in (0, 1]",
            |x| x > 0.0 && x <= 1.0,
        )?;
        let d = &self.dynamics;
        check(
            "dynamics.time_step_factor",
            d.time_step_factor,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check(
            "dynamics.drag_delay",
            d.drag_delay,
            "a finite number >= 0",
            |x| x >= 0.0,
        )?;
        check("dynamics.drag", d.drag, "a finite number >= 0", |x| {
            x >= 0.0
        })?;
        check(
            "dynamics.cell_mass",
            d.cell_mass,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check(
            "dynamics.cell_damping",
            d.cell_damping,
            "a finite number >= 0",
            |x| x >= 0.0,
        )?;
        check(
            "dynamics.max_strain_rate",
            d.max_strain_rate,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check("dynamics.skin", d.skin, "a finite number > 0", |x| x > 0.0)?;
        let e = &self.equilibrium;
        check(
            "equilibrium.tolerance",
            e.tolerance,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check(
            "equilibrium.check_interval",
            e.check_interval as f64,
            "an integer >= 1",
            |x| x >= 1.0,
        )?;
        check(
            "equilibrium.max_time",
            e.max_time,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        let f = &self.fire;
        for (key, value) in [
            ("fire.dt_start", f.dt_start),
            ("fire.dt_max", f.dt_max),
            ("fire.dt_min", f.dt_min),
            ("fire.f_inc", f.f_inc),
            ("fire.f_dec", f.f_dec),
            ("fire.alpha_start", f.alpha_start),
            ("fire.f_alpha", f.f_alpha),
            ("fire.max_displacement", f.max_displacement),
        ] {
            check(key, value, "a finite number > 0", |x| x > 0.0)?;
        }
        check(
            "fire.max_iterations",
            f.max_iterations as f64,
            "an integer >= 1",
            |x| x >= 1.0,
        )?;
        check(
            "equilibrium.stability_tolerance",
            e.stability_tolerance,
            "a finite number in (0, 1)",
            |x| x > 0.0 && x < 1.0,
        )?;
        check(
            "equilibrium.stability_modes",
            e.stability_modes as f64,
            "an integer >= 1",
            |x| x >= 1.0,
        )?;
        let st = &self.statics;
        check(
            "statics.newton_iterations",
            st.newton_iterations as f64,
            "an integer >= 1",
            |x| x >= 1.0,
        )?;
        for (key, value) in [
            ("statics.max_step", st.max_step),
            ("statics.margin", st.margin),
            ("statics.relaxation_time", st.relaxation_time),
            ("statics.max_relaxation_time", st.max_relaxation_time),
            ("statics.handoff", st.handoff),
            (
                "statics.relaxation_time_step_factor",
                st.relaxation_time_step_factor,
            ),
        ] {
            check(key, value, "a finite number > 0", |x| x > 0.0)?;
        }
        for (key, value) in [
            (
                "statics.relaxation_drag",
                st.relaxation_drag.unwrap_or(self.dynamics.drag),
            ),
            (
                "statics.relaxation_cell_mass_below",
                st.relaxation_cell_mass_below,
            ),
        ] {
            check(key, value, "a finite number >= 0", |x| x >= 0.0)?;
        }
        let p = &self.protocol;
        check(
            "protocol.assembly_pressure",
            p.assembly_pressure,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check(
            "protocol.final_pressure",
            p.final_pressure,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        check(
            "protocol.steps_per_decade",
            p.steps_per_decade,
            "a finite number > 0",
            |x| x > 0.0,
        )?;
        if let Some(u) = p.unload_to {
            check("protocol.unload_to", u, "a finite number > 0", |x| x > 0.0)?;
        }
        Ok(())
    }
}

fn check(
    key: &str,
    value: f64,
    expected: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<(), ConfigError> {
    if value.is_finite() && ok(value) {
        Ok(())
    } else {
        Err(ConfigError::Value {
            key: key.to_string(),
            expected: expected.to_string(),
            got: value.to_string(),
        })
    }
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
    let parsed: toml::Value = format!("v = {value_text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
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
