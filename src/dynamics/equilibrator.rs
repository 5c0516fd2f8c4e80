//! The dynamic ramp as an [`Equilibrator`]: integrate with the barostat (and the global drag, once
//! `drag_delay` has passed) until the equilibrium criterion of docs/MODEL.md section 5 holds, checked every
//! `check_interval` steps.

use super::{DynamicsParams, Integrator};
use crate::equilibrium::{Equilibrator, EquilibriumReport, Monitor, Progress, SolverError};
use crate::model::stress::pressure;
use crate::model::{LawParams, Load, Packing};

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
        while !residuals.is_equilibrium(self.tolerance)
            && packing.time - start < self.max_time
            && !stop(packing)
        {
            let drag = if packing.time - start < self.params.drag_delay {
                0.0
            } else {
                self.params.drag
            };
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
