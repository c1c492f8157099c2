//! One step of the servo's observer bank (the three fault observers O1, O2, O3 of section 5,
//! exact variant, advanced by one sample) three ways, side by side in one run:
//! `cargo bench --bench bank_step`.
//!
//! - `generated`: the module `lda_macros::observers!` emits from `models/servo.json`;
//! - `generated_drift_free`: the same with `identification = drift_free` (O1 and O2 with the
//!   sensitivity to a motor-speed bias beside them and the drift-free law; O3 unchanged);
//! - `runtime`: the generic `lda_runtime` observer (the design compiled at run time);
//! - `handwritten`: O1–O3 written by hand from the paper's formulas, with the model's
//!   parameters as constants, fixed-size arrays and no allocation: the physical limit of the
//!   same discretisation.
//!
//! The samples are recorded from a real run of `paper-constant` (1 s at 20 kHz, its three
//! faults moved into that second). Before timing, all three are run over the recording and
//! their estimates compared: the hand-written sizes must agree with the generated ones to
//! 1e-11 relative, the runtime's to 1e-12.

use criterion::{criterion_group, criterion_main, Criterion};
use lda_kernel::{Estimate, ObserverBank, Shape, ShapeError};
use lda_runtime::observe::bank::VariantBank;
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::run_with;
use lda_synth::{Analysis, Design, Model};
use std::hint::black_box;
use std::path::Path;
use std::sync::{Arc, Mutex};

mod gen {
    lda_macros::observers!("models/servo.json", module = servo);
}
use gen::servo;

mod gen_drift_free {
    lda_macros::observers!(
        "models/servo.json",
        identification = drift_free,
        module = servo
    );
}

/// The hand-written bank: O1, O2, O3 of the paper (eq. 9, 10 and the O3 block, with the
/// residual feedback of eq. 15, 22–24 and the identification of eq. 21, 25), for the servo of
/// section 5 (eq. 26, parameters of `models/servo.json`), exact variant (Φ̇x correction).
///
/// The discretisation is that of the generated code and of the runtime: a window of the last
/// `WINDOW` samples on the window's own clock (times since its oldest sample), one ENO piece
/// per channel and interval (`kernel::piece`), classical RK4 with one step of the pushed Δt
/// per sample interval and the state summed in two words, s + comp (`kernel::rk4_shared`: a
/// one-word sum leaves the open-loop rows a random walk of their rounding, 1e-10 N·m in d1),
/// the estimate three samples late (`kernel::interval`), the guarded division
/// (`kernel::Estimator`, `kernel::gate`).
///
/// What is hand-written is what an expert would write for firmware:
/// - one window for the three observers, holding only the channels they use (not `q1`);
/// - the exogenous part of every right-hand side (the channels, H, h, Ḣ, ḣ, M_E and the
///   terms built from them) is evaluated once per distinct time point of RK4 and shared by
///   the three observers: at the interval's ends the pieces interpolate through the samples
///   themselves (a Lagrange polynomial at one of its nodes is that node's value, exactly, in
///   floating point), so the left end is the right end of the previous step, kept, and the
///   right end serves the estimate too; the two RK4 midpoint stages share one evaluation.
///   Per step: 7 interpolations and 2 evaluations of eq. 26 (4 `sincos`, using
///   sin(a ± b) identities for the compound angles of M_E);
/// - the three observers integrated as one 15-state system by one `kernel::rk4_shared` call
///   (RK4 acts component-wise, so this is the same arithmetic as three calls).
mod hand {
    use lda_kernel::law::{additive, gate};
    use lda_kernel::math::sign;
    use lda_kernel::rk4::rk4_shared;
    use lda_kernel::window::{interval, piece, Basis};
    use lda_kernel::{Period, Piece, WINDOW};
    type Estimator = lda_kernel::Estimator<f64>;
    // (kernel::Basis: the Lagrange cubics of the window's stencils, as the generated code.)

