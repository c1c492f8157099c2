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
    /// Read a distribution as written in a campaign file.
    ///
    /// # Errors
    /// Not one of the [`FORMS`], or its arguments do not fit it.
    pub fn from_json(v: &Value) -> Result<Distribution, DistributionError> {
        if let Some(x) = v.as_f64() {
            return Ok(Distribution::Fixed(x));
        }
        let Some((form, arg)) = v
            .as_object()
            .filter(|o| o.len() == 1)
            .and_then(|o| o.iter().next())
        else {
            return Err(DistributionError::NoForm { got: short(v) });
        };
        let d = match form.as_str() {
            "uniform" => {
                let [lo, hi] = pair(form, arg, "two numbers [lo, hi]")?;
                ordered(form, lo, hi)?;
                Distribution::Uniform { lo, hi }
            }
            "normal" => {
                let [mean, sd] = pair(form, arg, "two numbers [mean, sd]")?;
                Distribution::Normal {
                    mean,
                    sd: non_negative(form, "sd", sd)?,
                }
            }
            "log_uniform" => {
                let [lo, hi] = pair(form, arg, "two numbers [lo, hi]")?;
                if lo <= 0.0 {
                    return Err(DistributionError::LogOfNonPositive { lo });
                }
                ordered(form, lo, hi)?;
                Distribution::LogUniform { lo, hi }
            }
            "relative_normal" => {
                let sd = arg
                    .as_f64()
                    .ok_or_else(|| arguments(form, "one number sd", arg))?;
                Distribution::RelativeNormal {
                    sd: non_negative(form, "sd", sd)?,
                }
            }
            "choice" => Distribution::Choice(choices(arg)?),
            other => return Err(DistributionError::Unknown(other.to_string())),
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

/// Why a distribution of a campaign file cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistributionError {
    /// Neither a number nor an object of one form.
    #[error("expected {FORMS}, got {got}")]
    NoForm {
        /// What was given, shortened.
        got: String,
    },
    /// A form that does not exist.
    #[error("unknown distribution `{0}`: expected {FORMS}")]
    Unknown(String),
    /// The arguments do not fit the form.
    #[error("{form} takes {takes}, got {got}")]
    Arguments {
        /// The form.
        form: String,
        /// What it takes.
        takes: &'static str,
        /// What was given, shortened.
        got: String,
    },
    /// A range with lo > hi.
    #[error("{form} needs lo ≤ hi, got [{}, {}]", lda_synth::input::number::Num(*lo), lda_synth::input::number::Num(*hi))]
    Unordered {
        /// The form.
        form: String,
        /// The lower end.
        lo: f64,
        /// The upper end.
        hi: f64,
    },
    /// A negative standard deviation.
    #[error("{form} needs {name} ≥ 0, got {}", lda_synth::input::number::Num(*value))]
    Negative {
        /// The form.
        form: String,
        /// The argument's name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A log-uniform range that does not start above 0.
    #[error("log_uniform needs 0 < lo, got lo = {}", lda_synth::input::number::Num(*lo))]
    LogOfNonPositive {
        /// The lower end.
        lo: f64,
    },
}

fn arguments(form: &str, takes: &'static str, arg: &Value) -> DistributionError {
    DistributionError::Arguments {
        form: form.to_string(),
        takes,
        got: short(arg),
    }
}

fn pair(form: &str, arg: &Value, takes: &'static str) -> Result<[f64; 2], DistributionError> {
    match arg.as_array().map(Vec::as_slice) {
        Some([a, b]) => match (a.as_f64(), b.as_f64()) {
            (Some(a), Some(b)) => Ok([a, b]),
            _ => Err(arguments(form, takes, arg)),
        },
        _ => Err(arguments(form, takes, arg)),
    }
}

fn ordered(form: &str, lo: f64, hi: f64) -> Result<(), DistributionError> {
    if lo <= hi {
        Ok(())
    } else {
        let form = form.to_string();
        Err(DistributionError::Unordered { form, lo, hi })
    }
}

fn non_negative(form: &str, name: &'static str, value: f64) -> Result<f64, DistributionError> {
    if value >= 0.0 {
        Ok(value)
    } else {
        let form = form.to_string();
        Err(DistributionError::Negative { form, name, value })
    }
}

fn choices(arg: &Value) -> Result<Vec<f64>, DistributionError> {
    let bad = || arguments("choice", "a non-empty list of numbers", arg);
    let list = arg.as_array().filter(|l| !l.is_empty()).ok_or_else(bad)?;
    list.iter().map(|x| x.as_f64().ok_or_else(bad)).collect()
}
