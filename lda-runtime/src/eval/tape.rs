//! Flat tapes: many expressions compiled into one graph of shared values, evaluated as
//! straight-line register code over a single value array.
//!
//! Every node of the [`Graph`] is one slot of the value array: a number, an input loaded
//! from outside, or one operation on earlier slots. Nodes are hash-consed, so a
//! subexpression that occurs many times (the same call on the same argument, the same
//! product of a coefficient and a channel) is computed once; the same IEEE operation on
//! the same operands gives the same bits, so sharing never changes a result. Operations on
//! numbers only are folded when the node is made, with the operations [`Expr::eval`] uses
//! (`a^b` is [`lda_kernel::math::powr`], calls are [`Func::apply`]), so a tape computes what
//! evaluating the expressions as written computes, bit for bit.
//!
//! Each node carries the classes of inputs it depends on (a bit set). A [`Tape`] is the
//! code of the nodes that some roots need, restricted to one class pattern, in the order
//! they were made (operands before uses): e.g. everything free of the observer state, run
//! once per distinct time, and the rest, run once per RK4 stage. Where a section takes both
//! sin x and cos x, one `sincos` gives both (the same bits, one argument reduction).

use lda_kernel::math;
use lda_synth::lang::expr::{BinOp, Expr, Func};
use std::collections::HashMap;

/// A name in an expression that the slot table does not hold.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown name `{name}`")]
pub struct UnknownName {
    /// The name.
    pub name: String,
}

/// An operation of the tape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Op {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    /// `a^n` for an integral constant |n| ≤ 64 (n in the second operand field).
    PowI,
    Neg,
    Sin,
    Cos,
    /// sin into the destination, cos into the second operand field's slot.
    SinCos,
    Tan,
    Exp,
    Ln,
    Sqrt,
    Abs,
    Sign,
    /// Any other one-argument call, as [`Func::apply`] computes it.
    Call1(u8),
    /// A two-argument call (`min`, `max`, `sat`), as [`Func::apply`] computes it.
    Call2(u8),
}

/// What a node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Key {
    /// A number (its bits).
    Num(u64),
    /// Input number `n`.
    Input(u32),
    /// An operation on earlier nodes.
    Op(Op, u32, u32),
}

/// One instruction: `v[dst] = op(v[a], v[b])`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ins {
    op: Op,
    dst: u32,
    a: u32,
    b: u32,
}

/// A run of instructions of one operation, independent of each other.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Group {
    op: Op,
    start: usize,
    end: usize,
}

/// A graph of shared values (see the module documentation).
#[derive(Debug, Clone, Default)]
pub struct Graph {
    keys: Vec<Key>,
    deps: Vec<u8>,
    index: HashMap<Key, u32>,
    inputs: u32,
}

/// The code of some nodes of a [`Graph`], in order.
#[derive(Debug, Clone, Default)]
pub struct Tape {
    code: Vec<Ins>,
    groups: Vec<Group>,
    /// One past the largest slot the code touches.
    needs: usize,
}

fn func_code(f: Func) -> u8 {
    Func::ALL.iter().position(|g| *g == f).unwrap_or(0) as u8
}

fn func_of(code: u8) -> Func {
    Func::ALL.get(code as usize).copied().unwrap_or(Func::Abs)
}

/// `op(a, b)` as [`Expr::eval`] computes it (`b` is the exponent n for [`Op::PowI`]).
#[inline(always)]
fn apply(op: Op, a: f64, b: f64) -> f64 {
    match op {
        Op::Add => a + b,
        Op::Sub => a - b,
        Op::Mul => a * b,
        Op::Div => a / b,
        Op::Pow => math::powr(a, b),
        Op::PowI => powi(a, b as i32),
        Op::Neg => -a,
        Op::Sin | Op::SinCos => math::sin(a),
        Op::Cos => math::cos(a),
        Op::Tan => math::tan(a),
        Op::Exp => math::exp(a),
        Op::Ln => math::ln(a),
        Op::Sqrt => math::sqrt(a),
        Op::Abs => a.abs(),
        Op::Sign => math::sign(a),
        Op::Call1(f) => func_of(f).apply(&[a]),
        Op::Call2(f) => func_of(f).apply(&[a, b]),
    }
}

/// [`math::powr`] for an exponent known to be an integer with |n| ≤ 64.
#[inline(always)]
fn powi(a: f64, n: i32) -> f64 {
    if n < 0 {
        1.0 / math::powi(a, n.unsigned_abs())
    } else {
        math::powi(a, n.unsigned_abs())
    }
}

