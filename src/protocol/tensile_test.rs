//! Isotropic tension tests (docs/MODEL.md section 7.6; stress and equilibrium of section 5): the tensile
//! strength `P_T*` of a state, by two procedures.
//!
//! - **Stepwise** ([`stepwise_tension`]): impose growing isotropic tensions `P* = -t_k` and seek
//!   equilibrium at each with an [`Equilibrator`], until equilibrium is lost; the strength is the last
//!   sustained tension. The sequence is geometric, `t_{k+1} = growth t_k` from `t_0` (the driver takes
//!   a small fraction of the Rumpf estimate), and is refined by bisection between the last sustained
//!   tension `t_a` (its state kept) and the first lost one `t_b`, always restarting from the state at
//!   `t_a`, until `t_b - t_a <= precision t_b` ([`StepwiseParams::precision`], 1 % by default). If
//!   `t_0` itself is lost the bisection starts from `t_a = 0` with the unloaded state (it then stops
//!   after `max_bisections`).
//! - **Smooth** ([`smooth_tension`]): stretch the cell isotropically at an imposed strain rate
//!   (`dL_k/dt = eps_dot L_k`, [`crate::dynamics::Integrator::run_at_strain_rate`]) with the drag on,
//!   record the pressure against the strain, and report the peak tension `max(-P)` (of a running mean
//!   over [`SmoothParams::window`] recorded points) and the strain at
//!   the peak; stop once the tension has stayed below `stop_fraction` of the peak over a strain
//!   `confirm_strain`, or at `max_strain`.
//!
//! # When is equilibrium lost?
//! A tension step is *lost* ([`Loss`]) when
//! - the equilibrator does not meet the criterion of docs/MODEL.md section 5 within its budget
//!   ([`Loss::NoEquilibrium`]; the budget is the equilibrator's `max_time`);
//! - the cell runs away: its linear strain `max_k |ln(L_k / L_k^ref)|` from the unloaded state
//!   exceeds `max_strain` ([`Loss::Runaway`]); with [`GuardedDynamic`] this also stops the search early;
//! - with `require_stable` (the static equilibrator): the equilibrium found is unstable
//!   ([`Loss::Unstable`]; [`crate::statics::stability::sparse_stability`]), so no stable equilibrium was
//!   found at that tension;
//! - the solver failed with an error ([`Loss::SolverFailure`]; e.g. a blow-up of a runaway state).

use crate::dynamics::{DynamicEquilibrator, DynamicsParams, Integrator};
use crate::equilibrium::{
    Equilibrator, EquilibriumReport, Monitor, Progress, SolverError, StabilitySummary, Verdict,
};
use crate::model::stress::pressure;
use crate::model::{LawParams, Load, Packing};
use serde::Serialize;

/// Linear cell strain `max_k |ln(L_k / L_k^ref)|` of `packing` from `reference` (cell edge lengths).
pub fn cell_strain(packing: &Packing, reference: [f64; 2]) -> f64 {
    packing.cell.linear_strain(reference)
}

/// Mean isotropic strain `(ln(L_1/L_1^ref) + ln(L_2/L_2^ref)) / 2` (positive in extension).
pub fn mean_strain(packing: &Packing, reference: [f64; 2]) -> f64 {
    0.5 * (0..2)
        .map(|k| (packing.cell.lengths[k] / reference[k]).ln())
        .sum::<f64>()
}

/// The dynamic ramp with a runaway guard: like [`DynamicEquilibrator`], but the search stops as soon
/// as the cell strain since the start of the call exceeds `max_strain` (a tension beyond the strength:
/// the cell would otherwise stretch at the capped rate for the whole budget).
pub struct GuardedDynamic {
    pub inner: DynamicEquilibrator,
    pub max_strain: f64,
}

impl Equilibrator for GuardedDynamic {
    fn name(&self) -> &'static str {
        "dynamic"
    }

    fn equilibrate(
        &mut self,
        packing: &mut Packing,
        load: Load,
        monitor: &mut dyn Monitor,
    ) -> Result<EquilibriumReport, SolverError> {
        let reference = packing.cell.lengths;
        let max_strain = self.max_strain;
        self.inner.equilibrate_unless(packing, load, monitor, &|p| {
            cell_strain(p, reference) > max_strain
        })
    }
}

