//! The closed loop's share of a sensor's error: a controller that reads the noisy outputs
//! feeds their noise to the plant, which moves the plant's state and with it the regressor
//! ψ and the excitation the observers divide by and are guarded by.
//!
//! To first order the observers' error does not see it: an observer built for the model
//! is exact for any input u it is given and any trajectory, so a perturbed u moves the
//! estimate only through the point its coefficients are taken at. What the state's noise
//! does is to spread ψ and the excitation about their ideal values, which matters where
//! they are small: with $\psi = \bar\psi + \eta$, $\eta \sim N(0, s^2)$,
//! $E[1/\psi^2] \approx (1 + 3 s^2/\bar\psi^2)/\bar\psi^2$ (second order), and the guard
//! holds the samples where the spread excitation dips below its threshold.
//!
//! The state's covariance is that of the sampled closed loop (plant, controller, rig)
//! linearised along the scenario's ideal run, by finite differences: the run is repeated
//! with an impulse ε on what the controller reads of output j every [`WINDOW_S`]; the
//! difference δx_k/ε over the window after an impulse is the impulse response h_k of the
//! model's states, and white noise of σ_j per sample gives $\Sigma = \sigma_j^2 \sum_k h_k h_k^T$
//! (the response is taken to have decayed within the window).

use crate::run::closed_loop::Kick;
use crate::run::scenario::Scenario;

/// Seconds between impulses (the response must decay within it).
pub const WINDOW_S: f64 = 0.5;

/// The model states' covariance per unit σ² of each output's white error, per window.
#[derive(Debug, Clone)]
pub struct LoopNoise {
    every: usize,
    n: usize,
    /// Per window, per output: Σ_j (n × n, row-major).
    windows: Vec<Vec<Vec<f64>>>,
}

impl LoopNoise {
    /// The covariances of `ideal` (a scenario with ideal sensors) whose controller reads
    /// the measured outputs; `None` where the runs cannot be made or end early.
    pub fn of(ideal: &Scenario, model: &lda_synth::Model) -> Option<LoopNoise> {
        use crate::run::simulate::model_path;
        let base = model_path(ideal, model, None).ok()?;
        let n = model.n();
        let every = ((WINDOW_S * ideal.sample_rate).round() as usize).clamp(1, base.len());
        let count = base.len().div_ceil(every);
        let mut windows = vec![Vec::with_capacity(model.p()); count];
        for j in 0..model.p() {
            let peak = base
                .iter()
                .map(|x| (0..n).map(|i| model.c[(j, i)] * x[i]).sum::<f64>().abs())
                .fold(0.0, f64::max);
            let eps = 1e-6 * peak.max(1e-3);
            let kick = Kick {
                output: j,
                size: eps,
                first: 0,
                every,
            };
            let path = model_path(ideal, model, Some(kick)).ok()?;
            if path.len() != base.len() {
                return None;
            }
            for (w, out) in windows.iter_mut().enumerate() {
                let mut s = vec![0.0; n * n];
                for k in w * every..((w + 1) * every).min(base.len()) {
                    let h: Vec<f64> = (0..n).map(|i| (path[k][i] - base[k][i]) / eps).collect();
                    for a in 0..n {
                        for b in 0..n {
                            s[a * n + b] += h[a] * h[b];
                        }
                    }
                }
                out.push(s);
            }
        }
        Some(LoopNoise { every, n, windows })
    }

    /// Samples between impulses.
    pub fn every(&self) -> usize {
        self.every
    }

    /// Samples covered.
    pub fn samples(&self) -> usize {
        self.every * self.windows.len()
    }

    /// $g^T \Sigma_j g$ at sample `k`: the variance per unit σ_j² of output j's error that
    /// the closed loop gives the quantity of gradient `g` (by the model's states).
    pub fn variance(&self, k: usize, j: usize, g: &[f64]) -> f64 {
        let w = (k / self.every).min(self.windows.len().saturating_sub(1));
        let Some(s) = self.windows.get(w).and_then(|w| w.get(j)) else {
            return 0.0;
        };
        let n = self.n;
        (0..n)
            .map(|a| (0..n).map(|b| g[a] * s[a * n + b] * g[b]).sum::<f64>())
            .sum()
    }
}