fn unary_op(f: Func) -> Op {
    match f {
        Func::Sin => Op::Sin,
        Func::Cos => Op::Cos,
        Func::Tan => Op::Tan,
        Func::Exp => Op::Exp,
        Func::Ln => Op::Ln,
        Func::Sqrt => Op::Sqrt,
        Func::Abs => Op::Abs,
        Func::Sign => Op::Sign,
        _ => Op::Call1(func_code(f)),
    }
}

fn binary_op(op: BinOp) -> Op {
    match op {
        BinOp::Add => Op::Add,
        BinOp::Sub => Op::Sub,
        BinOp::Mul => Op::Mul,
        BinOp::Div => Op::Div,
        BinOp::Pow => Op::Pow,
    }
}

impl Graph {
    /// An empty graph.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of nodes: the length of the value array.
    #[must_use]
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// True for a graph without nodes.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    fn node(&mut self, key: Key, deps: u8) -> u32 {
        if let Some(&i) = self.index.get(&key) {
            return i;
        }
        let i = self.keys.len() as u32;
        self.keys.push(key);
        self.deps.push(deps);
        self.index.insert(key, i);
        i
    }

    /// The node of the number `v`.
    pub fn num(&mut self, v: f64) -> u32 {
        self.node(Key::Num(v.to_bits()), 0)
    }

    /// A new input, of the dependency classes `deps` (a bit set of the caller's).
    pub fn input(&mut self, deps: u8) -> u32 {
        self.inputs += 1;
        self.node(Key::Input(self.inputs - 1), deps)
    }

    /// The value of node `i` if it is a number.
    #[must_use]
    pub fn constant(&self, i: u32) -> Option<f64> {
        match self.keys.get(i as usize) {
            Some(Key::Num(b)) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }

    fn op(&mut self, op: Op, a: u32, b: u32) -> u32 {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(apply(op, x, y)),
            _ => {
                let deps = self.deps[a as usize] | self.deps[b as usize];
                self.node(Key::Op(op, a, b), deps)
            }
        }
    }

    /// `-a`.
    pub fn neg(&mut self, a: u32) -> u32 {
        self.op(Op::Neg, a, a)
    }

    /// `a op b`, with `a^n` for an integral constant exponent specialised.
    pub fn binary(&mut self, op: BinOp, a: u32, b: u32) -> u32 {
        if op == BinOp::Pow && self.constant(a).is_none() {
            if let Some(n) = self.constant(b).and_then(lda_kernel::Real::small_integer) {
                let n = self.num(f64::from(n));
                return self.op(Op::PowI, a, n);
            }
        }
        self.op(binary_op(op), a, b)
    }

    /// `a + b`.
    pub fn add(&mut self, a: u32, b: u32) -> u32 {
        self.binary(BinOp::Add, a, b)
    }

    /// `a * b`.
    pub fn mul(&mut self, a: u32, b: u32) -> u32 {
        self.binary(BinOp::Mul, a, b)
    }

    /// The left fold of `+` over `terms` (`None` for none), as written `((a + b) + c)`.
    pub fn sum(&mut self, terms: impl IntoIterator<Item = u32>) -> Option<u32> {
        terms.into_iter().reduce(|a, b| self.add(a, b))
    }

    /// The call `f(args…)` as [`Func::apply`] computes it: no argument gives a number,
    /// `min`/`max` of several a left fold of two-argument calls (equal, NaN included),
    /// arguments a function ignores are dropped.
    pub fn call(&mut self, f: Func, args: &[u32]) -> u32 {
        match args {
            [] => self.num(f.apply(&[])),
            [a] => self.op(unary_op(f), *a, *a),
            [a, b, rest @ ..] => match f {
                Func::Min | Func::Max => {
                    let op = Op::Call2(func_code(f));
                    let first = self.op(op, *a, *b);
                    rest.iter().fold(first, |acc, c| self.op(op, acc, *c))
                }
                Func::Sat => self.op(Op::Call2(func_code(f)), *a, *b),
                _ => self.op(unary_op(f), *a, *a),
            },
        }
    }

    /// The node of `e`, each name resolved by `name` (its error, the name, is passed on);
    /// every argument of a call is resolved, even one the function ignores.
    ///
    /// # Errors
    /// The first name, from the left, that `name` does not resolve.
    pub fn expr(
        &mut self,
        e: &Expr,
        name: &mut dyn FnMut(&mut Graph, &str) -> Option<u32>,
    ) -> Result<u32, UnknownName> {
        Ok(match e {
            Expr::Num(v) => self.num(*v),
            Expr::Name(n) => name(self, n).ok_or_else(|| UnknownName { name: n.clone() })?,
            Expr::Neg(a) => {
                let a = self.expr(a, name)?;
                self.neg(a)
            }
            Expr::Bin(op, a, b) => {
                let a = self.expr(a, name)?;
                let b = self.expr(b, name)?;
                self.binary(*op, a, b)
            }
            Expr::Call(f, args) => {
                let a = args
                    .iter()
                    .map(|x| self.expr(x, name))
                    .collect::<Result<Vec<_>, _>>()?;
                self.call(*f, &a)
            }
        })
    }

    /// The value array: numbers in place, everything else 0.
    #[must_use]
    pub fn values(&self) -> Vec<f64> {
        self.keys
            .iter()
            .map(|k| match k {
                Key::Num(b) => f64::from_bits(*b),
                _ => 0.0,
            })
            .collect()
    }

    /// Which nodes `roots` need (themselves included).
    #[must_use]
    pub fn reach(&self, roots: &[u32]) -> Vec<bool> {
        let mut need = vec![false; self.len()];
        for &r in roots {
            if let Some(n) = need.get_mut(r as usize) {
                *n = true;
            }
        }
        for i in (0..self.len()).rev() {
            if let (true, Key::Op(_, a, b)) = (need[i], self.keys[i]) {
                need[a as usize] = true;
                need[b as usize] = true;
            }
        }
        need
    }

    /// For every node the largest `seed` among itself and the nodes it uses (`seed(i)` is
    /// consulted for every node, inputs included).
    #[must_use]
    pub fn levels(&self, seed: impl Fn(usize) -> u32) -> Vec<u32> {
        let mut level: Vec<u32> = (0..self.len()).map(&seed).collect();
        for i in 0..self.len() {
            if let Key::Op(_, a, b) = self.keys[i] {
                level[i] = level[i].max(level[a as usize]).max(level[b as usize]);
            }
        }
        level
    }

    /// The dependency classes of node `i`.
    #[must_use]
    pub fn deps(&self, i: u32) -> u8 {
        self.deps.get(i as usize).copied().unwrap_or(0)
    }

    /// The code of the operation nodes `i` with `pick(i)`, in order, sin and cos of one
    /// argument both picked fused into one `sincos`.
    pub fn tape(&self, pick: impl Fn(usize) -> bool) -> Tape {
        let mut code = Vec::new();
        let mut done = vec![false; self.len()];
        for i in (0..self.len()).filter(|&i| pick(i)) {
            let Key::Op(op, a, b) = self.keys[i] else {
                continue;
            };
            if done[i] {
                continue;
            }
            let partner = match op {
                Op::Sin => self.index.get(&Key::Op(Op::Cos, a, a)),
                Op::Cos => self.index.get(&Key::Op(Op::Sin, a, a)),
                _ => None,
            };
            let dst = i as u32;
            code.push(match partner.filter(|&&p| pick(p as usize)) {
                Some(&p) => {
                    done[p as usize] = true;
                    let (s, c) = if op == Op::Sin { (dst, p) } else { (p, dst) };
                    Ins {
                        op: Op::SinCos,
                        dst: s,
                        a,
                        b: c,
                    }
                }
                None => Ins { op, dst, a, b },
            });
        }
        Tape::scheduled(code, self.len())
    }
}

