//! Quantisation as the coloured error it is while a signal moves less than a few steps per
//! sample (an encoder on a slow axis), not as white noise of σ = q/√12.
//!
//! A signal moving at ẏ through steps of q has the quantisation error
//! $\epsilon(t) = q\,s(\dot y t/q)$, $s(x) = \tfrac12 - \operatorname{frac}(x) = \sum_k \sin(2\pi k x)/(\pi k)$:
//! a sawtooth of fundamental $f_0 = |\dot y|/q$ whose harmonic k carries the power
//! $q^2/(2\pi^2 k^2)$ (together q²/12). Sampled every Δt, harmonic k lies at
//! $\omega_k = 2\pi k f_0 \Delta t$ rad per sample (folded into [0, π]), where the estimate's
//! response weighs it by $|H(e^{j\omega_k})|^2$ ([`lda_synth::diagnose::robustness::Local::gain_squared`]).
//! White noise of σ added before the quantiser dithers it: the mean of harmonic k is
//! multiplied by the characteristic function $e^{-2\pi^2 k^2\sigma^2/q^2}$ (its power by the
//! square) and the rest of q²/12 becomes white (Widrow). So, per unit of the white-noise
//! response $r^2$ (variance per σ²):
//! $$\operatorname{var} = r^2\Big(\sigma^2 + \tfrac{q^2}{12} - \sum_{k\le K} P_k\Big) + \sum_{k\le K} P_k\,|H(e^{j\omega_k})|^2,
//! \qquad P_k = \frac{q^2}{2\pi^2k^2}\,e^{-4\pi^2k^2\sigma^2/q^2},$$
//! K = [`HARMONICS`]; the harmonics beyond K (under 1 % of q²/12) are counted as white.

/// Harmonics counted one by one.
pub const HARMONICS: usize = 64;

/// The ω grid (rad per sample) on which |H|² is tabulated: log-spaced over [10⁻⁵, π].
pub fn grid() -> Vec<f64> {
    const N: usize = 160;
    let (lo, hi) = (1e-5f64.ln(), std::f64::consts::PI.ln());
    (0..N)
        .map(|i| (lo + (hi - lo) * i as f64 / (N - 1) as f64).exp())
        .collect()
}

/// |H|² at ω from the table on `grid` (linear in ln ω; flat below the grid).
fn at(grid: &[f64], table: &[f64], w: f64) -> f64 {
    let w = fold(w);
    let k = grid.partition_point(|&g| g < w);
    match k {
        0 => table[0],
        k if k >= grid.len() => table[grid.len() - 1],
        k => {
            let (a, b) = (grid[k - 1].ln(), grid[k].ln());
            let f = (w.ln() - a) / (b - a);
            table[k - 1] + f * (table[k] - table[k - 1])
        }
    }
}

/// ω folded into [0, π] (a real system's |H| is even and 2π-periodic).
fn fold(w: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let w = w.rem_euclid(tau);
    if w > std::f64::consts::PI {
        tau - w
    } else {
        w
    }
}

/// The estimate's error variance for a sensor of white noise `sigma` and step `q` on a
/// signal moving at `rate`, sampled every `dt`: `white` is the response's variance per unit
/// σ² of white noise, `table` its |H|² on [`grid`] (`None`: quantisation counted as white).
pub fn variance(
    white: f64,
    table: Option<(&[f64], &[f64])>,
    sigma: f64,
    q: f64,
    rate: f64,
    dt: f64,
) -> f64 {
    let white_all = white * (sigma * sigma + q * q / 12.0);
    let Some((grid, table)) = table.filter(|_| q > 0.0) else {
        return white_all;
    };
    let f0 = rate.abs() / q;
    let (mut coloured, mut taken) = (0.0, 0.0);
    for k in 1..=HARMONICS {
        let kf = k as f64;
        let pi2 = std::f64::consts::PI * std::f64::consts::PI;
        let p =
            q * q / (2.0 * pi2 * kf * kf) * (-4.0 * pi2 * kf * kf * sigma * sigma / (q * q)).exp();
        if p < 1e-300 {
            break;
        }
        taken += p;
        coloured += p * at(grid, table, std::f64::consts::TAU * kf * f0 * dt);
    }
    (white_all - white * taken).max(0.0) + coloured
}