    // --- Model parameters (models/servo.json, section 5) -------------------------------
    /// Transmission stiffness (N·m/rad).
    const C: f64 = 5.0;
    /// Gear ratio.
    const I_G: f64 = 100.0;
    /// Motor inertia (kg·m²).
    const J: f64 = 0.001;
    /// Armature inductance (H).
    const L: f64 = 0.0005;
    /// Armature resistance (Ω).
    const R: f64 = 0.5;
    /// Counter-EMF coefficient (V·s/rad).
    const K_W: f64 = 0.04;
    /// Torque coefficient (N·m/A).
    const K_M: f64 = 0.04;
    /// Amplifier gain.
    const K_U: f64 = 800.0;
    /// Viscous friction, gear output and motor (N·m·s/rad).
    const K_VG: f64 = 0.005;
    const K_VM: f64 = 0.005;
    /// Coulomb friction moments, gear and motor (N·m).
    const M_CFG0: f64 = 0.02;
    const M_CFM0: f64 = 0.02;
    /// Links 2, 3 and the load (eq. 26).
    const L2: f64 = 0.5;
    const L3: f64 = 0.5;
    const L2S: f64 = 0.2;
    const L3S: f64 = 0.2;
    const M2: f64 = 5.0;
    const M3: f64 = 5.0;
    const M_G: f64 = 5.0;
    const J_S2: f64 = 0.007;
    const J_S3: f64 = 0.005;
    const J_N2: f64 = 0.14;
    const J_N3: f64 = 0.2;
    const G: f64 = 9.81;

    // --- Eq. 26 in the form H = H0 + H1 cos q3, h = −H1 q̇3 sin q3 ------------------------
    /// First moment of link 3 and the load about joint 3: m3 l3* + m_g l3.
    const K3: f64 = M3 * L3S + M_G * L3;
    const H0: f64 =
        J_N2 + J_N3 + M2 * L2S * L2S + M3 * L3S * L3S + (M3 + M_G) * L2 * L2 + M_G * L3 * L3;
    const H1: f64 = 2.0 * L2 * K3;
    /// Coupling inertia H23 = J_n3 + m3 l3*² + m_g l3² + K3 l2 cos q3 (first term of M_E).
    const H23: f64 = J_N3 + M3 * L3S * L3S + M_G * L3 * L3;
    /// Gravity: g (m2 l2* + (m3 + m_g) l2) sin q2 + g K3 sin(q2 + q3).
    const G2: f64 = G * (M2 * L2S + (M3 + M_G) * L2);
    const G3: f64 = G * K3;
    /// Centrifugal: −½ [A2 sin 2q2 + A3 sin 2(q2+q3) + 2 l2 K3 sin(2q2+q3)] q̇1².
    const A2: f64 = J_N2 - J_S2 + M2 * L2S * L2S + (M3 + M_G) * L2 * L2;
    const A3: f64 = J_N3 - J_S3 + M3 * L3S * L3S + M_G * L3 * L3;

    // --- Feedback gains (eq. 27) ---------------------------------------------------------
    /// O1: the poles (−90, −90, −90), T01 s³ + T1 s² + T2 s + 1 = (1 + s/90)³.
    const T01: f64 = 1.0 / (90.0 * 90.0 * 90.0);
    const T1: f64 = 3.0 / (90.0 * 90.0);
    const T2: f64 = 3.0 / 90.0;
    /// O2: T02 s² + T3 s + 1 as printed.
    const T02: f64 = 2.564e-4;
    const T3: f64 = 0.033;
    /// O3: T4 as printed.
    const T4: f64 = 100.0;

    /// Samples kept (three before the interval, its two ends, three after).
    const W: usize = WINDOW;
    /// Channels kept: a_g, ȧ_m, I (the outputs y), q̇1, q3, q̇3, q̈3 (the signals but q1).
    const CH: usize = 7;
    /// Length of the joint state: O1 [x*₁, x*₂, x*₃, z, ψ_f, ψ_f', ψ_f''], O2 [x*₁, x*₂, z,
    /// ψ_f, ψ_f'], O3 [x*₁, z, ψ_f].
    const N: usize = 15;

    /// One estimate.
    #[derive(Debug, Clone, Copy, Default, PartialEq)]
    pub struct Est {
        /// d̂ (eq. 21 or T4 r).
        pub additive: f64,
        /// The physical size (eq. 25), held while not excited.
        pub size: f64,
        /// r = N y − x*₁.
        pub residual: f64,
        /// Whether the excitation sufficed (the size was not held).
        pub excited: bool,
    }

