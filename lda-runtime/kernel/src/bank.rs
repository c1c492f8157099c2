//! Observer banks: what runs a model's observers on samples, whether generated at compile
//! time or compiled at run time.
//!
//! [`ObserverBank`] is the one interface both kinds implement: start on a sample, take the
//! next sample `dt` later, write one [`Estimate`] per fault, with the alarm decision set by
//! [`ObserverBank::set_alarm`] ([`Alarm`]: off until set). [`Bank`] is the bank of generated
//! code: the model-specific parts come from an [`Observers`] implementation (emitted by
//! `lda-macros`), the stepping is here, once.

use crate::law::Alarm;
use crate::rk4::rk4_shared;
use crate::window::{interval, Period, Piece, Pieces, Window, WINDOW};
use crate::{Buffer, Real};
use core::fmt;

/// One observer's output at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate<R> {
    /// The additive fault estimate d̂.
    pub additive: R,
    /// The physical size d̂/ψ_f (held while unexcited).
    pub size: R,
    /// The residual r = N y − x*₁.
    pub residual: R,
    /// Whether the size was computed at this sample (false: held).
    pub excited: bool,
    /// Whether the observer's [`Alarm`] decides a fault from d̂ at this sample (always false
    /// while the alarm is off, the default).
    pub alarm: bool,
}

/// The sizes of a bank: what its samples hold and how many estimates it gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Outputs y.
    pub outputs: usize,
    /// Inputs u.
    pub inputs: usize,
    /// Signals ρ.
    pub signals: usize,
    /// States x (of the initial state estimate).
    pub states: usize,
    /// Observers: one estimate each.
    pub observers: usize,
}

/// A vector of the wrong length was handed to a bank.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShapeError {
    /// Which vector: `y`, `u`, `signals`, `x0` or `estimates`.
    pub what: &'static str,
    /// The length the bank needs.
    pub expected: usize,
    /// The length given.
    pub found: usize,
}

impl fmt::Display for ShapeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "`{}` has {} entries, the observer bank needs {}",
            self.what, self.found, self.expected
        )
    }
}

impl core::error::Error for ShapeError {}

/// An alarm could not be set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlarmError {
    /// The bank has no observer of that index.
    NoObserver {
        /// The index given.
        observer: usize,
        /// The bank's number of observers.
        observers: usize,
    },
    /// The bank decides no alarms (an [`ObserverBank`] that keeps the trait's default).
    Unsupported,
}

impl fmt::Display for AlarmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AlarmError::NoObserver {
                observer,
                observers,
            } => write!(
                f,
                "the observer bank has {observers} observers, no observer {observer}"
            ),
            AlarmError::Unsupported => f.write_str("this observer bank decides no alarms"),
        }
    }
}

impl core::error::Error for AlarmError {}

impl Shape {
    /// `Ok` if the lengths of a sample match.
    pub fn check(&self, y: usize, u: usize, signals: usize) -> Result<(), ShapeError> {
        Self::check_len("y", self.outputs, y)?;
        Self::check_len("u", self.inputs, u)?;
        Self::check_len("signals", self.signals, signals)
    }

    /// `Ok` if a state estimate x₀ has `states` entries.
    pub fn check_states(&self, x0: usize) -> Result<(), ShapeError> {
        Self::check_len("x0", self.states, x0)
    }

    /// `Ok` if an estimate buffer has one entry per observer.
    pub fn check_estimates(&self, out: usize) -> Result<(), ShapeError> {
        Self::check_len("estimates", self.observers, out)
    }

    fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), ShapeError> {
        if expected == found {
            Ok(())
        } else {
            Err(ShapeError {
                what,
                expected,
                found,
            })
        }
    }
}

/// A set of fault observers stepped together on the samples of one model.
pub trait ObserverBank {
    /// The floating-point type.
    type Real: Real;

    /// The lengths of y, u, ρ and x0, and the number of estimates.
    fn shape(&self) -> Shape;

    /// The fault observer `i` estimates (in the order of the estimates).
    fn fault(&self, i: usize) -> Option<&str>;

    /// Start again on the sample at `t0` with the state estimate `x0` (x* = Φ(ρ₀)x₀, z = 0).
    ///
    /// # Errors
    /// A vector of the wrong length (nothing is changed then).
    fn restart(
        &mut self,
        t0: Self::Real,
        y: &[Self::Real],
        u: &[Self::Real],
        signals: &[Self::Real],
        x0: &[Self::Real],
    ) -> Result<(), ShapeError>;

    /// Take the next sample, `dt` after the last, and write one estimate per observer into
    /// `out`: each that of [`crate::LATENCY`] samples before, or the initial state's while
    /// fewer samples are known.
    ///
    /// # Errors
    /// A vector of the wrong length (nothing is changed then).
    fn step(
        &mut self,
        y: &[Self::Real],
        u: &[Self::Real],
        signals: &[Self::Real],
        dt: Self::Real,
        out: &mut [Estimate<Self::Real>],
    ) -> Result<(), ShapeError>;

