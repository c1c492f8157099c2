//! One stage evaluation of the right-hand side: the time phase (only when t changes), the
//! states and inputs, the stage segments with each `sign()` set between them (as written,
//! frozen to σ, or forced to ±1 for the two fields of a sliding state), then
//!
//! ```text
//! ẋ = F x + G u + B + Σ_j E_j r_j s_j
//! ```
//!
//! summed over the nonzero entries. Also the switching functions of a frozen step.

use super::build::Plant;
use super::scratch::{Ctx, Frozen, Slide, Work};
use crate::eval::tape::Tape;
use lda_synth::lang::expr::Func;

impl Plant {
    /// One stage evaluation: ẋ at `(t, x)` (n entries each) in the context `ctx`.
    pub(super) fn stage(&self, work: &mut Work, t: f64, x: &[f64], ctx: Ctx<'_>, dx: &mut [f64]) {
        self.load(work, t, x, ctx.u);
        self.sizes_into(&work.vals, ctx.window, &mut work.sizes);
        match ctx.frozen {
            Some(Frozen {
                sigma,
                slide: Some(s),
            }) => self.sliding_field(work, sigma, s, dx),
            frozen => {
                self.run_items(&mut work.vals, frozen.map(|f| f.sigma), None);
                self.assemble(&work.vals, &work.sizes, dx);
            }
        }
    }

    /// Filippov's field on the surface x_s = 0 of a sliding `sign(x_s)`:
    /// ẋ = λ f₊ + (1 − λ) f₋, with f± the fields for σ = ±1 and λ = f₋,ₛ / (f₋,ₛ − f₊,ₛ)
    /// so that ẋ_s = 0. Keeps `(f₊,ₛ, f₋,ₛ)` in `work.sides` and `min(−f₊,ₛ, f₋,ₛ)`,
    /// positive while both fields point to the surface, in `work.exit`.
    fn sliding_field(&self, work: &mut Work, sigma: &[f64], s: Slide, dx: &mut [f64]) {
        self.run_items(&mut work.vals, Some(sigma), Some((s.k, 1.0)));
        self.assemble(&work.vals, &work.sizes, &mut work.dplus);
        self.run_items(&mut work.vals, Some(sigma), Some((s.k, -1.0)));
        self.assemble(&work.vals, &work.sizes, dx);
        let (fp, fm) = (work.dplus[s.state], dx[s.state]);
        let lambda = if fm == fp { 0.5 } else { fm / (fm - fp) };
        for (d, p) in dx.iter_mut().zip(&work.dplus) {
            *d = lambda * p + (1.0 - lambda) * *d;
        }
        dx[s.state] = 0.0;
        (work.sides, work.exit) = ((fp, fm), (-fp).min(fm));
    }

    /// Sets t, the time phase (unless t is unchanged), the states and the inputs.
    pub(super) fn load(&self, work: &mut Work, t: f64, x: &[f64], u: &[f64]) {
        self.at_time(work, t);
        let c = &self.code;
        for (&node, v) in c.states.iter().zip(x).chain(c.inputs.iter().zip(u)) {
            work.vals[node as usize] = *v;
        }
    }

    /// Everything that depends on t only, at `t` (unless it is there already).
    pub(super) fn at_time(&self, work: &mut Work, t: f64) {
        if work.sig_t != Some(t) {
            work.vals[self.code.t as usize] = t;
            self.code.time.run(&mut work.vals);
            work.sig_t = Some(t);
        }
    }

    /// Runs the stage; `sign()` frozen to `sigma` if given, `over = (k, v)` sets sign
    /// number k to v.
    pub(super) fn run_items(
        &self,
        vals: &mut [f64],
        sigma: Option<&[f64]>,
        over: Option<(usize, f64)>,
    ) {
        self.run_segments(&self.code.stage, vals, sigma, over);
    }

    /// Runs `segments`, setting each `sign()` between them.
    #[inline]
    fn run_segments(
        &self,
        segments: &[Tape],
        vals: &mut [f64],
        sigma: Option<&[f64]>,
        over: Option<(usize, f64)>,
    ) {
        let mut segments = segments.iter();
        if let Some(first) = segments.next() {
            first.run(vals);
        }
        for (k, (&(arg, sign), seg)) in self.code.signs.iter().zip(segments).enumerate() {
            let a = vals[arg as usize];
            vals[sign as usize] = match (over, sigma) {
                (Some((j, v)), _) if j == k => v,
                (_, Some(m)) => m[k],
                _ => Func::Sign.apply(&[a]),
            };
            seg.run(vals);
        }
    }

    /// The switching functions at `(t, x)` in the frozen context `ctx`: the `sign()`
    /// arguments, and for a sliding one its exit function.
    pub(super) fn args_at(&self, work: &mut Work, t: f64, x: &[f64], ctx: Ctx<'_>, a: &mut [f64]) {
        let sigma = ctx.frozen.map(|f| f.sigma);
        if let Some(s) = ctx.frozen.and_then(|f| f.slide) {
            let mut d = std::mem::take(&mut work.dtmp);
            self.stage(work, t, x, ctx, &mut d);
            work.dtmp = d;
            self.read_signs(&work.vals, None, a);
            a[s.k] = work.exit;
            return;
        }
        self.load(work, t, x, ctx.u);
        self.run_segments(&self.code.args, &mut work.vals, sigma, None);
        self.read_signs(&work.vals, None, a);
    }

    /// Copies the arguments of `sign()` into `args` and, if given, their signs into `mode`.
    pub(super) fn read_signs(&self, vals: &[f64], mut mode: Option<&mut [f64]>, args: &mut [f64]) {
        for (k, &(arg, sign)) in self.code.signs.iter().enumerate() {
            if let Some(m) = mode.as_deref_mut() {
                m[k] = vals[sign as usize];
            }
            args[k] = vals[arg as usize];
        }
    }

    /// Fault sizes with the windows taken at `window` and the sizes at `vals[0]`.
    pub(super) fn sizes_into(&self, vals: &[f64], window: f64, out: &mut [f64]) {
        out.fill(0.0);
        for (inj, &size) in self.injections.iter().zip(&self.code.sizes) {
            if inj.on(window) {
                out[inj.fault] += vals[size as usize];
            }
        }
    }

    /// `dx = F x + G u + B + Σ E_j r_j s_j` from evaluated slots and sizes.
    fn assemble(&self, vals: &[f64], sizes: &[f64], dx: &mut [f64]) {
        let c = &self.code;
        let at = |n: u32| vals[n as usize];
        for (d, &row) in dx.iter_mut().zip(&c.rows) {
            *d = at(row);
        }
        for ((column, regressor), &s) in c.faults.iter().zip(sizes) {
            if s != 0.0 {
                let d = at(*regressor) * s;
                for &(i, k) in column {
                    dx[i] += at(k) * d;
                }
            }
        }
    }
}
