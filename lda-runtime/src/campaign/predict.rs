//! The analysis's prediction beside each run of a campaign: the trajectory of the campaign's
//! base scenario ([`Trajectory::of_campaign`]) as its [`Predictor`], which also fills each
//! run's detection thresholds.

use super::{Campaign, Predictor, PredictorError};
use crate::predict::prediction::{PredictionError, Trajectory};
use crate::run::scenario::Scenario;
use indexmap::IndexMap;

impl Trajectory {
    /// The analysis along a campaign's base scenario (without faults for a `fault_free` one).
    ///
    /// # Errors
    /// As [`Trajectory::of`].
    pub fn of_campaign(c: &Campaign) -> Result<Trajectory, PredictionError> {
        let mut base = c.scenario.clone();
        if c.fault_free {
            base.faults.clear();
        }
        Trajectory::of(&base, &c.model, &c.design)
    }
}

impl Predictor for Trajectory {
    fn predict(&self, scenario: &Scenario) -> Result<IndexMap<String, f64>, PredictorError> {
        Ok(Trajectory::predict(self, &scenario.sensors))
    }

    fn prepare(&self, scenario: &mut Scenario) -> Result<(), PredictorError> {
        self.fill_thresholds(scenario);
        Ok(())
    }
}
