//! What a run records at every sample. The true fault sizes and every observer's estimates
//! stay in memory ([`Trace`], for the metrics and figures); the whole sample, with the
//! plant's states, the measurements and the controls, goes to a [`Recorder`] (the trace
//! file) as it is made, so that a long run does not hold it.

use crate::observe::observer::Variant;
use lda_kernel::Estimate;

/// The estimates of one observer over a run.
#[derive(Debug, Clone)]
pub struct ObserverTrace {
    /// Fault name.
    pub fault: String,
    /// Variant.
    pub variant: Variant,
    /// Physical size estimate.
    pub size: Vec<f64>,
    /// Additive estimate d̂.
    pub additive: Vec<f64>,
    /// Residual.
    pub residual: Vec<f64>,
    /// Excited flag.
    pub excited: Vec<bool>,
    /// Alarm flag: empty unless the run decides alarms ([`Trace::alarms`]).
    pub alarm: Vec<bool>,
}

impl ObserverTrace {
    /// An empty trace of the observer of `fault`.
    pub fn new(fault: &str, variant: Variant) -> Self {
        ObserverTrace {
            fault: fault.to_string(),
            variant,
            size: Vec::new(),
            additive: Vec::new(),
            residual: Vec::new(),
            excited: Vec::new(),
            alarm: Vec::new(),
        }
    }

    /// Append one estimate (its alarm flag apart: the run appends it to [`Self::alarm`]
    /// where it decides alarms).
    pub fn record(&mut self, e: &lda_kernel::Estimate<f64>) {
        self.size.push(e.size);
        self.additive.push(e.additive);
        self.residual.push(e.residual);
        self.excited.push(e.excited);
    }
}

/// What the run keeps of the recorded samples.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Sample times.
    pub t: Vec<f64>,
    /// State names.
    pub states: Vec<String>,
    /// Output names.
    pub outputs: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Fault names (model order).
    pub faults: Vec<String>,
    /// True physical size of each fault, one row per fault.
    pub truth: Vec<Vec<f64>>,
    /// One trace per observer run.
    pub observers: Vec<ObserverTrace>,
    /// Whether the observers decide alarms (the scenario has `detection`): then every
    /// [`ObserverTrace::alarm`] has one flag per sample and the trace file an alarm column
    /// per observer.
    pub alarms: bool,
}

/// One sample of a run, as the run loop has it.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Time.
    pub t: f64,
    /// The plant's states.
    pub x: &'a [f64],
    /// The measured outputs.
    pub y: &'a [f64],
    /// The controls.
    pub u: &'a [f64],
    /// The true physical size of each fault.
    pub truth: &'a [f64],
    /// Every observer's estimate, in the order of [`Trace::observers`].
    pub estimates: &'a [Estimate<f64>],
}

/// Where every recorded sample goes as it is made (e.g. the CSV trace file).
pub trait Recorder {
    /// Before the first sample: the names of the columns.
    ///
    /// # Errors
    /// The recorder's own (e.g. a failed write).
    fn start(&mut self, trace: &Trace) -> std::io::Result<()>;
    /// One sample.
    ///
    /// # Errors
    /// As [`Recorder::start`].
    fn sample(&mut self, sample: &Sample<'_>) -> std::io::Result<()>;
    /// After the last sample.
    ///
    /// # Errors
    /// As [`Recorder::start`].
    fn finish(&mut self) -> std::io::Result<()>;
}
