//! The RK4 step with located discontinuities (see the module documentation of
//! [`super`]): the step split at fault-window boundaries, `sign()` frozen within a piece, a
//! crossing located by the Illinois iteration, and Filippov sliding on a state held at zero,
//!
//! ```text
//! ẋ = λ f₊ + (1 − λ) f₋,    λ = f₋,ₛ / (f₋,ₛ − f₊,ₛ),
//! ```
//!
//! left when the exit function min(−f₊,ₛ, f₋,ₛ) crosses zero.

use super::build::Plant;
use super::scratch::{fill_from, Ctx, Frozen, Rk, Scratch, Slide, Work};

/// Located `sign()` switchings per call of [`Plant::rk4_step`] before the rest of the
/// step is done without location.
pub const MAX_EVENTS: usize = 4;

/// Relative width (of the step) at which the search for a crossing stops.
const CROSSING_TOL: f64 = 1e-13;

/// Iteration limit of the search for a crossing.
const MAX_ITER: usize = 100;

impl Plant {
    /// One classical RK4 step of size `h` from `(t, x)` with `u` held constant (the
    /// controller is digital, zero-order hold), locating fault-window boundaries and
    /// `sign()` switchings inside the step and sliding on a state held at zero by
    /// friction (see the module documentation). Allocation-free. A short `x` or `u` reads
    /// NaN for the missing entries; entries past n (m) are ignored; `h ≤ 0` does nothing.
    pub fn rk4_step(&self, t: f64, x: &mut [f64], u: &[f64], h: f64) {
        let mut guard = self.scratch.borrow_mut();
        let sc = &mut *guard;
        fill_from(&mut sc.ev.x0, x);
        fill_from(&mut sc.ev.u, u);
        sc.ev.leave = None;
        let (mut tau0, mut events) = (0.0, 0);
        while tau0 < h {
            let tau1 = self.next_boundary(t, tau0, h);
            let locate = self.locate && events < MAX_EVENTS;
            let hit = self.substep(sc, t + tau0, tau1 - tau0, locate);
            events += usize::from(hit < tau1 - tau0);
            tau0 = if hit < tau1 - tau0 { tau0 + hit } else { tau1 };
        }
        for (xi, v) in x.iter_mut().zip(&sc.ev.x0) {
            *xi = *v;
        }
    }

    /// Advances `sc.ev.x0` from `t0` by `hs`, or up to a located switching; returns the
    /// length advanced.
    fn substep(&self, sc: &mut Scratch, t0: f64, hs: f64, locate: bool) -> f64 {
        let window = t0 + 0.5 * hs;
        let frozen = self.start(sc, t0, window, locate);
        let Scratch { work, rk, ev } = sc;
        let ctx = Ctx {
            u: &ev.u,
            window,
            frozen: frozen.then_some(Frozen {
                sigma: &ev.mode,
                slide: ev.slide,
            }),
        };
        self.rk4_rest(work, rk, t0, &ev.x0, hs, ctx, &mut ev.x_hi);
        if frozen {
            self.args_at(work, t0 + hs, &ev.x_hi, ctx, &mut ev.a1);
        }
        if !frozen || !crossed(&ev.mode, &ev.a1) {
            std::mem::swap(&mut ev.x0, &mut ev.x_hi);
            return hs;
        }
        let (hit, k) = self.locate(sc, t0, hs, window);
        match (sc.ev.slide, k) {
            (Some(s), Some(k)) if s.k == k => self.leave(sc, t0 + hit, window, s),
            (_, Some(k)) => self.project(sc, t0 + hit, window, k),
            (_, None) => {}
        }
        std::mem::swap(&mut sc.ev.x0, &mut sc.ev.x_hi);
        hit
    }

