//! The observer banks a run steps: any [`ObserverBank`] of `f64` (the generic
//! [`RuntimeBank`](crate::observe::observer::RuntimeBank), or a bank `lda-macros` generated), each
//! labelled with the variant it runs.

use crate::observe::observer::Variant;
use lda_kernel::{
    Alarm, AlarmError, Bank, Buffer, Estimate, Frame, ObserverBank, Observers, Period, Real, Shape,
    ShapeError,
};

/// A bank of `f64` observers behind the kernel's interface.
pub type DynBank = Box<dyn ObserverBank<Real = f64> + Send>;

/// One bank of a run and the variant its observers are.
pub struct VariantBank {
    /// Exact (with the Φ̇x correction) or frozen.
    pub variant: Variant,
    /// The observers.
    pub bank: DynBank,
}

impl VariantBank {
    /// Label `bank` as `variant`.
    pub fn new(variant: Variant, bank: impl ObserverBank<Real = f64> + Send + 'static) -> Self {
        VariantBank {
            variant,
            bank: Box::new(bank),
        }
    }
}

/// A generated bank of the observers `O` (a `Cores` emitted by `observers!`) as `variant`,
/// at rest until restarted on a run's first sample.
///
/// ```ignore
/// let bank = lda_runtime::observe::bank::generated::<servo::Cores>(Variant::Exact);
/// ```
pub fn generated<O: Observers<f64> + Send + 'static>(variant: Variant) -> VariantBank
where
    Bank<f64, O>: Send,
{
    VariantBank::new(variant, at_rest::<f64, O>())
}

/// A generated bank of `f32` observers (`observers!(…, float = f32)`) of `O` as `variant`,
/// run on the `f64` samples of a run through [`Narrowed`].
pub fn generated_f32<O: Observers<f32> + Send + 'static>(variant: Variant) -> VariantBank
where
    Bank<f32, O>: Send,
{
    VariantBank::new(variant, Narrowed::new(at_rest::<f32, O>()))
}

/// The bank of `O` on all-zero samples: a placeholder that a run restarts on its first.
fn at_rest<R: Real, O: Observers<R>>() -> Bank<R, O> {
    type Fr<R, O> = <O as Observers<R>>::Frame;
    Bank::with_state(
        R::ZERO,
        &Buffer::filled(R::ZERO, 0),
        &<Fr<R, O> as Frame<R>>::Controls::filled(R::ZERO, 0),
        &<Fr<R, O> as Frame<R>>::Signals::filled(R::ZERO, 0),
        &<Fr<R, O> as Frame<R>>::States::filled(R::ZERO, 0),
    )
}

/// An `f32` bank on `f64` samples: every value handed over is rounded to `f32` (as a
/// firmware's sampling would store it), every estimate widened back; no allocation per step.
#[derive(Debug, Clone)]
pub struct Narrowed<B> {
    bank: B,
    y: Vec<f32>,
    u: Vec<f32>,
    signals: Vec<f32>,
    x0: Vec<f32>,
    out: Vec<Estimate<f32>>,
}

impl<B: ObserverBank<Real = f32>> Narrowed<B> {
    /// Wrap `bank`.
    pub fn new(bank: B) -> Self {
        let shape = bank.shape();
        Narrowed {
            bank,
            y: vec![0.0; shape.outputs],
            u: vec![0.0; shape.inputs],
            signals: vec![0.0; shape.signals],
            x0: vec![0.0; shape.states],
            out: vec![Estimate::default(); shape.observers],
        }
    }

    /// The `f32` bank.
    pub fn inner(&self) -> &B {
        &self.bank
    }
}

/// `from` rounded into `to`, resized to it (no allocation once the length is right).
fn narrow(to: &mut Vec<f32>, from: &[f64]) {
    to.resize(from.len(), 0.0);
    for (t, f) in to.iter_mut().zip(from) {
        *t = *f as f32;
    }
}

fn widen(e: &Estimate<f32>) -> Estimate<f64> {
    Estimate {
        additive: f64::from(e.additive),
        size: f64::from(e.size),
        residual: f64::from(e.residual),
        excited: e.excited,
        alarm: e.alarm,
    }
}

impl<B: ObserverBank<Real = f32>> ObserverBank for Narrowed<B> {
    type Real = f64;

    fn shape(&self) -> Shape {
        self.bank.shape()
    }

    fn fault(&self, i: usize) -> Option<&str> {
        self.bank.fault(i)
    }

    fn restart(
        &mut self,
        t0: f64,
        y: &[f64],
        u: &[f64],
        signals: &[f64],
        x0: &[f64],
    ) -> Result<(), ShapeError> {
        narrow(&mut self.y, y);
        narrow(&mut self.u, u);
        narrow(&mut self.signals, signals);
        narrow(&mut self.x0, x0);
        self.bank
            .restart(t0 as f32, &self.y, &self.u, &self.signals, &self.x0)
    }

    fn step(
        &mut self,
        y: &[f64],
        u: &[f64],
        signals: &[f64],
        dt: f64,
        out: &mut [Estimate<f64>],
    ) -> Result<(), ShapeError> {
        self.bank.shape().check_estimates(out.len())?;
        narrow(&mut self.y, y);
        narrow(&mut self.u, u);
        narrow(&mut self.signals, signals);
        self.out.resize(out.len(), Estimate::default());
        // Δt as hi + lo: the f32 clock then steps by Δt itself (lda_kernel::Period).
        let dt = Period::from_f64(dt);
        self.bank
            .step_period(&self.y, &self.u, &self.signals, dt, &mut self.out)?;
        for (o, e) in out.iter_mut().zip(&self.out) {
            *o = widen(e);
        }
        Ok(())
    }

    fn set_alarm(&mut self, observer: usize, alarm: Alarm<f64>) -> Result<(), AlarmError> {
        let narrowed = Alarm::new(alarm.threshold as f32, alarm.arm_s as f32);
        self.bank.set_alarm(observer, narrowed)
    }

    fn alarm(&self, observer: usize) -> Option<Alarm<f64>> {
        let a = self.bank.alarm(observer)?;
        Some(Alarm::new(f64::from(a.threshold), f64::from(a.arm_s)))
    }
}
