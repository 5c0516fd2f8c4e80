//! The `stress` command, the stress suite: the program run on parameters and scenes nobody tried, each
//! case ending in a named [`CaseOutcome`] that is set beside the one expected (`cohpack stress
//! [--quick] --out DIR`, written as `DIR/stress.csv` and `DIR/stress.md`; the run directories of the
//! whole-protocol cases stay under `DIR/cases/`).
//!
//! The matrix: the normal stiffness `K_N a / F0` in {1e3, 1e5, 1e7}; the rolling-resistance length
//! `mu_R / a` in {0, 0.005, 0.5}; `P*` from 1e-4 to 1e3; `N` from 2 (too small for a periodic cell: refused
//! with the key named) to 1e5 (only the gas, the neighbour list, one force evaluation and one time step);
//! disks exactly touching (gap 0, at the kink of the adhesion law); a floppy chain without rolling
//! resistance; time steps past the stability limit of velocity Verlet (the blow-up must be detected, the
//! run stopped with a message and no NaN written); the static solver on singular and indefinite
//! stiffness. Every file a whole-protocol case leaves is scanned for non-finite numbers, and a case whose
//! files hold one ends as [`CaseOutcome::Failed`] whatever else it did: the program must never write NaN.
//!
//! `quick` picks the small cases (a few seconds in all, run as tests in `tests/stress.rs`); the full
//! suite adds larger `N`, ramps over the whole range of `P*` and the static equilibrator on stiff grains.

use crate::commands::run::{run_sample, RunOptions};
use crate::commands::Output;
use crate::dynamics::{DynamicEquilibrator, DynamicsParams, Integrator};
use crate::equilibrium::{DynamicsError, Equilibrator, EquilibriumReport, Silent, SolverError};
use crate::io::config::Config;
use crate::io::rundir::RunError;
use crate::io::snapshot::{self, SnapshotData};
use crate::io::table::write_csv;
use crate::model::{Cell, Grains, LawParams, Load, Packing};
use crate::statics::assemble::StaticProblem;
use crate::statics::equilibrator::{StabilityCheck, StaticEquilibrator, StaticParams};
use crate::statics::fire::FireParams;
use crate::statics::newton::{solve_increment, NewtonOutcome, NewtonParams};
use anyhow::Context;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// The stress suite: the program on extreme parameters and scenes (stiffness, rolling resistance,
/// P* from 1e-4 to 1e3, N from 2 to 1e5, touching disks, floppy chains, time steps past the stability
/// limit, singular and indefinite static problems), each case ending in a named outcome; writes
/// DIR/stress.csv and DIR/stress.md (run directories under DIR/cases/). Exits non-zero when a case
/// does not end as expected.
#[derive(clap::Args)]
pub struct StressArgs {
    /// Only the small cases (seconds).
    #[arg(long)]
    pub quick: bool,
    #[command(flatten)]
    pub output: Output,
}

/// `cohpack stress`: run the suite (a line per case), refused when a case did not end as expected.
pub fn execute(args: StressArgs) -> anyhow::Result<()> {
    let out = &args.output.out;
    let results = run_suite(args.quick, out, |r| {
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
    Ok(())
}

/// How a stress case ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CaseOutcome {
    /// Every state met the equilibrium criterion of docs/MODEL.md section 5.
    Equilibrium,
    /// The run ended, but at least one state is recorded with `equilibrium = false` (time budget spent).
    NotInEquilibrium,
    /// Newton reached the tolerance.
    Converged,
    /// Newton stopped: no step decreased the residual, or a disk left the pair list's reach.
    Stalled,
    /// Newton met a non-finite value or a failed factorisation, and said so.
    Diverged,
    /// The integration blew up; the run stopped with the message and wrote nothing of the stage.
    BlowUpDetected,
    /// The cell shrank below twice the neighbour-list radius; the run stopped with the message.
    CellTooSmall,
    /// The input was refused before anything ran, with the key named.
    RefusedInput,
    /// Setup only (large `N`): gas, neighbour list, one force evaluation and one step, all finite.
    Built,
    /// Anything else: an unexpected error, or a non-finite number in a result or a file.
    Failed,
}

impl CaseOutcome {
    pub fn name(&self) -> &'static str {
        match self {
            CaseOutcome::Equilibrium => "equilibrium",
            CaseOutcome::NotInEquilibrium => "not-in-equilibrium",
            CaseOutcome::Converged => "converged",
            CaseOutcome::Stalled => "stalled",
            CaseOutcome::Diverged => "diverged",
            CaseOutcome::BlowUpDetected => "blow-up-detected",
            CaseOutcome::CellTooSmall => "cell-too-small",
            CaseOutcome::RefusedInput => "refused-input",
            CaseOutcome::Built => "built",
            CaseOutcome::Failed => "failed",
        }
    }
}

