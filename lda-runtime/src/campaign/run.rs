//! Running a campaign's runs in parallel (rayon), each the generic runtime observers on the
//! run's scenario, into one JSON record per run.

use super::{Campaign, CampaignError, Hooks, Predictor, RunPlan};
use crate::run::cost::Limits;
use crate::run::simulate::{
    run_recorded, runtime_banks, ErrorClass, Outcome, RunError, RunOptions,
};
use indexmap::IndexMap;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::Value;
use std::sync::atomic::{AtomicBool, Ordering};

impl Campaign {
    /// Run the runs `indices` in parallel, every draw checked first; one JSON record per run
    /// (a line of `runs.jsonl`), in the order of `indices`.
    ///
    /// A run whose values stop being finite is recorded with its `failure`; any other error
    /// of a run stops the campaign.
    ///
    /// # Errors
    /// A draw cannot be used; a run cannot start; the predictor fails; `hooks.stop`.
    pub fn run(
        &self,
        indices: &[u64],
        predictor: Option<&dyn Predictor>,
        hooks: &Hooks<'_>,
    ) -> Result<Vec<String>, CampaignError> {
        for &i in indices {
            self.plan(i)?;
        }
        let abort = AtomicBool::new(false);
        let results: Vec<Result<String, CampaignError>> = indices
            .par_iter()
            .map(|&i| {
                let r = self.run_one(i, predictor, hooks, &abort);
                if r.is_err() {
                    abort.store(true, Ordering::SeqCst);
                } else {
                    (hooks.done)(i);
                }
                r
            })
            .collect();
        first_error(results)
    }

    fn run_one(
        &self,
        index: u64,
        predictor: Option<&dyn Predictor>,
        hooks: &Hooks<'_>,
        abort: &AtomicBool,
    ) -> Result<String, CampaignError> {
        let stopped = || (hooks.stop)() || abort.load(Ordering::SeqCst);
        if stopped() {
            return Err(CampaignError::Stopped);
        }
        let mut plan = self.plan(index)?;
        if let Some(p) = predictor {
            p.prepare(&mut plan.scenario)
                .map_err(|e| CampaignError::Predict {
                    index,
                    message: e.to_string(),
                })?;
        }
        let predicted = predictor
            .map(|p| p.predict(&plan.scenario))
            .transpose()
            .map_err(|e| CampaignError::Predict {
                index,
                message: e.to_string(),
            })?;
        let run_err = |source| CampaignError::Run {
            index,
            seed: plan.seed,
            source,
        };
        let mut banks = runtime_banks(&plan.scenario, &self.design).map_err(run_err)?;
        let mut go_on = |_: f64| !stopped();
        let options = RunOptions {
            limits: Limits::default(),
            decimate: 1,
            recorder: None,
            progress: &mut go_on,
        };
        let outcome = run_recorded(&plan.scenario, &self.model, &mut banks, options);
        let (outcome, failure) = match outcome {
            Ok(o) => (Some(o), None),
            Err(RunError::Stopped) => return Err(CampaignError::Stopped),
            Err(e) if e.class() == ErrorClass::Numerical => (None, Some(e.to_string())),
            Err(e) => return Err(run_err(e)),
        };
        record(&plan, outcome.as_ref(), predicted.as_ref(), failure)
    }
}

/// One line of `runs.jsonl`.
#[derive(Serialize)]
struct Record<'a> {
    index: u64,
    seed: u64,
    drawn: &'a Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    metrics: Option<&'a IndexMap<String, IndexMap<String, crate::assess::metrics::FaultMetrics>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    predicted_rms_error: Option<&'a IndexMap<String, f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    failure: Option<String>,
}

fn record(
    plan: &RunPlan,
    outcome: Option<&Outcome>,
    predicted: Option<&IndexMap<String, f64>>,
    failure: Option<String>,
) -> Result<String, CampaignError> {
    let r = Record {
        index: plan.index,
        seed: plan.seed,
        drawn: &plan.drawn,
        metrics: outcome.map(|o| &o.metrics.variants),
        predicted_rms_error: predicted,
        failure,
    };
    serde_json::to_string(&r).map_err(|e| CampaignError::Io {
        path: "runs.jsonl".into(),
        message: format!("cannot write run {}: {e}", plan.index),
    })
}

/// The records if every run succeeded; else the error of the lowest index that is not a
/// stop (runs stopped because another failed say nothing), or the stop.
fn first_error(results: Vec<Result<String, CampaignError>>) -> Result<Vec<String>, CampaignError> {
    let mut stopped = false;
    let mut lines = Vec::with_capacity(results.len());
    for r in results {
        match r {
            Ok(line) => lines.push(line),
            Err(CampaignError::Stopped) => stopped = true,
            Err(e) => return Err(e),
        }
    }
    if stopped {
        return Err(CampaignError::Stopped);
    }
    Ok(lines)
}
