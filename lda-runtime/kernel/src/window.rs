//! The sample window: the last [`WINDOW`] samples of every channel, their clock, and the
//! interpolation of the measured channels between samples.
//!
//! An observer integrates interval $[t_i, t_{i+1}]$ once [`LATENCY`] samples past its end are
//! known, so its estimate comes three samples late. Between samples the input u is held
//! (zero-order hold, as the digital controller holds it) and every measured channel v — an
//! output y or a signal ρ — is the cubic through four samples
//! $$v(\tau) = \sum_{a=0}^{3} v_{s+a} \prod_{b \ne a} \frac{\tau - t_{s+b}}{t_{s+a} - t_{s+b}},$$
//! the stencil $s$ chosen per channel among those containing the interval as the one with the
//! smallest third difference (ENO), so that a kink of a measured speed sits at a stencil's
//! edge; where every such stencil is rough, the kink is inside the interval and is located
//! (subcell resolution, [`Piece`]). The integration error is then $O(\Delta t^4)$, not the
//! $O(\Delta t^2)$ of first-order hold.
//!
//! Sample times are $t = t_b + j\ \Delta t$ ([`Window::push`]): the base moves when Δt changes,
//! and is never accumulated, so the clock does not drift by round-off (which matters in f32).
//! The interpolation and the integration run on the window's own clock ([`Window::local`]):
//! the times since its oldest sample, a few Δt, which keep the intervals to the last bits of
//! Δt. Absolute times would not: in f32 at t = 30 s a time is a multiple of 1.9·10⁻⁶ s, so an
//! interval of 5·10⁻⁵ s taken as the difference of two would be off by up to 4 %.

use crate::{Buffer, Real};

/// Samples the observer waits for beyond the interval it integrates.
pub const LATENCY: usize = 3;

/// Samples kept: three before the interval, its two ends, and [`LATENCY`] after.
pub const WINDOW: usize = 5 + LATENCY;

/// What an observer does once a new sample makes `n` samples in its window: while fewer
/// than `LATENCY + 2` are known it reports its initial state at sample 0 (`None`); then it
/// integrates window interval `i = n − LATENCY − 2` and reports the state at sample `i + 1`.
#[inline]
pub fn interval(n: usize) -> Option<usize> {
    (n >= LATENCY + 2).then(|| n - LATENCY - 2)
}

/// A sample interval Δt as the sum `hi + lo` of two numbers of the type, so that the
/// integration steps by Δt itself, not by its rounding: f32 holds 5·10⁻⁵ s only to
/// 2.6·10⁻⁸ relative, and an observer that integrates an unbounded angle against a measured
/// one (the servo's O1: the motor angle against i_g times the gear angle) turns a gain
/// error of its clock into an error growing with the angle — 4 % of d1 on section 5's run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Period<R> {
    /// Δt rounded to the type.
    pub hi: R,
    /// The rest, Δt − hi (0 where Δt is exact in the type).
    pub lo: R,
}

impl<R: Real> Period<R> {
    /// Δt as given (no rest).
    #[inline]
    pub fn new(dt: R) -> Self {
        Period {
            hi: dt,
            lo: R::ZERO,
        }
    }

    /// Δt from its `f64` value: the nearest `hi` and what remains.
    #[inline]
    pub fn from_f64(dt: f64) -> Self {
        let hi = R::from_f64(dt);
        Period {
            hi,
            lo: R::from_f64(dt - hi.to_f64()),
        }
    }
}

/// How one channel is interpolated on one interval (made by [`piece`] or [`Window::pieces`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Piece<R>(Kind<R>);

#[derive(Debug, Clone, Copy, PartialEq, Default)]
enum Kind<R> {
    /// The polynomial through `len` samples from `start` (a cubic once four are known).
    Poly { start: usize, len: usize },
    /// A kink inside the interval at `tau`: the cubic through the four samples from `left`
    /// before it, the one through the four from `right` after it.
    Split { left: usize, right: usize, tau: R },
    /// Not interpolated (a channel no observer reads between samples).
    #[default]
    Unused,
}

/// Lagrange polynomial through the points (`ts`, `vs`) at `tau`.
#[inline]
pub fn lagrange<R: Real>(ts: &[R], vs: &[R], tau: R) -> R {
    let mut acc = R::from_f64(-0.0);
    for a in 0..ts.len().min(vs.len()) {
        let mut w = R::ONE;
        for b in 0..ts.len() {
            if b != a {
                w *= (tau - ts[b]) / (ts[a] - ts[b]);
            }
        }
        acc += w * vs[a];
    }
    acc
}

