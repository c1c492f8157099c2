//! What a run will cost, computed from the scenario before it starts, and the limits it must
//! stay within.
//!
//! With sample interval $\Delta t = 1/f_s$, duration $T$, plant step $h$ and $s$ observer
//! substeps, a run of $o$ observers takes
//! $$N = \lfloor T f_s \rceil + 1 \text{ samples}, \quad
//!   N_\text{plant} = N \,\lceil \Delta t / h \rfloor, \quad
//!   N_\text{obs} = N\, s\, o \text{ RK4 steps,}$$
//! and holds, per recorded sample (every `decimate`-th), the time, the true size of each
//! fault and each observer's size, d̂, residual and excited flag. Everything else a sample
//! has (states, outputs, inputs) streams to the trace file and is not kept.

use crate::run::scenario::Scenario;

/// Bounds on a run; a scenario above any of them is refused before it starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest number of samples (default 10⁷: 500 s at 20 kHz).
    pub max_samples: f64,
    /// Largest number of RK4 steps, plant and observers together (default 2·10⁸).
    pub max_steps: f64,
    /// Largest memory the recorded trace may take, in bytes (default 1 GiB).
    pub max_memory: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_samples: 1e7,
            max_steps: 2e8,
            max_memory: 1024.0 * 1024.0 * 1024.0,
        }
    }
}

/// The cost of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Samples, including t = 0.
    pub samples: f64,
    /// Plant RK4 steps per sample interval.
    pub plant_substeps: f64,
    /// RK4 steps of the plant and of every observer.
    pub steps: f64,
    /// Bytes of the recorded trace held in memory.
    pub memory: f64,
}

/// Bytes one recorded sample holds: t, the true sizes, and per observer size, d̂, r (f64)
/// and the excited flag.
fn bytes_per_sample(faults: usize, observers: usize) -> f64 {
    (8 * (1 + faults) + observers * (3 * 8 + 1)) as f64
}

impl Cost {
    /// The cost of `scenario` with `faults` faults and `observers` observers in all, every
    /// `decimate`-th sample recorded.
    pub fn of(scenario: &Scenario, faults: usize, observers: usize, decimate: usize) -> Cost {
        let dt = 1.0 / scenario.sample_rate;
        // f64 throughout: the counts of a hostile scenario do not fit a usize.
        let samples = (scenario.duration * scenario.sample_rate).round() + 1.0;
        let plant_substeps = (dt / scenario.plant_step).round().max(1.0);
        let observer_steps = samples * scenario.observer_substeps as f64 * observers as f64;
        let recorded = (samples / decimate.max(1) as f64).ceil();
        Cost {
            samples,
            plant_substeps,
            steps: samples * plant_substeps + observer_steps,
            memory: recorded * bytes_per_sample(faults, observers),
        }
    }

    /// Whether the cost is within `limits`.
    ///
    /// # Errors
    /// The first limit exceeded, with what the run would need.
    pub fn check(&self, limits: &Limits) -> Result<(), BudgetError> {
        // NaN and ∞ are over every limit.
        let over = |resource, needed: f64, limit: f64| {
            (needed.is_nan() || needed > limit).then_some(BudgetError {
                resource,
                needed,
                limit,
            })
        };
        match over(Resource::Samples, self.samples, limits.max_samples)
            .or_else(|| over(Resource::Steps, self.steps, limits.max_steps))
            .or_else(|| over(Resource::Memory, self.memory, limits.max_memory))
        {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// What a limit bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resource {
    /// Samples (duration × sample rate).
    Samples,
    /// RK4 steps of the plant and the observers.
    Steps,
    /// Bytes of the recorded trace.
    Memory,
}

impl Resource {
    /// The name of the limit (the `lda simulate` option raising it is `--max-<name>`).
    pub fn limit_name(self) -> &'static str {
        match self {
            Resource::Samples => "samples",
            Resource::Steps => "steps",
            Resource::Memory => "memory",
        }
    }

    fn what(self) -> &'static str {
        match self {
            Resource::Samples => "samples (duration × sample_rate)",
            Resource::Steps => {
                "RK4 steps (samples × (sample interval / plant_step + observer_substeps × observers))"
            }
            Resource::Memory => "MiB of recorded trace",
        }
    }
}

/// A run above a limit.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "the run would take {} {}, above the limit of {} (--max-{})",
    show(*resource, *needed),
    resource.what(),
    show(*resource, *limit),
    resource.limit_name()
)]
pub struct BudgetError {
    /// The limit exceeded.
    pub resource: Resource,
    /// What the run needs.
    pub needed: f64,
    /// The limit.
    pub limit: f64,
}

fn show(resource: Resource, v: f64) -> String {
    let v = if resource == Resource::Memory {
        v / (1024.0 * 1024.0)
    } else {
        v
    };
    if v.abs() < 1e6 {
        format!("{v:.0}")
    } else {
        format!("{v:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(duration: f64, sample_rate: f64, plant_step: f64, substeps: usize) -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../models/scenarios/paper-constant.json");
        let mut s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        s.duration = duration;
        s.sample_rate = sample_rate;
        s.plant_step = plant_step;
        s.observer_substeps = substeps;
        s
    }

    #[test]
    fn counts_by_hand() {
        // 2 s at 1 kHz: 2001 samples; 1 ms / 0.25 ms = 4 plant steps each; 3 observers × 2.
        let c = Cost::of(&scenario(2.0, 1000.0, 2.5e-4, 2), 3, 3, 1);
        assert_eq!(c.samples, 2001.0);
        assert_eq!(c.plant_substeps, 4.0);
        assert_eq!(c.steps, 2001.0 * 4.0 + 2001.0 * 2.0 * 3.0);
        assert_eq!(c.memory, 2001.0 * (8.0 * 4.0 + 3.0 * 25.0));
        let d = Cost::of(&scenario(2.0, 1000.0, 2.5e-4, 2), 3, 3, 10);
        assert_eq!(d.memory, 201.0 * (8.0 * 4.0 + 3.0 * 25.0));
        assert!(c.check(&Limits::default()).is_ok());
    }

    #[test]
    fn hostile_numbers_are_refused_by_name() {
        let limits = Limits::default();
        let cases = [
            (scenario(1e9, 20000.0, 1e-4, 1), Resource::Samples),
            (scenario(1e308, 20000.0, 1e-4, 1), Resource::Samples),
            (scenario(10.0, 1000.0, 1e-300, 1), Resource::Steps),
            (scenario(10.0, 1000.0, 1e-4, 1usize << 60), Resource::Steps),
        ];
        for (s, resource) in cases {
            let e = Cost::of(&s, 3, 6, 1).check(&limits).err();
            assert_eq!(e.map(|e| e.resource), Some(resource), "{s:?}");
        }
        let e = Cost::of(&scenario(1e9, 20000.0, 1e-4, 1), 3, 6, 1)
            .check(&limits)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("2.000e13 samples") && e.contains("--max-samples"),
            "{e}"
        );
    }
}
