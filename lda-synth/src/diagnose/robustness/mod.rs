//! What real sensors do to each fault-size estimate: a constant bias, white noise (and
//! quantisation as noise), a delay, and a wrong parameter, per observer and output.
//!
//! Along a point of a trajectory each observer with its feedback (eq. 15, 22–24) is linear in
//! its error $e = (x^{\ast} - \Phi x,\ z)$ and in the measurement error δy:
//! $$\dot e = A e + B\ \delta y + g, \qquad \delta\hat d = C e + D\ \delta y, \qquad \delta\hat\Delta = \delta\hat d/\psi,$$
//! with A, B the Jacobians of the observer's right-hand side (its B*, M*, P_x, P_y, the
//! feedback $k_p r + k_i z$, $r = N y - x^{\ast}_1$), C, D the identification law
//! ($\hat d = z/(f_v T_0)$ or $T r/f_v$) and g the forcing of a model error. Fault free the
//! error is zero, so these are exact to first order in the imperfections.
//!
//! - **A constant bias** b on output j: where A is Hurwitz, the estimate settles at the
//!   offset $(D_j - C A^{-1} B_j)\ b$. Where A is singular (a row without feedback,
//!   [`crate::design::OpenLoopRow`]) the error grows as $t\ v + w$ with $v \in \ker A$,
//!   $W^T v = W^T B_j b$ (W the left null space): the estimate drifts at $C v$ per second.
//! - **White noise** of σ per sample, held between samples: $e_{k+1} = A_d e_k + b_d w_k$ with
//!   $A_d = e^{A\Delta t}$, $b_d = \int_0^{\Delta t} e^{A\tau}d\tau\ B_j$, the discrete Lyapunov
//!   equation $P = A_d P A_d^T + b_d b_d^T$ (solved as a Kronecker system), and the estimate's
//!   RMS $\sqrt{C P C^T + D_j^2}$ per unit σ. Where A is singular the noise is integrated: a
//!   random walk of $|C v|\sqrt{\Delta t}$ per √s.
//! - **Quantisation** of step q is noise of σ = q/√12 (uniform, white while the signal moves
//!   more than a step per sample).
//! - **A delay** of one sample is the bias $-\dot y_j\Delta t$ at the point.
//! - **A parameter error**: a plant with $p(1 + 1\,\%)$ against an observer built for p forces
//!   $g = -\Phi\,(f(x, u; p') - f(x, u; p))$.
//!
//! The coefficients are frozen at the point, so Φ̇ = 0 there and the correction terms
//! $P_x x^{\ast} + P_y y$ of the exact observer vanish: along a trajectory they rescale the
//! open-loop rows slowly (O1's $-\dot H/H$, ≈ 0.2/s against poles at −90), which a frozen
//! analysis cannot and need not follow.
//!
//! A unit fault is the forcing $-\Phi E$; [`Local::constant`] of it is exactly 1 for every
//! observer (a test holds it), which checks signs and the law at once.

mod analysis;
mod degenerate;
mod linearize;
mod point;
mod response;

pub use analysis::{guard_gradient, local, robustness, RobustnessOptions};
pub use linearize::{Linearization, Local};
pub use point::{state_rate, At};

use indexmap::IndexMap;
use serde::Serialize;

/// Why the robustness of an observer cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobustnessError {
    /// An expression of the observer could not be evaluated at the point.
    #[error("observer {fault}: {message}")]
    Eval {
        /// Fault name.
        fault: String,
        /// What failed.
        message: String,
    },
    /// The observer has no feedback, so no error dynamics.
    #[error("observer {fault}: no feedback design ({reason})")]
    NoFeedback {
        /// Fault name.
        fault: String,
        /// Why ([`crate::design::ObserverDesign::missing_feedback`]).
        reason: String,
    },
    /// The model could not be evaluated at the point.
    #[error(transparent)]
    Input(#[from] crate::input::error::InputError),
}