/// |third difference| of the four samples from `s`.
#[inline]
fn third<R: Real>(vs: &[R], s: usize) -> R {
    let three = R::from_f64(3.0);
    (vs[s + 3] - three * vs[s + 2] + three * vs[s + 1] - vs[s]).abs()
}

/// The interpolation of one channel (values `vs` at times `ts`, the window) on interval
/// `[ts[i], ts[i+1]]`: among the 4-sample stencils containing it the one with the smallest
/// third difference; where every such stencil is much rougher than those just left and right
/// of the interval, the kink inside it is located where the left and right cubics meet.
pub fn piece<R: Real>(ts: &[R], vs: &[R], i: usize) -> Piece<R> {
    let n = ts.len().min(vs.len()).min(WINDOW);
    if n < 4 {
        return Piece(Kind::Poly { start: 0, len: n });
    }
    // The third difference of every stencil, once: the choice and the kink test share them.
    let mut d3 = [R::ZERO; WINDOW];
    for (s, d) in d3.iter_mut().enumerate().take(n - 3) {
        *d = third(vs, s);
    }
    // The first smallest among the stencils that contain the interval (and fit the window).
    let (lo, hi) = (i.saturating_sub(2), i.min(n - 4));
    let mut best = if lo <= hi { lo } else { n - 4 };
    for s in lo + 1..=hi {
        if d3[s].total_cmp(&d3[best]).is_lt() {
            best = s;
        }
    }
    split(ts, vs, i, &d3, d3[best]).unwrap_or(Piece(Kind::Poly {
        start: best,
        len: 4,
    }))
}

/// `a > b`, false where either is NaN.
#[inline(always)]
fn exceeds<R: Real>(a: R, b: R) -> bool {
    a.partial_cmp(&b) == Some(core::cmp::Ordering::Greater)
}

/// A kink inside interval `i`, if the stencils around it (third differences `d3`) say so and
/// it can be located.
fn split<R: Real>(ts: &[R], vs: &[R], i: usize, d3: &[R; WINDOW], inner: R) -> Option<Piece<R>> {
    let n = ts.len().min(vs.len()).min(WINDOW);
    if i < 3 || i + 4 >= n {
        return None;
    }
    let (left, right) = (i - 3, i + 1);
    // (NaN compares as no kink.)
    if !exceeds(inner, R::from_f64(8.0) * d3[left].max(d3[right])) {
        return None;
    }
    let mut scale = R::ZERO;
    for v in &vs[left..right + 4] {
        scale = scale.max(v.abs());
    }
    if !exceeds(inner, R::from_f64(1e-12) * scale) {
        return None;
    }
    let gap = |tau: R| {
        lagrange(&ts[left..left + 4], &vs[left..left + 4], tau)
            - lagrange(&ts[right..right + 4], &vs[right..right + 4], tau)
    };
    let (mut a, mut b) = (ts[i], ts[i + 1]);
    let (ga, gb) = (gap(a), gap(b));
    if ga * gb >= R::ZERO || ga.is_nan() || gb.is_nan() {
        return None;
    }
    let half = R::from_f64(0.5);
    for _ in 0..60 {
        let m = half * (a + b);
        if gap(m) * ga > R::ZERO {
            a = m;
        } else {
            b = m;
        }
    }
    Some(Piece(Kind::Split {
        left,
        right,
        tau: half * (a + b),
    }))
}

/// The Lagrange weights of every 4-sample stencil of a window, for one interval:
/// $w_a(\tau) = \prod_{b \ne a}(\tau - t_b) \cdot \big(\prod_{b \ne a}(t_a - t_b)\big)^{-1}$, so
/// that a value at a new τ costs products, not divisions, and is shared by all channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis<R> {
    ts: [R; WINDOW],
    n: usize,
    i: usize,
    inv: [[R; 4]; WINDOW],
}

/// τ − t_j for every sample j of the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nodes<R> {
    d: [R; WINDOW],
}

impl<R: Real> Basis<R> {
    /// The stencils of the window times `ts` (at most [`WINDOW`] of them) for interval `i`.
    pub fn new(ts: &[R], i: usize) -> Basis<R> {
        let mut b = Basis {
            ts: [R::ZERO; WINDOW],
            n: 0,
            i,
            inv: [[R::ZERO; 4]; WINDOW],
        };
        b.fill(ts, i);
        b
    }