/// What a case does.
#[derive(Clone, Debug)]
pub enum Scenario {
    /// The whole protocol (gas, aggregation, assembly, ramp) of the default config with these `--set`
    /// overrides, into `DIR/cases/NAME`.
    Protocol(Vec<String>),
    /// Gas of `n` disks, neighbour list, one force evaluation, one time step.
    Setup { n: usize },
    /// Two disks exactly touching (gap 0) in a large fixed cell; `statics`: the static equilibrator,
    /// else the dynamics.
    TouchingPair { statics: bool },
    /// A triangular crystal of equal disks exactly touching, compressed at `P*` (dynamics).
    TouchingCrystal { pressure: f64 },
    /// A bent chain of disks at the rest gap without rolling resistance (floppy: no bending stiffness),
    /// shaken, brought to rest; `statics`: the static equilibrator, else the dynamics.
    FloppyChain { statics: bool },
    /// Newton on a singular tangent: a crystal with a free disk far from it (three zero modes).
    StaticSingular,
    /// A pair in the attractive range (an indefinite tangent): Newton, then the static equilibrator.
    StaticIndefinite,
}

/// One case of the suite.
#[derive(Clone, Debug)]
pub struct Case {
    pub group: &'static str,
    pub name: String,
    /// The parameters, in words.
    pub parameters: String,
    pub scenario: Scenario,
    /// The outcomes that count as right (the first is the one expected).
    pub expected: Vec<CaseOutcome>,
    pub quick: bool,
}

/// What a case gave.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    pub group: String,
    pub name: String,
    pub parameters: String,
    pub expected: String,
    pub outcome: CaseOutcome,
    /// The outcome is one of those expected.
    pub as_expected: bool,
    /// States recorded (whole-protocol cases).
    pub states: usize,
    /// Largest residual reached over the states, relative to `F1` (NaN where not measured).
    pub residual: f64,
    /// Time steps or Newton iterations.
    pub steps: u64,
    pub wall_s: f64,
    /// The message, or what was measured.
    pub detail: String,
}

/// A whole-protocol case: the default config with the `--set` overrides `sets`.
fn protocol(
    group: &'static str,
    name: String,
    parameters: String,
    sets: Vec<String>,
    expected: &[CaseOutcome],
    quick: bool,
) -> Case {
    Case {
        group,
        name,
        parameters,
        scenario: Scenario::Protocol(sets),
        expected: expected.to_vec(),
        quick,
    }
}

/// A case on a hand-made scene.
fn scene(
    group: &'static str,
    name: &str,
    parameters: &str,
    scenario: Scenario,
    expected: &[CaseOutcome],
    quick: bool,
) -> Case {
    Case {
        group,
        name: name.to_string(),
        parameters: parameters.to_string(),
        scenario,
        expected: expected.to_vec(),
        quick,
    }
}

