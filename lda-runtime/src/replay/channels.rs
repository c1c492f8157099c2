//! The mapping's channels compiled against a log's columns and a model: from each row of the
//! log, the time and, per instance, the outputs y, inputs u, signals ρ, the initial state
//! and the true fault sizes, in the model's order and units.
//!
//! A derivative channel is $s/(\tau s + 1)$ discretised exactly for a signal linear between
//! samples (whatever the steps): the backward difference through a first-order lag, with
//! $\alpha = 1 - e^{-\Delta t_k/\tau}$,
//! $$\dot v_k = (1 - \alpha)\,\dot v_{k-1} + \alpha\,\frac{v_k - v_{k-1}}{\Delta t_k},$$
//! so that a ramp's slope is a fixed point at any sequence of steps and τ = 0 gives the
//! backward difference; it starts at 0 on the first sample of a (re)start.

use super::mapping::{Instance, Located, Mapping, Spec};
use crate::eval::{compile, Program, Slots};
use indexmap::IndexMap;
use lda_synth::input::error::InputErrorKind as K;
use lda_synth::model::suggestion;
use lda_synth::{InputError, Model};

/// One compiled channel.
#[derive(Debug, Clone)]
enum Chan {
    Constant(f64),
    /// A slot of the table, `scale · v + offset`.
    Slot {
        slot: usize,
        scale: f64,
        offset: f64,
    },
    Program {
        p: Program,
        scale: f64,
        offset: f64,
    },
    /// `last`: the value of the sample before; `rate`: the derivative there.
    Derivative {
        of: Box<Chan>,
        tau: f64,
        last: f64,
        rate: f64,
    },
}

impl Chan {
    fn compile(spec: &Spec, slots: &mut Slots) -> Result<Chan, String> {
        Ok(match spec {
            Spec::Constant(v) => Chan::Constant(*v),
            Spec::Column {
                name,
                scale,
                offset,
            } => Chan::Slot {
                slot: slots.add(name),
                scale: *scale,
                offset: *offset,
            },
            Spec::Expr {
                expr,
                scale,
                offset,
            } => {
                expr.for_each_name(&mut |n| {
                    slots.add(n);
                });
                let p = compile(expr, slots).map_err(|e| format!("unknown name `{}`", e.name))?;
                match p.is_slot() {
                    Some(slot) => Chan::Slot {
                        slot,
                        scale: *scale,
                        offset: *offset,
                    },
                    None => Chan::Program {
                        p,
                        scale: *scale,
                        offset: *offset,
                    },
                }
            }
            Spec::Derivative { of, filter_s } => Chan::Derivative {
                of: Box::new(Chan::compile(of, slots)?),
                tau: *filter_s,
                last: 0.0,
                rate: 0.0,
            },
        })
    }

    /// The value on the table's row; `dt`: the step from the row before (`None`: a start).
    fn eval(&mut self, table: &[f64], dt: Option<f64>) -> f64 {
        match self {
            Chan::Constant(v) => *v,
            Chan::Slot {
                slot,
                scale,
                offset,
            } => scaled(table[*slot], *scale, *offset),
            Chan::Program { p, scale, offset } => scaled(p.eval(table), *scale, *offset),
            Chan::Derivative {
                of,
                tau,
                last,
                rate,
            } => {
                let v = of.eval(table, dt);
                let previous = std::mem::replace(last, v);
                let Some(dt) = dt else {
                    *rate = 0.0;
                    return 0.0;
                };
                let slope = (v - previous) / dt;
                let alpha = if *tau > 0.0 {
                    -(-dt / *tau).exp_m1()
                } else {
                    1.0
                };
                *rate += alpha * (slope - *rate);
                *rate
            }
        }
    }
}

/// `scale · v + offset`, exactly `v` where the scale is 1 and the offset 0 (so that a
/// mapped column reaches the observers bit for bit, −0 included).
fn scaled(v: f64, scale: f64, offset: f64) -> f64 {
    if scale == 1.0 && offset == 0.0 {
        v
    } else {
        scale.mul_add(v, offset)
    }
}

/// The columns of the log the mapping reads: the time's first, then each instance's with
/// its prefix, each once, in the order first named.
pub fn columns(mapping: &Mapping) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut add = |name: String| {
        if !out.contains(&name) {
            out.push(name);
        }
    };
    let mut names = Vec::new();
    mapping.time.spec.names(&mut names);
    names.into_iter().for_each(&mut add);
    for inst in &mapping.instances {
        let mut names = Vec::new();
        for l in all(inst) {
            l.spec.columns(&mut names);
        }
        for n in names {
            add(format!("{}{n}", inst.prefix));
        }
    }
    out
}

