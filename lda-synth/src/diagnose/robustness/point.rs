//! The operating point: a trajectory's point ([`At`]), its values as the observers'
//! expressions name them, and the plant's state rate $f(x, u)$ there.

use super::linearize::Linearization;
use super::RobustnessError;
use crate::design::Design;
use crate::model::{Evaluated, Model, Point};
use indexmap::IndexMap;

/// A point of a trajectory: the model's states, signals and inputs (parameters from the
/// model file unless set in `point`).
#[derive(Debug, Clone)]
pub struct At {
    /// Parameters, signals and states.
    pub point: Point,
    /// Input values, by the model's order.
    pub inputs: Vec<f64>,
}

impl At {
    /// The model's operating point, with the inputs' file values.
    pub fn operating(model: &Model) -> At {
        At {
            point: model.default_point(),
            inputs: model.inputs.iter().map(|u| u.value).collect(),
        }
    }
}

/// The values of a point as the observers' expressions name them: every model symbol,
/// the outputs by name, the inputs, the rates and x* = Φx.
pub(super) struct Env {
    pub(super) values: IndexMap<String, f64>,
    pub(super) evaluated: Evaluated,
}

impl Env {
    pub(super) fn new(model: &Model, design: &Design, at: &At) -> Result<Env, RobustnessError> {
        let evaluated = model.evaluate(&at.point)?;
        let mut values = evaluated.values.clone();
        let x = states(model, &values);
        for (i, y) in design.outputs.iter().enumerate() {
            let v = (0..model.n()).map(|j| evaluated.c[(i, j)] * x[j]).sum();
            values.insert(y.clone(), v);
        }
        for (u, v) in design.inputs.iter().zip(&at.inputs) {
            values.insert(u.clone(), *v);
        }
        for (n, e) in &design.rates {
            let v = e
                .eval(&|m| values.get(m).copied())
                .map_err(|err| RobustnessError::Eval {
                    fault: String::new(),
                    message: format!("rate {n}: {err}"),
                })?;
            values.insert(n.clone(), v);
        }
        Ok(Env { values, evaluated })
    }

    /// The values with `xs1 … xsk` = Φx of `lin`: the observer's own names over the shared
    /// ones, which are not copied (a model of many parts has many observers).
    pub(super) fn with_state<'e>(
        &'e self,
        model: &Model,
        lin: &Linearization,
    ) -> Result<Overlay<'e>, RobustnessError> {
        let names: Vec<&str> = model.states.iter().map(|s| s.name.as_str()).collect();
        let xs = lin.phi_x(&names, &|n| self.values.get(n).copied())?;
        Ok(Overlay {
            xs,
            base: &self.values,
        })
    }
}

/// The values of a point with an observer's state `xs1 … xsk` on top.
pub(super) struct Overlay<'e> {
    xs: Vec<f64>,
    base: &'e IndexMap<String, f64>,
}

impl Overlay<'_> {
    /// The value of `name`: `xs<i>` from the observer's state where it has row i, else the
    /// point's.
    pub(super) fn get(&self, name: &str) -> Option<f64> {
        let row = name
            .strip_prefix("xs")
            .filter(|i| !i.starts_with('0'))
            .and_then(|i| i.parse::<usize>().ok())
            .and_then(|i| i.checked_sub(1))
            .and_then(|i| self.xs.get(i));
        row.copied().or_else(|| self.base.get(name).copied())
    }
}

fn states(model: &Model, values: &IndexMap<String, f64>) -> Vec<f64> {
    model
        .states
        .iter()
        .map(|s| values.get(&s.name).copied().unwrap_or(f64::NAN))
        .collect()
}

/// f(x, u) = F x + G u + B(x) of `model` at `at` (fault free).
pub fn state_rate(model: &Model, at: &At) -> Result<Vec<f64>, RobustnessError> {
    let ev = model.evaluate(&at.point)?;
    let x = states(model, &ev.values);
    let mut f = Vec::with_capacity(model.n());
    for i in 0..model.n() {
        let mut v = model.eval_entry(&model.b[i], &ev.values)?;
        v += (0..model.n()).map(|j| ev.f[(i, j)] * x[j]).sum::<f64>();
        v += (0..at.inputs.len())
            .map(|l| ev.g[(i, l)] * at.inputs[l])
            .sum::<f64>();
        f.push(v);
    }
    Ok(f)
}
