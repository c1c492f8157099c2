//! The servo loop the paper leaves out: the joint must follow q₂ = sin 0.5t, and u is the
//! amplifier input (k_u = 800), so a position controller is needed.
//!
//! A digital cascade at the sensor rate, from measured outputs (a_g, ȧ_m, I) and the known
//! signals only, with zero-order hold:
//! - **position (computed torque)**: the desired joint acceleration
//!   $a^{\ast} = \ddot q_r + k_d(\dot q_r - \dot a_m/i_g) + k_p(q_r - a_g)$ — damping from the
//!   motor speed, which is collocated with the torque and so does not excite the torsional
//!   mode — gives the link torque $H a^{\ast} + (k_{vg} + h)\dot a_m/i_g + M_E$ and the motor
//!   torque $\tau = (\ldots)/i_g + J i_g a^{\ast} + k_{vm}\dot a_m$, so $I_r = \tau / k_m$;
//! - **current**: $u = (R I_r + k_w \dot a_m + k_c R (I_r - I))/k_u$, feed-forward of the
//!   armature equation plus a proportional correction; with the 1 ms sample and the
//!   L/R = 1 ms electrical time constant the discrete current loop has its pole at
//!   $e^{-1} - (1 - e^{-1})k_c$, stable for $k_c < 2.16$.

use super::controller::{Controller, ControllerError, ServoSummary};
use crate::eval::{compile, load, Derived, Program, Slots};
use lda_synth::lang::expr::Expr;
use lda_synth::Model;

/// Gains and reference of the servo controller, as read from a scenario file
/// ([`crate::sim::control::RawController`]).
#[derive(Debug, Clone)]
pub struct ServoGains {
    /// Reference joint angle q_r(t).
    pub reference: String,
    /// Its derivative.
    pub reference_dot: String,
    /// Its second derivative.
    pub reference_ddot: String,
    /// Position gain k_p (1/s²).
    pub kp: f64,
    /// Speed gain k_d (1/s).
    pub kd: f64,
    /// Current-loop gain k_c (1).
    pub kc: f64,
}

impl ServoGains {
    /// The gains are finite, k_p, k_d ≥ 0 and 0 ≤ k_c < 2.16, the references parse and use
    /// only `t`; (field, message, column in the expression) otherwise.
    pub fn validate(&self) -> Result<(), (&'static str, String, Option<usize>)> {
        for (f, v) in [("kp", self.kp), ("kd", self.kd), ("kc", self.kc)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((
                    f,
                    format!(
                        "must be a finite number ≥ 0, got {}",
                        lda_synth::input::number::Num(v)
                    ),
                    None,
                ));
            }
        }
        if self.kc >= 2.16 {
            return Err((
                "kc",
                format!(
                    "{} makes the 1 ms current loop unstable (k_c < 2.16)",
                    self.kc
                ),
                None,
            ));
        }
        for (f, s) in [
            ("reference", &self.reference),
            ("reference_dot", &self.reference_dot),
            ("reference_ddot", &self.reference_ddot),
        ] {
            let e = Expr::parse(s).map_err(|e| (f, e.message, Some(e.column)))?;
            if let Some(n) = e.names().into_iter().find(|n| n != "t") {
                let column = lda_synth::lang::expr::name_column(s, &n);
                return Err((f, format!("`{n}`: the reference may use only `t`"), column));
            }
        }
        Ok(())
    }
}

/// The compiled controller.
#[derive(Debug, Clone)]
pub struct Servo {
    gains: ServoGains,
    refs: [Program; 3],
    slots: Slots,
    values: Vec<f64>,
    derived: Derived,
    signals: Vec<usize>,
    outputs: Vec<usize>,
    at: Names,
    /// The states a_g and I, and the amplifier gain k_u, for the plant summary.
    summary: (usize, usize, f64),
    peaks: Peaks,
}

/// Running maxima and sums of [`Servo::observe`].
#[derive(Debug, Clone, Copy, Default)]
struct Peaks {
    u: f64,
    current: f64,
    error_sq: f64,
    error_max: f64,
    errors: usize,
}

#[derive(Debug, Clone, Copy)]
struct Names {
    a_g: usize,
    a_m_dot: usize,
    current: usize,
    h_big: usize,
    h_small: usize,
    m_e: usize,
    i_g: usize,
    j: usize,
    k_m: usize,
    k_w: usize,
    k_vg: usize,
    k_vm: usize,
    r: usize,
    k_u: usize,
}

