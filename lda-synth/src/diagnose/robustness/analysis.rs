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
    let (mut not_computed, mut warnings) = (IndexMap::new(), Vec::new());
    let mut shared = Shared::default();
    let inl = super::linearize::inliner(design);
    for od in &design.observers {
        if od.feedback.is_none() {
            continue;
        }
        let lin = Linearization::inlined(design, od, false, &inl)?;
        let (fr, excitation) = fault_robustness(model, design, od, &lin, at, opts, &mut shared)?;
        let spot = super::degenerate::Spot { model, at, od };
        warnings.extend(spot.low_excitation(excitation));
        match spot.not_computable(&fr) {
            Some(why) => {
                not_computed.insert(od.fault.clone(), why);
            }
            None => {
                faults.insert(od.fault.clone(), fr);
            }
        }
    }
    Ok(Robustness {
        sample_rate: opts.sample_rate,
        horizon_s: opts.horizon_s,
        faults,
        not_computed,
        warnings,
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
    lin.at(&|n| v.get(n))
}

/// What every observer's robustness at one point shares, each computed on first use (in the
/// order one observer needs them, so errors are the same): the whole model is evaluated once
/// per point and per moved parameter, not once per observer.
#[derive(Default)]
struct Shared {
    env: Option<Env>,
    rate: Option<Vec<f64>>,
    /// ẏ = C f(x, u).
    output_rates: Option<Vec<f64>>,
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

    fn output_rates(
        &mut self,
        model: &Model,
        at: &At,
        env: &Env,
    ) -> Result<&[f64], RobustnessError> {
        if self.output_rates.is_none() {
            let rate = self.rate(model, at)?;
            let c = &env.evaluated.c;
            let y = (0..c.nrows())
                .map(|m| (0..model.n()).map(|j| c[(m, j)] * rate[j]).sum())
                .collect();
            self.output_rates = Some(y);
        }
        Ok(self.output_rates.as_deref().unwrap_or_default())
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
) -> Result<(FaultRobustness, f64), RobustnessError> {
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
) -> Result<(FaultRobustness, f64), RobustnessError> {
    let v = env.with_state(model, lin)?;
    let loc = lin.at(&|n| v.get(n))?;
    let per = 1.0 / loc.psi;
    let dt = 1.0 / opts.sample_rate;
    let y_rates = shared.output_rates(model, at, env)?;
    let mut outputs = IndexMap::new();
    for (m, y) in design.outputs.iter().enumerate() {
        let y_dot = y_rates[m];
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
    let fr = FaultRobustness {
        size: law.size.clone(),
        unit: law.unit.clone(),
        regressor: loc.psi,
        outputs,
        parameters,
    };
    Ok((fr, loc.excitation))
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

/// (ψ, excitation) at a point, and per state of the model (∂ψ/∂x_i, ∂excitation/∂x_i).
pub type GuardGradient = ((f64, f64), Vec<(f64, f64)>);

/// ψ and the excitation of `lin` at `at`, with their gradients by the model's states
/// (central differences; the observer's state x* = Φx follows the plant's): how a
/// perturbation of the plant's state, such as the noise the controller feeds it, moves them.
///
/// # Errors
/// As [`robustness`].
pub fn guard_gradient(
    model: &Model,
    design: &Design,
    lin: &Linearization,
    at: &At,
) -> Result<GuardGradient, RobustnessError> {
    let eval = |at: &At| -> Result<(f64, f64), RobustnessError> {
        let env = Env::new(model, design, at)?;
        let v = env.with_state(model, lin)?;
        lin.guard_at(&|n| v.get(n))
    };
    let base = eval(at)?;
    let mut grad = Vec::with_capacity(model.n());
    for s in &model.states {
        let x = at.point.get(&s.name).unwrap_or(0.0);
        let h = 1e-6 * x.abs().max(1e-3);
        let moved = |d: f64| {
            let mut a = at.clone();
            let _ = a.point.set(&s.name, x + d);
            eval(&a)
        };
        let (p, m) = (moved(h)?, moved(-h)?);
        grad.push(((p.0 - m.0) / (2.0 * h), (p.1 - m.1) / (2.0 * h)));
    }
    Ok((base, grad))
}
