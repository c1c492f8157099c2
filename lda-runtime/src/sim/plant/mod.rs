//! The actuator simulator: the model's state equation driven by known signals, the
//! controller's input and injected faults,
//!
//! ```text
//! ẋ = F(ρ)x + G(ρ)u + B(x, ρ) + Σ_j E_j(ρ) d_j,    d_j = r_j(x, ρ) · s_j(t),    y = Cx,
//! ```
//!
//! with ρ(t) the model's signals given as expressions of `t`, r_j the fault's regressor
//! and s_j(t) its physical size (eq. 3): the sum of the sizes of the [`FaultInjection`]s
//! of fault j that are on at t (on in `[start, end)`). Unknown inputs W w are not simulated.
//!
//! Every expression is compiled once ([`crate::eval`]) against one slot table
//! `[t, parameters, signals, states, inputs, named expressions, internal slots]`, with the
//! parameters substituted as numbers so that parameter-only parts fold to constants; the
//! compiled programs then become one graph of shared values ([`crate::eval::tape`]), a slot read
//! being the node that computes the slot, so that every distinct operation (`sin q3` in H,
//! h and M_E, the sin and cos of one argument) is done once per evaluation, as straight-line
//! code. Evaluation has two phases, with results bit-identical to evaluating each
//! expression as written:
//!
//! - the *time phase*, run only when t changes (twice per RK4 step: stages 2 and 3 share
//!   t + h/2, and stage 4's t + h is the next step's stage 1): the signals, the named
//!   expressions that depend on t only (H, h of the servo) and every maximal t-only
//!   subexpression of the others (the q3 terms of M_E, each distinct one once);
//! - the *stage phase*, per RK4 stage: the states and inputs, the remaining named
//!   expressions in their topological order (in segments between the `sign()`s, whose
//!   values are set between them: as written, frozen, or forced while sliding), then the
//!   sum of the nonzero entries of F, G, B and E (zero entries are skipped).
//!
//! Neither allocates. The scratch space lives in a `RefCell` inside the plant, so the
//! methods take `&self`; a plant is `Send`, not `Sync` (clone it for another thread).
//!
//! # Stepping across discontinuities
//!
//! [`Plant::rk4_step`] is classical RK4 with u held (zero-order hold). RK4 is fourth-order
//! only for a smooth right-hand side; across a switching of `sign(a)` (Coulomb friction at
//! a speed reversal) or a fault switching on, a fixed step is only first-order accurate,
//! with an error that depends erratically on where the switch falls in the step. The step
//! therefore locates its discontinuities:
//!
//! - fault windows: the step is split at every `start`/`end` inside it, and each piece
//!   uses the on/off pattern of its open interval (found at its midpoint);
//! - `sign()` switchings: every `sign(a)` in B, F, G, E, the regressors and the named
//!   expressions is evaluated in *frozen mode* during a step, `sign(a)` replaced by its
//!   value σ at the step start, so the right-hand side is smooth and RK4 is fourth-order.
//!   If some argument a ends the step with the opposite sign, the crossing time τ is found
//!   by the Illinois (modified regula falsi) iteration on τ ↦ a(RK4_σ(t₀, x₀, τ)) to a
//!   relative width of 1e-13 of the step; the step goes to the upper end of that bracket
//!   (strictly past the surface), σ is refreshed from the new state and the rest of the
//!   step follows. If another argument crossed earlier, the search restarts on the
//!   shorter interval.
//! - *sliding* (Filippov): where the argument is a state x_s (a speed under Coulomb
//!   friction) and, at the crossing, both fields f₊ (σ = +1) and f₋ (σ = −1) push it back,
//!   f₊,ₛ ≤ 0 ≤ f₋,ₛ, the friction holds it: the state is put on the surface (x_s = 0) and
//!   moves with ẋ = λ f₊ + (1 − λ) f₋, λ = f₋,ₛ / (f₋,ₛ − f₊,ₛ), so that ẋ_s = 0 (for
//!   friction, σ = 2λ − 1 is the friction torque that balances the others). It leaves
//!   when the exit function min(−f₊,ₛ, f₋,ₛ) crosses zero, located like a switching, to
//!   the side of the mean field. On the servo the motor sticks this way for about 14 ms
//!   at the speed reversal near t = 3.56 s, where plain RK4 chatters and loses its order.
//!
//! A step that starts with a `sign()` argument exactly 0 that is not a state held by
//! friction (e.g. at rest, or two at once) is a plain RK4 step with `sign()` evaluated at
//! each stage (`sign(0) = 0`), and so is the rest of a step after [`MAX_EVENTS`] located
//! switchings. Only one state slides at a time. Two crossings of the same argument within
//! one step, and discontinuities in t of the signal and size expressions themselves, are
//! not located. `tests/it/sim/plant.rs` shows the resulting convergence on the servo.

mod build;
mod code;
mod compile;
mod error;
mod faults;
mod integrate;
mod queries;
mod scratch;
mod stages;

pub use build::Plant;
pub use error::PlantError;
pub use faults::FaultInjection;
pub use integrate::MAX_EVENTS;