impl Tape {
    /// `code` (in an order where operands come first) by dependency level, and within a
    /// level by operation: instructions of one level are independent, so they may run in
    /// any order, and a run of one operation is one loop.
    fn scheduled(mut code: Vec<Ins>, nodes: usize) -> Tape {
        let mut level = vec![0u32; nodes];
        let mut of = Vec::with_capacity(code.len());
        for ins in &code {
            let l = 1 + level[ins.a as usize].max(level[ins.b as usize]);
            level[ins.dst as usize] = l;
            if ins.op == Op::SinCos {
                level[ins.b as usize] = l;
            }
            of.push(l);
        }
        let mut order: Vec<usize> = (0..code.len()).collect();
        order.sort_by_key(|&k| (of[k], code[k].op));
        code = order.into_iter().map(|k| code[k]).collect();
        let mut groups: Vec<Group> = Vec::new();
        for (k, ins) in code.iter().enumerate() {
            match groups.last_mut() {
                Some(g) if g.op == ins.op => g.end = k + 1,
                _ => groups.push(Group {
                    op: ins.op,
                    start: k,
                    end: k + 1,
                }),
            }
        }
        let needs = code
            .iter()
            .map(|s| s.dst.max(s.a).max(s.b) as usize + 1)
            .max()
            .unwrap_or(0);
        Tape {
            code,
            groups,
            needs,
        }
    }
}