    /// Everything of the three right-hand sides that does not depend on the observer
    /// states, at one time point.
    ///
    /// Rounding: O1's row 2 and O2's row 1 are small differences of large terms (x*₃ ≈ 3·10³
    /// against c i_g²/H · a_g; x*₂ = −c/J a_m ≈ −2·10⁵ against c i_g/J a_g), so the sums are
    /// associated as in the generated code (and as the equations read: B* + M* y, then x*,
    /// then the feedback). Otherwise the estimates differ by round-off only (≈ 1e-14 N·m),
    /// which at a fault's onset, where the size is a few 1e-6, is more than 1e-9 of it.
    #[derive(Debug, Clone, Copy, Default)]
    struct Exo {
        a_g: f64,
        a_m_dot: f64,
        i: f64,
        /// H (eq. 26).
        h_big: f64,
        /// −M_E (eq. 26).
        neg_m_e: f64,
        /// Φ₂₁ = (k_vg + h)/H (O1's Φ, eq. 9, row 2).
        phi21: f64,
        /// −c i_g²/H · a_g (O1's M*, row 2).
        o1_m2: f64,
        /// Φ̇₂₁ a_g = (ḣ H − (k_vg + h) Ḣ)/H² · a_g: the P_y term of the Φ̇x correction, row 2.
        o1_corr2: f64,
        /// c i_g/H · ȧ_m (O1's M*, row 3).
        o1_m3: f64,
        /// −Ḣ/H: the correction of row 3, d(c i_g/H · a_m)/dt = c i_g/H ȧ_m − Ḣ/H x*₃.
        neg_hdot_h: f64,
        /// O2 row 1 without x*₂ and the feedback: B*₁ + M*₁ y =
        /// −M_cfm0 sign(ȧ_m)/J + (c i_g/J a_g − k_vm/J ȧ_m + k_m/J I).
        o2_row1: f64,
        /// ψ₂ = −sign(ȧ_m)/J (eq. 3, the regressor of d2).
        psi2: f64,
        /// O3 without the input and the feedback: M* y = −k_w/L ȧ_m − R/L I.
        o3_row1: f64,
    }

    impl Exo {
        /// At the channel values `v` = [a_g, ȧ_m, I, q̇1, q3, q̇3, q̈3].
        #[inline(always)]
        fn at(v: &[f64; CH]) -> Exo {
            let [a_g, a_m_dot, i, q1_dot, q3, q3_dot, q3_ddot] = *v;
            // q2 = a_g (the gear output angle is joint 2's angle).
            let (s2, c2) = libm::sincos(a_g);
            let (s3, c3) = libm::sincos(q3);
            let s23 = s2 * c3 + c2 * s3; // sin(q2 + q3)
            let c23 = c2 * c3 - s2 * s3; // cos(q2 + q3)
            let sin_2q2 = 2.0 * s2 * c2;
            let sin_2q23 = 2.0 * s23 * c23; // sin 2(q2 + q3)
            let sin_2q2_q3 = s2 * c23 + c2 * s23; // sin(2q2 + q3)
                                                  // Eq. 26.
            let h_big = H0 + H1 * c3;
            let h = -H1 * q3_dot * s3;
            let m_e = (H23 + 0.5 * H1 * c3) * q3_ddot - 0.5 * H1 * (q3_dot * q3_dot) * s3
                + G2 * s2
                + G3 * s23
                - 0.5 * (A2 * sin_2q2 + A3 * sin_2q23 + H1 * sin_2q2_q3) * (q1_dot * q1_dot);
            // Their time derivatives along the signals: Ḣ, ḣ.
            let h_big_dot = -H1 * s3 * q3_dot;
            let h_dot = -H1 * q3_dot * c3 * q3_dot - H1 * s3 * q3_ddot;
            let phi21_dot = (-K_VG * h_big_dot + h_big * h_dot - h * h_big_dot) / (h_big * h_big);
            Exo {
                a_g,
                a_m_dot,
                i,
                h_big,
                neg_m_e: -m_e,
                phi21: (K_VG + h) / h_big,
                o1_m2: -C * I_G * I_G / h_big * a_g,
                o1_corr2: phi21_dot * a_g,
                o1_m3: C * I_G / h_big * a_m_dot,
                neg_hdot_h: -h_big_dot / h_big,
                o2_row1: -M_CFM0 * sign(a_m_dot) / J
                    + (C * I_G / J * a_g + -K_VM / J * a_m_dot + K_M / J * i),
                psi2: -sign(a_m_dot) / J,
                o3_row1: -K_W / L * a_m_dot + -R / L * i,
            }
        }
    }

