//! Sampled sensors, per output, at the sample rate $f_s = 1/\Delta t$:
//! $$b_0 = b,\qquad b_{k+1} = b_k + \sigma_d\sqrt{\Delta t}\,\eta_k,\qquad
//! v_k = \mathrm{sat}(y_k + b_k + \sigma\,\nu_k),\qquad m_k = Q(v_k),\qquad
//! y^{\mathrm{meas}}_k = m_{k-D}$$
//! with $\nu_k, \eta_k$ independent standard Gaussian draws: white `noise` σ, a `bias` b
//! that walks at the `drift` rate σ_d (its standard deviation grows as σ_d √t), the
//! `saturation` limits, Q rounding to a multiple of the `quantum` q (or of
//! q = (hi − lo)/2^`bits` over a `range` [lo, hi], which also saturates), and a `delay` of D
//! samples (before the D-th sample the first measurement is held). All zero in the paper's
//! scenarios.
//!
//! Each sensor draws from its own two streams (noise, drift), seeded from the scenario's
//! `seed` and the output's position, so a run repeats exactly, and giving one sensor noise
//! does not change the draws of another.

use lda_synth::input::number::{Num, Span};
use serde::{Deserialize, Serialize};

/// Imperfections of one sensor, as written in a scenario file (`$.sensors.<output>`).
#[derive(Deserialize, Serialize, Default, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Standard deviation of white Gaussian noise, in the output's unit.
    #[serde(default)]
    pub noise: f64,
    /// Constant offset at t = 0.
    #[serde(default)]
    pub bias: f64,
    /// Random-walk rate of the bias (output unit per √s).
    #[serde(default)]
    pub drift: f64,
    /// Quantization step (0 = none).
    #[serde(default)]
    pub quantum: f64,
    /// Resolution of a converter over `range`, in bits.
    #[serde(default)]
    pub bits: Option<u32>,
    /// Span [lo, hi] of the converter of `bits`.
    #[serde(default)]
    pub range: Option<[f64; 2]>,
    /// Transport delay, in samples.
    #[serde(default)]
    pub delay: usize,
    /// Output limits: `[lo, hi]`, or one number s for [−s, s].
    #[serde(default)]
    pub saturation: Option<Saturation>,
}

/// Limits of a saturating sensor.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq)]
#[serde(untagged, expecting = "a number s (for [-s, s]) or [lo, hi]")]
pub enum Saturation {
    /// [−s, s].
    Symmetric(f64),
    /// [lo, hi].
    Range([f64; 2]),
}

/// The longest delay accepted, in samples (the delay line is held in memory).
pub const MAX_DELAY: usize = 1_000_000;

/// The largest magnitude of any value of a sensor (noise, bias, drift, quantum, limits):
/// past it a value is no physical sensor's, and its square (a variance) would overflow.
pub const MAX_MAGNITUDE: f64 = 1e12;

/// The smallest nonzero σ, σ_d or q: below it a value is a typo or a subnormal, not a
/// sensor (and v/q would overflow).
pub const MIN_POSITIVE: f64 = 1e-12;

type Invalid = (&'static str, String);

/// `v` finite and |v| ≤ [`MAX_MAGNITUDE`].
fn magnitude(field: &'static str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v.abs() <= MAX_MAGNITUDE {
        Ok(())
    } else {
        Err((
            field,
            format!(
                "must be finite with |value| ≤ {}, got {}",
                Num(MAX_MAGNITUDE),
                Num(v)
            ),
        ))
    }
}

impl Sensor {
    /// Check the values: finite and within ±[`MAX_MAGNITUDE`]; σ, σ_d, q zero or in
    /// [[`MIN_POSITIVE`], [`MAX_MAGNITUDE`]]; lo < hi; `bits` with `range` only (1–52), q
    /// and `bits` not both; `saturation` overlapping `range`; (field, message) otherwise.
    pub fn validate(&self) -> Result<(), Invalid> {
        for (f, v) in [
            ("noise", self.noise),
            ("drift", self.drift),
            ("quantum", self.quantum),
        ] {
            magnitude(f, v)?;
            if !(v == 0.0 || (MIN_POSITIVE..=MAX_MAGNITUDE).contains(&v)) {
                let m = format!(
                    "must be 0 or between {} and {}, got {}",
                    Num(MIN_POSITIVE),
                    Num(MAX_MAGNITUDE),
                    Num(v)
                );
                return Err((f, m));
            }
        }
        magnitude("bias", self.bias)?;
        if self.delay > MAX_DELAY {
            return Err((
                "delay",
                format!("{} samples is more than {MAX_DELAY}", self.delay),
            ));
        }
        if let Some(s) = self.saturation {
            let [lo, hi] = s.limits();
            magnitude("saturation", lo)?;
            magnitude("saturation", hi)?;
            if lo >= hi {
                let m = format!("needs limits lo < hi, got {}", Span([lo, hi]));
                return Err(("saturation", m));
            }
        }
        self.validate_converter()?;
        self.validate_overlap()
    }