/// Parameters of the stepwise test.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StepwiseParams {
    /// First tension `t_0` (units of `F0/a`).
    pub first: f64,
    /// Ratio of two successive tensions of the geometric sequence (> 1).
    pub growth: f64,
    /// Relative precision of the bisection: stop when `t_b - t_a <= precision t_b`.
    pub precision: f64,
    /// Runaway threshold on the linear cell strain from the unloaded state.
    pub max_strain: f64,
    /// Require a stable equilibrium (the static equilibrator's stability check).
    pub require_stable: bool,
    /// Most steps of the geometric sequence.
    pub max_steps: usize,
    /// Most bisection steps.
    pub max_bisections: usize,
}

impl Default for StepwiseParams {
    fn default() -> Self {
        StepwiseParams {
            first: 1e-3,
            growth: 10f64.powf(0.25),
            precision: 0.01,
            max_strain: 0.05,
            require_stable: false,
            max_steps: 60,
            max_bisections: 20,
        }
    }
}

/// Why a tension step was not sustained (module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Loss {
    NoEquilibrium { relative_residual: f64 },
    Runaway { strain: f64 },
    Unstable { lowest_eigenvalue: f64 },
    SolverFailure { message: String },
}

impl std::fmt::Display for Loss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Loss::NoEquilibrium { relative_residual } => {
                write!(f, "no equilibrium (residual {relative_residual:.2e} F1)")
            }
            Loss::Runaway { strain } => write!(f, "runaway (strain {strain:.3e})"),
            Loss::Unstable { lowest_eigenvalue } => {
                write!(f, "unstable (lowest eigenvalue {lowest_eigenvalue:.3e})")
            }
            Loss::SolverFailure { message } => write!(f, "solver failure: {message}"),
        }
    }
}

/// One tension step of the stepwise test.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TensionStep {
    /// Imposed tension `t` (`P* = -t`).
    pub tension: f64,
    /// Bisection step (rather than a step of the geometric sequence).
    pub bisection: bool,
    /// `None` when sustained.
    pub loss: Option<Loss>,
    /// Linear cell strain from the unloaded state at the end of the step.
    pub strain: f64,
    pub solid_fraction: f64,
    /// Simulated time spent (T0).
    pub simulated_time: f64,
}

/// The outcome of a stepwise test.
#[derive(Clone, Debug)]
pub struct StepwiseResult {
    /// The last sustained tension `t_a` (0 if none was).
    pub strength: f64,
    /// The lowest tension found lost `t_b` (`None` if every step up to `max_steps` was sustained).
    pub lost_at: Option<f64>,
    /// Mean isotropic strain from the unloaded state at the last sustained tension.
    pub strain_at_strength: f64,
    pub steps: Vec<TensionStep>,
    /// The equilibrium state at `strength` (the unloaded state if no tension was sustained).
    pub state: Packing,
}

/// Try one tension from `from`: the state reached and why it was lost, if it was.
fn try_tension(
    equilibrator: &mut dyn Equilibrator,
    check: Option<&StabilityCheckFn>,
    from: &Packing,
    tension: f64,
    reference: [f64; 2],
    params: &StepwiseParams,
    monitor: &mut dyn Monitor,
) -> (Packing, Option<Loss>, f64) {
    let mut packing = from.clone();
    let time = packing.time;
    let load = Load::Isotropic { pressure: -tension };
    let report = equilibrator.equilibrate(&mut packing, load, monitor);
    let spent = packing.time - time;
    let strain = cell_strain(&packing, reference);
    let loss = match report {
        Err(e) => Some(Loss::SolverFailure {
            message: e.to_string(),
        }),
        // A non-finite strain (a blown-up cell) counts as a runaway.
        Ok(_) if strain.is_nan() || strain > params.max_strain => Some(Loss::Runaway { strain }),
        Ok(r) if !r.equilibrium => Some(Loss::NoEquilibrium {
            relative_residual: r.residuals.relative(),
        }),
        Ok(r) => match r.stability {
            Some(s) if params.require_stable && s.verdict == Verdict::Unstable => {
                Some(Loss::Unstable {
                    lowest_eigenvalue: s.lowest_eigenvalue,
                })
            }
            None if params.require_stable => match check.map(|f| f(&packing, load)) {
                Some(s) if s.verdict == Verdict::Unstable => Some(Loss::Unstable {
                    lowest_eigenvalue: s.lowest_eigenvalue,
                }),
                Some(_) => None,
                None => Some(Loss::SolverFailure {
                    message: "the equilibrator made no stability check".into(),
                }),
            },
            _ => None,
        },
    };
    (packing, loss, spent)
}

/// A stability check of an equilibrium state under a load.
pub type StabilityCheckFn = dyn Fn(&Packing, Load) -> StabilitySummary;