    /// [`ObserverBank::step`] with Δt to more than the type's precision (see [`Period`]: what
    /// an f32 bank needs where Δt is not exact in f32). The default steps by `dt.hi`.
    ///
    /// # Errors
    /// As [`ObserverBank::step`].
    fn step_period(
        &mut self,
        y: &[Self::Real],
        u: &[Self::Real],
        signals: &[Self::Real],
        dt: Period<Self::Real>,
        out: &mut [Estimate<Self::Real>],
    ) -> Result<(), ShapeError> {
        self.step(y, u, signals, dt.hi, out)
    }

    /// Observer `observer`'s alarm decision from now on ([`Estimate::alarm`]); kept by
    /// [`ObserverBank::restart`], which restarts the observers, not their configuration.
    /// The default implementation decides no alarms and refuses every one.
    ///
    /// # Errors
    /// No such observer (nothing is changed then), or a bank that decides no alarms.
    fn set_alarm(&mut self, observer: usize, alarm: Alarm<Self::Real>) -> Result<(), AlarmError> {
        let _ = (observer, alarm);
        Err(AlarmError::Unsupported)
    }

    /// Observer `observer`'s alarm decision (`None`: no such observer, or a bank that
    /// decides no alarms).
    fn alarm(&self, observer: usize) -> Option<Alarm<Self::Real>> {
        let _ = observer;
        None
    }
}

/// What generated code knows of its model at one time: the channels of the samples, the
/// values its observers read there, and their interpolation between samples.
pub trait Frame<R: Real> {
    /// Everything the observers read at one time (outputs, signals, inputs, named
    /// expressions, and state-free terms of their right-hand sides), computed once for all.
    type Inputs: Copy + fmt::Debug;
    /// The window's channels: `[[R; WINDOW]; NY + NR + NU]`.
    type Channels: Buffer<[R; WINDOW]> + Copy + fmt::Debug;
    /// One piece per measured channel: `[Piece<R>; NY + NR]`.
    type Pieces: Buffer<Piece<R>> + Copy + fmt::Debug;
    /// y: `[R; NY]`.
    type Outputs: Buffer<R>;
    /// u: `[R; NU]`.
    type Controls: Buffer<R>;
    /// ρ: `[R; NR]`.
    type Signals: Buffer<R>;
    /// x: `[R; NX]`.
    type States: Buffer<R>;
    /// The measured channels (outputs, then signals) some observer reads between samples.
    const INTERPOLATED: &'static [bool];
    /// RK4 steps per sample interval.
    const SUBSTEPS: usize;

    /// At `tau` inside window interval `i`: y and ρ by their pieces, u held from sample `i`.
    fn at(
        win: &Window<R, Self::Channels>,
        p: &Pieces<R, Self::Pieces>,
        tau: R,
        i: usize,
    ) -> Self::Inputs;
    /// At window sample `j`.
    fn sample(win: &Window<R, Self::Channels>, j: usize) -> Self::Inputs;
    /// `x` (the inputs at an interval's end, where u is held from its start) with u and what
    /// depends on it from sample `j`: the inputs of the sample there.
    fn with_u(x: Self::Inputs, win: &Window<R, Self::Channels>, j: usize) -> Self::Inputs;
    /// The state estimate from a measurement: measured states from y, the others 0.
    fn measured(y: &Self::Outputs) -> Self::States;
}

/// Where one observer's state lies in a bank's state vector (x*, z, ψ_f, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    /// First entry.
    pub offset: usize,
    /// Observer order k: x* is `offset..offset + k`, z at `offset + k`.
    pub order: usize,
}

/// The observers of a generated bank: their start, right-hand side and estimates.
pub trait Observers<R: Real>: Copy + fmt::Debug {
    /// The model's frame.
    type Frame: Frame<R>;
    /// All observers' states, one after the other.
    type State: Buffer<R> + Copy + fmt::Debug;
    /// RK4 scratch: five times the state.
    type Work: Buffer<R>;
    /// One estimate per observer: `[Estimate<R>; NF]`.
    type Estimates: Buffer<Estimate<R>> + Copy;
    /// One alarm decision per observer: `[Alarm<R>; NF]`.
    type Alarms: Buffer<Alarm<R>> + Copy + fmt::Debug;
    /// The faults, one observer each.
    const FAULTS: &'static [&'static str];
    /// Each observer's place in the state.
    const SLOTS: &'static [Slot];

    /// Start on the window's first sample with the state estimate `x0`, writing the state.
    fn start(win: &Window<R, Channels<R, Self>>, x0: &[R], s: &mut [R]) -> Self;
    /// The right-hand side of every observer at one time.
    fn rate(x: &Inputs<R, Self>, s: &[R], out: &mut [R]);
    /// Every observer's estimate with state `s` and the inputs `x` of its sample at `t`.
    fn estimate(&mut self, x: &Inputs<R, Self>, s: &[R], t: R, out: &mut [Estimate<R>]);
}

