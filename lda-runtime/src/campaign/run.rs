//! Running a campaign's runs in parallel (rayon), each the generic runtime observers on the
//! run's scenario, into one JSON record per run.

use super::{Campaign, CampaignError, Hooks, Predictor, RunPlan};
use crate::run::cost::{Cost, Limits};
use crate::run::simulate::{
    run_recorded, runtime_banks, ErrorClass, Outcome, RunError, RunOptions,
};
use indexmap::IndexMap;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::Value;
use std::sync::atomic::{AtomicBool, Ordering};

/// Runs run at once between two hand-overs of their records (at least 8 per thread): what
/// a campaign holds of its runs is at most a batch of records, whatever the number of runs.
pub const BATCH: usize = 64;

/// The default bound on a campaign's RK4 steps, every run together (`--max-steps`): about
/// an hour of a 2-core machine.
pub const MAX_STEPS: f64 = 1e11;

/// The work of a campaign's runs, known before the first starts: every run costs what its
/// base scenario does ([`Cost`]; the draws change sizes and sensors, not the steps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Work {
    /// Runs to run.
    pub runs: u64,
    /// One run's cost.
    pub per_run: Cost,
    /// RK4 steps of every run together.
    pub steps: f64,
}

impl Campaign {
    /// The work of running `runs` of the campaign's runs, each within the default run
    /// [`Limits`] and all together within `max_steps` RK4 steps.
    ///
    /// # Errors
    /// One run exceeds a run limit, or the runs together `max_steps` ([`CampaignError::Usage`],
    /// saying what they would take).
    pub fn work(&self, runs: u64, max_steps: f64) -> Result<Work, CampaignError> {
        let banks =
            runtime_banks(&self.scenario, &self.design).map_err(|source| CampaignError::Run {
                index: 0,
                seed: super::draw::run_seed(self.seed, 0),
                source,
            })?;
        let observers = banks.iter().map(|b| b.bank.shape().observers).sum();
        let per_run = Cost::of(&self.scenario, self.model.faults.len(), observers, 1);
        per_run
            .check(&Limits::default())
            .map_err(|e| CampaignError::Usage(format!("{}: each run: {e}", self.file)))?;
        let steps = per_run.steps * runs as f64;
        if steps.is_nan() || steps > max_steps {
            return Err(CampaignError::Usage(format!(
                "{}: {runs} runs of {:.3e} RK4 steps each would take {steps:.3e} steps, above \
                 the limit of {max_steps:.3e} (--max-steps; fewer --runs, or --shard)",
                self.file, per_run.steps
            )));
        }
        Ok(Work {
            runs,
            per_run,
            steps,
        })
    }

    /// Run the runs `indices` in parallel, every draw checked first; one JSON record per run
    /// (a line of `runs.jsonl`), in the order of `indices`.
    ///
    /// # Errors
    /// As [`Campaign::run_each`].
    pub fn run(
        &self,
        indices: &[u64],
        predictor: Option<&dyn Predictor>,
        hooks: &Hooks<'_>,
    ) -> Result<Vec<String>, CampaignError> {
        let mut lines = Vec::with_capacity(indices.len());
        self.run_each(indices, predictor, hooks, &mut |l| {
            lines.push(l);
            Ok(())
        })?;
        Ok(lines)
    }

    /// Run the runs `indices` in parallel, a [`BATCH`] at a time, every draw checked first,
    /// and hand each run's record to `sink` in the order of `indices` as its batch ends, so
    /// that no more than a batch of records is held.
    ///
    /// A run whose values stop being finite is recorded with its `failure`; any other error
    /// of a run stops the campaign.
    ///
    /// # Errors
    /// A draw cannot be used; a run cannot start; the predictor fails; `hooks.stop`; the
    /// sink's error.
    pub fn run_each(
        &self,
        indices: &[u64],
        predictor: Option<&dyn Predictor>,
        hooks: &Hooks<'_>,
        sink: &mut dyn FnMut(String) -> Result<(), CampaignError>,
    ) -> Result<(), CampaignError> {
        for &i in indices {
            self.plan(i)?;
        }
        let abort = AtomicBool::new(false);
        for batch in indices.chunks(BATCH.max(8 * super::threads())) {
            let results: Vec<Result<String, CampaignError>> = batch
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
            for line in first_error(results)? {
                sink(line)?;
            }
        }
        Ok(())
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