/// The tries of one stepwise test, each recorded and shown as it is done.
struct Tries<'a> {
    check: Option<&'a StabilityCheckFn>,
    reference: [f64; 2],
    params: &'a StepwiseParams,
    monitor: &'a mut dyn Monitor,
    on_step: &'a mut dyn FnMut(&TensionStep),
    steps: Vec<TensionStep>,
}

impl Tries<'_> {
    /// Try `tension` from `from` with `equilibrator`, record the step, and return the state reached
    /// if it was sustained.
    fn at(
        &mut self,
        equilibrator: &mut dyn Equilibrator,
        from: &Packing,
        tension: f64,
        bisection: bool,
    ) -> Option<Packing> {
        let (p, loss, spent) = try_tension(
            equilibrator,
            self.check,
            from,
            tension,
            self.reference,
            self.params,
            self.monitor,
        );
        let step = TensionStep {
            tension,
            bisection,
            loss: loss.clone(),
            strain: cell_strain(&p, self.reference),
            solid_fraction: p.solid_fraction(),
            simulated_time: spent,
        };
        (self.on_step)(&step);
        self.steps.push(step);
        loss.is_none().then_some(p)
    }

    /// Bisect between the sustained tension `sustained.0` (its state `sustained.1`, replaced by each
    /// newly sustained one) and the lost one `lost`, until `lost - sustained <= precision lost` or
    /// `max_bisections` tries; returns the lowest tension found lost.
    fn bisect(
        &mut self,
        equilibrator: &mut dyn Equilibrator,
        sustained: &mut (f64, Packing),
        mut lost: f64,
    ) -> f64 {
        for _ in 0..self.params.max_bisections {
            if lost - sustained.0 <= self.params.precision * lost {
                break;
            }
            let t = 0.5 * (sustained.0 + lost);
            match self.at(equilibrator, &sustained.1, t, true) {
                Some(p) => *sustained = (t, p),
                None => lost = t,
            }
        }
        lost
    }
}

/// The stepwise tension test of `unloaded` (an equilibrium state at a small pressure) with
/// `equilibrator` (module docs). With `params.require_stable`, a state the equilibrator returns without
/// a stability check (the static one does so when Newton did not converge from a state that meets the
/// criterion) is checked with `check` (and counted lost without one). `on_step` sees every step as it
/// is done (for progress lines).
pub fn stepwise_tension(
    equilibrator: &mut dyn Equilibrator,
    check: Option<&StabilityCheckFn>,
    unloaded: &Packing,
    params: &StepwiseParams,
    monitor: &mut dyn Monitor,
    on_step: &mut dyn FnMut(&TensionStep),
) -> StepwiseResult {
    let reference = unloaded.cell.lengths;
    let mut tries = Tries {
        check,
        reference,
        params,
        monitor,
        on_step,
        steps: Vec::new(),
    };
    let mut sustained = (0.0, unloaded.clone());
    let mut lost_at = None;
    // The geometric sequence.
    let mut t = params.first;
    for _ in 0..params.max_steps {
        match tries.at(equilibrator, &sustained.1, t, false) {
            Some(p) => sustained = (t, p),
            None => {
                lost_at = Some(t);
                break;
            }
        }
        t *= params.growth;
    }
    // Bisection between the last sustained and the first lost tension.
    if let Some(lost) = lost_at {
        lost_at = Some(tries.bisect(equilibrator, &mut sustained, lost));
    }
    let (strength, state) = sustained;
    StepwiseResult {
        strength,
        lost_at,
        strain_at_strength: mean_strain(&state, reference),
        steps: tries.steps,
        state,
    }
}

/// Parameters of the smooth test.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SmoothParams {
    /// Imposed strain rate `eps_dot` (1/T0, positive: extension).
    pub rate: f64,
    /// Global drag rate (1/T0) during the stretch.
    pub drag: f64,
    /// Strain between two recorded points; the pressure recorded is the mean over the interval,
    /// sampled every `sample_steps` steps.
    pub record_strain: f64,
    pub sample_steps: u64,
    /// The peak and the fall are read on the running mean of the last `window` recorded points
    /// (a strain `window record_strain`): a dynamic burst, as when a bond snaps and the structure
    /// rattles, does not make a peak.
    pub window: usize,
    /// Stop once, after the peak, the tension has stayed below this fraction of the peak tension over
    /// a strain of `confirm_strain` (a transient drop, as when a bond snaps, does not stop the test).
    pub stop_fraction: f64,
    pub confirm_strain: f64,
    /// Stop at this mean strain at the latest.
    pub max_strain: f64,
}

