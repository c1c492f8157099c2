//! Compiled expressions: a model [`Expr`] turned into a flat postfix program over a slot
//! table, evaluated without allocation.
//!
//! Every name is resolved once, at [`compile`], to an index into a [`Slots`] table; the
//! program then reads `values[index]`. The semantics are exactly those of [`Expr::eval`]:
//! `+ - * /` are the IEEE operations, `a^b` is [`lda_kernel::math::powr`], and every function call goes through
//! [`Func::apply`] with its arguments in their written order, so results agree bit for bit.
//! Two rewrites keep that identity:
//!
//! - *constant folding*: a node whose operands are all numbers is evaluated at compile
//!   time with the same operations (nothing else is simplified: `x + 0` is not `x` for
//!   `x = -0`);
//! - `min`/`max` of k ≥ 2 arguments become a left fold of two-argument calls,
//!   `min(min(a, b), c)`, which equals `min(a, b, c)` including NaN (both give the
//!   canonical NaN when any argument is NaN).
//!
//! The top of the evaluation stack is held in an accumulator, leaf operands are fused
//! into the operator (`acc = acc * values[i]`), and operands are ordered by the
//! Sethi–Ullman rule (the taller subtree first, with a "reversed" operator when the right
//! one was evaluated first). A program that needs h stack entries then has at least 2^h
//! leaves, so the fixed array of [`STACK`] entries serves every expression of fewer than
//! 2³³ leaves (larger ones would still evaluate, on a heap stack).
//!
//! Compiling recurses over the tree, like [`Expr::eval`]; parsed expressions are at most
//! 1000 levels deep.

pub mod tape;

use lda_synth::lang::expr::{BinOp, Expr, Func};
use std::collections::HashMap;

/// Capacity of the fixed evaluation stack of [`Program::eval`].
pub const STACK: usize = 32;

/// The stack used for the common short programs (less to clear per call).
const SMALL_STACK: usize = 8;

pub use tape::UnknownName;

/// A table of named value slots: each name gets a fixed index into the values slice.
#[derive(Debug, Clone, Default)]
pub struct Slots {
    names: Vec<String>,
    index: HashMap<String, usize>,
}

impl Slots {
    /// An empty table.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The slot of `name`, adding it at the end if it is new.
    pub fn add(&mut self, name: &str) -> usize {
        if let Some(&i) = self.index.get(name) {
            return i;
        }
        let i = self.names.len();
        self.names.push(name.to_string());
        self.index.insert(name.to_string(), i);
        i
    }

    /// The slot of `name`, if present.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }

    /// Number of slots.
    #[must_use]
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True if there are no slots.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The names, by slot index.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The slots of `names`, added where new (a name already present keeps its slot).
    pub fn add_all<'a>(&mut self, names: impl IntoIterator<Item = &'a str>) -> Vec<usize> {
        names.into_iter().map(|n| self.add(n)).collect()
    }
}

/// Writes `values` into the `slots` of a value table.
#[inline]
pub fn load(table: &mut [f64], slots: &[usize], values: &[f64]) {
    for (&s, v) in slots.iter().zip(values) {
        table[s] = *v;
    }
}

/// Named expressions, each compiled into its own slot and evaluated in order (each may use
/// the ones before it).
///
/// They run as one tape ([`crate::eval::tape`]) where they are small enough for a value array on
/// the stack ([`DERIVED_NODES`]): a subexpression they share (sin q3 in H, h and M_E) is
/// computed once, with the same bits.
#[derive(Debug, Clone, Default)]
pub struct Derived {
    items: Vec<(usize, Program)>,
    tape: Option<DerivedTape>,
}

/// Largest graph of named expressions run as one tape.
pub const DERIVED_NODES: usize = 256;

/// The tape of [`Derived`]: the slots it reads, its code, the slots it writes.
#[derive(Debug, Clone)]
struct DerivedTape {
    init: Vec<f64>,
    loads: Vec<(usize, u32)>,
    code: crate::eval::tape::Tape,
    stores: Vec<(usize, u32)>,
}