fn all(inst: &Instance) -> impl Iterator<Item = &Located> {
    let c = &inst.channels;
    c.outputs
        .values()
        .chain(c.inputs.values())
        .chain(c.signals.values())
        .chain(c.initial_state.values())
        .chain(c.truth.values())
}

/// The time of a row, in seconds.
#[derive(Debug, Clone)]
pub struct Time {
    chan: Chan,
}

impl Time {
    /// Compile the mapping's time against the log's `columns` (those of [`columns`], which
    /// hold every name the time reads).
    pub fn new(mapping: &Mapping, columns: &[String]) -> Time {
        let mut slots = Slots::new();
        slots.add_all(columns.iter().map(String::as_str));
        let chan =
            Chan::compile(&mapping.time.spec, &mut slots).unwrap_or(Chan::Constant(f64::NAN));
        Time { chan }
    }

    /// The time of `row` (s).
    pub fn of(&mut self, row: &[f64]) -> f64 {
        self.chan.eval(row, Some(1.0))
    }
}

/// The channels of one instance, compiled, with the values of the last row.
#[derive(Debug, Clone)]
pub struct InstanceChannels {
    /// Table slot i + 1 is column `from[i]` of the log's row; slot 0 is t.
    from: Vec<usize>,
    table: Vec<f64>,
    outputs: Vec<Chan>,
    inputs: Vec<Chan>,
    signals: Vec<Chan>,
    states: Vec<Chan>,
    truth: Vec<Option<Chan>>,
    /// Outputs (model order).
    pub y: Vec<f64>,
    /// Inputs.
    pub u: Vec<f64>,
    /// Signals.
    pub rho: Vec<f64>,
    /// The state to (re)start from.
    pub x0: Vec<f64>,
    /// True sizes (NaN for a fault the log has none of).
    pub truth_values: Vec<f64>,
}

impl InstanceChannels {
    /// Compile the channels of `inst` for `model` against the log's `columns`.
    ///
    /// # Errors
    /// An output, input or signal of the model is not mapped; the mapping names one the
    /// model does not have (with a suggestion); an expression names `t` where none is.
    pub fn new(
        file: &str,
        inst: &Instance,
        model: &Model,
        columns: &[String],
    ) -> Result<InstanceChannels, InputError> {
        let c = &inst.channels;
        let mut slots = Slots::new();
        slots.add("t");
        let inputs: Vec<&str> = model.inputs.iter().map(|v| v.name.as_str()).collect();
        let signals: Vec<&str> = model.signals.iter().map(|v| v.name.as_str()).collect();
        let states: Vec<&str> = model.states.iter().map(|v| v.name.as_str()).collect();
        let faults: Vec<&str> = model.faults.iter().map(|f| f.name.as_str()).collect();
        let outputs: Vec<&str> = model.outputs.iter().map(String::as_str).collect();
        let g = Group { file, inst };
        let outputs = g.required("outputs", &c.outputs, &outputs, &mut slots)?;
        let inputs = g.required("inputs", &c.inputs, &inputs, &mut slots)?;
        let signals = g.required("signals", &c.signals, &signals, &mut slots)?;
        let st = g.optional("initial_state", &c.initial_state, &states, &mut slots)?;
        let states = st
            .into_iter()
            .zip(&model.states)
            .map(|(c, v)| c.unwrap_or(Chan::Constant(v.value)))
            .collect();
        let truth = g.optional("truth", &c.truth, &faults, &mut slots)?;
        let from = slots.names()[1..]
            .iter()
            .map(|n| {
                let col = format!("{}{n}", inst.prefix);
                columns.iter().position(|c| *c == col).unwrap_or(0)
            })
            .collect();
        Ok(InstanceChannels {
            table: vec![0.0; slots.len()],
            from,
            y: vec![0.0; model.outputs.len()],
            u: vec![0.0; model.inputs.len()],
            rho: vec![0.0; model.signals.len()],
            x0: vec![0.0; model.states.len()],
            truth_values: vec![f64::NAN; model.faults.len()],
            outputs,
            inputs,
            signals,
            states,
            truth,
        })
    }

    /// Whether the log has the true size of fault j.
    pub fn has_truth(&self, j: usize) -> bool {
        self.truth.get(j).is_some_and(Option::is_some)
    }

    /// Evaluate every channel on the log's `row` at time `t`; `dt`: the step from the row
    /// before, `None` at a (re)start.
    pub fn eval(&mut self, t: f64, row: &[f64], dt: Option<f64>) {
        self.table[0] = t;
        for (v, &i) in self.table[1..].iter_mut().zip(&self.from) {
            *v = row[i];
        }
        let table = &self.table;
        fill(&mut self.y, &mut self.outputs, table, dt);
        fill(&mut self.u, &mut self.inputs, table, dt);
        fill(&mut self.rho, &mut self.signals, table, dt);
        if dt.is_none() {
            fill(&mut self.x0, &mut self.states, table, dt);
        }
        for (v, c) in self.truth_values.iter_mut().zip(&mut self.truth) {
            if let Some(c) = c {
                *v = c.eval(table, dt);
            }
        }
    }
}