    /// The joint right-hand side of O1, O2, O3 at `e` with the input `u` held, state `s`.
    #[inline(always)]
    fn rhs(e: &Exo, u: f64, s: &[f64], out: &mut [f64]) {
        let (s, out) = (&s[..N], &mut out[..N]);
        // O1 (eq. 9 with the Φ̇x correction, feedback eq. 22: w₁₁ = T1/T01 r,
        // w₁₂ = T2/T01 r + ∫r/T01). x*₂ − Φ₂₁ a_g is the gear speed ȧ_g reconstructed
        // through [Φ; C]: the logic-dynamic argument of sign() in B*.
        let r1 = e.a_g - s[0];
        let a_g_dot = s[1] - e.phi21 * e.a_g;
        let sg = sign(a_g_dot);
        out[0] = a_g_dot + T1 / T01 * r1;
        out[1] = s[2]
            + ((e.neg_m_e - M_CFG0 * sg) / e.h_big + e.o1_m2)
            + e.o1_corr2
            + T2 / T01 * r1
            + s[3] / T01;
        out[2] = e.o1_m3 + e.neg_hdot_h * s[2];
        out[3] = r1; // z = ∫ r
                     // ψ_f = ψ/P(s), P = T01 s³ + T1 s² + T2 s + 1, ψ₁ = −sign(ȧ_g)/H (eq. 3).
        out[4] = s[5];
        out[5] = s[6];
        out[6] = (-sg / e.h_big - (s[4] + T2 * s[5] + T1 * s[6])) / T01;
        // O2 (eq. 10, feedback eq. 23: w₁₂ = T3/T02 r + ∫r/T02).
        let r2 = e.a_m_dot - s[7];
        out[7] = s[8] + e.o2_row1 + T3 / T02 * r2 + s[9] / T02;
        out[8] = -C / J * e.a_m_dot;
        out[9] = r2;
        // ψ_f = ψ/P(s), P = T02 s² + T3 s + 1.
        out[10] = s[11];
        out[11] = (e.psi2 - (s[10] + T3 * s[11])) / T02;
        // O3 (F* = 0, G* = k_u/L, M* = [0, −k_w/L, −R/L], feedback eq. 24: w = T4 r).
        let r3 = e.i - s[12];
        out[12] = K_U / L * u + e.o3_row1 + T4 * r3;
        out[13] = r3;
        // ψ_f = ψ/P(s), P = s/T4 + 1, ψ₃ = −I/L.
        out[14] = (-e.i / L - s[14]) / (1.0 / T4);
    }

    /// The last `W` samples of the channels used, with their times t = t_b + j Δt, their
    /// times on the window's own clock (since its oldest sample, as `kernel::Window::local`:
    /// the interpolation and RK4 run on it) and the Δt that ended each.
    #[derive(Debug, Clone, Copy)]
    struct Window {
        n: usize,
        t: [f64; W],
        local: [f64; W],
        span: [f64; W],
        v: [[f64; W]; CH],
        u: [f64; W],
        base: f64,
        dt: f64,
        count: u64,
    }

    impl Window {
        #[inline(always)]
        fn put(&mut self, (t, dt): (f64, f64), y: &[f64; 3], u: f64, rho: &[f64; 5]) {
            let j = self.n;
            self.t[j] = t;
            self.local[j] = if j == 0 { 0.0 } else { self.local[j - 1] + dt };
            self.span[j] = dt;
            let v = [y[0], y[1], y[2], rho[1], rho[2], rho[3], rho[4]];
            for (c, x) in v.into_iter().enumerate() {
                self.v[c][j] = x;
            }
            self.u[j] = u;
            self.n += 1;
        }

        #[inline(always)]
        fn sample(&self, j: usize) -> [f64; CH] {
            core::array::from_fn(|c| self.v[c][j])
        }

        #[inline(always)]
        fn settle(&mut self) {
            if self.n < W {
                return;
            }
            let origin = self.local[1];
            for j in 0..W - 1 {
                self.t[j] = self.t[j + 1];
                self.local[j] = self.local[j + 1] - origin;
                self.span[j] = self.span[j + 1];
                self.u[j] = self.u[j + 1];
                for c in 0..CH {
                    self.v[c][j] = self.v[c][j + 1];
                }
            }
            self.n -= 1;
        }
    }

    /// The three observers and their shared window.
    #[derive(Debug, Clone, Copy)]
    pub struct Bank {
        win: Window,
        s: [f64; N],
        /// The low word of `s` (the kernel's two-word sum, `rk4_shared`).
        comp: [f64; N],
        est: [Estimator; 3],
        /// The exogenous terms at the newest sample whose interval end has been integrated
        /// to (window sample `i + 1` of the last step, sample 0 before the first).
        node: Exo,
    }

