//! The dynamic ramp as an [`Equilibrator`]: integrate with the barostat (and the global drag, once
//! `drag_delay` has passed, or earlier once the cell has settled over `settle_window`) until the
//! equilibrium criterion of docs/MODEL.md section 5 holds, checked every `check_interval` steps.

use super::{DynamicsParams, Integrator};
use crate::equilibrium::{Equilibrator, EquilibriumReport, Monitor, Progress, SolverError};
use crate::model::stress::pressure;
use crate::model::{LawParams, Load, Packing};
use std::collections::VecDeque;

pub struct DynamicEquilibrator {
    pub law: LawParams,
    pub params: DynamicsParams,
    /// Relative tolerance of the criterion (1e-4 in docs/MODEL.md).
    pub tolerance: f64,
    /// Steps between two checks of the criterion.
    pub check_interval: u64,
    /// Longest simulated time spent on one state (T0) before giving up on it.
    pub max_time: f64,
}

impl DynamicEquilibrator {
    /// Integrate until the criterion holds, the time budget is spent, or `stop` holds for the packing
    /// (checked with the criterion, every `check_interval` steps).
    pub fn equilibrate_unless(
        &self,
        packing: &mut Packing,
        load: Load,
        monitor: &mut dyn Monitor,
        stop: &dyn Fn(&Packing) -> bool,
    ) -> Result<EquilibriumReport, SolverError> {
        let start = packing.time;
        let mut it = Integrator::new(self.law, self.params, packing)?;
        let mut residuals = it.residuals(packing, &load);
        let mut watch = (self.params.settle_window > 0.0).then(|| CellWatch {
            window: self.params.settle_window,
            rate: self.params.settled_strain_rate,
            history: VecDeque::new(),
        });
        let mut drag_on = false;
        while !residuals.is_equilibrium(self.tolerance)
            && packing.time - start < self.max_time
            && !stop(packing)
        {
            if !drag_on {
                let elapsed = packing.time - start;
                drag_on = elapsed >= self.params.drag_delay
                    || watch
                        .as_mut()
                        .is_some_and(|w| w.settled(elapsed, packing.cell.lengths));
            }
            let drag = if drag_on { self.params.drag } else { 0.0 };
            it.run(packing, &load, drag, self.check_interval)?;
            residuals = it.residuals(packing, &load);
            monitor.update(&Progress {
                time: packing.time - start,
                steps: it.steps,
                relative_residual: residuals.relative(),
                clusters: None,
            });
        }
        it.store_history(packing);
        Ok(EquilibriumReport {
            residuals,
            equilibrium: residuals.is_equilibrium(self.tolerance),
            steps: it.steps,
            simulated_time: packing.time - start,
            pressure: pressure(&it.stress(packing)),
            contacts: it.forces.contacts,
            counts: Default::default(),
            stability: None,
            strain_rate: it.strain_rate_record,
        })
    }
}

/// The cell's edge lengths at the checks of the last `window` (T0) of a search.
struct CellWatch {
    window: f64,
    /// Mean strain rate (1/T0) below which the cell counts as settled.
    rate: f64,
    /// `(time, lengths)` at the checks, oldest first, back to the last one at least `window` ago.
    history: VecDeque<(f64, [f64; 2])>,
}

impl CellWatch {
    /// Record the cell at `time` (T0 since the search began) and say whether it has settled: a whole
    /// window recorded, and `|ln(L_k(time) / L_k(then))|` below `rate (time - then)` on both edges,
    /// `then` the last check at least `window` ago.
    fn settled(&mut self, time: f64, lengths: [f64; 2]) -> bool {
        self.history.push_back((time, lengths));
        while self.history.len() > 1 && self.history[1].0 <= time - self.window {
            self.history.pop_front();
        }
        let (then, before) = self.history[0];
        let span = time - then;
        span >= self.window
            && (0..2).all(|k| (lengths[k] / before[k]).ln().abs() <= self.rate * span)
    }
}

impl Equilibrator for DynamicEquilibrator {
    fn name(&self) -> &'static str {
        "dynamic"
    }

    fn equilibrate(
        &mut self,
        packing: &mut Packing,
        load: Load,
        monitor: &mut dyn Monitor,
    ) -> Result<EquilibriumReport, SolverError> {
        self.equilibrate_unless(packing, load, monitor, &|_| false)
    }
}
