//! What a run records at every sample: the plant, the measurements, the controls, the true
//! fault sizes and every observer's estimates.

use crate::observer::Variant;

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
        }
    }

    /// Append one estimate.
    pub fn record(&mut self, e: &lda_kernel::Estimate<f64>) {
        self.size.push(e.size);
        self.additive.push(e.additive);
        self.residual.push(e.residual);
        self.excited.push(e.excited);
    }
}

/// Everything recorded at the samples.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Sample times.
    pub t: Vec<f64>,
    /// State names.
    pub states: Vec<String>,
    /// States, one row per sample.
    pub x: Vec<Vec<f64>>,
    /// Output names.
    pub outputs: Vec<String>,
    /// Measured outputs, one row per sample.
    pub y: Vec<Vec<f64>>,
    /// Input names.
    pub inputs: Vec<String>,
    /// The controls u, one row per sample.
    pub u: Vec<Vec<f64>>,
    /// Fault names (model order).
    pub faults: Vec<String>,
    /// True physical size of each fault, one row per fault.
    pub truth: Vec<Vec<f64>>,
    /// One trace per observer run.
    pub observers: Vec<ObserverTrace>,
}