impl DerivedTape {
    fn new(items: &[(usize, Program)]) -> Option<DerivedTape> {
        let mut g = crate::eval::tape::Graph::new();
        let mut node: HashMap<usize, u32> = HashMap::new();
        let mut loads = Vec::new();
        let mut stores = Vec::new();
        for (slot, p) in items {
            for s in p.reads() {
                if let std::collections::hash_map::Entry::Vacant(e) = node.entry(s) {
                    let n = g.input(0);
                    e.insert(n);
                    loads.push((s, n));
                }
            }
            let n = p.to_graph(&mut g, &mut |s| node.get(&s).copied().unwrap_or(u32::MAX));
            node.insert(*slot, n);
            stores.push((*slot, n));
        }
        if g.len() > DERIVED_NODES {
            return None;
        }
        let roots: Vec<u32> = stores.iter().map(|s| s.1).collect();
        let need = g.reach(&roots);
        Some(DerivedTape {
            init: g.values(),
            loads,
            code: g.tape(|i| need[i]),
            stores,
        })
    }

    #[inline]
    fn run(&self, values: &mut [f64]) {
        // (A value array no larger than needed: it is filled at every call.)
        match self.init.len() {
            0..=64 => self.run_in(values, &mut [0.0; 64]),
            65..=128 => self.run_in(values, &mut [0.0; 128]),
            _ => self.run_in(values, &mut [0.0; DERIVED_NODES]),
        }
    }

    #[inline]
    fn run_in(&self, values: &mut [f64], v: &mut [f64]) {
        let Some(v) = v.get_mut(..self.init.len()) else {
            return;
        };
        v.copy_from_slice(&self.init);
        for &(s, n) in &self.loads {
            v[n as usize] = values.get(s).copied().unwrap_or(f64::NAN);
        }
        self.code.run(v);
        for &(s, n) in &self.stores {
            if let Some(x) = values.get_mut(s) {
                *x = v[n as usize];
            }
        }
    }
}

impl Derived {
    /// Add a slot for every name of `exprs` and compile each one; those that use a name the
    /// table lacks (an unmeasured state) are left out.
    pub fn new<'a>(
        exprs: impl IntoIterator<Item = (&'a str, &'a Expr)>,
        slots: &mut Slots,
    ) -> Self {
        let exprs: Vec<(&str, &Expr)> = exprs.into_iter().collect();
        for (n, _) in &exprs {
            slots.add(n);
        }
        let items: Vec<(usize, Program)> = exprs
            .into_iter()
            .filter_map(|(n, e)| Some((slots.get(n)?, compile(e, slots).ok()?)))
            .collect();
        let tape = DerivedTape::new(&items);
        Derived { items, tape }
    }

    /// Evaluate every expression into its slot, in order.
    #[inline]
    pub fn refresh(&self, values: &mut [f64]) {
        if let Some(t) = &self.tape {
            return t.run(values);
        }
        for (slot, p) in &self.items {
            values[*slot] = p.eval(values);
        }
    }
}

/// A two-operand operation: arithmetic, or a function called with two arguments.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op2 {
    Arith(BinOp),
    Call(Func),
}

impl Op2 {
    /// `a op b`, as [`Expr::eval`] computes it.
    #[inline(always)]
    fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            Op2::Arith(BinOp::Add) => a + b,
            Op2::Arith(BinOp::Sub) => a - b,
            Op2::Arith(BinOp::Mul) => a * b,
            Op2::Arith(BinOp::Div) => a / b,
            Op2::Arith(BinOp::Pow) => lda_kernel::math::powr(a, b),
            Op2::Call(f) => f.apply(&[a, b]),
        }
    }
}

/// A one-operand operation: negation, or a function called with one argument.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op1 {
    Neg,
    Call(Func),
}

impl Op1 {
    #[inline(always)]
    fn apply(self, a: f64) -> f64 {
        match self {
            Op1::Neg => -a,
            Op1::Call(f) => f.apply(&[a]),
        }
    }
}