    fn validate_converter(&self) -> Result<(), Invalid> {
        match (self.bits, self.range) {
            (None, None) => Ok(()),
            (Some(_), None) => Err(("bits", "needs a `range` [lo, hi]".into())),
            (None, Some(_)) => Err((
                "range",
                "is the span of a converter: give `bits` too (or `saturation` for limits)".into(),
            )),
            (Some(b), Some([lo, hi])) => {
                magnitude("range", lo)?;
                magnitude("range", hi)?;
                if !(1..=52).contains(&b) {
                    Err(("bits", format!("must be 1 to 52, got {b}")))
                } else if lo >= hi {
                    Err(("range", format!("needs lo < hi, got {}", Span([lo, hi]))))
                } else if self.quantum > 0.0 {
                    Err(("quantum", "give `quantum` or `bits`, not both".into()))
                } else {
                    Ok(())
                }
            }
        }
    }

    /// The measured value is clamped to `saturation` ∩ `range`: they must overlap.
    fn validate_overlap(&self) -> Result<(), Invalid> {
        let (Some(s), Some(r)) = (self.saturation, self.range) else {
            return Ok(());
        };
        let [lo, hi] = self.limits();
        if lo < hi {
            return Ok(());
        }
        let m = format!(
            "{} does not overlap the converter's `range` {}: the output would have no value \
             (give limits that overlap it, or drop one of them)",
            Span(s.limits()),
            Span(r)
        );
        Err(("saturation", m))
    }

    /// The quantization step: `quantum`, or (hi − lo)/2^bits.
    pub fn step(&self) -> f64 {
        match (self.bits, self.range) {
            (Some(b), Some([lo, hi])) => (hi - lo) / 2f64.powi(b as i32),
            _ => self.quantum,
        }
    }

    /// The output limits: `saturation` intersected with `range`.
    pub fn limits(&self) -> [f64; 2] {
        let [mut lo, mut hi] = self
            .saturation
            .map_or([f64::NEG_INFINITY, f64::INFINITY], Saturation::limits);
        if let (Some(_), Some([a, b])) = (self.bits, self.range) {
            lo = lo.max(a);
            hi = hi.min(b);
        }
        [lo, hi]
    }

    /// Whether the sensor is ideal.
    pub fn is_ideal(&self) -> bool {
        *self == Sensor::default()
    }
}

impl Saturation {
    /// [lo, hi].
    pub fn limits(self) -> [f64; 2] {
        match self {
            Saturation::Symmetric(s) => [-s, s],
            Saturation::Range(r) => r,
        }
    }
}

/// One sensor while it runs.
#[derive(Debug, Clone)]
struct Channel {
    noise: f64,
    drift: f64,
    step: f64,
    limits: [f64; 2],
    bias: f64,
    noise_rng: Rng,
    drift_rng: Rng,
    /// The last `delay + 1` measurements, a ring.
    line: Vec<f64>,
    next: usize,
    started: bool,
}

/// The sensors of all outputs.
#[derive(Debug, Clone)]
pub struct Sensors {
    each: Vec<Channel>,
    drift_scale: f64,
    ideal: bool,
}

impl Sensors {
    /// One sensor per output (ideal where none is given), the sample interval `dt` (s) and
    /// the scenario's seed.
    pub fn new(each: &[Sensor], dt: f64, seed: u64) -> Sensors {
        let ideal = each.iter().all(Sensor::is_ideal);
        let each = each
            .iter()
            .enumerate()
            .map(|(i, s)| Channel {
                noise: s.noise,
                drift: s.drift,
                step: s.step(),
                limits: s.limits(),
                bias: s.bias,
                noise_rng: Rng::stream(seed, 2 * i as u64),
                drift_rng: Rng::stream(seed, 2 * i as u64 + 1),
                line: vec![0.0; s.delay + 1],
                next: 0,
                started: false,
            })
            .collect();
        Sensors {
            each,
            drift_scale: dt.sqrt(),
            ideal,
        }
    }