    /// Evaluates k1 at the start of a substep and sets the frozen mode: σ = sign(a) for
    /// each argument; an argument exactly 0 that is a state slides if both fields push it
    /// back (unless it has just left), else takes the side of the mean field. Returns whether the step is frozen (`false`:
    /// plain RK4, for a NaN argument, a zero that is not a state, or two zeros).
    fn start(&self, sc: &mut Scratch, t0: f64, window: f64, locate: bool) -> bool {
        let Scratch { work, rk, ev } = sc;
        let plain = Ctx {
            u: &ev.u,
            window,
            frozen: None,
        };
        self.stage(work, t0, &ev.x0, plain, &mut rk.k1);
        self.read_signs(&work.vals, Some(&mut ev.mode), &mut ev.a0);
        let leave = ev.leave.take();
        ev.slide = None;
        if !locate || self.n_signs == 0 || ev.a0.iter().any(|a| a.is_nan()) {
            return false;
        }
        let mut zeros = (0..self.n_signs).filter(|&k| ev.a0[k] == 0.0);
        let k = match (zeros.next(), zeros.next()) {
            (None, _) => return true,
            (Some(k), None) => k,
            (Some(_), Some(_)) => return false,
        };
        let Some(state) = self.slide_state[k] else {
            return false;
        };
        let slide = Slide { k, state };
        let (fp, fm) = self.sides(work, t0, &ev.x0, &ev.u, &ev.mode, slide, window, &mut rk.k1);
        let leave = leave.filter(|l| l.0 == k);
        if fp <= 0.0 && fm >= 0.0 && leave.is_none() {
            (ev.slide, ev.mode[k], ev.a0[k]) = (Some(slide), 1.0, work.exit);
            return true;
        }
        ev.mode[k] = leave.map_or(side(fp, fm), |l| l.1);
        let ctx = Ctx {
            u: &ev.u,
            window,
            frozen: Some(Frozen {
                sigma: &ev.mode,
                slide: None,
            }),
        };
        self.stage(work, t0, &ev.x0, ctx, &mut rk.k1);
        true
    }

    /// The sliding field at `(t, x)` into `dx`; returns `(f₊, f₋)`, the state's
    /// derivative with σ_k = +1 and −1.
    #[allow(clippy::too_many_arguments)]
    fn sides(
        &self,
        work: &mut Work,
        t: f64,
        x: &[f64],
        u: &[f64],
        sigma: &[f64],
        slide: Slide,
        window: f64,
        dx: &mut [f64],
    ) -> (f64, f64) {
        let frozen = Some(Frozen {
            sigma,
            slide: Some(slide),
        });
        self.stage(work, t, x, Ctx { u, window, frozen }, dx);
        work.sides
    }

    /// After a located exit from sliding on `s` (state in `ev.x_hi`, on the surface):
    /// records the side it leaves to, that of the mean field (f₊ + f₋)/2, for the next
    /// substep (at the exit both fields may be numerically on the surface).
    fn leave(&self, sc: &mut Scratch, t: f64, window: f64, s: Slide) {
        let Scratch { work, rk, ev } = sc;
        let (fp, fm) = self.sides(work, t, &ev.x_hi, &ev.u, &ev.mode, s, window, &mut rk.tmp);
        ev.leave = Some((s.k, side(fp, fm)));
    }

    /// After a located crossing of argument `k` (state in `ev.x_hi`): if `k` is a state
    /// that both fields push back to zero there, puts the state on the surface (value 0),
    /// so that the next substep slides. Only one surface slides at a time.
    fn project(&self, sc: &mut Scratch, t: f64, window: f64, k: usize) {
        let Scratch { work, rk, ev } = sc;
        let Some(state) = self.slide_state[k].filter(|_| ev.slide.is_none()) else {
            return;
        };
        ev.x_try.copy_from_slice(&ev.x_hi);
        ev.x_try[state] = 0.0;
        let slide = Slide { k, state };
        let (fp, fm) = self.sides(
            work,
            t,
            &ev.x_try,
            &ev.u,
            &ev.mode,
            slide,
            window,
            &mut rk.tmp,
        );
        if fp <= 0.0 && fm >= 0.0 {
            std::mem::swap(&mut ev.x_hi, &mut ev.x_try);
        }
    }

    /// Finds the first switching in `(0, hs]` after a frozen step that switched (`ev.a1`,
    /// `ev.x_hi` at `hs`); returns the upper end of its bracket (state there in
    /// `ev.x_hi`) and the switching argument.
    fn locate(&self, sc: &mut Scratch, t0: f64, mut hs: f64, window: f64) -> (f64, Option<usize>) {
        loop {
            let Some(k) = first_estimate(&sc.ev.mode, &sc.ev.a0, &sc.ev.a1) else {
                return (hs, None);
            };
            let (lo, hi) = self.bracket(sc, t0, hs, window, k);
            let ev = &sc.ev;
            let other = (0..self.n_signs).any(|j| j != k && ev.mode[j] * ev.a_lo[j] < 0.0);
            if !other || lo <= 0.0 {
                return (hi, Some(k));
            }
            let ev = &mut sc.ev;
            std::mem::swap(&mut ev.x_hi, &mut ev.x_lo);
            std::mem::swap(&mut ev.a1, &mut ev.a_lo);
            hs = lo;
        }
    }