/// `a op b` as a node.
fn arith(g: &mut crate::eval::tape::Graph, op: BinOp, a: u32, b: u32) -> u32 {
    g.binary(op, a, b)
}

/// `a op k` (or `k op a` where `left`) as a node.
fn arith_n(g: &mut crate::eval::tape::Graph, op: BinOp, a: u32, k: f64, left: bool) -> u32 {
    let k = g.num(k);
    if left {
        g.binary(op, k, a)
    } else {
        g.binary(op, a, k)
    }
}

impl Op2 {
    /// `a op b` as a node.
    fn node(self, g: &mut crate::eval::tape::Graph, a: u32, b: u32) -> u32 {
        match self {
            Op2::Arith(op) => g.binary(op, a, b),
            Op2::Call(f) => g.call(f, &[a, b]),
        }
    }
}

impl Op1 {
    /// `op(a)` as a node.
    fn node(self, g: &mut crate::eval::tape::Graph, a: u32) -> u32 {
        match self {
            Op1::Neg => g.neg(a),
            Op1::Call(f) => g.call(f, &[a]),
        }
    }
}

/// A leaf operand fused into an instruction.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Leaf {
    Num(f64),
    Slot(usize),
}

impl Leaf {
    #[inline(always)]
    fn get(self, values: &[f64]) -> f64 {
        match self {
            Leaf::Num(v) => v,
            Leaf::Slot(i) => values[i],
        }
    }
}

/// One postfix instruction; the top of the stack is held in an accumulator `acc`.
/// Leaf operands of `+ - * /` are fused into their own instructions (one dispatch each).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Instr {
    /// Push a number.
    Num(f64),
    /// Push a slot's value.
    Slot(usize),
    /// `acc = op(acc)`.
    Unary(Op1),
    /// Pop a (below `acc`): `acc = a op acc`.
    Binary(Op2),
    /// Pop b (below `acc`, evaluated first): `acc = acc op b`.
    BinaryRev(Op2),
    /// `acc = acc op leaf` (powers and two-argument calls).
    RightLeaf(Op2, Leaf),
    /// `acc = leaf op acc` (powers and two-argument calls).
    LeftLeaf(Op2, Leaf),
    /// `acc = acc + values[s]`.
    AddS(usize),
    /// `acc = acc - values[s]`.
    SubS(usize),
    /// `acc = acc * values[s]`.
    MulS(usize),
    /// `acc = acc / values[s]`.
    DivS(usize),
    /// `acc = acc + k`.
    AddN(f64),
    /// `acc = acc - k`.
    SubN(f64),
    /// `acc = acc * k`.
    MulN(f64),
    /// `acc = acc / k`.
    DivN(f64),
    /// `acc = values[s] - acc`.
    SSub(usize),
    /// `acc = values[s] / acc`.
    SDiv(usize),
    /// `acc = k - acc`.
    NSub(f64),
    /// `acc = k / acc`.
    NDiv(f64),
}

impl Instr {
    /// The push of a leaf.
    fn push(l: Leaf) -> Instr {
        match l {
            Leaf::Num(v) => Instr::Num(v),
            Leaf::Slot(s) => Instr::Slot(s),
        }
    }