/// The overrides of a small whole-protocol case: `n` disks, seed 4, at most 1000 T0 per state (the
/// assembly of 16 disks with `mu_R/a = 0.5` collapses at the cap for about 500 T0), then `extra`.
fn small(n: usize, extra: &[&str]) -> Vec<String> {
    let mut v = vec![
        format!("sample.n={n}"),
        "sample.seed=4".into(),
        "equilibrium.max_time=1000".into(),
    ];
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

/// The cases of the suite (`quick`: only the small ones).
pub fn cases(quick: bool) -> Vec<Case> {
    let mut all = stiffness_cases();
    all.extend(rolling_cases());
    all.extend(pressure_cases());
    all.extend(size_cases());
    all.extend(time_step_cases());
    all.extend(static_solver_cases());
    all.extend(scene_cases());
    all.retain(|c| c.quick || !quick);
    all
}

/// Stiffness: the time step follows sqrt(m / K_N), so K_N = 1e7 takes 10 times the steps of 1e5.
fn stiffness_cases() -> Vec<Case> {
    let mut all = Vec::new();
    for (k_n, label) in [(1e3, "1e3"), (1e5, "1e5"), (1e7, "1e7")] {
        for n in [16usize, 64] {
            all.push(protocol(
                "stiffness",
                format!("k_n-{label}-n{n}"),
                format!("K_N a/F0 = {label}, N = {n}, P* 0.01 -> 0.0178"),
                small(
                    n,
                    &[&format!("law.k_n={k_n}"), "protocol.final_pressure=0.0178"],
                ),
                &[CaseOutcome::Equilibrium],
                n == 16 && k_n != 1e5,
            ));
        }
    }
    all
}

/// Rolling resistance.
fn rolling_cases() -> Vec<Case> {
    let mut all = Vec::new();
    for mu_r in ["0", "0.005", "0.5"] {
        for n in [16usize, 64] {
            all.push(protocol(
                "rolling",
                format!("mu_r-{mu_r}-n{n}"),
                format!("mu_R/a = {mu_r}, N = {n}, P* 0.01 -> 0.0178"),
                small(
                    n,
                    &[
                        &format!("law.mu_r={mu_r}"),
                        "protocol.final_pressure=0.0178",
                    ],
                ),
                &[CaseOutcome::Equilibrium],
                n == 16,
            ));
        }
    }
    all
}

/// Pressure: single states at the ends of the range, and the whole range in one ramp.
fn pressure_cases() -> Vec<Case> {
    let mut all = Vec::new();
    for (p, label) in [(1e-4, "1e-4"), (1e3, "1e3")] {
        all.push(protocol(
            "pressure",
            format!("p-{label}-n16"),
            format!("P* = {label} straight after aggregation, N = 16"),
            small(
                16,
                &[
                    &format!("protocol.assembly_pressure={p}"),
                    &format!("protocol.final_pressure={p}"),
                ],
            ),
            &[CaseOutcome::Equilibrium],
            true,
        ));
    }
    all.push(protocol(
        "pressure",
        "ramp-1e-4-to-1e3-n64".into(),
        "P* 1e-4 -> 1e3, one state per decade, N = 64".into(),
        small(
            64,
            &[
                "protocol.assembly_pressure=1e-4",
                "protocol.final_pressure=1e3",
                "protocol.steps_per_decade=1",
            ],
        ),
        &[CaseOutcome::Equilibrium],
        false,
    ));
    all.push(protocol(
        "pressure",
        "ramp-1e-4-to-1e3-k_n-1e7-n16".into(),
        "P* 1e-4 -> 1e3, one state per decade, K_N a/F0 = 1e7, N = 16".into(),
        small(
            16,
            &[
                "law.k_n=1e7",
                "protocol.assembly_pressure=1e-4",
                "protocol.final_pressure=1e3",
                "protocol.steps_per_decade=1",
            ],
        ),
        &[CaseOutcome::Equilibrium],
        false,
    ));
    all
}

/// Size.
fn size_cases() -> Vec<Case> {
    use CaseOutcome::*;
    let mut all = Vec::new();
    for (n, expected, quick) in [
        (2usize, RefusedInput, true),
        (5, Equilibrium, true),
        (8, Equilibrium, true),
        (400, Equilibrium, false),
    ] {
        all.push(protocol(
            "size",
            format!("n-{n}"),
            format!("N = {n}, P* = 0.01"),
            small(n, &["protocol.final_pressure=0.01"]),
            // Whether 5 disks fit depends on the radii drawn (the cell edge must exceed 2 (2 R_max +
            // D0 + skin)); 2 never fit at Phi_I = 0.36. Five disks that fit at the start may not
            // after the assembly's collapse: the undamped cell carries the compression on until the
            // edge is below that bound, and the run stops there.
            if n == 5 {
                &[Equilibrium, RefusedInput, CellTooSmall][..]
            } else {
                std::slice::from_ref(&expected)
            },
            quick,
        ));
    }
    all
}

/// Time steps past the stability limit (velocity Verlet: dt omega < 2 for one contact, about
/// 2 / sqrt(z) for a disk with z contacts).
fn time_step_cases() -> Vec<Case> {
    use CaseOutcome::*;
    let mut all = Vec::new();
    for (factor, expected, quick) in [
        ("1.5", &[NotInEquilibrium, BlowUpDetected][..], false),
        ("2", &[BlowUpDetected, CellTooSmall][..], true),
        ("5", &[BlowUpDetected][..], true),
        ("50", &[BlowUpDetected][..], true),
    ] {
        all.push(protocol(
            "time-step",
            format!("time_step_factor-{factor}"),
            format!("dt omega_max = {factor} (default 0.2), N = 16, P* 0.01 -> 1e3 (1 per decade)"),
            small(
                16,
                &[
                    &format!("dynamics.time_step_factor={factor}"),
                    "protocol.final_pressure=1e3",
                    "protocol.steps_per_decade=1",
                    "equilibrium.max_time=200",
                ],
            ),
            expected,
            quick,
        ));
    }
    all
}

/// The static equilibrator through a whole protocol on stiff grains.
fn static_solver_cases() -> Vec<Case> {
    vec![protocol(
        "statics",
        "static-solver-k_n-1e7-n16".into(),
        "static equilibrator, K_N a/F0 = 1e7, N = 16, P* 0.01 -> 1".into(),
        small(
            16,
            &[
                "law.k_n=1e7",
                "equilibrium.solver=\"static\"",
                "protocol.final_pressure=1",
                "protocol.steps_per_decade=2",
            ],
        ),
        &[CaseOutcome::Equilibrium],
        false,
    )]
}

/// The hand-made scenes: large `N` set up only, touching disks, floppy chains, singular and indefinite
/// static problems.
fn scene_cases() -> Vec<Case> {
    use CaseOutcome::*;
    vec![
        scene(
            "size",
            "setup-n-100000",
            "N = 1e5: gas, neighbour list, one force evaluation, one step",
            Scenario::Setup { n: 100_000 },
            &[Built],
            false,
        ),
        scene(
            "size",
            "setup-n-10000",
            "N = 1e4: gas, neighbour list, one force evaluation, one step",
            Scenario::Setup { n: 10_000 },
            &[Built],
            true,
        ),
        scene(
            "touching",
            "pair-dynamic",
            "two disks at gap exactly 0, fixed cell, dynamics",
            Scenario::TouchingPair { statics: false },
            &[Equilibrium],
            true,
        ),
        scene(
            "touching",
            "pair-static",
            "two disks at gap exactly 0, fixed cell, static equilibrator",
            Scenario::TouchingPair { statics: true },
            &[Equilibrium],
            true,
        ),
        scene(
            "touching",
            "crystal-p-0.01",
            "8 x 8 triangular crystal at gap exactly 0, P* = 0.01, dynamics",
            Scenario::TouchingCrystal { pressure: 0.01 },
            &[Equilibrium],
            true,
        ),
        scene(
            "touching",
            "crystal-p-100",
            "8 x 8 triangular crystal at gap exactly 0, P* = 100, dynamics",
            Scenario::TouchingCrystal { pressure: 100.0 },
            &[Equilibrium],
            false,
        ),
        scene(
            "floppy",
            "chain-dynamic",
            "bent chain of 8 disks, mu_R = 0, shaken, fixed cell, dynamics",
            Scenario::FloppyChain { statics: false },
            &[Equilibrium],
            true,
        ),
        scene(
            "floppy",
            "chain-static",
            "bent chain of 8 disks, mu_R = 0, static equilibrator (floppy modes)",
            Scenario::FloppyChain { statics: true },
            &[Equilibrium],
            true,
        ),
        scene(
            "statics",
            "singular-free-disk",
            "Newton, 6 x 6 crystal (one disk pushed off its site) plus a free disk (three zero modes), fixed cell",
            Scenario::StaticSingular,
            &[Converged],
            true,
        ),
        scene(
            "statics",
            "indefinite-attractive-pair",
            "pair at gap D0/2 (negative stiffness): Newton, then the static equilibrator",
            Scenario::StaticIndefinite,
            &[Equilibrium],
            true,
        ),
    ]
}

/// Run one case; a whole-protocol case runs into `dir/cases/NAME` (replaced if it exists).
pub fn run_case(case: &Case, dir: &Path) -> CaseResult {
    let start = Instant::now();
    let mut r = CaseResult {
        group: case.group.to_string(),
        name: case.name.clone(),
        parameters: case.parameters.clone(),
        expected: case
            .expected
            .iter()
            .map(|o| o.name())
            .collect::<Vec<_>>()
            .join(" or "),
        outcome: CaseOutcome::Failed,
        as_expected: false,
        states: 0,
        residual: f64::NAN,
        steps: 0,
        wall_s: 0.0,
        detail: String::new(),
    };
    match &case.scenario {
        Scenario::Protocol(sets) => {
            protocol_case(sets, &dir.join("cases").join(&case.name), &mut r)
        }
        Scenario::Setup { n } => setup_case(*n, &mut r),
        Scenario::TouchingPair { statics } => touching_pair_case(*statics, &mut r),
        Scenario::TouchingCrystal { pressure } => touching_crystal_case(*pressure, &mut r),
        Scenario::FloppyChain { statics } => floppy_chain_case(*statics, &mut r),
        Scenario::StaticSingular => static_singular_case(&mut r),
        Scenario::StaticIndefinite => static_indefinite_case(&mut r),
    }
    r.as_expected = case.expected.contains(&r.outcome);
    r.wall_s = start.elapsed().as_secs_f64();
    r
}

/// Two disks exactly touching (gap 0) in a large fixed cell, brought to rest: bonded at the rest gap,
/// or apart out of the adhesion range.
fn touching_pair_case(statics: bool, r: &mut CaseResult) {
    let law = LawParams::paper(0.005);
    let mut p = Packing::at_rest(
        Cell::square(10.0),
        Grains::from_radii(vec![0.5, 0.5]),
        vec![[0.3, 0.5], [0.4, 0.5]],
    );
    let report = equilibrate(&law, &mut p, Load::FixedCell, statics);
    let gap_check = |p: &Packing| {
        let l = p.cell.branch(p.position[0], p.position[1]);
        let gap = l[0].hypot(l[1]) - 1.0;
        let state = if (gap - law.rest_gap()).abs() < 1e-9 {
            "bonded at the rest gap"
        } else if gap >= law.adhesion_range - 1e-12 {
            "apart, out of the adhesion range (force-free)"
        } else {
            "neither bonded nor apart"
        };
        format!(
            "{state}: gap {gap:.6e} a (rest gap -F0/K_N = {:.6e} a)",
            law.rest_gap()
        )
    };
    report_case(report, &p, r, gap_check);
}

/// A triangular crystal of equal disks exactly touching, compressed at `pressure` (dynamics).
fn touching_crystal_case(pressure: f64, r: &mut CaseResult) {
    let law = LawParams::paper(0.005);
    let mut p = Packing::triangular_crystal(8, 8, 1.0, 0.5);
    let report = equilibrate(&law, &mut p, Load::Isotropic { pressure }, false);
    report_case(report, &p, r, |p| {
        format!("Phi = {:.6}", p.solid_fraction())
    });
}

/// A bent chain without rolling resistance brought to rest, then its stability (floppy modes).
fn floppy_chain_case(statics: bool, r: &mut CaseResult) {
    let law = LawParams::paper(0.0);
    let mut p = bent_chain(8, &law);
    let report = equilibrate(&law, &mut p, Load::FixedCell, statics);
    report_case(report, &p, r, |p| {
        let st = crate::statics::stability::dense_stability(&law, p, Load::FixedCell, 1e-9, 3);
        format!(
            "stability {} ({} floppy, {} negative modes)",
            st.verdict.name(),
            st.floppy_modes,
            st.negative_modes
        )
    });
}

/// Newton on a singular tangent: a crystal with a free disk far from it.
fn static_singular_case(r: &mut CaseResult) {
    let law = LawParams::paper(0.005);
    let mut p = Packing::triangular_crystal(6, 6, 1.0 - 1e-5, 0.5).with_free_disks(4.0, &[0.4]);
    // Disk 0 pushed off its site: Newton must iterate (and factorise) with the free disk's
    // three zero modes in the tangent.
    p.position[0][0] += 2e-6 / p.cell.lengths[0];
    p.position[0][1] += 1e-6 / p.cell.lengths[1];
    newton_case(&law, &p, r);
}

/// A pair in the attractive range (an indefinite tangent): Newton alone, then the static
/// equilibrator.
fn static_indefinite_case(r: &mut CaseResult) {
    let law = LawParams::paper(0.005);
    let mut p = Packing::at_rest(
        Cell::square(10.0),
        Grains::from_radii(vec![0.5, 0.5]),
        vec![[0.4, 0.5], [0.4 + (1.0 + 5e-4) / 10.0, 0.5]],
    );
    let problem = StaticProblem::new(law, Load::FixedCell, &p, 0.05);
    let (_, newton) = solve_increment(&problem, 1e-10, &NewtonParams::default());
    let report = equilibrate(&law, &mut p, Load::FixedCell, true);
    report_case(report, &p, r, |_| {
        format!(
            "Newton alone: {} after {} iterations (residual {:.2e} F1)",
            newton.outcome, newton.iterations, newton.relative_residual
        )
    });
}

/// Run the suite into `dir`: `stress.csv`, `stress.md`, and the run directories under `cases/`.
pub fn run_suite(
    quick: bool,
    dir: &Path,
    mut progress: impl FnMut(&CaseResult),
) -> Result<Vec<CaseResult>, RunError> {
    std::fs::create_dir_all(dir.join("cases")).map_err(|source| RunError::Directory {
        path: dir.join("cases").display().to_string(),
        source,
    })?;
    let mut results = Vec::new();
    for case in cases(quick) {
        let r = run_case(&case, dir);
        progress(&r);
        results.push(r);
    }
    write_tables(&results, quick, dir)?;
    Ok(results)
}

/// Columns of `stress.csv`.
pub const STRESS_COLUMNS: [&str; 11] = [
    "group",
    "case",
    "parameters",
    "expected",
    "outcome",
    "as_expected",
    "states",
    "residual",
    "steps",
    "wall_s",
    "detail",
];

fn write_tables(results: &[CaseResult], quick: bool, dir: &Path) -> Result<(), RunError> {
    // Cells never hold a comma (the table is read back by splitting on commas).
    let quote = |s: &str| s.replace(',', ";").replace('"', "'");
    let number = |x: f64| {
        if x.is_finite() {
            format!("{x:.3e}")
        } else {
            String::new()
        }
    };
    let rows: Vec<Vec<String>> = results
        .iter()
        .map(|r| {
            vec![
                r.group.clone(),
                r.name.clone(),
                quote(&r.parameters),
                r.expected.clone(),
                r.outcome.name().to_string(),
                r.as_expected.to_string(),
                r.states.to_string(),
                number(r.residual),
                r.steps.to_string(),
                format!("{:.2}", r.wall_s),
                quote(&r.detail),
            ]
        })
        .collect();
    write_csv(&dir.join("stress.csv"), &STRESS_COLUMNS, &rows)?;
    let mut md = String::new();
    let right = results.iter().filter(|r| r.as_expected).count();
    md.push_str(&format!(
        "# Stress suite{}\n\nCommand: `cohpack stress{} --out DIR` ({} cases, {} as expected, {:.0} s in all).\n\n\
         Outcomes: equilibrium (every state met the criterion of docs/MODEL.md section 5), not-in-equilibrium \
         (the run ended with states recorded as not in equilibrium), converged / stalled / diverged \
         (Newton), blow-up-detected (the run stopped with the message; nothing of the stage was written), \
         cell-too-small, refused-input (refused with the key named), built (setup only), failed (an \
         unexpected error or a non-finite number in a result or a file).\n\n\
         | group | case | parameters | expected | outcome | states | residual / F1 | steps | wall (s) | detail |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
        if quick { " (quick)" } else { "" },
        if quick { " --quick" } else { "" },
        results.len(),
        right,
        results.iter().map(|r| r.wall_s).sum::<f64>()
    ));
    for r in results {
        md.push_str(&format!(
            "| {} | {} | {} | {} | **{}**{} | {} | {} | {} | {:.2} | {} |\n",
            r.group,
            r.name,
            r.parameters,
            r.expected,
            r.outcome.name(),
            if r.as_expected { "" } else { " (UNEXPECTED)" },
            r.states,
            number(r.residual),
            r.steps,
            r.wall_s,
            r.detail.replace('|', "/").replace('\n', " ")
        ));
    }
    Ok(snapshot::write_atomic(
        &dir.join("stress.md"),
        md.as_bytes(),
    )?)
}

fn protocol_case(sets: &[String], dir: &Path, r: &mut CaseResult) {
    let config = match Config::from_toml("", "stress case", sets) {
        Ok(c) => c,
        Err(e) => {
            r.outcome = CaseOutcome::RefusedInput;
            r.detail = e.to_string();
            return;
        }
    };
    if dir.exists() {
        if let Err(e) = std::fs::remove_dir_all(dir) {
            r.detail = format!("cannot clear {}: {e}", dir.display());
            return;
        }
    }
    let options = RunOptions {
        resume: false,
        progress: false,
        aggregate_only: false,
    };
    match run_sample(&config, 0, dir, &options) {
        Ok(summary) => {
            let rows = &summary.rows;
            r.states = rows.len();
            r.steps = rows.iter().map(|row| row.steps).sum();
            r.residual = rows
                .iter()
                .map(|row| {
                    row.max_force_residual
                        .max(row.max_moment_residual)
                        .max(row.max_stress_residual)
                        / row.force_scale
                })
                .fold(0.0, f64::max);
            let failed = rows.iter().filter(|row| !row.equilibrium).count();
            r.outcome = if failed == 0 {
                CaseOutcome::Equilibrium
            } else {
                CaseOutcome::NotInEquilibrium
            };
            r.detail = match rows.last() {
                Some(last) => format!(
                    "{failed} of {} states not in equilibrium; last P* = {}: Phi = {:.4}, z = {:.3}",
                    rows.len(),
                    last.p_star,
                    last.solid_fraction,
                    last.z
                ),
                None => "no state".into(),
            };
            if !r.residual.is_finite() {
                r.outcome = CaseOutcome::Failed;
                r.detail = format!("a non-finite residual was recorded; {}", r.detail);
            }
        }
        Err(e) => {
            r.outcome = match &e {
                RunError::Config(_) | RunError::Gas(_) => CaseOutcome::RefusedInput,
                RunError::Stopped {
                    error: SolverError::Dynamics(DynamicsError::Unstable { .. }),
                    ..
                } => CaseOutcome::BlowUpDetected,
                RunError::Stopped {
                    error: SolverError::Dynamics(DynamicsError::Neighbors(_)),
                    ..
                } => CaseOutcome::CellTooSmall,
                _ => CaseOutcome::Failed,
            };
            r.detail = e.to_string();
            if let Ok(record) = crate::io::rundir::RunRecord::load(dir) {
                r.states = record.rows.len();
            }
        }
    }
    if let Err(problem) = scan_for_non_finite(dir) {
        r.outcome = CaseOutcome::Failed;
        r.detail = format!("{problem}; {}", r.detail);
    }
}

/// Check every file a run left in `dir`: snapshots (and the checkpoint's packing) must load with every
/// number finite, and no CSV or XYZ file may hold a `NaN` or `inf` token.
pub fn scan_for_non_finite(dir: &Path) -> Result<(), String> {
    let mut files = Vec::new();
    for sub in [dir.to_path_buf(), dir.join("states")] {
        if let Ok(entries) = std::fs::read_dir(&sub) {
            files.extend(entries.flatten().map(|e| e.path()).filter(|p| p.is_file()));
        }
    }
    files.sort();
    for path in files {
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        let ext = path.extension().unwrap_or_default().to_string_lossy();
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        match ext.as_ref() {
            "csv" | "xyz" => {
                if let Some(token) = text
                    .split(|c: char| c == ',' || c.is_whitespace() || c == '"' || c == '=')
                    .find(|t| {
                        let t = t.trim_start_matches(['+', '-']).to_ascii_lowercase();
                        t == "nan" || t == "inf" || t == "infinity"
                    })
                {
                    return Err(format!("{} holds `{token}`", path.display()));
                }
            }
            "json" if name == "checkpoint.json" => {
                let value: serde_json::Value =
                    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
                let packing: SnapshotData = serde_json::from_value(value["packing"].clone())
                    .map_err(|e| format!("{}: packing: {e}", path.display()))?;
                packing
                    .into_packing(&path.display().to_string())
                    .map_err(|e| e.to_string())?;
            }
            "json" => {
                snapshot::load(&path).map_err(|e| e.to_string())?;
            }
            _ => {}
        }
    }
    Ok(())
}

fn setup_case(n: usize, r: &mut CaseResult) {
    let config = match Config::from_toml("", "stress case", &[format!("sample.n={n}")]) {
        Ok(c) => c,
        Err(e) => {
            r.outcome = CaseOutcome::RefusedInput;
            r.detail = e.to_string();
            return;
        }
    };
    let t0 = Instant::now();
    let mut packing = match crate::commands::run::initial_gas(&config, 0) {
        Ok(p) => p,
        Err(e) => {
            r.outcome = CaseOutcome::RefusedInput;
            r.detail = e.to_string();
            return;
        }
    };
    let gas_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let law = config.law.params();
    let mut it = match Integrator::new(law, config.dynamics, &mut packing) {
        Ok(it) => it,
        Err(e) => {
            r.detail = e.to_string();
            return;
        }
    };
    let build_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    if let Err(e) = it.run(&mut packing, &Load::FixedCell, 0.0, 1) {
        r.detail = e.to_string();
        return;
    }
    let step_s = t2.elapsed().as_secs_f64();
    r.steps = it.steps;
    let finite = packing.is_finite() && it.forces.force.iter().flatten().all(|f| f.is_finite());
    r.outcome = if finite {
        CaseOutcome::Built
    } else {
        CaseOutcome::Failed
    };
    r.detail = format!(
        "{} pairs in the list; gas {gas_s:.2} s, list and forces {build_s:.2} s, one step {step_s:.3} s",
        it.list.pairs.len()
    );
}

/// The dynamic or the static equilibrator on a hand-made scene, with the defaults of a run.
fn equilibrate(
    law: &LawParams,
    packing: &mut Packing,
    load: Load,
    statics: bool,
) -> Result<EquilibriumReport, SolverError> {
    let dynamics = DynamicsParams::default();
    if statics {
        StaticEquilibrator {
            law: *law,
            params: StaticParams::default(),
            dynamics,
            fire: FireParams::default(),
            stability: Some(StabilityCheck {
                tolerance: 1e-9,
                modes: 6,
            }),
            tolerance: 1e-4,
            check_interval: 200,
            max_time: 2000.0,
            strain_guard: None,
            tangents: Default::default(),
        }
        .equilibrate(packing, load, &mut Silent)
    } else {
        DynamicEquilibrator {
            law: *law,
            params: dynamics,
            tolerance: 1e-4,
            check_interval: 200,
            max_time: 2000.0,
        }
        .equilibrate(packing, load, &mut Silent)
    }
}

fn report_case(
    report: Result<EquilibriumReport, SolverError>,
    packing: &Packing,
    r: &mut CaseResult,
    measure: impl Fn(&Packing) -> String,
) {
    match report {
        Ok(report) => {
            r.states = 1;
            r.residual = report.residuals.relative();
            r.steps = report.steps;
            r.outcome = if !(r.residual.is_finite() && packing.is_finite()) {
                CaseOutcome::Failed
            } else if report.equilibrium {
                CaseOutcome::Equilibrium
            } else {
                CaseOutcome::NotInEquilibrium
            };
            r.detail = measure(packing);
            if let Some(st) = report.stability {
                r.detail += &format!(
                    "; solver's stability check: {} ({} floppy, {} negative)",
                    st.verdict.name(),
                    st.floppy_modes,
                    st.negative_modes
                );
            }
        }
        Err(SolverError::Dynamics(e @ DynamicsError::Unstable { .. })) => {
            r.outcome = CaseOutcome::BlowUpDetected;
            r.detail = e.to_string();
        }
        Err(e) => {
            r.outcome = CaseOutcome::Failed;
            r.detail = e.to_string();
        }
    }
}

fn newton_case(law: &LawParams, packing: &Packing, r: &mut CaseResult) {
    let problem = StaticProblem::new(*law, Load::FixedCell, packing, 0.05);
    let (q, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
    r.states = 1;
    r.residual = report.relative_residual;
    r.steps = report.iterations as u64;
    r.outcome = match report.outcome {
        _ if !(report.relative_residual.is_finite() && q.iter().all(|x| x.is_finite())) => {
            CaseOutcome::Failed
        }
        NewtonOutcome::Converged => CaseOutcome::Converged,
        NewtonOutcome::Stalled { .. } | NewtonOutcome::Moved { .. } => CaseOutcome::Stalled,
        NewtonOutcome::Diverged { .. } => CaseOutcome::Diverged,
    };
    r.detail = format!(
        "{} in {} iterations, {} factorisations",
        report.outcome, report.iterations, report.factorisations
    );
}

/// A zig-zag chain of `n` disks of diameter `a`, each bonded to the next at the rest gap, bent by 30
/// degrees at every disk, in a large fixed cell, with the contacts closed and transverse velocities that
/// shake it (zero total momentum).
fn bent_chain(n: usize, law: &LawParams) -> Packing {
    let edge = 4.0 * n as f64;
    let spacing = 1.0 + law.rest_gap();
    let mut real = vec![[0.25 * edge, 0.5 * edge]];
    for k in 1..n {
        let angle = if k % 2 == 0 { 0.25 } else { -0.25 } * std::f64::consts::PI / 3.0;
        let last = real[k - 1];
        real.push([
            last[0] + spacing * angle.cos(),
            last[1] + spacing * angle.sin(),
        ]);
    }
    let position = real.iter().map(|r| [r[0] / edge, r[1] / edge]).collect();
    let mut p = Packing::at_rest(
        Cell::square(edge),
        Grains::from_radii(vec![0.5; n]),
        position,
    );
    p.contacts = (0..n as u32 - 1)
        .map(|i| crate::model::Contact {
            i,
            j: i + 1,
            history: Default::default(),
        })
        .collect();
    for (k, v) in p.velocity.iter_mut().enumerate() {
        v[1] = if k % 2 == 0 { 0.01 } else { -0.01 };
    }
    if n % 2 == 1 {
        p.velocity[n - 1][1] = 0.0;
    }
    p
}
