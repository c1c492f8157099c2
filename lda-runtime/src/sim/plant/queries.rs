//! The plant read outside a step: the derivative, the outputs y = Cx, the signals, the
//! fault sizes and additive faults d_j = r_j s_j, and the value of any name at (t, x).

use super::build::Plant;
use super::scratch::{fill_from, Ctx, Events, Scratch, Work};

impl Plant {
    /// The derivative ẋ at `(t, x)` with input `u`, `sign()` evaluated as written
    /// (`sign(0) = 0`) and the faults on at `t`. A short `x` or `u` reads NaN for the
    /// missing entries.
    pub fn derivative(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let Scratch { work, rk, ev } = &mut *guard;
        fill_from(&mut ev.x_try, x);
        fill_from(&mut ev.u, u);
        let ctx = Ctx {
            u: &ev.u,
            window: t,
            frozen: None,
        };
        self.stage(work, t, &ev.x_try, ctx, &mut rk.k1);
        for (d, v) in dx.iter_mut().zip(&rk.k1) {
            *d = *v;
        }
    }

    /// The outputs `y = C x` (p entries; missing states read as NaN).
    pub fn outputs(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.p()) {
            let row = &self.c[i * self.n..(i + 1) * self.n];
            *yi = (0..self.n)
                .filter(|&j| row[j] != 0.0)
                .map(|j| row[j] * x.get(j).copied().unwrap_or(f64::NAN))
                .sum();
        }
    }

    /// The signals at `t`, in the model's order.
    pub fn signals_at(&self, t: f64, out: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let work = &mut guard.work;
        self.at_time(work, t);
        for (o, &node) in out.iter_mut().zip(&self.code.signals) {
            *o = work.vals[node as usize];
        }
    }

    /// The physical size of each model fault at `t`: the sum of the sizes of its
    /// injections on at `t` (0 where none is on).
    pub fn fault_sizes(&self, t: f64, out: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let work = &mut guard.work;
        self.at_time(work, t);
        self.sizes_into(&work.vals, t, &mut work.sizes);
        for (o, s) in out.iter_mut().zip(&work.sizes) {
            *o = *s;
        }
    }

    /// The additive faults `d_j = r_j(x, ρ) · s_j(t)` at `(t, x)`, one per model fault.
    pub fn additive_faults(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let Scratch { work, ev, .. } = &mut *guard;
        self.eval_all(work, ev, t, x);
        self.sizes_into(&work.vals, t, &mut work.sizes);
        for ((o, fault), s) in out.iter_mut().zip(&self.code.faults).zip(&work.sizes) {
            *o = if *s == 0.0 {
                0.0
            } else {
                work.vals[fault.1 as usize] * s
            };
        }
    }

    /// The value of a parameter, signal, state, named expression or `t` at `(t, x)`;
    /// `None` for other names (inputs included).
    #[must_use]
    pub fn value(&self, name: &str, t: f64, x: &[f64]) -> Option<f64> {
        let slot = self.slots.get(name)?;
        if name.starts_with('#')
            || (self.layout.input_start..self.layout.input_start + self.m).contains(&slot)
        {
            return None;
        }
        let mut guard = self.scratch.borrow_mut();
        let Scratch { work, ev, .. } = &mut *guard;
        self.eval_all(work, ev, t, x);
        let node = self.code.slot.get(slot).copied().flatten()?;
        Some(work.vals[node as usize])
    }

    /// Evaluates every slot at `(t, x)` with the inputs NaN.
    fn eval_all(&self, work: &mut Work, ev: &mut Events, t: f64, x: &[f64]) {
        fill_from(&mut ev.x_try, x);
        ev.u.fill(f64::NAN);
        self.load(work, t, &ev.x_try, &ev.u);
        self.run_items(&mut work.vals, None, None);
    }
}