    /// `acc = acc op l` (`right`) or `acc = l op acc`, fused where there is an instruction.
    fn leaf(op: Op2, l: Leaf, right: bool) -> Instr {
        use BinOp::{Add, Div, Mul, Sub};
        use Leaf::{Num as N, Slot as S};
        match (op, l, right) {
            // IEEE + and * are commutative (up to NaN payloads): one instruction each side.
            (Op2::Arith(Add), S(s), _) => Instr::AddS(s),
            (Op2::Arith(Sub), S(s), true) => Instr::SubS(s),
            (Op2::Arith(Mul), S(s), _) => Instr::MulS(s),
            (Op2::Arith(Div), S(s), true) => Instr::DivS(s),
            (Op2::Arith(Add), N(k), _) => Instr::AddN(k),
            (Op2::Arith(Sub), N(k), true) => Instr::SubN(k),
            (Op2::Arith(Mul), N(k), _) => Instr::MulN(k),
            (Op2::Arith(Div), N(k), true) => Instr::DivN(k),
            (Op2::Arith(Sub), S(s), false) => Instr::SSub(s),
            (Op2::Arith(Div), S(s), false) => Instr::SDiv(s),
            (Op2::Arith(Sub), N(k), false) => Instr::NSub(k),
            (Op2::Arith(Div), N(k), false) => Instr::NDiv(k),
            (_, _, true) => Instr::RightLeaf(op, l),
            (_, _, false) => Instr::LeftLeaf(op, l),
        }
    }

    /// The slot the instruction reads, if any.
    fn slot(self) -> Option<usize> {
        match self {
            Instr::Slot(s)
            | Instr::RightLeaf(_, Leaf::Slot(s))
            | Instr::LeftLeaf(_, Leaf::Slot(s))
            | Instr::AddS(s)
            | Instr::SubS(s)
            | Instr::MulS(s)
            | Instr::DivS(s)
            | Instr::SSub(s)
            | Instr::SDiv(s) => Some(s),
            _ => None,
        }
    }
}

/// A resolved, constant-folded tree, before it is flattened; `usize` fields are the
/// stack heights [`Node::emit`] needs.
enum Node {
    Leaf(Leaf),
    Unary(Op1, Box<Node>, usize),
    Binary(Op2, Box<Node>, Box<Node>, usize),
}

impl Node {
    fn constant(&self) -> Option<f64> {
        match self {
            Node::Leaf(Leaf::Num(v)) => Some(*v),
            _ => None,
        }
    }

    fn unary(op: Op1, a: Node) -> Node {
        match a.constant() {
            Some(v) => Node::Leaf(Leaf::Num(op.apply(v))),
            None => {
                let h = a.height();
                Node::Unary(op, Box::new(a), h)
            }
        }
    }

    fn binary(op: Op2, a: Node, b: Node) -> Node {
        if let (Some(x), Some(y)) = (a.constant(), b.constant()) {
            return Node::Leaf(Leaf::Num(op.apply(x, y)));
        }
        let h = match (&a, &b) {
            (_, Node::Leaf(_)) => a.height(),
            (Node::Leaf(_), _) => b.height(),
            _ if a.height() == b.height() => a.height() + 1,
            _ => a.height().max(b.height()),
        };
        Node::Binary(op, Box::new(a), Box::new(b), h)
    }

    /// Stack entries needed to evaluate the node as [`Node::emit`] orders it.
    fn height(&self) -> usize {
        match self {
            Node::Leaf(_) => 1,
            Node::Unary(.., h) | Node::Binary(.., h) => *h,
        }
    }

    /// Appends the postfix code.
    fn emit(&self, code: &mut Vec<Instr>) {
        match self {
            Node::Leaf(l) => code.push(Instr::push(*l)),
            Node::Unary(op, a, _) => {
                a.emit(code);
                code.push(Instr::Unary(*op));
            }
            Node::Binary(op, a, b, _) => emit_binary(*op, a, b, code),
        }
    }
}

/// Emits `a op b`: a leaf operand fused into the operator, else the taller operand first.
fn emit_binary(op: Op2, a: &Node, b: &Node, code: &mut Vec<Instr>) {
    match (a, b) {
        (_, Node::Leaf(l)) => {
            a.emit(code);
            code.push(Instr::leaf(op, *l, true));
        }
        (Node::Leaf(l), _) => {
            b.emit(code);
            code.push(Instr::leaf(op, *l, false));
        }
        _ if b.height() > a.height() => {
            b.emit(code);
            a.emit(code);
            code.push(Instr::BinaryRev(op));
        }
        _ => {
            a.emit(code);
            b.emit(code);
            code.push(Instr::Binary(op));
        }
    }
}