/// The window channels of the frame of `O`.
pub type Channels<R, O> = <<O as Observers<R>>::Frame as Frame<R>>::Channels;
/// The inputs of the frame of `O`.
pub type Inputs<R, O> = <<O as Observers<R>>::Frame as Frame<R>>::Inputs;
type F<R, O> = <O as Observers<R>>::Frame;

/// The bank of generated observers `O` on one shared window: one step advances them all,
/// integrated as one system so that the inputs at each time are computed once.
#[derive(Debug, Clone, Copy)]
pub struct Bank<R: Real, O: Observers<R>> {
    win: Window<R, Channels<R, O>>,
    /// The interpolation of the current interval (kept to be filled in place).
    pieces: Pieces<R, <F<R, O> as Frame<R>>::Pieces>,
    /// The inputs of the last estimate's sample, where the next interval starts.
    last: Inputs<R, O>,
    s: O::State,
    /// The compensation of the sum that integrates `s` ([`rk4_shared`]).
    comp: O::State,
    obs: O,
    /// Each observer's alarm decision (configuration: kept by a restart).
    alarms: O::Alarms,
}

impl<R: Real, O: Observers<R>> Bank<R, O> {
    /// Start on the first measurement at `t0`; the states no output measures start at 0. A
    /// wrong start of a state that an open-loop row integrates stays as an offset of the
    /// estimate: where the true state is known, use [`Bank::with_state`].
    pub fn new(
        t0: R,
        y: &<F<R, O> as Frame<R>>::Outputs,
        u: &<F<R, O> as Frame<R>>::Controls,
        signals: &<F<R, O> as Frame<R>>::Signals,
    ) -> Self {
        Self::with_state(t0, y, u, signals, &F::<R, O>::measured(y))
    }

    /// Start with x* = Φ(ρ₀)x₀ from the state estimate `x0` (the matched initial values of
    /// the paper), z = 0 and the regressor filters at rest.
    pub fn with_state(
        t0: R,
        y: &<F<R, O> as Frame<R>>::Outputs,
        u: &<F<R, O> as Frame<R>>::Controls,
        signals: &<F<R, O> as Frame<R>>::Signals,
        x0: &<F<R, O> as Frame<R>>::States,
    ) -> Self {
        Self::start(t0, y.as_ref(), u.as_ref(), signals.as_ref(), x0.as_ref())
    }

    fn start(t0: R, y: &[R], u: &[R], signals: &[R], x0: &[R]) -> Self {
        let win = Window::new(t0, y, u, signals);
        let mut s = O::State::filled(R::ZERO, 0);
        let obs = O::start(&win, x0, s.as_mut());
        let last = F::<R, O>::sample(&win, 0);
        let pieces = win.pieces(0, F::<R, O>::INTERPOLATED);
        Bank {
            win,
            pieces,
            last,
            s,
            comp: O::State::filled(R::ZERO, 0),
            obs,
            alarms: O::Alarms::filled(Alarm::off(), 0),
        }
    }

    /// Take the next sample, `dt` after the last; one estimate per fault, in the order of
    /// [`Observers::FAULTS`], each that of [`crate::LATENCY`] samples before.
    pub fn step(
        &mut self,
        y: &<F<R, O> as Frame<R>>::Outputs,
        u: &<F<R, O> as Frame<R>>::Controls,
        signals: &<F<R, O> as Frame<R>>::Signals,
        dt: R,
    ) -> O::Estimates {
        self.step_period(y, u, signals, Period::new(dt))
    }

    /// [`Bank::step`] with Δt to more than `R`'s precision: in f32, pass
    /// `Period::from_f64(1.0 / RATE)` where the sample period is not exact in f32 (5·10⁻⁵ s is
    /// not), so that an observer integrating an unbounded angle keeps it.
    pub fn step_period(
        &mut self,
        y: &<F<R, O> as Frame<R>>::Outputs,
        u: &<F<R, O> as Frame<R>>::Controls,
        signals: &<F<R, O> as Frame<R>>::Signals,
        dt: Period<R>,
    ) -> O::Estimates {
        let mut out = O::Estimates::filled(Estimate::default(), 0);
        self.advance(y.as_ref(), u.as_ref(), signals.as_ref(), dt, out.as_mut());
        out
    }

