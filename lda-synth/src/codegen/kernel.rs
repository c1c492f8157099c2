// The observer kernel: everything of the sampled observer that does not depend on the model.
//
// This one file is compiled twice: into `lda_synth::kernel` (Real = f64, used by the
// expression evaluator and by lda-runtime's generic observer) and, as tokens, into every
// module that `lda-macros` emits (Real = f64 or f32, core only). The generic runtime and the
// generated code therefore share this arithmetic operation for operation, which is what
// makes them agree bit for bit in f64. It needs in scope: `type Real` and `fn m_pow(Real,
// Real) -> Real`. No std, no alloc, no panics on any input.

/// `a^b`: for an integral exponent with |b| ≤ 64 the exact product by repeated squaring
/// (as a compiler would for `x*x`), otherwise `pow`.
#[inline]
pub fn powr(a: Real, b: Real) -> Real {
    if b == (b as i32) as Real && b.abs() <= 64.0 {
        let n = b.abs() as u32;
        if b < 0.0 {
            1.0 / powi(a, n)
        } else {
            powi(a, n)
        }
    } else {
        m_pow(a, b)
    }
}

/// `x^n` by repeated squaring, in a fixed order of operations.
#[inline]
pub fn powi(x: Real, n: u32) -> Real {
    let (mut acc, mut base, mut n) = (1.0, x, n);
    loop {
        if n & 1 == 1 {
            acc *= base;
        }
        n >>= 1;
        if n == 0 {
            return acc;
        }
        base *= base;
    }
}

/// `sign(x)`: ±1 for nonzero `x`; zeros and NaN are returned unchanged.
#[inline]
pub fn sign(x: Real) -> Real {
    if x == 0.0 || x.is_nan() {
        x
    } else {
        x.signum()
    }
}

/// Clamps `x` to `[-|limit|, |limit|]`, propagating NaN.
#[inline]
pub fn sat(x: Real, limit: Real) -> Real {
    let limit = limit.abs();
    if x.is_nan() || limit.is_nan() {
        Real::NAN
    } else if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else {
        x
    }
}

/// Minimum of two, NaN if either is NaN.
#[inline]
pub fn min2(a: Real, b: Real) -> Real {
    if a.is_nan() || b.is_nan() {
        Real::NAN
    } else {
        a.min(b)
    }
}

/// Maximum of two, NaN if either is NaN.
#[inline]
pub fn max2(a: Real, b: Real) -> Real {
    if a.is_nan() || b.is_nan() {
        Real::NAN
    } else {
        a.max(b)
    }
}

/// Samples the observer waits for beyond the interval it integrates.
pub const LATENCY: usize = 3;

/// Samples kept: three before the interval, its two ends, and `LATENCY` after.
pub const WINDOW: usize = 5 + LATENCY;

/// What the observer does once a new sample makes `n` samples in its window: while fewer
/// than `LATENCY + 2` are known it reports its initial state at sample 0 (`None`); then it
/// integrates window interval `i = n − LATENCY − 2` and reports the state at sample `i + 1`.
/// A full window (`n == WINDOW`) drops its oldest sample afterwards.
#[inline]
pub fn interval(n: usize) -> Option<usize> {
    (n >= LATENCY + 2).then(|| n - LATENCY - 2)
}

/// How one channel is interpolated on one interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    /// The cubic (or lower, while few samples are known) through `len` samples from `start`.
    Poly {
        /// First sample.
        start: usize,
        /// Number of samples.
        len: usize,
    },
    /// A kink inside the interval at `tau`: the cubic through the four samples from `left`
    /// before it, the one through the four from `right` after it.
    Split {
        /// First sample of the left cubic.
        left: usize,
        /// First sample of the right cubic.
        right: usize,
        /// Where the two cubics meet.
        tau: Real,
    },
}

/// Lagrange polynomial through the points (`ts`, `vs`) at `tau`.
#[inline]
pub fn lagrange(ts: &[Real], vs: &[Real], tau: Real) -> Real {
    let mut acc = -0.0;
    for a in 0..ts.len() {
        let mut w = 1.0;
        for b in 0..ts.len() {
            if b != a {
                w *= (tau - ts[b]) / (ts[a] - ts[b]);
            }
        }
        acc += w * vs[a];
    }
    acc
}

