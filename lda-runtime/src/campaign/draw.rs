//! Distributions of a campaign file and the values one run draws from them.
//!
//! Every drawn quantity has its own stream of the sensors' SplitMix64 generator, seeded from
//! the run's seed and a hash of the quantity's key (`sensors.I.noise`), so a value depends on
//! the campaign seed, the run index and the key only: not on the shard that runs it, nor on
//! which other quantities the file draws.

use crate::sim::sensors::Rng;
use serde_json::{json, Value};

/// How a campaign draws one quantity, run by run.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// Always this value (a plain number in the file).
    Fixed(f64),
    /// Uniform on [lo, hi].
    Uniform {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// Gaussian.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// ln of the value uniform on [ln lo, ln hi] (0 < lo ≤ hi).
    LogUniform {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// nominal·(1 + sd·N(0, 1)), the nominal being the scenario's value.
    RelativeNormal {
        /// Relative standard deviation.
        sd: f64,
    },
    /// One of the values, each with the same probability.
    Choice(Vec<f64>),
}

/// The forms a distribution may take, for messages.
pub const FORMS: &str = "a number, {\"uniform\": [lo, hi]}, {\"normal\": [mean, sd]}, \
{\"log_uniform\": [lo, hi]}, {\"relative_normal\": sd} or {\"choice\": [a, b, …]}";

impl Distribution {
    /// Read a distribution as written in a campaign file; the message says what is wrong.
    pub fn from_json(v: &Value) -> Result<Distribution, String> {
        if let Some(x) = v.as_f64() {
            return Ok(Distribution::Fixed(x));
        }
        let Some((form, arg)) = v
            .as_object()
            .filter(|o| o.len() == 1)
            .and_then(|o| o.iter().next())
        else {
            return Err(format!("expected {FORMS}, got {}", short(v)));
        };
        let d = match form.as_str() {
            "uniform" => {
                let [lo, hi] = pair(form, arg, "[lo, hi]")?;
                ordered(form, lo, hi)?;
                Distribution::Uniform { lo, hi }
            }
            "normal" => {
                let [mean, sd] = pair(form, arg, "[mean, sd]")?;
                Distribution::Normal {
                    mean,
                    sd: non_negative(form, "sd", sd)?,
                }
            }
            "log_uniform" => {
                let [lo, hi] = pair(form, arg, "[lo, hi]")?;
                if lo <= 0.0 {
                    return Err(format!("log_uniform needs 0 < lo, got lo = {lo}"));
                }
                ordered(form, lo, hi)?;
                Distribution::LogUniform { lo, hi }
            }
            "relative_normal" => {
                let sd = arg.as_f64().ok_or_else(|| {
                    format!("relative_normal takes one number sd, got {}", short(arg))
                })?;
                Distribution::RelativeNormal {
                    sd: non_negative(form, "sd", sd)?,
                }
            }
            "choice" => Distribution::Choice(choices(arg)?),
            other => return Err(format!("unknown distribution `{other}`: expected {FORMS}")),
        };
        Ok(d)
    }

    /// The distribution as a campaign file writes it.
    pub fn to_json(&self) -> Value {
        match self {
            Distribution::Fixed(x) => json!(x),
            Distribution::Uniform { lo, hi } => json!({ "uniform": [lo, hi] }),
            Distribution::Normal { mean, sd } => json!({ "normal": [mean, sd] }),
            Distribution::LogUniform { lo, hi } => json!({ "log_uniform": [lo, hi] }),
            Distribution::RelativeNormal { sd } => json!({ "relative_normal": sd }),
            Distribution::Choice(v) => json!({ "choice": v }),
        }
    }

    /// Whether the draws are relative to the scenario's (nominal) value.
    pub fn is_relative(&self) -> bool {
        matches!(self, Distribution::RelativeNormal { .. })
    }

    /// The value of the quantity `key` in the run of seed `seed`; `nominal` is the
    /// scenario's value (used by `relative_normal` only).
    pub fn draw(&self, nominal: f64, seed: u64, key: &str) -> f64 {
        let mut rng = Rng::stream(seed, fnv1a64(key.as_bytes()));
        match self {
            Distribution::Fixed(x) => *x,
            Distribution::Uniform { lo, hi } => lo + (hi - lo) * rng.uniform(),
            Distribution::Normal { mean, sd } => mean + sd * rng.gaussian(),
            Distribution::LogUniform { lo, hi } => {
                let (a, b) = (lo.ln(), hi.ln());
                (a + (b - a) * rng.uniform()).exp().clamp(*lo, *hi)
            }
            Distribution::RelativeNormal { sd } => nominal * (1.0 + sd * rng.gaussian()),
            Distribution::Choice(v) => {
                let i = (rng.uniform() * v.len() as f64) as usize;
                v.get(i).or(v.last()).copied().unwrap_or(nominal)
            }
        }
    }
}

/// The seed of run `index` of a campaign of seed `seed`: its sensors' seed, and the seed of
/// its draws; 53 bits, so that every JSON reader of `runs.jsonl` keeps it exactly.
pub fn run_seed(seed: u64, index: u64) -> u64 {
    Rng::stream(seed, index).next_u64() >> 11
}

/// At most 80 characters of `v`, for messages.
/// FNV-1a, 64 bits: the content hashes of `campaign.json` and the streams of the draws.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    match s.char_indices().nth(80) {
        Some((i, _)) => format!("{}…", &s[..i]),
        None => s,
    }
}

fn pair(form: &str, arg: &Value, what: &str) -> Result<[f64; 2], String> {
    match arg.as_array().map(Vec::as_slice) {
        Some([a, b]) => match (a.as_f64(), b.as_f64()) {
            (Some(a), Some(b)) => Ok([a, b]),
            _ => Err(format!(
                "{form} takes two numbers {what}, got {}",
                short(arg)
            )),
        },
        _ => Err(format!(
            "{form} takes two numbers {what}, got {}",
            short(arg)
        )),
    }
}

fn ordered(form: &str, lo: f64, hi: f64) -> Result<(), String> {
    if lo <= hi {
        Ok(())
    } else {
        Err(format!("{form} needs lo ≤ hi, got [{lo}, {hi}]"))
    }
}

fn non_negative(form: &str, name: &str, v: f64) -> Result<f64, String> {
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{form} needs {name} ≥ 0, got {v}"))
    }
}

fn choices(arg: &Value) -> Result<Vec<f64>, String> {
    let bad = || {
        format!(
            "choice takes a non-empty list of numbers, got {}",
            short(arg)
        )
    };
    let list = arg.as_array().filter(|l| !l.is_empty()).ok_or_else(bad)?;
    list.iter().map(|x| x.as_f64().ok_or_else(bad)).collect()
}
