//! Classical fourth-order Runge–Kutta over one sample interval, in `substeps` steps:
//! $$k_1 = f(t, s),\ k_2 = f(t + \tfrac h2, s + \tfrac h2 k_1),\ k_3 = f(t + \tfrac h2, s + \tfrac h2 k_2),
//!   \ k_4 = f(t + h, s + h k_3),\qquad s \leftarrow s + \tfrac h6 (k_1 + 2k_2 + 2k_3 + k_4).$$
//!
//! The update is summed in two words: the state is s + comp, comp carrying what the rounding
//! of s drops (and the part of the step below s's last bit, see [`Period`]). An observer row that nothing
//! feeds back (an open-loop row) otherwise integrates its rounding as a random walk: in f32
//! a state of 10⁴ loses 5·10⁻⁴ per step, which over 6·10⁵ steps buries a fault that moves
//! the row by 10⁻³.

use crate::window::Period;
use crate::Real;

/// [`rk4_shared`] with the right-hand side `f(t, state, rate)` computed afresh at each stage.
///
/// `work` holds five vectors of `s.len()` (a shorter one does nothing).
#[inline]
pub fn rk4<R: Real, F: FnMut(R, &[R], &mut [R])>(
    s: &mut [R],
    work: &mut [R],
    t0: R,
    t1: R,
    substeps: usize,
    mut f: F,
) {
    rk4_shared(
        (s, &mut []),
        work,
        (t0, t1, substeps, Period::new(t1 - t0)),
        None,
        |t, _| t,
        |t: &R, st: &[R], out: &mut [R]| f(*t, st, out),
    );
}

/// RK4 of `s` over `[t0, t1]` in `substeps` steps, with the inputs of the right-hand side
/// computed once per distinct time: `inputs(t, end)` at t, t + h/2 (shared by stages 2 and 3)
/// and t + h, then `rate(inputs, state, out)` at each stage; `first`, where given, is
/// `inputs(t0, false)` known already. The last stage is at `t1` itself (not `t0 + substeps·h`,
/// which may differ in the last bit) and is the one called with `end` true. Returns the inputs
/// of the last stage. The state advances by `span`, the interval's length t1 − t0 to more than
/// the type's precision ([`Period`]), so that the sum of the steps is the interval.
///
/// `comp` is the low word of `s` (as long as `s`, kept between calls, zero at the start; the
/// state is s + comp, of which the right-hand side sees s; empty: the plain sum). `work` holds five vectors of `s.len()`; with a shorter one nothing
/// is integrated.
#[inline]
pub fn rk4_shared<R, I, FI, FR>(
    (s, comp): (&mut [R], &mut [R]),
    work: &mut [R],
    (t0, t1, substeps, span): (R, R, usize, Period<R>),
    mut first: Option<I>,
    mut inputs: FI,
    mut rate: FR,
) -> Option<I>
where
    R: Real,
    FI: FnMut(R, bool) -> I,
    FR: FnMut(&I, &[R], &mut [R]),
{
    let len = s.len();
    if work.len() < 5 * len {
        return None;
    }
    let (k1, rest) = work.split_at_mut(len);
    let (k2, rest) = rest.split_at_mut(len);
    let (k3, rest) = rest.split_at_mut(len);
    let (k4, tmp) = rest.split_at_mut(len);
    let tmp = &mut tmp[..len];
    let n = R::from_u64(substeps as u64);
    let h = span.hi / n;
    // What h drops of the span, per step: with it the steps add up to Δt, not to its rounding.
    let h_lo = (span.hi - h * n + span.lo) / n;
    let (two, six, half) = (R::from_f64(2.0), R::from_f64(6.0), h / R::from_f64(2.0));
    let mut last = None;
    for step in 0..substeps {
        let t = t0 + R::from_u64(step as u64) * h;
        let a = match first.take() {
            Some(a) => a,
            None => inputs(t, false),
        };
        rate(&a, s, k1);
        axpy(s, k1, half, tmp);
        let b = inputs(t + half, false);
        rate(&b, tmp, k2);
        axpy(s, k2, half, tmp);
        rate(&b, tmp, k3);
        axpy(s, k3, h, tmp);
        let end = step + 1 == substeps;
        let c = if end {
            inputs(t1, true)
        } else {
            inputs(t + h, false)
        };
        rate(&c, tmp, k4);
        let slope = |j: usize| (k1[j] + two * k2[j] + two * k3[j] + k4[j]) / six;
        if comp.len() == len {
            for (j, (sj, cj)) in s.iter_mut().zip(comp.iter_mut()).enumerate() {
                let k = slope(j);
                let (x, x_lo) = (k * h, k * h_lo);
                // s + comp += x + x_lo as a two-word sum (TwoSum, then renormalised): x_lo
                // is below half an ulp of x, so one rounded sum would drop it at every step.
                let sum = *sj + x;
                let b = sum - *sj;
                let e = (*sj - (sum - b)) + (x - b);
                let lo = *cj + e + x_lo;
                let hi = sum + lo;
                *cj = lo - (hi - sum);
                *sj = hi;
            }
        } else {
            for (j, sj) in s.iter_mut().enumerate() {
                let k = slope(j);
                *sj += k * h + k * h_lo;
            }
        }
        last = Some(c);
    }
    last
}

