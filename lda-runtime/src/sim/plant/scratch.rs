//! The scratch space of a plant, allocated once so that stepping does not allocate: the
//! slot values and fault sizes of a stage, the RK4 stage derivatives, the buffers of the
//! crossing search, and the context a stage is evaluated in (held input, fault windows,
//! frozen `sign()`s).

/// The values of the slots and the fault sizes for one stage evaluation.
#[derive(Debug, Clone)]
pub(super) struct Work {
    pub(super) vals: Vec<f64>,
    pub(super) sizes: Vec<f64>,
    /// Time at which the time phase was last evaluated.
    pub(super) sig_t: Option<f64>,
    /// The field with σ = +1 of a sliding stage, and a spare derivative.
    pub(super) dplus: Vec<f64>,
    pub(super) dtmp: Vec<f64>,
    /// The last sliding stage's `(f₊, f₋)` of the sliding state, and its exit function.
    pub(super) sides: (f64, f64),
    pub(super) exit: f64,
}

/// A `sign()` (number `k`) whose argument is a state held at zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Slide {
    pub(super) k: usize,
    pub(super) state: usize,
}

/// How `sign()` is evaluated during a frozen step: σ for each, and the sliding one.
#[derive(Debug, Clone, Copy)]
pub(super) struct Frozen<'a> {
    pub(super) sigma: &'a [f64],
    pub(super) slide: Option<Slide>,
}

/// The context of a stage: the held input, the time at which the fault windows are
/// taken, and the frozen `sign()`s (`None`: evaluated as written).
#[derive(Debug, Clone, Copy)]
pub(super) struct Ctx<'a> {
    pub(super) u: &'a [f64],
    pub(super) window: f64,
    pub(super) frozen: Option<Frozen<'a>>,
}

/// RK4 stage derivatives and the stage state.
#[derive(Debug, Clone)]
pub(super) struct Rk {
    pub(super) k1: Vec<f64>,
    pub(super) k2: Vec<f64>,
    pub(super) k3: Vec<f64>,
    pub(super) k4: Vec<f64>,
    pub(super) tmp: Vec<f64>,
}

/// Buffers of the crossing search: sign modes and arguments, states at the bracket ends.
#[derive(Debug, Clone)]
pub(super) struct Events {
    pub(super) mode: Vec<f64>,
    pub(super) slide: Option<Slide>,
    /// After a located exit from sliding: the `sign()` and the side it leaves to.
    pub(super) leave: Option<(usize, f64)>,
    pub(super) a0: Vec<f64>,
    pub(super) a1: Vec<f64>,
    pub(super) a_lo: Vec<f64>,
    pub(super) a_try: Vec<f64>,
    pub(super) x0: Vec<f64>,
    pub(super) x_lo: Vec<f64>,
    pub(super) x_hi: Vec<f64>,
    pub(super) x_try: Vec<f64>,
    pub(super) u: Vec<f64>,
}

/// All scratch space, allocated once.
#[derive(Debug, Clone)]
pub(super) struct Scratch {
    pub(super) work: Work,
    pub(super) rk: Rk,
    pub(super) ev: Events,
}

/// Copies `src` into `dst`, NaN where `src` is short.
pub(super) fn fill_from(dst: &mut [f64], src: &[f64]) {
    for (i, d) in dst.iter_mut().enumerate() {
        *d = src.get(i).copied().unwrap_or(f64::NAN);
    }
}

impl Scratch {
    pub(super) fn new(
        vals: Vec<f64>,
        n: usize,
        m: usize,
        n_signs: usize,
        n_faults: usize,
    ) -> Scratch {
        let v = |len: usize| vec![0.0; len];
        Scratch {
            work: Work {
                vals,
                sizes: v(n_faults),
                sig_t: None,
                dplus: v(n),
                dtmp: v(n),
                sides: (0.0, 0.0),
                exit: 0.0,
            },
            rk: Rk {
                k1: v(n),
                k2: v(n),
                k3: v(n),
                k4: v(n),
                tmp: v(n),
            },
            ev: Events {
                mode: v(n_signs),
                slide: None,
                leave: None,
                a0: v(n_signs),
                a1: v(n_signs),
                a_lo: v(n_signs),
                a_try: v(n_signs),
                x0: v(n),
                x_lo: v(n),
                x_hi: v(n),
                x_try: v(n),
                u: v(m),
            },
        }
    }
}
