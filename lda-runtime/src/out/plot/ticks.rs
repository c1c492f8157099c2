//! Tick labels: as many decimals as an axis' tick spacing needs ([`tick_format`]), or three
//! significant digits ([`tick`]); exponent form for very small or large values.

/// Tick labels for an axis over `range`: as many decimals as its tick spacing needs
/// (trailing zeros dropped), in exponent form for very small or large values.
pub(super) fn tick_format(range: (f64, f64)) -> impl Fn(&f64) -> String {
    let step = (range.1 - range.0).abs() / 10.0;
    let m = range.0.abs().max(range.1.abs());
    let step_exp = if step > 0.0 && step.is_finite() {
        step.log10().floor() as i32
    } else {
        0
    };
    let sci = m.is_finite() && m > 0.0 && !(1e-3..1e5).contains(&m);
    move |&v: &f64| {
        if v == 0.0 || v.abs() < step * 1e-6 {
            return "0".into();
        }
        let trim = |s: String| -> String {
            if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            }
        };
        if sci {
            let e = v.abs().log10().floor() as i32;
            let p = (e - step_exp + 1).clamp(0, 6) as usize;
            let text = format!("{v:.p$e}");
            match text.split_once('e') {
                Some((mant, exp)) => format!("{}e{exp}", trim(mant.to_string())),
                None => text,
            }
        } else {
            let d = (1 - step_exp).clamp(0, 12) as usize;
            trim(format!("{v:.d$}"))
        }
    }
}

/// A tick label: three significant digits, in exponent form outside 10⁻³ to 10⁴.
pub(super) fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

#[cfg(test)]
mod tests {
    use super::tick_format;

    #[test]
    fn tick_labels_have_the_digits_their_spacing_needs() {
        let f = tick_format((-0.02, 0.02));
        assert_eq!(
            (f(&0.005), f(&-0.01), f(&0.0)),
            ("0.005".into(), "-0.01".into(), "0".into())
        );
        let f = tick_format((-5e-6, 3e-6));
        assert_eq!((f(&2e-6), f(&-1.5e-6)), ("2e-6".into(), "-1.5e-6".into()));
        let f = tick_format((-8000.0, 8000.0));
        assert_eq!(f(&6000.0), "6000");
    }
}