    /// Whether every sensor is ideal.
    pub fn ideal(&self) -> bool {
        self.ideal
    }

    /// Measure the true outputs `y` in place, one sample.
    pub fn measure(&mut self, y: &mut [f64]) {
        if self.ideal {
            return;
        }
        let scale = self.drift_scale;
        for (v, c) in y.iter_mut().zip(&mut self.each) {
            *v = c.measure(*v, scale);
        }
    }
}

impl Channel {
    fn measure(&mut self, y: f64, drift_scale: f64) -> f64 {
        let noise = if self.noise > 0.0 {
            self.noise * self.noise_rng.gaussian()
        } else {
            0.0
        };
        let [lo, hi] = self.limits;
        // max/min, not clamp: never a panic, whatever the limits (validated to overlap).
        let v = (y + self.bias + noise).max(lo).min(hi);
        let steps = v / self.step;
        let m = if self.step > 0.0 && steps.is_finite() {
            steps.round() * self.step
        } else {
            v
        };
        if self.drift > 0.0 {
            self.bias += self.drift * drift_scale * self.drift_rng.gaussian();
        }
        self.delayed(m)
    }

    /// Push `m` into the delay line; the measurement of `delay` samples ago.
    fn delayed(&mut self, m: f64) -> f64 {
        if self.line.len() == 1 {
            return m;
        }
        if !self.started {
            self.line.fill(m);
            self.started = true;
        }
        self.line[self.next] = m;
        self.next = (self.next + 1) % self.line.len();
        self.line[self.next]
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a fast generator whose streams, seeded from
/// distinct (seed, stream) pairs, are independent enough for sensor noise (and for the
/// draws of a campaign, [`crate::campaign`]).
#[derive(Debug, Clone)]
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn stream(seed: u64, stream: u64) -> Rng {
        let mut r = Rng(seed ^ stream.wrapping_mul(0xd1b5_4a32_d192_ed03));
        r.next_u64();
        r
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform on (0, 1), never 0.
    pub(crate) fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard Gaussian (Box–Muller, one of the pair).
    pub(crate) fn gaussian(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measured(s: Sensor, ys: &[f64]) -> Vec<f64> {
        let mut q = Sensors::new(&[s], 1e-3, 1);
        ys.iter()
            .map(|&y| {
                let mut v = [y];
                q.measure(&mut v);
                v[0]
            })
            .collect()
    }

    #[test]
    fn bias_saturation_quantum_and_delay_by_hand() {
        let s = Sensor {
            bias: 0.5,
            quantum: 0.25,
            saturation: Some(Saturation::Symmetric(2.0)),
            delay: 2,
            ..Sensor::default()
        };
        // 1.1 + 0.5 = 1.6 → 1.5; 3 + 0.5 saturates at 2 → 2; −0.2 + 0.5 = 0.3 → 0.25;
        // two samples late, the first held.
        let m = measured(s, &[1.1, 3.0, -0.2, 0.0, 0.0]);
        assert_eq!(m, [1.5, 1.5, 1.5, 2.0, 0.25]);
    }

    #[test]
    fn bits_over_a_range_quantize_and_saturate() {
        let s = Sensor {
            bits: Some(4),
            range: Some([-1.0, 1.0]),
            ..Sensor::default()
        };
        assert_eq!(s.step(), 0.125);
        assert_eq!(measured(s, &[0.3, 5.0, -5.0]), [0.25, 1.0, -1.0]);
    }

    #[test]
    fn invalid_sensors_name_the_field() {
        let bad = |s: Sensor| s.validate().err().map(|(f, _)| f);
        let base = Sensor::default;
        assert_eq!(bad(base()), None);
        assert_eq!(
            bad(Sensor {
                noise: -1.0,
                ..base()
            }),
            Some("noise")
        );
        assert_eq!(
            bad(Sensor {
                bits: Some(8),
                ..base()
            }),
            Some("bits")
        );
        assert_eq!(
            bad(Sensor {
                range: Some([0.0, 1.0]),
                ..base()
            }),
            Some("range")
        );
        let both = Sensor {
            bits: Some(8),
            range: Some([0.0, 1.0]),
            quantum: 0.1,
            ..base()
        };
        assert_eq!(bad(both), Some("quantum"));
        let huge = Sensor {
            bits: Some(8),
            range: Some([-1e308, 1e308]),
            ..base()
        };
        assert_eq!(bad(huge), Some("range"));
        let flat = Some(Saturation::Range([1.0, 1.0]));
        assert_eq!(
            bad(Sensor {
                saturation: flat,
                ..base()
            }),
            Some("saturation")
        );
    }

    #[test]
    fn a_saturation_outside_the_range_is_refused_and_never_reaches_clamp() {
        let s = Sensor {
            bits: Some(8),
            range: Some([-1.0, 1.0]),
            saturation: Some(Saturation::Range([5.0, 6.0])),
            ..Sensor::default()
        };
        let (field, message) = s.validate().expect_err("no overlap");
        assert_eq!(field, "saturation");
        assert!(
            message.contains("[5, 6]") && message.contains("[-1, 1]"),
            "{message}"
        );
        // Unvalidated, the sensor still measures (limits crossed: max then min), no panic.
        assert_eq!(measured(s, &[0.0]), [1.0]);
        let inside = Sensor {
            bits: Some(8),
            range: Some([-1.0, 1.0]),
            saturation: Some(Saturation::Symmetric(0.5)),
            ..Sensor::default()
        };
        assert_eq!(inside.validate(), Ok(()));
        assert_eq!(inside.limits(), [-0.5, 0.5]);
    }

    #[test]
    fn magnitudes_past_physical_ones_are_refused_in_exponent_form() {
        let bad = |s: Sensor| s.validate().err();
        let (f, m) = bad(Sensor {
            noise: 1e308,
            ..Sensor::default()
        })
        .expect("huge noise");
        assert_eq!(f, "noise");
        assert!(m.contains("1e308") && !m.contains("000000000"), "{m}");
        let (f, m) = bad(Sensor {
            quantum: 1e-320,
            ..Sensor::default()
        })
        .expect("subnormal quantum");
        assert_eq!(f, "quantum");
        assert!(m.contains("1e-320"), "{m}");
        for s in [
            Sensor {
                bias: -2e12,
                ..Sensor::default()
            },
            Sensor {
                saturation: Some(Saturation::Symmetric(f64::INFINITY)),
                ..Sensor::default()
            },
        ] {
            assert!(bad(s).is_some());
        }
        // At the bounds: accepted.
        let edge = Sensor {
            noise: MAX_MAGNITUDE,
            drift: MIN_POSITIVE,
            bias: -MAX_MAGNITUDE,
            ..Sensor::default()
        };
        assert_eq!(edge.validate(), Ok(()));
    }

    #[test]
    fn noise_is_white_with_the_given_deviation() {
        let s = Sensor {
            noise: 2.0,
            ..Sensor::default()
        };
        let xs = measured(s, &[0.0; 20000]);
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let lag1 = xs
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / n
            / var;
        // 20000 samples: standard errors 2/√20000 ≈ 0.014 (mean), ≈ 0.01 (σ), 0.007 (lag-1).
        assert!(mean.abs() < 0.06, "{mean}");
        assert!((var.sqrt() - 2.0).abs() < 0.05, "{}", var.sqrt());
        assert!(lag1.abs() < 0.03, "{lag1}");
    }

    #[test]
    fn the_bias_walks_at_the_drift_rate() {
        // Increments of the bias have variance σ_d² Δt: 0.1² · 1e-3 = 1e-5.
        let s = Sensor {
            drift: 0.1,
            ..Sensor::default()
        };
        let xs = measured(s, &[0.0; 20001]);
        let inc: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
        let var = inc.iter().map(|d| d * d).sum::<f64>() / inc.len() as f64;
        // Relative standard error of a variance from 20000 draws: √(2/20000) = 1 %.
        assert!((var / 1e-5 - 1.0).abs() < 0.05, "{var}");
        assert_eq!(xs[0], 0.0, "the walk starts at the bias");
    }

    #[test]
    fn streams_are_independent_per_sensor() {
        let noisy = Sensor {
            noise: 1.0,
            ..Sensor::default()
        };
        let run = |first: Sensor| {
            let mut q = Sensors::new(&[first, noisy.clone()], 1e-3, 9);
            let mut y = [0.0, 0.0];
            q.measure(&mut y);
            y[1]
        };
        assert_eq!(run(Sensor::default()), run(noisy.clone()));
    }
}