fn fill(out: &mut [f64], chans: &mut [Chan], table: &[f64], dt: Option<f64>) {
    for (v, c) in out.iter_mut().zip(chans) {
        *v = c.eval(table, dt);
    }
}

/// The channel groups of one instance, checked against the model's names.
struct Group<'a> {
    file: &'a str,
    inst: &'a Instance,
}

impl Group<'_> {
    fn err(&self, path: &str, message: String) -> InputError {
        InputError::at(self.file, path, K::Invalid(message))
    }

    /// Every name of `group` one of `names`.
    fn known(
        &self,
        what: &str,
        group: &IndexMap<String, Located>,
        names: &[&str],
    ) -> Result<(), InputError> {
        match group.iter().find(|(k, _)| !names.contains(&k.as_str())) {
            None => Ok(()),
            Some((k, l)) => {
                let hint = suggestion(k, names.iter().copied());
                let m = format!("`{k}` is not one of the model's {what}{hint}");
                let m = m
                    .replace("initial_state", "states")
                    .replace("truth", "faults");
                Err(self.err(&l.path, m))
            }
        }
    }

    fn compile(&self, l: &Located, slots: &mut Slots) -> Result<Chan, InputError> {
        Chan::compile(&l.spec, slots).map_err(|m| self.err(&l.path, m))
    }

    /// One channel per name, every name mapped.
    fn required(
        &self,
        what: &str,
        group: &IndexMap<String, Located>,
        names: &[&str],
        slots: &mut Slots,
    ) -> Result<Vec<Chan>, InputError> {
        self.known(what, group, names)?;
        names
            .iter()
            .map(|n| match group.get(*n) {
                Some(l) => self.compile(l, slots),
                None => {
                    let one = what.trim_end_matches('s');
                    let m = format!(
                        "the model's {one} `{n}` is not mapped (map every one of: {})",
                        names.join(", ")
                    );
                    Err(self.err(&format!("{}.{what}", self.inst.path), m))
                }
            })
            .collect()
    }

    /// A channel per name where the group has one.
    fn optional(
        &self,
        what: &str,
        group: &IndexMap<String, Located>,
        names: &[&str],
        slots: &mut Slots,
    ) -> Result<Vec<Option<Chan>>, InputError> {
        self.known(what, group, names)?;
        names
            .iter()
            .map(|n| group.get(*n).map(|l| self.compile(l, slots)).transpose())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn derivative(tau: f64) -> Chan {
        Chan::Derivative {
            of: Box::new(Chan::Slot {
                slot: 0,
                scale: 1.0,
                offset: 0.0,
            }),
            tau,
            last: 0.0,
            rate: 0.0,
        }
    }

    #[test]
    fn a_ramps_slope_is_the_filtered_derivative_at_any_steps() {
        for tau in [0.0, 1e-3, 0.05] {
            let mut d = derivative(tau);
            assert_eq!(d.eval(&[1.0], None), 0.0);
            let (mut t, mut v) = (0.0, 1.0);
            // Irregular steps; after the start transient every value is the slope 3.
            for (k, dt) in [1e-4, 3e-4, 2e-4].iter().cycle().take(3000).enumerate() {
                t += dt;
                v += 3.0 * dt;
                let got = d.eval(&[v], Some(*dt));
                // From 0 it converges as e^(−t/τ); τ = 0 is exact from the second sample.
                if t > 15.0 * tau && k > 0 {
                    assert!((got - 3.0).abs() < 1e-5, "tau {tau}, t {t}: {got}");
                }
            }
        }
    }

    #[test]
    fn the_filtered_derivative_of_a_sine_lags_by_its_time_constant() {
        // s/(τs + 1) on sin ωt: amplitude ω/√(1 + (ωτ)²), phase lag atan(ωτ).
        let (w, tau, dt) = (2.0, 0.01, 1e-4);
        let mut d = derivative(tau);
        d.eval(&[0.0], None);
        let mut worst: f64 = 0.0;
        for k in 1..60_000 {
            let t = k as f64 * dt;
            let got = d.eval(&[(w * t).sin()], Some(dt));
            let want = w / (1.0 + (w * tau).powi(2)).sqrt() * (w * t - (w * tau).atan()).cos();
            if t > 0.2 {
                worst = worst.max((got - want).abs());
            }
        }
        // Differencing lags by dt/2 more: an error of about ω²·dt/2.
        assert!(worst < 2.0 * w * w * dt, "{worst}");
    }
}
