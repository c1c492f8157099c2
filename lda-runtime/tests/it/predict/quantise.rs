//! Quantisation of a slowly moving signal through a linear response: the sawtooth's
//! harmonics weighed by |H|² (`predict::quantise`) against a direct simulation of a
//! quantiser feeding a first-order discrete filter.

use lda_runtime::predict::quantise::{grid, variance};

/// e_{k+1} = a e_k + (1 − a) w_k: |H(e^{jω})|² = (1 − a)²/(1 − 2a cos ω + a²), white
/// variance (1 − a)²/(1 − a²) per unit σ².
const A: f64 = 0.99;

fn h2(w: f64) -> f64 {
    (1.0 - A).powi(2) / (1.0 - 2.0 * A * w.cos() + A * A)
}

/// A small deterministic normal generator (xorshift64*, Box–Muller).
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The filter's output variance for a ramp of `v` steps per sample quantised by q = 1,
/// with white noise `sigma` before the quantiser.
fn simulated(v: f64, sigma: f64) -> f64 {
    let mut rng = Normal(0x9e37_79b9_7f4a_7c15);
    let (mut e, mut sum, mut n) = (0.0, 0.0, 0usize);
    for k in 0..2_000_000usize {
        let x = 0.3 + v * k as f64;
        let w = (x + sigma * rng.next()).round() - x;
        if k > 5_000 {
            sum += e * e;
            n += 1;
        }
        e = A * e + (1.0 - A) * w;
    }
    sum / n as f64
}

fn predicted(v: f64, sigma: f64) -> f64 {
    let g = grid();
    let table: Vec<f64> = g.iter().map(|&w| h2(w)).collect();
    let white = (1.0 - A).powi(2) / (1.0 - A * A);
    // q = 1 per sample: the rate is v steps per second with dt = 1.
    variance(white, Some((&g, &table)), sigma, 1.0, v, 1.0)
}

/// Slow (0.013 steps per sample: the sawtooth's fundamental inside the filter's band), fast
/// (0.6/φ ≈ 0.371, irrational so that no two harmonics alias onto one line: its harmonics far
/// above the band) and dithered (σ = q: white): the predicted variance is the simulated one
/// within 8 %, where white noise of q²/12 would be off by 2× and 30×.
#[test]
fn a_quantised_ramp_through_a_filter_has_the_variance_of_its_harmonics() {
    let white = (1.0 - A).powi(2) / (1.0 - A * A) / 12.0;
    let fast = 0.6 * (5f64.sqrt() - 1.0) / 2.0;
    for (v, sigma, white_off) in [(0.013, 0.0, true), (fast, 0.0, true), (0.013, 1.0, false)] {
        let (s, p) = (simulated(v, sigma), predicted(v, sigma));
        println!("v {v}, σ {sigma}: simulated {s:.4e}, predicted {p:.4e}, white {white:.4e}");
        assert!(
            (p / s - 1.0).abs() < 0.08,
            "v {v}, σ {sigma}: simulated {s}, predicted {p}"
        );
        let w = white * (1.0 + 12.0 * sigma * sigma);
        assert_eq!(
            (w / s - 1.0).abs() > 0.3,
            white_off,
            "white {w} against {s}"
        );
    }
}