impl Default for SmoothParams {
    fn default() -> Self {
        SmoothParams {
            rate: 1e-4,
            drag: 0.2,
            record_strain: 1e-5,
            sample_steps: 10,
            window: 20,
            stop_fraction: 0.5,
            confirm_strain: 1e-3,
            max_strain: 0.05,
        }
    }
}

/// One recorded point of the smooth test.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StressPoint {
    /// Mean isotropic strain from the start (positive in extension).
    pub strain: f64,
    /// Simulated time since the start (T0).
    pub time: f64,
    /// Mean pressure over the interval (`F0/a`, negative in tension).
    pub pressure: f64,
}

/// The outcome of a smooth test.
#[derive(Clone, Debug)]
pub struct SmoothResult {
    /// Peak tension `max(-P)` of the running mean (0 if the pressure never became negative).
    pub peak_tension: f64,
    /// Mean strain at the peak (the middle of the window).
    pub peak_strain: f64,
    /// Did the tension fall below `stop_fraction` of the peak (rather than reaching `max_strain`)?
    pub fell: bool,
    pub curve: Vec<StressPoint>,
}

/// The smooth tension test: stretch `unloaded` at `params.rate` and record the stress (module docs).
pub fn smooth_tension(
    law: LawParams,
    dynamics: DynamicsParams,
    unloaded: &Packing,
    params: &SmoothParams,
    monitor: &mut dyn Monitor,
) -> Result<SmoothResult, SolverError> {
    let mut packing = unloaded.clone();
    packing.strain_rate = [0.0; 2];
    let reference = packing.cell.lengths;
    let start = packing.time;
    let mut it = Integrator::new(law, dynamics, &mut packing)?;
    let mut curve = Vec::new();
    let (mut peak_tension, mut peak_strain, mut fell) = (0.0f64, 0.0, false);
    let mut below_since: Option<f64> = None;
    // Steps per recorded interval.
    let per_record = ((params.record_strain / params.rate / it.dt).ceil() as u64).max(1);
    let samples = per_record.div_ceil(params.sample_steps.max(1));
    let chunk = per_record / samples;
    loop {
        let mut sum = 0.0;
        for _ in 0..samples {
            it.run_at_strain_rate(&mut packing, params.rate, params.drag, chunk)?;
            sum += pressure(&it.stress(&packing));
        }
        let point = StressPoint {
            strain: mean_strain(&packing, reference),
            time: packing.time - start,
            pressure: sum / samples as f64,
        };
        curve.push(point);
        let recent = &curve[curve.len().saturating_sub(params.window.max(1))..];
        let mean = recent.iter().map(|p| p.pressure).sum::<f64>() / recent.len() as f64;
        let mean_strain = recent.iter().map(|p| p.strain).sum::<f64>() / recent.len() as f64;
        monitor.update(&Progress {
            time: point.time,
            steps: it.steps,
            relative_residual: f64::NAN,
            clusters: None,
        });
        if -mean > peak_tension {
            peak_tension = -mean;
            peak_strain = mean_strain;
        }
        if peak_tension > 0.0 && -mean < params.stop_fraction * peak_tension {
            let since = *below_since.get_or_insert(point.strain);
            if point.strain - since >= params.confirm_strain {
                fell = true;
                break;
            }
        } else {
            below_since = None;
        }
        if point.strain >= params.max_strain {
            break;
        }
    }
    Ok(SmoothResult {
        peak_tension,
        peak_strain,
        fell,
        curve,
    })
}

/// Unload `packing` from `from` to `to` (`to < from`) with a geometric ramp of `steps_per_decade`
/// steps per decade (docs/MODEL.md section 7.5), each state brought to equilibrium; returns the reports.
pub fn unload(
    equilibrator: &mut dyn Equilibrator,
    packing: &mut Packing,
    from: f64,
    to: f64,
    steps_per_decade: f64,
    monitor: &mut dyn Monitor,
) -> Result<Vec<EquilibriumReport>, SolverError> {
    let mut reports = Vec::new();
    if to >= from {
        return Ok(reports);
    }
    let mut pressures: Vec<f64> = super::ramp(from, to, steps_per_decade)
        .into_iter()
        .skip(1)
        .collect();
    // The ramp stops within half a step of `to`: end exactly there.
    match pressures.last_mut() {
        Some(last) => *last = to,
        None => pressures.push(to),
    }
    for p in pressures {
        reports.push(equilibrator.equilibrate(
            packing,
            Load::Isotropic { pressure: p },
            monitor,
        )?);
    }
    Ok(reports)
}