    fn advance(&mut self, y: &[R], u: &[R], signals: &[R], dt: Period<R>, out: &mut [Estimate<R>]) {
        self.win.push_period(y, u, signals, dt);
        let (j, end) = match interval(self.win.len()) {
            None => (0, None),
            Some(i) => (i + 1, self.integrate(i)),
        };
        let x = match end {
            Some(x) => F::<R, O>::with_u(x, &self.win, j),
            None => F::<R, O>::sample(&self.win, j),
        };
        self.last = x;
        let t = self.win.t(j);
        self.obs.estimate(&x, self.s.as_ref(), t, out);
        for (e, a) in out.iter_mut().zip(self.alarms.as_ref()) {
            e.alarm = a.decide(t, e.additive);
        }
    }

    /// Every observer over window interval `i` as one RK4 system; the inputs of its last
    /// stage, at sample `i + 1` (`None` only for a zero-substep frame).
    ///
    /// At the interval's end the pieces give the samples themselves, so the inputs there are
    /// those of sample `i + 1` with u held from sample `i` (the same values, without the
    /// interpolation).
    fn integrate(&mut self, i: usize) -> Option<Inputs<R, O>> {
        let win = &self.win;
        win.fill_pieces(i, F::<R, O>::INTERPOLATED, &mut self.pieces);
        let p = &self.pieces;
        let mut work = O::Work::filled(R::ZERO, 0);
        rk4_shared(
            (self.s.as_mut(), self.comp.as_mut()),
            work.as_mut(),
            (
                win.local(i),
                win.local(i + 1),
                F::<R, O>::SUBSTEPS,
                win.span(i + 1),
            ),
            Some(self.last),
            |tau, end| {
                if end {
                    F::<R, O>::with_u(F::<R, O>::sample(win, i + 1), win, i)
                } else {
                    F::<R, O>::at(win, p, tau, i)
                }
            },
            O::rate,
        )
    }

    /// Observer `i`'s state x*.
    pub fn state(&self, i: usize) -> &[R] {
        let s = self.s.as_ref();
        O::SLOTS
            .get(i)
            .and_then(|sl| s.get(sl.offset..sl.offset + sl.order))
            .unwrap_or(&[])
    }

    /// Observer `i`'s residual integral z = ∫r (NaN for no such observer).
    pub fn integral(&self, i: usize) -> R {
        let s = self.s.as_ref();
        O::SLOTS
            .get(i)
            .and_then(|sl| s.get(sl.offset + sl.order))
            .copied()
            .unwrap_or(R::NAN)
    }

    /// The observers (their estimators).
    pub fn observers(&self) -> &O {
        &self.obs
    }
}

impl<R: Real, O: Observers<R>> ObserverBank for Bank<R, O> {
    type Real = R;

    fn shape(&self) -> Shape {
        let (outputs, signals, inputs) = self.win.channels();
        Shape {
            outputs,
            inputs,
            signals,
            states: <F<R, O> as Frame<R>>::States::filled(R::ZERO, 0)
                .as_ref()
                .len(),
            observers: O::FAULTS.len(),
        }
    }

    fn fault(&self, i: usize) -> Option<&str> {
        O::FAULTS.get(i).copied()
    }

    fn restart(
        &mut self,
        t0: R,
        y: &[R],
        u: &[R],
        signals: &[R],
        x0: &[R],
    ) -> Result<(), ShapeError> {
        let shape = self.shape();
        shape.check(y.len(), u.len(), signals.len())?;
        shape.check_states(x0.len())?;
        let alarms = self.alarms;
        *self = Self::start(t0, y, u, signals, x0);
        self.alarms = alarms;
        Ok(())
    }

    fn step(
        &mut self,
        y: &[R],
        u: &[R],
        signals: &[R],
        dt: R,
        out: &mut [Estimate<R>],
    ) -> Result<(), ShapeError> {
        let shape = self.shape();
        shape.check(y.len(), u.len(), signals.len())?;
        shape.check_estimates(out.len())?;
        self.advance(y, u, signals, Period::new(dt), out);
        Ok(())
    }

    fn step_period(
        &mut self,
        y: &[R],
        u: &[R],
        signals: &[R],
        dt: Period<R>,
        out: &mut [Estimate<R>],
    ) -> Result<(), ShapeError> {
        let shape = self.shape();
        shape.check(y.len(), u.len(), signals.len())?;
        shape.check_estimates(out.len())?;
        self.advance(y, u, signals, dt, out);
        Ok(())
    }

    fn set_alarm(&mut self, observer: usize, alarm: Alarm<R>) -> Result<(), AlarmError> {
        let alarms = self.alarms.as_mut();
        let observers = alarms.len();
        let slot = alarms.get_mut(observer).ok_or(AlarmError::NoObserver {
            observer,
            observers,
        })?;
        *slot = alarm;
        Ok(())
    }

    fn alarm(&self, observer: usize) -> Option<Alarm<R>> {
        self.alarms.as_ref().get(observer).copied()
    }
}