/// The effect of a constant input on an estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Bias {
    /// The estimate settles at `gain` × the input.
    Offset {
        /// Per unit input.
        gain: f64,
    },
    /// The estimate drifts at `rate` × the input per second, integrated by `rows`.
    Drift {
        /// Per unit input, per second.
        rate: f64,
        /// The observer rows (1-based) that integrate it open loop.
        rows: Vec<usize>,
    },
    /// The error grows faster than linearly, or the loop is unstable.
    Unbounded,
}

impl Bias {
    fn scaled(self, s: f64) -> Bias {
        match self {
            Bias::Offset { gain } => Bias::Offset { gain: gain * s },
            Bias::Drift { rate, rows } => Bias::Drift {
                rate: rate * s,
                rows,
            },
            Bias::Unbounded => Bias::Unbounded,
        }
    }

    /// The error after `t` seconds of a unit input: |gain|, or |rate|·t.
    pub fn after(&self, t: f64) -> f64 {
        match self {
            Bias::Offset { gain } => gain.abs(),
            Bias::Drift { rate, .. } => rate.abs() * t,
            Bias::Unbounded => f64::INFINITY,
        }
    }
}

/// The effect of white noise on an estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Noise {
    /// A stationary error of `rms` per unit σ of the samples.
    Stationary {
        /// Per unit σ.
        rms: f64,
    },
    /// A random walk: after t seconds an RMS of `rms_per_sqrt_s`·√t per unit σ.
    RandomWalk {
        /// Per unit σ, per √s.
        rms_per_sqrt_s: f64,
    },
    /// Not bounded or not computable.
    Unbounded,
}

impl Noise {
    /// The RMS over `[0, t]` per unit σ (a random walk's RMS over its first t seconds is
    /// its value at t/√2).
    pub fn rms_over(&self, t: f64) -> f64 {
        match self {
            Noise::Stationary { rms } => *rms,
            Noise::RandomWalk { rms_per_sqrt_s } => rms_per_sqrt_s * (t / 2.0).sqrt(),
            Noise::Unbounded => f64::INFINITY,
        }
    }

    fn scaled(self, s: f64) -> Noise {
        match self {
            Noise::Stationary { rms } => Noise::Stationary { rms: rms * s },
            Noise::RandomWalk { rms_per_sqrt_s } => Noise::RandomWalk {
                rms_per_sqrt_s: rms_per_sqrt_s * s,
            },
            Noise::Unbounded => Noise::Unbounded,
        }
    }
}

/// What one output's imperfections do to one fault's size estimate (in the size's unit).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputEffect {
    /// A constant bias, per unit of the output.
    pub bias: Bias,
    /// The size estimate's RMS per unit σ of white noise at the sample rate (a random walk:
    /// its RMS over the horizon).
    pub noise_rms_per_unit: f64,
    /// The noise response itself.
    pub noise: Noise,
    /// One sample of delay at the point.
    pub delay_per_sample: Bias,
}

/// One observer's robustness at one point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultRobustness {
    /// Name of the physical size.
    pub size: String,
    /// Its unit.
    pub unit: String,
    /// The regressor ψ at the point (the size is d̂/ψ).
    pub regressor: f64,
    /// Per output.
    #[serde(flatten)]
    pub outputs: IndexMap<String, OutputEffect>,
    /// Per parameter: a plant whose parameter is 1 % larger than the observer's.
    pub parameters: IndexMap<String, Bias>,
}

/// The robustness of every observer of a design at one point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Robustness {
    /// Sample rate of the noise analysis (Hz).
    pub sample_rate: f64,
    /// Horizon of the random-walk RMS (s).
    pub horizon_s: f64,
    /// Per fault with an observer.
    #[serde(flatten)]
    pub faults: IndexMap<String, FaultRobustness>,
    /// Per fault whose robustness cannot be computed at this point: why, and what to set
    /// (a regressor ψ = 0 would turn every result into NaN or ∞).
    #[serde(skip_serializing_if = "IndexMap::is_empty")]
    pub not_computed: IndexMap<String, String>,
    /// What the point makes doubtful, e.g. an excitation below its threshold.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}
