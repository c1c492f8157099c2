//! The analysis driver: every observer's linearisation at a point, its responses to each
//! output's bias, noise and delay scaled from d̂ to the size (÷ψ), and to each parameter.

use super::linearize::{Linearization, Local};
use super::point::{state_rate, At, Env};
use super::{Bias, FaultRobustness, OutputEffect, Robustness, RobustnessError};
use crate::design::{Design, ObserverDesign};
use crate::model::Model;
use indexmap::IndexMap;

/// How the robustness is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustnessOptions {
    /// Sample rate of the sensors (Hz).
    pub sample_rate: f64,
    /// Horizon of a random walk's RMS (s).
    pub horizon_s: f64,
    /// Relative parameter error (0.01: 1 %).
    pub parameter_step: f64,
}

impl Default for RobustnessOptions {
    fn default() -> Self {
        RobustnessOptions {
            sample_rate: 20_000.0,
            horizon_s: 30.0,
            parameter_step: 0.01,
        }
    }
}

/// The robustness of every observer of `design` (built from `model`) at `at`.
///
/// # Errors
/// The model or an observer expression cannot be evaluated at the point.
pub fn robustness(
    model: &Model,
    design: &Design,
    at: &At,
    opts: &RobustnessOptions,
) -> Result<Robustness, RobustnessError> {
    let mut faults = IndexMap::new();
    for od in &design.observers {
        if od.feedback.is_none() {
            continue;
        }
        let lin = Linearization::new(design, od, false)?;
        faults.insert(
            od.fault.clone(),
            fault_robustness(model, design, od, &lin, at, opts)?,
        );
    }
    Ok(Robustness {
        sample_rate: opts.sample_rate,
        horizon_s: opts.horizon_s,
        faults,
    })
}

/// The local error dynamics of `lin` at `at`.
///
/// # Errors
/// As [`robustness`].
pub fn local(
    model: &Model,
    design: &Design,
    lin: &Linearization,
    at: &At,
) -> Result<Local, RobustnessError> {
    let env = Env::new(model, design, at)?;
    let v = env.with_state(model, lin)?;
    lin.at(&|n| v.get(n).copied())
}

fn fault_robustness(
    model: &Model,
    design: &Design,
    od: &ObserverDesign,
    lin: &Linearization,
    at: &At,
    opts: &RobustnessOptions,
) -> Result<FaultRobustness, RobustnessError> {
    let env = Env::new(model, design, at)?;
    let v = env.with_state(model, lin)?;
    let loc = lin.at(&|n| v.get(n).copied())?;
    let per = 1.0 / loc.psi;
    let dt = 1.0 / opts.sample_rate;
    let rate = state_rate(model, at)?;
    let c = &env.evaluated.c;
    let mut outputs = IndexMap::new();
    for (m, y) in design.outputs.iter().enumerate() {
        let y_dot: f64 = (0..model.n()).map(|j| c[(m, j)] * rate[j]).sum();
        let bias = loc.bias(m);
        let noise = loc.noise(m, dt).scaled(per.abs());
        outputs.insert(
            y.clone(),
            OutputEffect {
                delay_per_sample: bias.clone().scaled(-y_dot * dt * per),
                bias: bias.scaled(per),
                noise_rms_per_unit: noise.rms_over(opts.horizon_s),
                noise,
            },
        );
    }
    let parameters = parameter_effects(model, lin, &loc, &env, at, opts)?
        .into_iter()
        .map(|(n, b)| (n, b.scaled(per)))
        .collect();
    let law = &od.identification;
    Ok(FaultRobustness {
        size: law.size.clone(),
        unit: law.unit.clone(),
        regressor: loc.psi,
        outputs,
        parameters,
    })
}

/// Every parameter the model's equations use, with the estimate's response (d̂ units) to a
/// plant whose value is `parameter_step` larger.
fn parameter_effects(
    model: &Model,
    lin: &Linearization,
    loc: &Local,
    env: &Env,
    at: &At,
    opts: &RobustnessOptions,
) -> Result<IndexMap<String, Bias>, RobustnessError> {
    let phi = lin.phi_at(&|n| env.values.get(n).copied())?;
    let base = state_rate(model, at)?;
    let mut out = IndexMap::new();
    for q in &model.parameters {
        let mut moved = at.clone();
        let value = q.value * (1.0 + opts.parameter_step);
        if moved.point.set(&q.name, value).is_err() || q.value == 0.0 {
            continue;
        }
        let Ok(f) = state_rate(model, &moved) else {
            continue;
        };
        let df: Vec<f64> = f.iter().zip(&base).map(|(a, b)| a - b).collect();
        if df.iter().all(|&x| x == 0.0) {
            continue;
        }
        let mut g = vec![0.0; loc.a.nrows()];
        for (gi, row) in g.iter_mut().zip(&phi) {
            *gi = -row.iter().zip(&df).map(|(p, d)| p * d).sum::<f64>();
        }
        out.insert(q.name.clone(), loc.constant(&g, 0.0));
    }
    Ok(out)
}