    impl Bank {
        /// Start on the first sample (time `t0`) with the known plant state `x0`: x* = Φ(ρ₀)x₀,
        /// z = 0, the regressor filters at rest on ψ(0) (the matched initial values of
        /// section 4).
        pub fn new(t0: f64, y: &[f64; 3], u: &[f64; 1], rho: &[f64; 5], x0: &[f64; 5]) -> Self {
            let mut win = Window {
                n: 0,
                t: [0.0; W],
                local: [0.0; W],
                span: [f64::NAN; W],
                v: [[0.0; W]; CH],
                u: [0.0; W],
                base: t0,
                dt: f64::NAN,
                count: 0,
            };
            win.put((t0, f64::NAN), y, u[0], rho);
            let node = Exo::at(&win.sample(0));
            let mut s = [0.0; N];
            // O1: Φ (eq. 9) on x0.
            s[0] = x0[0];
            s[1] = node.phi21 * x0[0] + x0[1];
            s[2] = C * I_G / node.h_big * x0[2];
            s[4] = -sign(s[1] - node.phi21 * x0[0]) / node.h_big;
            // O2: Φ (eq. 10) on x0.
            s[7] = x0[3];
            s[8] = -C / J * x0[2];
            s[10] = -sign(x0[3]) / J;
            // O3: Φ = [0 0 0 0 1].
            s[12] = x0[4];
            s[14] = -x0[4] / L;
            Bank {
                win,
                s,
                comp: [0.0; N],
                est: [
                    Estimator::new(0.02, 0.1),
                    Estimator::new(2.0, 0.1),
                    Estimator::new(0.05, 0.03),
                ],
                node,
            }
        }

        /// Take the next sample, `dt` after the last; the estimates of the sample `LATENCY`
        /// before (of sample 0 while the window fills).
        #[inline]
        pub fn step(&mut self, y: &[f64; 3], u: &[f64; 1], rho: &[f64; 5], dt: f64) -> [Est; 3] {
            let w = &mut self.win;
            if dt != w.dt {
                w.base = w.t[w.n - 1];
                w.dt = dt;
                w.count = 0;
            }
            w.count += 1;
            let t = w.base + w.count as f64 * dt;
            w.put((t, dt), y, u[0], rho);
            let out = match interval(w.n) {
                None => self.estimate(0),
                Some(i) => {
                    let w = &self.win;
                    let ts = &w.local[..w.n];
                    let (t0, t1) = (ts[i], ts[i + 1]);
                    let pieces: [Piece<f64>; CH] =
                        core::array::from_fn(|c| piece(ts, &w.v[c][..w.n], i));
                    let basis = Basis::new(ts, i);
                    let at = |tau: f64| {
                        let x = basis.nodes(tau);
                        Exo::at(&core::array::from_fn(|c| {
                            basis.value(pieces[c], &x, tau, &w.v[c][..w.n])
                        }))
                    };
                    // The interval's right end: the samples themselves (the left one is
                    // `self.node`, kept from the last step).
                    let ends = Exo::at(&w.sample(i + 1));
                    let u_i = w.u[i];
                    let mut work = [0.0; 5 * N];
                    rk4_shared(
                        (&mut self.s, &mut self.comp),
                        &mut work,
                        (t0, t1, 1, Period::new(w.span[i + 1])),
                        Some(self.node),
                        |tau, end| if end { ends } else { at(tau) },
                        |e: &Exo, s, out| rhs(e, u_i, s, out),
                    );
                    self.node = ends;
                    self.estimate(i + 1)
                }
            };
            self.win.settle();
            out
        }

        /// The estimates with the states at window sample `j`, whose exogenous terms are
        /// `self.node`.
        #[inline(always)]
        fn estimate(&mut self, j: usize) -> [Est; 3] {
            let (e, s, t) = (&self.node, &self.s, self.win.t[j]);
            // O1: d̂₁ = ∫r/(f_v T01) (eq. 21), ΔM_cfg0 = d̂₁/ψ₁ (eq. 25, read as the gear's:
            // −H sign(ȧ_g) d̂₁), ψ₁ by its lag-matched filter.
            let r1 = e.a_g - s[0];
            let d1 = additive(true, T01, 1.0, r1, s[3]);
            let a_g_dot = s[1] - e.phi21 * e.a_g;
            let psi1 = -sign(a_g_dot) / e.h_big;
            let exc1 = gate(a_g_dot, psi1, s[4]);
            let (size1, ok1) = self.est[0].update(t, d1, s[4], exc1);
            // O2: d̂₂ = ∫r/(f_v T02), ΔM_cfm0 = −J sign(ȧ_m) d̂₂.
            let r2 = e.a_m_dot - s[7];
            let d2 = additive(true, T02, 1.0, r2, s[9]);
            let exc2 = gate(e.a_m_dot, e.psi2, s[10]);
            let (size2, ok2) = self.est[1].update(t, d2, s[10], exc2);
            // O3: d̂₃ = T4 r, ΔR = −L T4 r/I (eq. 25).
            let r3 = e.i - s[12];
            let d3 = additive(false, T4, 1.0, r3, s[13]);
            let exc3 = gate(e.i, -e.i / L, s[14]);
            let (size3, ok3) = self.est[2].update(t, d3, s[14], exc3);
            [
                Est {
                    additive: d1,
                    size: size1,
                    residual: r1,
                    excited: ok1,
                },
                Est {
                    additive: d2,
                    size: size2,
                    residual: r2,
                    excited: ok2,
                },
                Est {
                    additive: d3,
                    size: size3,
                    residual: r3,
                    excited: ok3,
                },
            ]
        }
    }
}