/// Resolves names and folds constants.
fn resolve(e: &Expr, slots: &Slots) -> Result<Node, UnknownName> {
    Ok(match e {
        Expr::Num(v) => Node::Leaf(Leaf::Num(*v)),
        Expr::Name(n) => match slots.get(n) {
            Some(i) => Node::Leaf(Leaf::Slot(i)),
            None => return Err(UnknownName { name: n.clone() }),
        },
        Expr::Neg(a) => Node::unary(Op1::Neg, resolve(a, slots)?),
        Expr::Bin(op, a, b) => {
            let a = resolve(a, slots)?;
            Node::binary(Op2::Arith(*op), a, resolve(b, slots)?)
        }
        Expr::Call(f, args) => resolve_call(*f, args, slots)?,
    })
}

/// A call: every argument is resolved (an unknown name is an error even where
/// [`Func::apply`] ignores the argument), then applied as [`Func::apply`] would.
fn resolve_call(f: Func, args: &[Expr], slots: &Slots) -> Result<Node, UnknownName> {
    let mut nodes = args
        .iter()
        .map(|a| resolve(a, slots))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter();
    let (first, second) = (nodes.next(), nodes.next());
    Ok(match (first, second) {
        (None, _) => Node::Leaf(Leaf::Num(f.apply(&[]))),
        (Some(a), None) => Node::unary(Op1::Call(f), a),
        (Some(a), Some(b)) => match f {
            Func::Min | Func::Max => nodes.fold(Node::binary(Op2::Call(f), a, b), |acc, c| {
                Node::binary(Op2::Call(f), acc, c)
            }),
            Func::Sat => Node::binary(Op2::Call(f), a, b),
            _ => Node::unary(Op1::Call(f), a),
        },
    })
}

/// An expression compiled against a [`Slots`] table.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    code: Vec<Instr>,
    /// Stack entries needed.
    height: usize,
    /// One past the largest slot read.
    needs: usize,
}

/// Compiles `e` against `slots`.
///
/// # Errors
///
/// [`UnknownName`] for the first name (left to right) that `slots` does not hold.
pub fn compile(e: &Expr, slots: &Slots) -> Result<Program, UnknownName> {
    let node = resolve(e, slots)?;
    let mut code = Vec::new();
    node.emit(&mut code);
    let height = node.height();
    let mut p = Program {
        code,
        height,
        needs: 0,
    };
    p.needs = p.reads().last().map_or(0, |s| s + 1);
    Ok(p)
}

impl Program {
    /// A program that returns `v`.
    #[must_use]
    pub fn constant(v: f64) -> Program {
        Program {
            code: vec![Instr::Num(v)],
            height: 1,
            needs: 0,
        }
    }

    /// Evaluates with `values[i]` the value of slot `i`. Allocation-free (unless the
    /// program needs more than [`STACK`] stack entries). A `values` slice shorter than
    /// the slots the program reads gives NaN.
    #[must_use]
    pub fn eval(&self, values: &[f64]) -> f64 {
        if values.len() < self.needs {
            return f64::NAN;
        }
        if self.height <= SMALL_STACK {
            self.run(values, &mut [0.0; SMALL_STACK])
        } else if self.height <= STACK {
            self.run(values, &mut [0.0; STACK])
        } else {
            self.run(values, &mut vec![0.0; self.height])
        }
    }

    /// The value, if the program does not read any slot (it was folded to a number).
    #[must_use]
    pub fn is_constant(&self) -> Option<f64> {
        match self.code.as_slice() {
            [Instr::Num(v)] => Some(*v),
            _ => None,
        }
    }

    /// The slot, if the program only reads one slot (`x` or a hoisted subexpression).
    #[must_use]
    pub fn is_slot(&self) -> Option<usize> {
        match self.code.as_slice() {
            [Instr::Slot(s)] => Some(*s),
            _ => None,
        }
    }