#[inline]
fn axpy<R: Real>(x: &[R], d: &[R], h: R, out: &mut [R]) {
    for ((o, a), b) in out.iter_mut().zip(x).zip(d) {
        *o = *a + h * *b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_a_quartic_in_time_and_fourth_order_for_a_decay() {
        // s' = 4t³ integrates exactly: RK4 is Simpson's rule for a time-only right-hand side.
        let mut s = [0.0f64];
        let mut work = [0.0; 5];
        rk4(&mut s, &mut work, 0.0, 2.0, 1, |t, _, out| {
            out[0] = 4.0 * t * t * t
        });
        assert!((s[0] - 16.0).abs() < 1e-12);
        // s' = −s: the errors of 4 and of 8 substeps differ by about 2⁴.
        let mut err = |n: usize| {
            let mut s = [1.0f64];
            rk4(&mut s, &mut work, 0.0, 1.0, n, |_, st, out| out[0] = -st[0]);
            (s[0] - libm::exp(-1.0)).abs()
        };
        let (e1, e2) = (err(4), err(8));
        let ratio = e1 / e2;
        assert!((14.0..18.0).contains(&ratio), "{ratio}");
    }

    #[test]
    fn the_two_word_sum_keeps_an_open_loop_integral_in_f32() {
        // s' = 1000 from s = 6250 over 6·10⁵ steps of 5·10⁻⁵ s (not exact in f32): the exact
        // end is 6250 + 30 000. In one word each step's 0.05 loses up to half an ulp of s
        // (2·10⁻³), and the rounded Δt a gain of 2.6·10⁻⁸.
        let run = |two_words: bool| {
            let (mut s, mut comp, mut work) = ([6250.0f32], [0.0f32], [0.0f32; 5]);
            let dt = Period::<f32>::from_f64(5e-5);
            for _ in 0..600_000 {
                let c: &mut [f32] = if two_words { &mut comp } else { &mut [] };
                let span = if two_words { dt } else { Period::new(dt.hi) };
                rk4_shared(
                    (&mut s, c),
                    &mut work,
                    (0.0, dt.hi, 1, span),
                    None,
                    |t, _| t,
                    |_, _, o| o[0] = 1000.0,
                );
            }
            (f64::from(s[0]) + f64::from(comp[0]) - 36250.0).abs()
        };
        let (two, one) = (run(true), run(false));
        assert!(two < 2e-3, "two words: {two}");
        assert!(one > 100.0 * two, "one word: {one}, two: {two}");
    }
}