/// The interpolation of one channel (values `vs` at times `ts`, the window) on interval
/// `[ts[i], ts[i+1]]`: essentially non-oscillatory (ENO) with subcell resolution. Among the
/// 4-sample stencils that contain the interval the one with the smallest third difference is
/// used, so that a kink at a sample lies at a stencil's edge. Where every such stencil is much
/// rougher than those just left and right of the interval, the kink is inside it: it is
/// located where the left and right cubics meet, and each side uses its own.
pub fn piece(ts: &[Real], vs: &[Real], i: usize) -> Piece {
    let n = ts.len().min(vs.len());
    if n < 4 {
        return Piece::Poly { start: 0, len: n };
    }
    let third = |s: usize| (vs[s + 3] - 3.0 * vs[s + 2] + 3.0 * vs[s + 1] - vs[s]).abs();
    let mut best: Option<usize> = None;
    for s in i.saturating_sub(2)..=i {
        if s + 3 < n && best.is_none_or(|b| third(s).total_cmp(&third(b)).is_lt()) {
            best = Some(s);
        }
    }
    let best = best.unwrap_or(n - 4);
    split(ts, vs, i, third(best)).unwrap_or(Piece::Poly {
        start: best,
        len: 4,
    })
}

/// A kink inside interval `i`, if the stencils around it say so and it can be located.
fn split(ts: &[Real], vs: &[Real], i: usize, inner: Real) -> Option<Piece> {
    let n = ts.len().min(vs.len());
    if i < 3 || i + 4 >= n {
        return None;
    }
    let third = |s: usize| (vs[s + 3] - 3.0 * vs[s + 2] + 3.0 * vs[s + 1] - vs[s]).abs();
    let (left, right) = (i - 3, i + 1);
    let outer = third(left).max(third(right));
    let mut scale: Real = 0.0;
    for v in &vs[left..right + 4] {
        scale = scale.max(v.abs());
    }
    if !(inner > 8.0 * outer && inner > 1e-12 * scale) {
        return None;
    }
    let gap = |tau: Real| {
        lagrange(&ts[left..left + 4], &vs[left..left + 4], tau)
            - lagrange(&ts[right..right + 4], &vs[right..right + 4], tau)
    };
    let (mut a, mut b) = (ts[i], ts[i + 1]);
    let (ga, gb) = (gap(a), gap(b));
    if ga * gb >= 0.0 || ga.is_nan() || gb.is_nan() {
        return None;
    }
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if gap(m) * ga > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    Some(Piece::Split {
        left,
        right,
        tau: 0.5 * (a + b),
    })
}

/// The Lagrange denominators of every 4-sample stencil of a window, for one interval:
/// $w_a(\tau) = \prod_{b \ne a}(\tau - t_b) \cdot \big(\prod_{b \ne a}(t_a - t_b)\big)^{-1}$, so
/// that a value at a new τ costs products, not divisions, and is shared by all channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    ts: [Real; WINDOW],
    n: usize,
    i: usize,
    inv: [[Real; 4]; WINDOW],
}

/// τ − t_j for every sample j of the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nodes {
    d: [Real; WINDOW],
}

impl Basis {
    /// The stencils of the window times `ts` (at most [`WINDOW`] of them) for interval `i`.
    pub fn new(ts: &[Real], i: usize) -> Basis {
        let n = ts.len().min(WINDOW);
        let mut b = Basis {
            ts: [0.0; WINDOW],
            n,
            i,
            inv: [[0.0; 4]; WINDOW],
        };
        b.ts[..n].copy_from_slice(&ts[..n]);
        for s in 0..n.saturating_sub(3) {
            for a in 0..4 {
                let mut den = 1.0;
                for c in 0..4 {
                    if c != a {
                        den *= ts[s + a] - ts[s + c];
                    }
                }
                b.inv[s][a] = 1.0 / den;
            }
        }
        b
    }

    /// The differences τ − t_j.
    #[inline]
    pub fn nodes(&self, tau: Real) -> Nodes {
        let mut d = [0.0; WINDOW];
        for (dj, tj) in d.iter_mut().zip(&self.ts[..self.n]) {
            *dj = tau - tj;
        }
        Nodes { d }
    }

    /// One channel (its window values `vs`) at the nodes' τ by its piece; at the interval's
    /// ends the samples themselves, whatever the piece (not their round-off).
    #[inline]
    pub fn value(&self, p: Piece, x: &Nodes, tau: Real, vs: &[Real]) -> Real {
        let i = self.i;
        if i + 1 < self.n {
            if x.d[i] == 0.0 {
                return vs[i];
            }
            if x.d[i + 1] == 0.0 {
                return vs[i + 1];
            }
        }
        let start = match p {
            Piece::Poly { start, len: 4 } => start,
            Piece::Poly { start, len } => {
                return lagrange(&self.ts[start..start + len], &vs[start..start + len], tau)
            }
            Piece::Split {
                left,
                right,
                tau: k,
            } => {
                if tau < k {
                    left
                } else {
                    right
                }
            }
        };
        let d = &x.d[start..start + 4];
        let inv = &self.inv[start];
        let (d01, d23) = (d[0] * d[1], d[2] * d[3]);
        (d[1] * d23 * inv[0]) * vs[start]
            + (d[0] * d23 * inv[1]) * vs[start + 1]
            + (d01 * d[3] * inv[2]) * vs[start + 2]
            + (d01 * d[2] * inv[3]) * vs[start + 3]
    }
}

