//! The floating-point operations of one step of the generated servo bank, counted.
//!
//! `build.rs` emits the servo observers twice from `models/servo.json`: `servo` in `f64`
//! and `servo_counted` over [`Counted`], an `f64` whose every operation increments a
//! counter. Both run on the 300 recorded samples of `lda-macros/tests/servo_fault_free.csv`;
//! their estimates must agree bit for bit (the counting changes no arithmetic), and the
//! counts per step are printed. Run: see `tests/firmware/README.md`.

use core::cmp::Ordering;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

include!(concat!(env!("OUT_DIR"), "/servo.rs"));
include!(concat!(env!("OUT_DIR"), "/servo_counted.rs"));

/// What is counted, one counter each.
#[derive(Clone, Copy)]
enum Op {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    Sqrt,
    Cmp,
    Abs,
    MinMax,
    Class,
    Sin,
    Cos,
    SinCos,
    Tan,
    Exp,
    Ln,
    Pow,
}

const NAMES: [&str; 17] = [
    "add",
    "sub",
    "mul",
    "div",
    "neg",
    "sqrt",
    "compare",
    "abs",
    "min/max",
    "is_nan/is_finite",
    "sin",
    "cos",
    "sincos",
    "tan",
    "exp",
    "ln",
    "pow",
];

static COUNTS: [AtomicU64; 17] = [const { AtomicU64::new(0) }; 17];

fn count(op: Op) {
    COUNTS[op as usize].fetch_add(1, Relaxed);
}

fn snapshot() -> [u64; 17] {
    core::array::from_fn(|i| COUNTS[i].load(Relaxed))
}

/// An `f64` that counts its operations.
#[derive(Clone, Copy, Default, Debug)]
pub struct Counted(pub f64);

impl PartialEq for Counted {
    fn eq(&self, other: &Self) -> bool {
        count(Op::Cmp);
        self.0 == other.0
    }
}

impl PartialOrd for Counted {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        count(Op::Cmp);
        self.0.partial_cmp(&other.0)
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:ident, $sym:tt) => {
        impl $tr for Counted {
            type Output = Counted;
            fn $f(self, o: Counted) -> Counted {
                count(Op::$op);
                Counted(self.0 $sym o.0)
            }
        }
        impl $tra for Counted {
            fn $fa(&mut self, o: Counted) {
                *self = $tr::$f(*self, o);
            }
        }
    };
}

binary!(Add, add, AddAssign, add_assign, Add, +);
binary!(Sub, sub, SubAssign, sub_assign, Sub, -);
binary!(Mul, mul, MulAssign, mul_assign, Mul, *);
binary!(Div, div, DivAssign, div_assign, Div, /);

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        count(Op::Neg);
        Counted(-self.0)
    }
}

impl lda_kernel::Real for Counted {
    const ZERO: Self = Counted(0.0);
    const ONE: Self = Counted(1.0);
    const NAN: Self = Counted(f64::NAN);
    const INFINITY: Self = Counted(f64::INFINITY);
    const NEG_INFINITY: Self = Counted(f64::NEG_INFINITY);

    fn from_f64(v: f64) -> Self {
        Counted(v)
    }
    fn to_f64(self) -> f64 {
        self.0
    }
    fn from_u64(n: u64) -> Self {
        Counted(n as f64)
    }
    fn abs(self) -> Self {
        count(Op::Abs);
        Counted(self.0.abs())
    }
    fn is_nan(self) -> bool {
        count(Op::Class);
        self.0.is_nan()
    }
    fn is_finite(self) -> bool {
        count(Op::Class);
        self.0.is_finite()
    }
    fn total_cmp(&self, other: &Self) -> Ordering {
        count(Op::Cmp);
        self.0.total_cmp(&other.0)
    }
    fn min(self, other: Self) -> Self {
        count(Op::MinMax);
        Counted(self.0.min(other.0))
    }
    fn max(self, other: Self) -> Self {
        count(Op::MinMax);
        Counted(self.0.max(other.0))
    }
    fn small_integer(self) -> Option<i32> {
        <f64 as lda_kernel::Real>::small_integer(self.0)
    }
    fn pow(self, y: Self) -> Self {
        count(Op::Pow);
        Counted(lda_kernel::Real::pow(self.0, y.0))
    }
    fn sin(self) -> Self {
        count(Op::Sin);
        Counted(lda_kernel::Real::sin(self.0))
    }
    fn sincos(self) -> (Self, Self) {
        count(Op::SinCos);
        let (s, c) = lda_kernel::Real::sincos(self.0);
        (Counted(s), Counted(c))
    }
    fn cos(self) -> Self {
        count(Op::Cos);
        Counted(lda_kernel::Real::cos(self.0))
    }
    fn tan(self) -> Self {
        count(Op::Tan);
        Counted(lda_kernel::Real::tan(self.0))
    }
    fn exp(self) -> Self {
        count(Op::Exp);
        Counted(lda_kernel::Real::exp(self.0))
    }
    fn ln(self) -> Self {
        count(Op::Ln);
        Counted(lda_kernel::Real::ln(self.0))
    }
    fn sqrt(self) -> Self {
        count(Op::Sqrt);
        Counted(lda_kernel::Real::sqrt(self.0))
    }
}

