//! What a model file (or an option) says of a fault's residual feedback: closed-loop poles
//! or the gains themselves, and the syntax of their lists (`-90, -50+20i`; `1.372e-6, 0.033`).
//! Placing the gains is [`crate::design::feedback`]'s.

use num_complex::Complex64;

/// How the feedback of one observer is given: closed-loop poles, or the gains themselves.
#[derive(Debug, Clone, PartialEq)]
pub enum FeedbackSpec {
    /// Closed-loop poles (real or in conjugate pairs).
    Poles(Vec<Complex64>),
    /// Gains T₀ … T_v, or the single T of the proportional scheme.
    Gains(Vec<f64>),
}

impl FeedbackSpec {
    /// The number of poles or gains.
    pub fn len(&self) -> usize {
        match self {
            FeedbackSpec::Poles(p) => p.len(),
            FeedbackSpec::Gains(g) => g.len(),
        }
    }

    /// Whether no pole or gain is given.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An item of a comma-separated list of poles or gains that could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("item {position} `{item}`: {reason}")]
pub struct FeedbackParseError {
    /// 1-based position of the item in the list.
    pub position: usize,
    /// The offending item, trimmed.
    pub item: String,
    /// What is wrong with it.
    pub reason: String,
}

/// Parses comma-separated poles: reals (`-90`, `-9e1`) or complex numbers (`-50+20i`,
/// `-50 - 20j`, `-3i`, `-i`); whitespace is allowed around items and signs.
pub fn parse_poles(s: &str) -> Result<Vec<Complex64>, FeedbackParseError> {
    split_items(s)?
        .into_iter()
        .enumerate()
        .map(|(i, item)| parse_pole(i, item))
        .collect()
}

/// Parses pole number `index` (0-based) of a list: a real or complex number as in
/// [`parse_poles`].
pub fn parse_pole(index: usize, item: &str) -> Result<Complex64, FeedbackParseError> {
    parse_complex(item.trim()).map_err(|reason| FeedbackParseError {
        position: index + 1,
        item: item.trim().to_string(),
        reason,
    })
}

/// Parses comma-separated real gains (`1.372e-6, 3.704e-4, 0.033`).
pub fn parse_gains(s: &str) -> Result<Vec<f64>, FeedbackParseError> {
    split_items(s)?
        .into_iter()
        .enumerate()
        .map(|(i, item)| {
            parse_real(item).map_err(|reason| FeedbackParseError {
                position: i + 1,
                item: item.to_string(),
                reason,
            })
        })
        .collect()
}

fn split_items(s: &str) -> Result<Vec<&str>, FeedbackParseError> {
    if s.trim().is_empty() {
        return Err(FeedbackParseError {
            position: 1,
            item: String::new(),
            reason: "no values given".into(),
        });
    }
    let items: Vec<&str> = s.split(',').map(str::trim).collect();
    match items.iter().position(|x| x.is_empty()) {
        Some(i) => Err(FeedbackParseError {
            position: i + 1,
            item: String::new(),
            reason: "empty item (a doubled or trailing comma?)".into(),
        }),
        None => Ok(items),
    }
}

fn parse_number(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err("not a finite number".into()),
        Err(_) => Err("not a number".into()),
    }
}

fn parse_real(s: &str) -> Result<f64, String> {
    parse_number(s).map_err(|e| format!("{e} (expected e.g. -90, 0.033 or 1.372e-6)"))
}

/// A signed coefficient of `i`: `"+ 20"`, `"-"`, `"3.5"`; a bare sign means 1.
fn parse_imag_coeff(s: &str) -> Result<f64, String> {
    let s = s.trim();
    let (sign, rest) = match s.strip_prefix('-') {
        Some(r) => (-1.0, r.trim_start()),
        None => (1.0, s.strip_prefix('+').unwrap_or(s).trim_start()),
    };
    if rest.is_empty() {
        return Ok(sign);
    }
    if rest.starts_with(['+', '-']) {
        return Err("doubled sign in the imaginary part".into());
    }
    parse_number(rest).map(|x| sign * x)
}

fn parse_complex(s: &str) -> Result<Complex64, String> {
    let Some(body) = s.strip_suffix(['i', 'j', 'I', 'J']) else {
        return parse_number(s)
            .map(|x| Complex64::new(x, 0.0))
            .map_err(|e| {
                format!("{e} (expected a real pole like -90 or a complex one like -50+20i)")
            });
    };
    let bytes = body.as_bytes();
    // The real/imaginary split is the last sign that is not an exponent's.
    let split = (1..bytes.len()).rev().find(|&k| {
        matches!(bytes[k], b'+' | b'-')
            && !matches!(body[..k].trim_end().bytes().last(), Some(b'e' | b'E'))
    });
    let bad = |e: String| format!("{e} in a part of the complex number (expected e.g. -50+20i)");
    match split {
        Some(k) => {
            let re = parse_number(&body[..k]).map_err(bad)?;
            let im = parse_imag_coeff(&body[k..]).map_err(bad)?;
            Ok(Complex64::new(re, im))
        }
        None => Ok(Complex64::new(0.0, parse_imag_coeff(body).map_err(bad)?)),
    }
}