impl Servo {
    /// Build the controller for `model` (parameters, signals, outputs, named expressions).
    ///
    /// # Errors
    /// A name the controller reads is not in the model.
    pub fn new(model: &Model, gains: &ServoGains) -> Result<Servo, ControllerError> {
        let mut slots = Slots::new();
        slots.add("t");
        let mut values = vec![0.0];
        for q in &model.parameters {
            slots.add(&q.name);
            values.push(q.value);
        }
        let signals = slots.add_all(model.signals.iter().map(|q| q.name.as_str()));
        let outputs = slots.add_all(model.outputs.iter().map(String::as_str));
        let derived = Derived::new(
            model
                .expressions
                .iter()
                .map(|e| (e.name.as_str(), &e.entry.expr)),
            &mut slots,
        );
        values.resize(slots.len(), 0.0);
        let get = |n: &str| {
            slots
                .get(n)
                .ok_or_else(|| ControllerError::Missing(n.into()))
        };
        let at = Names {
            a_g: get("a_g")?,
            a_m_dot: get("a_m_dot")?,
            current: get("I")?,
            h_big: get("H")?,
            h_small: get("h")?,
            m_e: get("M_E")?,
            i_g: get("i_g")?,
            j: get("J")?,
            k_m: get("k_m")?,
            k_w: get("k_w")?,
            k_vg: get("k_vg")?,
            k_vm: get("k_vm")?,
            r: get("R")?,
            k_u: get("k_u")?,
        };
        let program = |s: &str| -> Result<Program, ControllerError> {
            let e = Expr::parse(s).map_err(|_| ControllerError::Missing(s.into()))?;
            compile(&e, &slots).map_err(|u| ControllerError::Missing(u.name))
        };
        let refs = [
            program(&gains.reference)?,
            program(&gains.reference_dot)?,
            program(&gains.reference_ddot)?,
        ];
        let state = |n: &str| {
            model
                .state_index(n)
                .ok_or_else(|| ControllerError::Missing(n.into()))
        };
        let k_u = values[at.k_u];
        let summary = (state("a_g")?, state("I")?, k_u);
        Ok(Servo {
            gains: gains.clone(),
            refs,
            slots,
            values,
            derived,
            signals,
            outputs,
            at,
            summary,
            peaks: Peaks::default(),
        })
    }

    /// u at time t from the measured outputs and the signals (model order).
    pub fn control_u(&mut self, t: f64, y: &[f64], signals: &[f64]) -> f64 {
        self.values[0] = t;
        load(&mut self.values, &self.signals, signals);
        load(&mut self.values, &self.outputs, y);
        self.derived.refresh(&mut self.values);
        let v = |i: usize| self.values[i];
        let a = self.at;
        let [q, qd, qdd] = [0, 1, 2].map(|i| self.refs[i].eval(&self.values));
        let (i_g, speed) = (v(a.i_g), v(a.a_m_dot));
        let g = &self.gains;
        let acc = qdd + g.kd * (qd - speed / i_g) + g.kp * (q - v(a.a_g));
        let link = v(a.h_big) * acc + (v(a.k_vg) + v(a.h_small)) * speed / i_g + v(a.m_e);
        let torque = link / i_g + v(a.j) * i_g * acc + v(a.k_vm) * speed;
        let i_ref = torque / v(a.k_m);
        let r = v(a.r);
        (r * i_ref + v(a.k_w) * speed + g.kc * r * (i_ref - v(a.current))) / v(a.k_u)
    }

    /// The names the controller reads, for reports.
    pub fn slots(&self) -> &Slots {
        &self.slots
    }
}

impl Controller for Servo {
    fn control(&mut self, t: f64, y: &[f64], signals: &[f64], u: &mut [f64]) {
        let v = self.control_u(t, y, signals);
        if let Some(u0) = u.first_mut() {
            *u0 = v;
        }
    }

    /// Peak current and amplifier input; the tracking error of the joint angle after the
    /// first second.
    fn observe(&mut self, t: f64, x: &[f64], u: &[f64]) {
        let (a_g, current, _) = self.summary;
        let p = &mut self.peaks;
        let peak = |a: f64, v: f64| a.max(v.abs());
        p.u = peak(p.u, u.first().copied().unwrap_or(f64::NAN));
        p.current = peak(p.current, x.get(current).copied().unwrap_or(f64::NAN));
        if t >= 1.0 {
            self.values[0] = t;
            let e = self.refs[0].eval(&self.values) - x.get(a_g).copied().unwrap_or(f64::NAN);
            p.error_sq += e * e;
            p.error_max = peak(p.error_max, e);
            p.errors += 1;
        }
    }

    fn servo_summary(&self) -> Option<ServoSummary> {
        let p = &self.peaks;
        Some(ServoSummary {
            peak_current: p.current,
            peak_voltage: p.u * self.summary.2,
            peak_u: p.u,
            tracking_rms: (p.error_sq / p.errors.max(1) as f64).sqrt(),
            tracking_max: p.error_max,
        })
    }
}