    /// Illinois iteration on τ ↦ a_k(RK4_σ(t₀, x₀, τ)) over `[0, hs]`; returns the bracket
    /// `(lo, hi)` with the state and arguments at `lo` in `ev.x_lo`, `ev.a_lo` and the
    /// state at `hi` in `ev.x_hi`.
    fn bracket(&self, sc: &mut Scratch, t0: f64, hs: f64, window: f64, k: usize) -> (f64, f64) {
        let Scratch { work, rk, ev } = sc;
        let frozen = Some(Frozen {
            sigma: &ev.mode,
            slide: ev.slide,
        });
        let ctx = Ctx {
            u: &ev.u,
            window,
            frozen,
        };
        let s = ev.mode[k];
        ev.x_lo.copy_from_slice(&ev.x0);
        ev.a_lo.copy_from_slice(&ev.a0);
        let (mut lo, mut hi, mut f_lo, mut f_hi) = (0.0, hs, ev.a0[k] * s, ev.a1[k] * s);
        let mut last = 0i8; // side updated last: -1 lo, 1 hi
        for _ in 0..MAX_ITER {
            if hi - lo <= CROSSING_TOL * hs {
                break;
            }
            let mut tau = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
            if !(tau > lo && tau < hi) {
                tau = 0.5 * (lo + hi);
            }
            self.rk4_rest(work, rk, t0, &ev.x0, tau, ctx, &mut ev.x_try);
            self.args_at(work, t0 + tau, &ev.x_try, ctx, &mut ev.a_try);
            // A zero counts as not yet crossed, so that the state at `hi` is strictly past
            // the surface (a state exactly on it would need the sliding test).
            let f = ev.a_try[k] * s;
            if f >= 0.0 {
                (lo, f_lo) = (tau, f);
                std::mem::swap(&mut ev.x_lo, &mut ev.x_try);
                std::mem::swap(&mut ev.a_lo, &mut ev.a_try);
                f_hi *= if last == -1 { 0.5 } else { 1.0 };
                last = -1;
            } else {
                (hi, f_hi) = (tau, f);
                std::mem::swap(&mut ev.x_hi, &mut ev.x_try);
                f_lo *= if last == 1 { 0.5 } else { 1.0 };
                last = 1;
                if f.is_nan() {
                    break;
                }
            }
        }
        (lo, hi)
    }

    /// Offsets of the fault-window boundaries: the first one in `(tau0, h)` (with a slack
    /// of 1e-9 h at both ends), else `h`.
    fn next_boundary(&self, t: f64, tau0: f64, h: f64) -> f64 {
        let slack = 1e-9 * h;
        self.injections
            .iter()
            .flat_map(|j| [j.start - t, j.end - t])
            .filter(|&b| b > tau0 + slack && b < h - slack)
            .fold(h, f64::min)
    }

    /// Completes an RK4 step of size `hs` from `(t0, x)` with `rk.k1 = ẋ(t0, x)` given:
    /// `out = x + hs/6 (k1 + 2k2 + 2k3 + k4)`.
    #[allow(clippy::too_many_arguments)]
    fn rk4_rest(
        &self,
        work: &mut Work,
        rk: &mut Rk,
        t0: f64,
        x: &[f64],
        hs: f64,
        ctx: Ctx<'_>,
        out: &mut [f64],
    ) {
        let Rk {
            k1,
            k2,
            k3,
            k4,
            tmp,
        } = rk;
        let axpy = |tmp: &mut Vec<f64>, a: f64, k: &[f64]| {
            for ((t, xi), ki) in tmp.iter_mut().zip(x).zip(k) {
                *t = xi + a * ki;
            }
        };
        axpy(tmp, 0.5 * hs, k1);
        self.stage(work, t0 + 0.5 * hs, tmp, ctx, k2);
        axpy(tmp, 0.5 * hs, k2);
        self.stage(work, t0 + 0.5 * hs, tmp, ctx, k3);
        axpy(tmp, hs, k3);
        self.stage(work, t0 + hs, tmp, ctx, k4);
        for (i, o) in out.iter_mut().enumerate() {
            *o = x[i] + hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// The side (±1) of the mean of the fields `f₊`, `f₋` of a state on its surface.
fn side(fp: f64, fm: f64) -> f64 {
    if fp + fm >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// True if some argument in `a` has the opposite sign of its mode.
fn crossed(mode: &[f64], a: &[f64]) -> bool {
    mode.iter().zip(a).any(|(m, a)| m * a < 0.0)
}

/// The crossed argument with the earliest linearly interpolated crossing, if any.
fn first_estimate(mode: &[f64], a0: &[f64], a1: &[f64]) -> Option<usize> {
    (0..mode.len())
        .filter(|&k| mode[k] * a1[k] < 0.0)
        .map(|k| (k, a0[k] / (a0[k] - a1[k])))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}