/// The samples of one run and the plant's initial state.
#[derive(Default)]
struct Recording {
    x0: Vec<f64>,
    samples: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

/// A bank that only records what the run loop gives it.
struct Recorder(Arc<Mutex<Recording>>, Shape);

impl ObserverBank for Recorder {
    type Real = f64;

    fn shape(&self) -> Shape {
        self.1
    }

    fn fault(&self, _: usize) -> Option<&str> {
        None
    }

    fn restart(
        &mut self,
        _t0: f64,
        y: &[f64],
        u: &[f64],
        rho: &[f64],
        x0: &[f64],
    ) -> Result<(), ShapeError> {
        let Ok(mut r) = self.0.lock() else {
            return Ok(());
        };
        r.x0 = x0.to_vec();
        r.samples = vec![(y.to_vec(), u.to_vec(), rho.to_vec())];
        Ok(())
    }

    fn step(
        &mut self,
        y: &[f64],
        u: &[f64],
        rho: &[f64],
        _dt: f64,
        _out: &mut [Estimate<f64>],
    ) -> Result<(), ShapeError> {
        if let Ok(mut r) = self.0.lock() {
            r.samples.push((y.to_vec(), u.to_vec(), rho.to_vec()));
        }
        Ok(())
    }
}

/// The first `N` values of `v`.
fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    core::array::from_fn(|i| v.get(i).copied().unwrap_or(f64::NAN))
}

/// The recorded samples as the arrays of generated code (times t = k·dt from 0).
struct Data {
    dt: f64,
    x0: [f64; servo::NX],
    y: Vec<[f64; servo::NY]>,
    u: Vec<[f64; servo::NU]>,
    rho: Vec<[f64; servo::NR]>,
}

impl Data {
    fn len(&self) -> usize {
        self.y.len()
    }
    fn generated(&self) -> servo::Bank {
        servo::Bank::with_state(0.0, &self.y[0], &self.u[0], &self.rho[0], &self.x0)
    }
    fn generated_drift_free(&self) -> gen_drift_free::servo::Bank {
        gen_drift_free::servo::Bank::with_state(0.0, &self.y[0], &self.u[0], &self.rho[0], &self.x0)
    }
    fn handwritten(&self) -> hand::Bank {
        hand::Bank::new(0.0, &self.y[0], &self.u[0], &self.rho[0], &self.x0)
    }
    fn runtime(&self, d: &Design) -> RuntimeBank {
        let mut b = RuntimeBank::new(d, Variant::Exact, 1).expect("observers");
        b.restart(0.0, &self.y[0], &self.u[0], &self.rho[0], &self.x0)
            .expect("restart");
        b
    }
}

fn record(root: &Path) -> (Data, Design) {
    let mut s =
        Scenario::from_file(&root.join("models/scenarios/paper-constant.json")).expect("scenario");
    s.duration = 1.0;
    s.variants = vec![Variant::Exact];
    // Move the three faults into the recorded second so that every size is exercised.
    for (f, start) in s.faults.iter_mut().zip([0.2, 0.4, 0.6]) {
        f.start = start;
        f.end = 2.0;
    }
    let model = Model::from_file(&s.model).expect("model");
    let d = Design::new(&Analysis::of(&model).expect("analysis")).expect("design");
    let rec = Arc::new(Mutex::new(Recording::default()));
    let shape = Shape {
        outputs: model.p(),
        inputs: model.inputs.len(),
        signals: model.signals.len(),
        states: model.n(),
        observers: 0,
    };
    let mut banks = vec![VariantBank::new(
        Variant::Exact,
        Recorder(rec.clone(), shape),
    )];
    run_with(&s, &model, &mut banks, &mut |_| {}).expect("run");
    drop(banks);
    let Recording { x0, samples } = Arc::try_unwrap(rec)
        .ok()
        .and_then(|m| m.into_inner().ok())
        .expect("recorder");
    let data = Data {
        dt: 1.0 / s.sample_rate,
        x0: arr(&x0),
        y: samples.iter().map(|p| arr(&p.0)).collect(),
        u: samples.iter().map(|p| arr(&p.1)).collect(),
        rho: samples.iter().map(|p| arr(&p.2)).collect(),
    };
    (data, d)
}