    /// Make this the basis of `ts` for interval `i`, in place.
    #[inline]
    pub fn fill(&mut self, ts: &[R], i: usize) {
        let n = ts.len().min(WINDOW);
        (self.n, self.i) = (n, i);
        for (bt, t) in self.ts.iter_mut().zip(ts) {
            *bt = *t;
        }
        for s in 0..n.saturating_sub(3) {
            for a in 0..4 {
                let mut den = R::ONE;
                for c in 0..4 {
                    if c != a {
                        den *= ts[s + a] - ts[s + c];
                    }
                }
                self.inv[s][a] = R::ONE / den;
            }
        }
    }

    /// The differences τ − t_j.
    #[inline(always)]
    pub fn nodes(&self, tau: R) -> Nodes<R> {
        let mut d = [R::ZERO; WINDOW];
        for (dj, tj) in d.iter_mut().zip(&self.ts[..self.n]) {
            *dj = tau - *tj;
        }
        Nodes { d }
    }

    /// One channel (its window values `vs`) at the nodes' τ by its piece; at the interval's
    /// ends the samples themselves, whatever the piece (not their round-off).
    #[inline(always)]
    pub fn value(&self, p: Piece<R>, x: &Nodes<R>, tau: R, vs: &[R]) -> R {
        let (i, n) = (self.i, self.n.min(vs.len()));
        if i + 1 < n {
            if x.d[i] == R::ZERO {
                return vs[i];
            }
            if x.d[i + 1] == R::ZERO {
                return vs[i + 1];
            }
        }
        let start = match p.0 {
            Kind::Poly { start, len: 4 } if start + 4 <= n => start,
            Kind::Poly { start, len } if start + len <= n => {
                return lagrange(&self.ts[start..start + len], &vs[start..start + len], tau)
            }
            Kind::Split {
                left,
                right,
                tau: k,
            } if right + 4 <= n => {
                if tau < k {
                    left
                } else {
                    right
                }
            }
            _ => return R::NAN,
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

/// The last [`WINDOW`] samples, channel by channel, with their times.
///
/// `C` holds one `[R; WINDOW]` per channel: the outputs y, then the signals ρ, then the
/// inputs u (an array of exactly that many in generated code, a `Vec` in the runtime).
#[derive(Debug, Clone, Copy)]
pub struct Window<R, C> {
    n: usize,
    ny: usize,
    nr: usize,
    nu: usize,
    t: [R; WINDOW],
    /// The times since the oldest sample held (`local[0] = 0`).
    local: [R; WINDOW],
    /// The interval that ends at each sample (as given to [`Window::push_period`]).
    span: [Period<R>; WINDOW],
    ch: C,
    base: R,
    dt: Period<R>,
    count: u64,
}

/// The interpolation of every measured channel (y, then ρ) on one interval; `P` holds one
/// [`Piece`] per channel.
#[derive(Debug, Clone, Copy)]
pub struct Pieces<R, P> {
    p: P,
    basis: Basis<R>,
}

impl<R: Real, P: Buffer<Piece<R>>> Pieces<R, P> {
    /// The differences τ − t_j, shared by every channel at one τ.
    #[inline]
    pub fn nodes(&self, tau: R) -> Nodes<R> {
        self.basis.nodes(tau)
    }
}

impl<R: Real, C: Buffer<[R; WINDOW]>> Window<R, C> {
    /// A window holding the first sample at time `t0`; the channel counts are those of the
    /// slices (as many as `C` can hold).
    pub fn new(t0: R, y: &[R], u: &[R], signals: &[R]) -> Self {
        let ch = C::filled([R::ZERO; WINDOW], y.len() + signals.len() + u.len());
        let cap = ch.as_ref().len();
        let ny = y.len().min(cap);
        let nr = signals.len().min(cap - ny);
        let nu = u.len().min(cap - ny - nr);
        let mut w = Window {
            n: 0,
            ny,
            nr,
            nu,
            t: [R::ZERO; WINDOW],
            local: [R::ZERO; WINDOW],
            span: [Period::new(R::NAN); WINDOW],
            ch,
            base: t0,
            dt: Period::new(R::NAN),
            count: 0,
        };
        w.put((t0, R::ZERO), y, u, signals);
        w
    }

    fn put(&mut self, (t, local): (R, R), y: &[R], u: &[R], signals: &[R]) {
        let (j, ny, nr) = (self.n, self.ny, self.nr);
        self.t[j] = t;
        self.local[j] = local;
        let value = |s: &[R], c: usize| s.get(c).copied().unwrap_or(R::NAN);
        for (c, v) in self.ch.as_mut().iter_mut().enumerate() {
            v[j] = if c < ny {
                value(y, c)
            } else if c < ny + nr {
                value(signals, c - ny)
            } else {
                value(u, c - ny - nr)
            };
        }
        self.n += 1;
    }

    /// Append the sample `dt` after the last one, dropping the oldest if the window is full.
    /// A slice shorter than its channel count gives NaN in the missing channels.
    pub fn push(&mut self, y: &[R], u: &[R], signals: &[R], dt: R) {
        self.push_period(y, u, signals, Period::new(dt));
    }

    /// [`Window::push`] with Δt to more than the type's precision.
    pub fn push_period(&mut self, y: &[R], u: &[R], signals: &[R], dt: Period<R>) {
        if self.n == WINDOW {
            // Element by element: a handful of values per channel, not worth a memmove each.
            let origin = self.local[1];
            for j in 0..WINDOW - 1 {
                self.t[j] = self.t[j + 1];
                self.local[j] = self.local[j + 1] - origin;
                self.span[j] = self.span[j + 1];
            }
            for v in self.ch.as_mut() {
                for j in 0..WINDOW - 1 {
                    v[j] = v[j + 1];
                }
            }
            self.n -= 1;
        }
        if dt != self.dt {
            self.base = self.time();
            self.dt = dt;
            self.count = 0;
        }
        self.count += 1;
        let t = self.base + R::from_u64(self.count) * dt.hi;
        let local = self.local[self.n - 1] + dt.hi;
        self.span[self.n] = dt;
        self.put((t, local), y, u, signals);
    }

    /// Number of samples held (at least 1).
    pub fn len(&self) -> usize {
        self.n
    }

    /// Never: a window holds its first sample from [`Window::new`] on.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Numbers of outputs, signals and inputs.
    pub fn channels(&self) -> (usize, usize, usize) {
        (self.ny, self.nr, self.nu)
    }

    /// The time of the newest sample.
    pub fn time(&self) -> R {
        self.t(self.n.saturating_sub(1))
    }

    /// The interpolation of the measured channels on interval `i`: those where `used` (one
    /// flag per output, then per signal) is true; the others are not interpolated.
    pub fn pieces<P: Buffer<Piece<R>>>(&self, i: usize, used: &[bool]) -> Pieces<R, P> {
        let mut p = Pieces {
            p: P::filled(Piece::default(), self.ny + self.nr),
            basis: Basis::new(&[], i),
        };
        self.fill_pieces(i, used, &mut p);
        p
    }

    /// [`Window::pieces`] into `p`, in place.
    #[inline]
    pub fn fill_pieces<P: Buffer<Piece<R>>>(&self, i: usize, used: &[bool], p: &mut Pieces<R, P>) {
        let ts = &self.local[..self.n];
        let measured = self.ny + self.nr;
        for (c, (out, v)) in p.p.as_mut().iter_mut().zip(self.ch.as_ref()).enumerate() {
            if c < measured && used.get(c).copied().unwrap_or(true) {
                *out = piece(ts, &v[..self.n], i);
            }
        }
        p.basis.fill(ts, i);
    }

    /// Measured channel `c` (the outputs, then the signals) at `tau`, with its nodes `x`, by
    /// its piece.
    #[inline(always)]
    pub fn at<P: Buffer<Piece<R>>>(&self, p: &Pieces<R, P>, x: &Nodes<R>, c: usize, tau: R) -> R {
        match (p.p.as_ref().get(c), self.ch.as_ref().get(c)) {
            (Some(pc), Some(v)) => p.basis.value(*pc, x, tau, &v[..self.n]),
            _ => R::NAN,
        }
    }

    /// Output `c` at `tau` (with its nodes `x`) by its piece.
    #[inline]
    pub fn y_at<P: Buffer<Piece<R>>>(&self, p: &Pieces<R, P>, x: &Nodes<R>, c: usize, tau: R) -> R {
        if c < self.ny {
            self.at(p, x, c, tau)
        } else {
            R::NAN
        }
    }

    /// Signal `c` at `tau` (with its nodes `x`) by its piece.
    #[inline]
    pub fn rho_at<P: Buffer<Piece<R>>>(
        &self,
        p: &Pieces<R, P>,
        x: &Nodes<R>,
        c: usize,
        tau: R,
    ) -> R {
        if c < self.nr {
            self.at(p, x, self.ny + c, tau)
        } else {
            R::NAN
        }
    }

    /// Time of sample `j`.
    #[inline]
    pub fn t(&self, j: usize) -> R {
        self.t.get(j).copied().unwrap_or(R::NAN)
    }

    /// The interval that ends at sample `j`, as pushed (NaN for the first sample).
    #[inline]
    pub fn span(&self, j: usize) -> Period<R> {
        self.span.get(j).copied().unwrap_or(Period::new(R::NAN))
    }

    /// Time of sample `j` on the window's clock: since the oldest sample held. The pieces'
    /// τ and the integration's times are on this clock.
    #[inline]
    pub fn local(&self, j: usize) -> R {
        self.local.get(j).copied().unwrap_or(R::NAN)
    }

    /// Channel `c` (the outputs, then the signals, then the inputs) at sample `j`.
    #[inline(always)]
    pub fn get(&self, c: usize, j: usize) -> R {
        match self.ch.as_ref().get(c) {
            Some(v) if j < self.n => v[j],
            _ => R::NAN,
        }
    }

    /// Output `c` at sample `j`.
    #[inline]
    pub fn y(&self, c: usize, j: usize) -> R {
        if c < self.ny {
            self.get(c, j)
        } else {
            R::NAN
        }
    }

    /// Signal `c` at sample `j`.
    #[inline]
    pub fn rho(&self, c: usize, j: usize) -> R {
        if c < self.nr {
            self.get(self.ny + c, j)
        } else {
            R::NAN
        }
    }

    /// Input `c` at sample `j`.
    #[inline]
    pub fn u(&self, c: usize, j: usize) -> R {
        if c < self.nu {
            self.get(self.ny + self.nr + c, j)
        } else {
            R::NAN
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_is_base_plus_count_times_dt() {
        let mut w: Window<f64, [[f64; WINDOW]; 1]> = Window::new(0.5, &[1.0], &[], &[]);
        for k in 1..=20u32 {
            w.push(&[f64::from(k)], &[], &[], 0.1);
            assert_eq!(w.time(), 0.5 + f64::from(k) * 0.1);
            assert_eq!(w.len(), (k as usize + 1).min(WINDOW));
            assert_eq!(w.y(0, w.len() - 1), f64::from(k));
        }
        // A new Δt moves the base to the newest sample.
        w.push(&[0.0], &[], &[], 0.25);
        assert_eq!(w.time(), (0.5 + 20.0 * 0.1) + 0.25);
    }

    #[test]
    fn the_local_clock_keeps_the_interval_in_f32() {
        // At t ≈ 30 s an f32 time is a multiple of 2⁻¹⁹ s ≈ 1.9 µs; the intervals of a
        // 20 kHz clock on the window's own clock stay within 1e-6 of 5e-5 s (relative),
        // where differences of absolute times are off by up to 4 %.
        let dt = 5e-5f32;
        let mut w: Window<f32, [[f32; WINDOW]; 1]> = Window::new(30.0, &[0.0], &[], &[]);
        let mut worst_abs = 0.0f32;
        for _ in 0..1000 {
            w.push(&[0.0], &[], &[], dt);
            let n = w.len();
            assert_eq!(w.local(0), 0.0);
            for j in 1..n {
                let local = (w.local(j) - w.local(j - 1)) / dt - 1.0;
                assert!(local.abs() < 1e-6, "{local}");
                worst_abs = worst_abs.max(((w.t(j) - w.t(j - 1)) / dt - 1.0).abs());
            }
        }
        assert!(worst_abs > 0.01, "{worst_abs}");
    }

    #[test]
    fn a_cubic_is_reproduced_and_a_kink_located() {
        let ts: [f64; WINDOW] = core::array::from_fn(|j| j as f64 * 0.5);
        let cubic = |t: f64| 1.0 - 2.0 * t + 0.5 * t * t * t;
        let vs = ts.map(cubic);
        let b = Basis::new(&ts, 3);
        for tau in [1.5, 1.6, 1.9, 2.0] {
            let got = b.value(piece(&ts, &vs, 3), &b.nodes(tau), tau, &vs);
            assert!((got - cubic(tau)).abs() < 1e-12, "{tau}: {got}");
        }
        // |t − 1.7| has its kink inside [1.5, 2]: both sides are exact lines.
        let vs = ts.map(|t: f64| (t - 1.7).abs());
        let p = piece(&ts, &vs, 3);
        assert!(matches!(p.0, Kind::Split { .. }), "{p:?}");
        for tau in [1.55, 1.65, 1.75, 1.95] {
            let got = b.value(p, &b.nodes(tau), tau, &vs);
            assert!((got - (tau - 1.7f64).abs()).abs() < 1e-9, "{tau}: {got}");
        }
    }

    #[test]
    fn missing_channels_are_nan_not_a_panic() {
        let w: Window<f64, [[f64; WINDOW]; 2]> = Window::new(0.0, &[1.0, 2.0, 3.0], &[4.0], &[]);
        assert_eq!(w.channels(), (2, 0, 0));
        assert!(w.u(0, 0).is_nan() && w.y(5, 0).is_nan() && w.y(0, 7).is_nan());
    }
}
