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
    let mut shared = Shared::default();
    let inl = super::linearize::inliner(design);
    for od in &design.observers {
        if od.feedback.is_none() {
            continue;
        }
        let lin = Linearization::inlined(design, od, false, &inl)?;
        faults.insert(
            od.fault.clone(),
            fault_robustness(model, design, od, &lin, at, opts, &mut shared)?,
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

/// What every observer's robustness at one point shares, each computed on first use (in the
/// order one observer needs them, so errors are the same): the whole model is evaluated once
/// per point and per moved parameter, not once per observer.
#[derive(Default)]
struct Shared {
    env: Option<Env>,
    rate: Option<Vec<f64>>,
    /// Per parameter of the model, f(x, u) with it moved minus f(x, u), where it moves.
    moved: Option<Vec<Option<Vec<f64>>>>,
}

impl Shared {
    fn rate(&mut self, model: &Model, at: &At) -> Result<Vec<f64>, RobustnessError> {
        if self.rate.is_none() {
            self.rate = Some(state_rate(model, at)?);
        }
        Ok(self.rate.clone().unwrap_or_default())
    }
}

fn fault_robustness(
    model: &Model,
    design: &Design,
    od: &ObserverDesign,
    lin: &Linearization,
    at: &At,
    opts: &RobustnessOptions,
    shared: &mut Shared,
) -> Result<FaultRobustness, RobustnessError> {
    let env = match shared.env.take() {
        Some(env) => env,
        None => Env::new(model, design, at)?,
    };
    let out = fault_with(model, design, od, lin, at, opts, shared, &env);
    shared.env = Some(env);
    out
}

#[allow(clippy::too_many_arguments)]
fn fault_with(
    model: &Model,
    design: &Design,
    od: &ObserverDesign,
    lin: &Linearization,
    at: &At,
    opts: &RobustnessOptions,
    shared: &mut Shared,
    env: &Env,
) -> Result<FaultRobustness, RobustnessError> {
    let v = env.with_state(model, lin)?;
    let loc = lin.at(&|n| v.get(n).copied())?;
    let per = 1.0 / loc.psi;
    let dt = 1.0 / opts.sample_rate;
    let rate = shared.rate(model, at)?;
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
    let parameters = parameter_effects(model, lin, &loc, env, at, opts, shared)?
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
    shared: &mut Shared,
) -> Result<IndexMap<String, Bias>, RobustnessError> {
    let phi = lin.phi_at(&|n| env.values.get(n).copied())?;
    let base = shared.rate(model, at)?;
    let moved = shared
        .moved
        .get_or_insert_with(|| moved_rates(model, at, opts, &base));
    let mut out = IndexMap::new();
    for (q, df) in model.parameters.iter().zip(moved.iter()) {
        let Some(df) = df else { continue };
        let mut g = vec![0.0; loc.a.nrows()];
        for (gi, row) in g.iter_mut().zip(&phi) {
            *gi = -row.iter().zip(df.iter()).map(|(p, d)| p * d).sum::<f64>();
        }
        out.insert(q.name.clone(), loc.constant(&g, 0.0));
    }
    Ok(out)
}

/// Per parameter, f(x, u) with it `parameter_step` larger minus `base`, or `None` where it is
/// zero, cannot be set, the rate cannot be evaluated or nothing moves.
fn moved_rates(
    model: &Model,
    at: &At,
    opts: &RobustnessOptions,
    base: &[f64],
) -> Vec<Option<Vec<f64>>> {
    model
        .parameters
        .iter()
        .map(|q| {
            let mut moved = at.clone();
            let value = q.value * (1.0 + opts.parameter_step);
            if moved.point.set(&q.name, value).is_err() || q.value == 0.0 {
                return None;
            }
            let f = state_rate(model, &moved).ok()?;
            let df: Vec<f64> = f.iter().zip(base).map(|(a, b)| a - b).collect();
            (!df.iter().all(|&x| x == 0.0)).then_some(df)
        })
        .collect()
}