/// Over the samples where |b| > `floor`: the largest |a − b|/|b| (with its sample) and the
/// largest |a − b|/max(`rel`·|b|, `abs`) (≤ 1: within the tolerance); and the largest
/// |a − b| over all samples.
fn worst(a: &[f64], b: &[f64], floor: f64, rel: f64, abs: f64) -> (f64, usize, f64, f64) {
    let mut w = (0.0, 0, 0.0, 0.0);
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        if x == y {
            continue;
        }
        let diff = (x - y).abs();
        w.2 = f64::max(w.2, diff);
        if y.abs() <= floor {
            continue;
        }
        let r = diff / y.abs();
        if r > w.0 || r.is_nan() {
            (w.0, w.1) = (r, k);
        }
        let q = diff / (rel * y.abs()).max(abs);
        if q > w.3 || q.is_nan() {
            w.3 = q;
        }
    }
    w
}

/// Sizes and excitation flags of one bank over the recording, per observer.
type Run = (Vec<Vec<f64>>, Vec<Vec<bool>>);

fn run_bank<F: FnMut(usize) -> [(f64, bool); 3]>(n: usize, mut step: F) -> Run {
    let (mut sizes, mut flags) = (vec![vec![0.0; n]; 3], vec![vec![false; n]; 3]);
    for k in 1..n {
        for (o, (size, excited)) in step(k).into_iter().enumerate() {
            sizes[o][k] = size;
            flags[o][k] = excited;
        }
    }
    (sizes, flags)
}