impl Tape {
    /// Number of instructions.
    #[must_use]
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// True for no instructions.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// Runs the code on the value array of its graph (a shorter one is left as it is).
    #[inline]
    pub fn run(&self, v: &mut [f64]) {
        if v.len() < self.needs {
            return;
        }
        for g in &self.groups {
            let code = &self.code[g.start..g.end];
            macro_rules! each {
                (|$x:ident, $y:ident| $e:expr) => {
                    for i in code {
                        let ($x, $y) = (v[i.a as usize], v[i.b as usize]);
                        v[i.dst as usize] = $e;
                    }
                };
            }
            match g.op {
                Op::Add => each!(|x, y| x + y),
                Op::Sub => each!(|x, y| x - y),
                Op::Mul => each!(|x, y| x * y),
                Op::Div => each!(|x, y| x / y),
                Op::Neg => each!(|x, _y| -x),
                Op::SinCos => {
                    for i in code {
                        let (sin, cos) = math::sincos(v[i.a as usize]);
                        v[i.b as usize] = cos;
                        v[i.dst as usize] = sin;
                    }
                }
                op => each!(|x, y| apply(op, x, y)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(src: &str) -> Expr {
        match Expr::parse(src) {
            Ok(e) => e,
            Err(e) => panic!("{src}: {e}"),
        }
    }

    /// The tape of `srcs` over inputs x, y agrees bit for bit with `Expr::eval`.
    #[test]
    fn tapes_agree_with_expr_eval_and_share_subexpressions() {
        let srcs = [
            "sin(x)*cos(x) + sin(x)^2 - x^-3",
            "min(x, y, 2) + max(y, x) + sat(x, y) + sat(x)",
            "2^0.5*x + sign(y - x) + abs(-y) + exp(x/10) + ln(y) + sqrt(y) + tan(x)",
            "(1 + 2)*x + 0*y + x^y",
        ];
        let mut g = Graph::new();
        let (x, y) = (g.input(1), g.input(2));
        let mut name = |_: &mut Graph, n: &str| match n {
            "x" => Some(x),
            "y" => Some(y),
            _ => None,
        };
        let roots: Vec<u32> = srcs
            .iter()
            .map(|s| g.expr(&parse(s), &mut name).unwrap_or(u32::MAX))
            .collect();
        let before = g.len();
        let again = g.expr(&parse(srcs[0]), &mut name);
        assert_eq!((again, g.len()), (Ok(roots[0]), before));
        let need = g.reach(&roots);
        let tape = g.tape(|i| need[i]);
        for (xv, yv) in [(0.3, 1.7), (-2.5, 0.25), (4.0, f64::NAN)] {
            let mut v = g.values();
            (v[x as usize], v[y as usize]) = (xv, yv);
            tape.run(&mut v);
            for (s, &r) in srcs.iter().zip(&roots) {
                let lookup = |n: &str| match n {
                    "x" => Some(xv),
                    "y" => Some(yv),
                    _ => None,
                };
                let want = parse(s).eval(&lookup).unwrap_or(f64::NAN);
                let got = v[r as usize];
                assert!(
                    want.to_bits() == got.to_bits() || (want.is_nan() && got.is_nan()),
                    "{s}: {want:e} vs {got:e}"
                );
            }
        }
        assert_eq!(
            g.expr(&parse("x + z"), &mut name),
            Err(UnknownName {
                name: "z".to_string()
            })
        );
    }

    #[test]
    fn numbers_fold_and_sections_follow_dependencies() {
        let mut g = Graph::new();
        let (x, s) = (g.input(1), g.input(4));
        let two = g.num(2.0);
        let four = g.mul(two, two);
        assert_eq!(g.constant(four), Some(4.0));
        let xs = g.mul(x, four);
        let top = g.add(xs, s);
        assert_eq!((g.deps(xs), g.deps(top)), (1, 5));
        let need = g.reach(&[top]);
        let free = g.tape(|i| need[i] && g.deps(i as u32) & 4 == 0);
        let stage = g.tape(|i| need[i] && g.deps(i as u32) & 4 != 0);
        assert_eq!((free.len(), stage.len()), (1, 1));
    }
}
