//! A trajectory of the servo's samples to step generated observers on, without a plant:
//! smooth, with speed reversals (the friction switches), on the stack.

/// y = (a_g, a_m_dot, I), u, ρ = (q1, q1_dot, q3, q3_dot, q3_ddot) at time `t`.
pub fn sample(t: f64) -> ([f64; 3], [f64; 1], [f64; 5]) {
    let (a, w) = ((0.5 * t).sin(), 0.5 * (0.5 * t).cos());
    (
        [a, 100.0 * w, 6.8 * (3.0 * t).cos()],
        [0.3 * (2.0 * t).sin()],
        [
            (0.2 * t).sin(),
            0.2 * (0.2 * t).cos(),
            t.sin(),
            t.cos(),
            -t.sin(),
        ],
    )
}