    /// The slots the program reads, ascending, each once.
    #[must_use]
    pub fn reads(&self) -> Vec<usize> {
        let mut out: Vec<usize> = self.code.iter().filter_map(|i| i.slot()).collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Number of instructions (a measure of the evaluation cost).
    #[must_use]
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// True for an empty program (never produced by [`compile`]).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// The program as nodes of `g`, slot `s` read as node `slot(s)`: every instruction the
    /// same operation on the same operands, so the node computes the same bits.
    pub fn to_graph(
        &self,
        g: &mut crate::eval::tape::Graph,
        slot: &mut dyn FnMut(usize) -> u32,
    ) -> u32 {
        let (mut acc, mut stack) = (None::<u32>, Vec::new());
        for instr in &self.code {
            let a = acc.unwrap_or_else(|| g.num(0.0));
            let leaf = |g: &mut crate::eval::tape::Graph,
                        l: Leaf,
                        slot: &mut dyn FnMut(usize) -> u32| match l {
                Leaf::Num(v) => g.num(v),
                Leaf::Slot(s) => slot(s),
            };
            let next = match *instr {
                Instr::Num(v) => {
                    stack.extend(acc);
                    g.num(v)
                }
                Instr::Slot(s) => {
                    stack.extend(acc);
                    slot(s)
                }
                Instr::Unary(op) => op.node(g, a),
                Instr::Binary(op) => {
                    let b = stack.pop().unwrap_or(a);
                    op.node(g, b, a)
                }
                Instr::BinaryRev(op) => {
                    let b = stack.pop().unwrap_or(a);
                    op.node(g, a, b)
                }
                Instr::RightLeaf(op, l) => {
                    let l = leaf(g, l, slot);
                    op.node(g, a, l)
                }
                Instr::LeftLeaf(op, l) => {
                    let l = leaf(g, l, slot);
                    op.node(g, l, a)
                }
                Instr::AddS(s) => arith(g, BinOp::Add, a, slot(s)),
                Instr::SubS(s) => arith(g, BinOp::Sub, a, slot(s)),
                Instr::MulS(s) => arith(g, BinOp::Mul, a, slot(s)),
                Instr::DivS(s) => arith(g, BinOp::Div, a, slot(s)),
                Instr::AddN(k) => arith_n(g, BinOp::Add, a, k, false),
                Instr::SubN(k) => arith_n(g, BinOp::Sub, a, k, false),
                Instr::MulN(k) => arith_n(g, BinOp::Mul, a, k, false),
                Instr::DivN(k) => arith_n(g, BinOp::Div, a, k, false),
                Instr::SSub(s) => arith(g, BinOp::Sub, slot(s), a),
                Instr::SDiv(s) => arith(g, BinOp::Div, slot(s), a),
                Instr::NSub(k) => arith_n(g, BinOp::Sub, a, k, true),
                Instr::NDiv(k) => arith_n(g, BinOp::Div, a, k, true),
            };
            acc = Some(next);
        }
        acc.unwrap_or_else(|| g.num(0.0))
    }

    /// Runs the code with the top of the stack held in `acc`; `stack` has at least
    /// `self.height` entries (a push spills `acc`, the first one a dummy) and `values` at
    /// least `self.needs`, so no index is out of bounds.
    #[inline]
    fn run(&self, values: &[f64], stack: &mut [f64]) -> f64 {
        let (mut acc, mut sp) = (0.0, 0usize);
        for instr in &self.code {
            match *instr {
                Instr::Num(_) | Instr::Slot(_) => {
                    stack[sp] = acc;
                    sp += 1;
                    acc = match *instr {
                        Instr::Slot(s) => values[s],
                        Instr::Num(v) => v,
                        _ => acc,
                    };
                }
                Instr::Unary(op) => acc = op.apply(acc),
                Instr::Binary(op) => {
                    sp -= 1;
                    acc = op.apply(stack[sp], acc);
                }
                Instr::BinaryRev(op) => {
                    sp -= 1;
                    acc = op.apply(acc, stack[sp]);
                }
                Instr::RightLeaf(op, l) => acc = op.apply(acc, l.get(values)),
                Instr::LeftLeaf(op, l) => acc = op.apply(l.get(values), acc),
                Instr::AddS(s) => acc += values[s],
                Instr::SubS(s) => acc -= values[s],
                Instr::MulS(s) => acc *= values[s],
                Instr::DivS(s) => acc /= values[s],
                Instr::AddN(k) => acc += k,
                Instr::SubN(k) => acc -= k,
                Instr::MulN(k) => acc *= k,
                Instr::DivN(k) => acc /= k,
                Instr::SSub(s) => acc = values[s] - acc,
                Instr::SDiv(s) => acc = values[s] / acc,
                Instr::NSub(k) => acc = k - acc,
                Instr::NDiv(k) => acc = k / acc,
            }
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slots(names: &[&str]) -> Slots {
        let mut s = Slots::new();
        for n in names {
            s.add(n);
        }
        s
    }

    fn parse(src: &str) -> Expr {
        match Expr::parse(src) {
            Ok(e) => e,
            Err(e) => panic!("{src}: {e}"),
        }
    }

    #[test]
    fn slots_reuse_existing_indices() {
        let mut s = slots(&["a", "b"]);
        assert_eq!(s.add("a"), 0);
        assert_eq!(s.add("c"), 2);
        assert_eq!((s.len(), s.get("b"), s.get("z")), (3, Some(1), None));
        assert_eq!(s.names(), ["a", "b", "c"]);
    }

    #[test]
    fn unknown_name_is_the_first_from_the_left() {
        let s = slots(&["x"]);
        let err = compile(&parse("x + sin(y) * z"), &s);
        assert_eq!(err, Err(UnknownName { name: "y".into() }));
    }

    #[test]
    fn constants_fold() {
        let s = slots(&["x"]);
        let p = compile(&parse("2*sin(1) + max(1, 2, 3)^2"), &s).ok();
        let want = 2.0 * 1f64.sin() + 9.0;
        assert_eq!(p.and_then(|p| p.is_constant()), Some(want));
        let p = compile(&parse("x*0"), &s).ok();
        assert_eq!(p.map(|p| p.is_constant()), Some(None));
    }

    /// splitmix64.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }

        /// Mostly ordinary numbers, sometimes zeros of both signs, huge, tiny or non-finite.
        fn number(&mut self) -> f64 {
            const SPECIAL: [f64; 10] = [
                0.0,
                -0.0,
                1.0,
                -1.0,
                0.5,
                1e-300,
                1e300,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NAN,
            ];
            if self.below(4) == 0 {
                SPECIAL[self.below(SPECIAL.len())]
            } else {
                ((self.next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 8.0
            }
        }
    }

    const NAMES: [&str; 4] = ["x", "y", "z", "w"];
    const FUNCS: [Func; 11] = Func::ALL;
    const OPS: [BinOp; 5] = [BinOp::Add, BinOp::Sub, BinOp::Mul, BinOp::Div, BinOp::Pow];

    /// A random tree; calls get 0 to 4 arguments (also arities the parser rejects).
    fn random_expr(rng: &mut Rng, depth: usize) -> Expr {
        let pick = if depth == 0 {
            rng.below(2)
        } else {
            rng.below(6)
        };
        match pick {
            0 => Expr::Num(rng.number()),
            1 => Expr::Name(NAMES[rng.below(NAMES.len())].into()),
            2 => Expr::Neg(Box::new(random_expr(rng, depth - 1))),
            3 | 4 => Expr::Bin(
                OPS[rng.below(OPS.len())],
                Box::new(random_expr(rng, depth - 1)),
                Box::new(random_expr(rng, depth - 1)),
            ),
            _ => {
                let args = (0..rng.below(5))
                    .map(|_| random_expr(rng, depth - 1))
                    .collect();
                Expr::Call(FUNCS[rng.below(FUNCS.len())], args)
            }
        }
    }

    /// Equal bits, or both NaN (NaN payloads are not specified).
    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    fn check(e: &Expr, s: &Slots, values: &[f64]) {
        let lookup = |n: &str| s.get(n).map(|i| values[i]);
        let want = e.eval(&lookup);
        let got = compile(e, s).map(|p| p.eval(values));
        match (want, got) {
            (Ok(w), Ok(g)) => assert!(same(w, g), "{e}: {w:e} vs compiled {g:e} at {values:?}"),
            (w, g) => panic!("{e}: {w:?} vs {g:?}"),
        }
    }

    #[test]
    fn random_expressions_agree_with_expr_eval_bitwise() {
        let s = slots(&NAMES);
        let mut rng = Rng(42);
        let mut finite = 0;
        for _ in 0..3000 {
            let depth = 1 + rng.below(6);
            let e = random_expr(&mut rng, depth);
            for _ in 0..5 {
                let values: Vec<f64> = (0..NAMES.len()).map(|_| rng.number()).collect();
                check(&e, &s, &values);
                let lookup = |n: &str| s.get(n).map(|i| values[i]);
                finite += usize::from(e.eval(&lookup).is_ok_and(f64::is_finite));
            }
        }
        assert!(
            finite > 5000,
            "most checks compare finite values: {finite} of 15000"
        );
    }

    #[test]
    fn tricky_expressions_agree_with_expr_eval_bitwise() {
        let s = slots(&NAMES);
        let long_sum = vec!["x"; 900].join(" + ");
        let right_deep = format!("{}x{}", "y^(".repeat(60), ")".repeat(60));
        let sources = [
            "x - -2",
            "2^-3 + x^-y",
            "-x^2 + (-x)^2",
            "x^y^z",
            "(x^y)^z",
            "min(x, y, z, w) + max(w, z, y, x)",
            "min(x, ln(-1)) - max(ln(-1), y)",
            "min(x, -x) + max(-0*x, 0*x)",
            "sat(x) + sat(x, y) + sat(y/z, -w)",
            "sign(x)*abs(y) + sign(0*x) + sign(-0*x)",
            "sqrt(x) + ln(y) + exp(z) + tan(w)",
            "sin(x)*cos(y) - tan(z)/exp(w)",
            "1/x + x/0 + 0/0",
            "(x + y)*(z - w)/((x - y)*(z + w))",
            "-(k - x)",
            &long_sum,
            &right_deep,
        ];
        let mut rng = Rng(3);
        for src in sources {
            let src = src.replace('k', "2");
            let e = parse(&src);
            for _ in 0..50 {
                let values: Vec<f64> = (0..NAMES.len()).map(|_| rng.number()).collect();
                check(&e, &s, &values);
            }
        }
    }

    /// A complete binary tree of `depth` levels over the names.
    fn balanced(rng: &mut Rng, depth: usize) -> Expr {
        if depth == 0 {
            return Expr::Name(NAMES[rng.below(NAMES.len())].into());
        }
        let op = OPS[rng.below(4)];
        let (a, b) = (balanced(rng, depth - 1), balanced(rng, depth - 1));
        Expr::Bin(op, Box::new(a), Box::new(b))
    }

    #[test]
    fn balanced_trees_need_a_deeper_stack_and_still_agree() {
        let s = slots(&NAMES);
        let mut rng = Rng(11);
        let e = balanced(&mut rng, 12);
        let p = compile(&e, &s).ok();
        // Leaf operands are fused, so 2^12 leaves need 12 stack entries: past SMALL_STACK.
        assert_eq!(p.map(|p| p.height), Some(12));
        for _ in 0..20 {
            let values: Vec<f64> = (0..NAMES.len()).map(|_| 0.5 + rng.number().abs()).collect();
            check(&e, &s, &values);
        }
    }

    #[test]
    fn short_values_give_nan() {
        let p = compile(&parse("b + 1"), &slots(&["a", "b"])).ok();
        assert!(p.is_some_and(|p| p.eval(&[1.0]).is_nan()));
    }
}