const LOG: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../lda-macros/tests/servo_fault_free.csv"
));
const DT: f64 = 5e-5;

fn signals(t: f64) -> [f64; servo::NR] {
    [
        (0.2 * t).sin(),
        0.2 * (0.2 * t).cos(),
        t.sin(),
        t.cos(),
        -t.sin(),
    ]
}

type Sample = ([f64; servo::NY], [f64; servo::NU]);

fn samples() -> Result<Vec<Sample>, Box<dyn std::error::Error>> {
    LOG.lines()
        .skip(1)
        .map(|line| {
            let v = line
                .split(',')
                .map(str::parse)
                .collect::<Result<Vec<f64>, _>>()?;
            match v[..] {
                [_t, a_g, a_m_dot, i, u] => Ok(([a_g, a_m_dot, i], [u])),
                _ => Err(format!("expected 5 columns: {line}").into()),
            }
        })
        .collect()
}

fn wrap<const N: usize>(v: &[f64; N]) -> [Counted; N] {
    v.map(Counted)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let samples = samples()?;
    let (y0, u0) = samples.first().ok_or("empty log")?;
    let x0 = [0.0, 0.5, 0.0, 50.0, 6.8];
    let mut plain = servo::Bank::with_state(0.0, y0, u0, &signals(0.0), &x0);
    let mut counted = servo_counted::Bank::with_state(
        Counted(0.0),
        &wrap(y0),
        &wrap(u0),
        &wrap(&signals(0.0)),
        &wrap(&x0),
    );
    let (mut startup, mut steady, mut n) = ([0u64; 17], [0u64; 17], 0u64);
    let (mut min, mut max) = (u64::MAX, 0u64);
    for (k, (y, u)) in (1..).zip(&samples[1..]) {
        let t = k as f64 * DT;
        let rho = signals(t);
        let a = plain.step(y, u, &rho, DT);
        let before = snapshot();
        let b = counted.step(&wrap(y), &wrap(u), &wrap(&rho), Counted(DT));
        let after = snapshot();
        for (ea, eb) in a.iter().zip(&b) {
            let same = ea.size.to_bits() == eb.size.0.to_bits()
                && ea.additive.to_bits() == eb.additive.0.to_bits()
                && ea.residual.to_bits() == eb.residual.0.to_bits()
                && ea.excited == eb.excited;
            if !same {
                return Err(format!("step {k}: {ea:?} != {eb:?}").into());
            }
        }
        let d: [u64; 17] = core::array::from_fn(|i| after[i] - before[i]);
        if k <= servo::LATENCY + 1 {
            for (s, x) in startup.iter_mut().zip(d) {
                *s += x;
            }
        } else {
            let flops: u64 = d[..6].iter().sum();
            min = min.min(flops);
            max = max.max(flops);
            for (s, x) in steady.iter_mut().zip(d) {
                *s += x;
            }
            n += 1;
        }
    }
    println!(
        "size_of::<servo::Bank>() = {} bytes",
        core::mem::size_of::<servo::Bank>()
    );
    println!(
        "servo bank (f64 arithmetic counted), {} steps after the first {} (start-up):",
        n,
        servo::LATENCY + 1
    );
    println!(
        "{:>18} {:>12} {:>14}",
        "operation", "per step", "start-up total"
    );
    for (i, name) in NAMES.iter().enumerate() {
        if steady[i] + startup[i] > 0 {
            println!(
                "{name:>18} {:>12.1} {:>14}",
                steady[i] as f64 / n.max(1) as f64,
                startup[i]
            );
        }
    }
    let flops: u64 = steady[..6].iter().sum();
    println!(
        "flops (add, sub, mul, div, neg, sqrt) per step: {:.1} (min {min}, max {max}); estimates identical to the f64 bank's",
        flops as f64 / n.max(1) as f64
    );
    Ok(())
}