/// Runs the banks over the recording and checks that they agree with the generated one.
///
/// The generated and runtime banks share the kernel and the order of every operation: they
/// must agree to 1e-12 relative. The hand-written bank computes the same observers with its
/// own arithmetic (the sine identities, its own grouping of the exogenous terms) on the same
/// clock and two-word state sum: its sizes must agree to 1e-11 relative where |size| > 1e-6
/// (7.7e-13 measured; a one-word sum or absolute times give 7e-8 to 8e-6).
fn check(data: &Data, d: &Design) {
    let n = data.len();
    let (y, u, rho, dt) = (&data.y, &data.u, &data.rho, data.dt);
    let mut g = data.generated();
    let generated = run_bank(n, |k| {
        g.step(&y[k], &u[k], &rho[k], dt)
            .map(|e| (e.size, e.excited))
    });
    let mut h = data.handwritten();
    let hand = run_bank(n, |k| {
        h.step(&y[k], &u[k], &rho[k], dt)
            .map(|e| (e.size, e.excited))
    });
    let mut r = data.runtime(d);
    let runtime = run_bank(n, |k| {
        let mut e = [Estimate::default(); 3];
        r.step(&y[k], &u[k], &rho[k], dt, &mut e).expect("estimate");
        e.map(|e| (e.size, e.excited))
    });
    eprintln!("bank_step: agreement over {n} samples (1 s at 20 kHz, faults from 0.2/0.4/0.6 s):");
    for (o, fault) in servo::FAULTS.iter().enumerate() {
        let reference = &generated.0[o];
        let seen = reference.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(
            seen > 1e-3,
            "{fault}: the generated observer never estimates"
        );
        eprintln!("  {fault} (max |size| {seen:.3e}) against generated:");
        for (name, other, rel_tol, abs_tol) in [
            ("handwritten", &hand, 1e-11, 0.0),
            ("runtime", &runtime, 1e-12, 0.0),
        ] {
            let (rel, k, abs, ratio) = worst(&other.0[o], reference, 1e-6, rel_tol, abs_tol);
            let flags = other.1[o]
                .iter()
                .zip(&generated.1[o])
                .filter(|(a, b)| a != b)
                .count();
            eprintln!(
                "    {name:<36} worst rel {rel:.3e} (sample {k}, size {:.3e}), worst abs \
                 {abs:.3e}, {:.3} of the tolerance, {flags} excitation-flag differences",
                reference[k], ratio
            );
            assert!(
                ratio <= 1.0,
                "{fault}: {name} sizes differ by more than {rel_tol:e} relative / {abs_tol:e} \
                 absolute (worst relative {rel:.3e} at sample {k}: {} vs {})",
                other.0[o][k],
                reference[k]
            );
            assert_eq!(flags, 0, "{fault}: {name} excitation flags differ");
        }
    }
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (data, d) = record(root);
    check(&data, &d);
    let n = data.len();

    let mut group = c.benchmark_group("bank_step");
    {
        let (mut bank, mut k) = (data.generated(), 1);
        group.bench_function("generated", |b| {
            b.iter(|| {
                if k == n {
                    (bank, k) = (data.generated(), 1);
                }
                let e = bank.step(
                    black_box(&data.y[k]),
                    black_box(&data.u[k]),
                    black_box(&data.rho[k]),
                    black_box(data.dt),
                );
                k += 1;
                black_box(e)
            })
        });
    }
    {
        let (mut bank, mut k) = (data.generated_drift_free(), 1);
        group.bench_function("generated_drift_free", |b| {
            b.iter(|| {
                if k == n {
                    (bank, k) = (data.generated_drift_free(), 1);
                }
                let e = bank.step(
                    black_box(&data.y[k]),
                    black_box(&data.u[k]),
                    black_box(&data.rho[k]),
                    black_box(data.dt),
                );
                k += 1;
                black_box(e)
            })
        });
    }
    {
        let (mut bank, mut k) = (data.runtime(&d), 1);
        group.bench_function("runtime", |b| {
            b.iter(|| {
                if k == n {
                    (bank, k) = (data.runtime(&d), 1);
                }
                let mut e = [Estimate::default(); 3];
                let ok = bank.step(
                    black_box(&data.y[k]),
                    black_box(&data.u[k]),
                    black_box(&data.rho[k]),
                    black_box(data.dt),
                    &mut e,
                );
                k += 1;
                black_box((ok, e))
            })
        });
    }
    {
        let (mut bank, mut k) = (data.handwritten(), 1);
        group.bench_function("handwritten", |b| {
            b.iter(|| {
                if k == n {
                    (bank, k) = (data.handwritten(), 1);
                }
                let e = bank.step(
                    black_box(&data.y[k]),
                    black_box(&data.u[k]),
                    black_box(&data.rho[k]),
                    black_box(data.dt),
                );
                k += 1;
                black_box(e)
            })
        });
    }
    group.finish();
    if std::env::var_os("BANK_STEP_PARTS").is_some() {
        parts(c, &data);
    }
}

/// With `BANK_STEP_PARTS=1`: the primitives a bank step is made of, one call each, to account
/// for the difference between the generated and the hand-written step (not part of the
/// default run).
fn parts(c: &mut Criterion, data: &Data) {
    use lda_kernel::window::{piece, Basis};
    let k = data.len() / 2;
    let ts: [f64; 8] = core::array::from_fn(|j| (k + j) as f64 * data.dt);
    let vs: [f64; 8] = core::array::from_fn(|j| data.y[k + j][1]);
    let mid = 0.5 * (ts[3] + ts[4]);
    let mut win = servo::Window::new(ts[0], &data.y[k], &data.u[k], &data.rho[k]);
    for j in 1..8 {
        win.push(&data.y[k + j], &data.u[k + j], &data.rho[k + j], data.dt);
    }
    let mut group = c.benchmark_group("bank_step_parts");
    let x = data.rho[k][2];
    group.bench_function("libm_sin", |b| b.iter(|| libm::sin(black_box(x))));
    group.bench_function("libm_sincos", |b| b.iter(|| libm::sincos(black_box(x))));
    group.bench_function("piece", |b| {
        b.iter(|| piece(black_box(&ts), black_box(&vs), 3))
    });
    let p = piece(&ts, &vs, 3);
    group.bench_function("basis_new", |b| b.iter(|| Basis::new(black_box(&ts), 3)));
    let basis = Basis::new(&ts, 3);
    group.bench_function("basis_value", |b| {
        b.iter(|| {
            let x = basis.nodes(black_box(mid));
            basis.value(black_box(p), &x, mid, black_box(&vs))
        })
    });
    group.bench_function("generated_pieces_8ch", |b| {
        b.iter(|| black_box(&win).pieces::<[lda_kernel::Piece<f64>; 8]>(black_box(3), &[true; 8]))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