/// Classical RK4 of `s` over `[t0, t1]` in `substeps` steps; `work` holds five vectors of
/// `s.len()` and `f(t, state, rate)` writes the rate.
#[inline]
pub fn rk4<F: FnMut(Real, &[Real], &mut [Real])>(
    s: &mut [Real],
    work: &mut [Real],
    t0: Real,
    t1: Real,
    substeps: usize,
    mut f: F,
) {
    rk4_shared(
        s,
        work,
        (t0, t1, substeps),
        None,
        |t| t,
        |t: &Real, st: &[Real], out: &mut [Real]| f(*t, st, out),
    );
}

/// [`rk4`] with the inputs of the right-hand side computed once per distinct time:
/// `inputs(t)` at t, t + h/2 (shared by stages 2 and 3) and t + h, then `rate(inputs,
/// state, out)` at each stage; `first`, where given, is `inputs(t0)` known already. Same
/// operations as [`rk4`] with `f = rate(inputs(t), …)`. Returns the inputs of the last
/// stage with its time.
#[inline]
pub fn rk4_shared<I, FI: FnMut(Real) -> I, FR: FnMut(&I, &[Real], &mut [Real])>(
    s: &mut [Real],
    work: &mut [Real],
    (t0, t1, substeps): (Real, Real, usize),
    mut first: Option<I>,
    mut inputs: FI,
    mut rate: FR,
) -> Option<(I, Real)> {
    let len = s.len();
    let (k1, rest) = work.split_at_mut(len);
    let (k2, rest) = rest.split_at_mut(len);
    let (k3, rest) = rest.split_at_mut(len);
    let (k4, tmp) = rest.split_at_mut(len);
    let tmp = &mut tmp[..len];
    let h = (t1 - t0) / substeps as Real;
    let mut last = None;
    for step in 0..substeps {
        let t = t0 + step as Real * h;
        let a = match first.take() {
            Some(a) => a,
            None => inputs(t),
        };
        rate(&a, s, k1);
        axpy(s, k1, h / 2.0, tmp);
        let b = inputs(t + h / 2.0);
        rate(&b, tmp, k2);
        axpy(s, k2, h / 2.0, tmp);
        rate(&b, tmp, k3);
        axpy(s, k3, h, tmp);
        let c = inputs(t + h);
        rate(&c, tmp, k4);
        for j in 0..len {
            s[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        last = Some((c, t + h));
    }
    last
}

#[inline]
fn axpy(x: &[Real], d: &[Real], h: Real, out: &mut [Real]) {
    for ((o, a), b) in out.iter_mut().zip(x).zip(d) {
        *o = a + h * b;
    }
}

/// The additive fault estimate: $\hat d = z/(f_v T_0)$ (integral scheme) or $T r/f_v$
/// (proportional); NaN where the gain is not finite.
#[inline]
pub fn additive(integral: bool, t0: Real, fv: Real, r: Real, z: Real) -> Real {
    let (gain, w) = if integral {
        (1.0 / (fv * t0), z)
    } else {
        (t0 / fv, r)
    };
    if gain.is_finite() {
        gain * w
    } else {
        Real::NAN
    }
}

/// The excitation, zeroed while the lag-matched regressor ψ_f is far from ψ itself.
#[inline]
pub fn gate(excitation: Real, psi: Real, psi_f: Real) -> Real {
    if psi_f.abs() >= 0.5 * psi.abs() {
        excitation
    } else {
        0.0
    }
}

/// The guarded division size = d̂ / ψ: held at its last value (and flagged unexcited) while
/// |excitation| < `min_excitation`, for `hold_s` after, and where the quotient is not finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimator {
    /// Excitation below which the division is not trusted.
    pub min_excitation: Real,
    /// Time (s) the estimate stays held after the excitation returns.
    pub hold_s: Real,
    held: Real,
    hold_until: Real,
}

impl Estimator {
    /// A fresh estimator (held value 0).
    pub const fn new(min_excitation: Real, hold_s: Real) -> Estimator {
        Estimator {
            min_excitation,
            hold_s,
            held: 0.0,
            hold_until: Real::NEG_INFINITY,
        }
    }

    /// The size at time `t`, and whether it was computed (true) or held (false).
    #[inline]
    pub fn update(
        &mut self,
        t: Real,
        d_hat: Real,
        regressor: Real,
        excitation: Real,
    ) -> (Real, bool) {
        let low = excitation.is_nan() || excitation.abs() < self.min_excitation;
        if low {
            self.hold_until = t + self.hold_s;
        }
        let size = d_hat / regressor;
        if low || t < self.hold_until || !size.is_finite() {
            return (self.held, false);
        }
        self.held = size;
        (size, true)
    }
}
