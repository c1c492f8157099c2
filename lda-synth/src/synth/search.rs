//! Numeric LDA synthesis: the least-order diagnostic observer of each fault (eq. 6–8).
//!
//! For k = 1, 2, …, n the chain end and the decoupling conditions $\Phi E_j = 0$ (every other
//! fault j and every unknown input) form one homogeneous system $A_k v = 0$ in
//! $v = [N, m_1, \dots, m_k]$ (see [`crate::linalg::chain`]). Its null space, computed on the
//! equilibrated system so that rank decisions do not depend on units, holds every linear
//! observer of order k. The logic-dynamic condition then decides each nonlinear row $b_r$ of B:
//! it is *annihilated* when $\Phi_{:,r} = 0$, *admissible* when every state it depends on
//! lies in the row space of $[\Phi; C]$ (so $B^{\ast} = \Phi B$ is a function of $(x^{\ast}, y, \rho)$),
//! and *blocking* otherwise. The least k with a solution that sees its own fault
//! ($\Phi E_i \ne 0$) and has no blocking term is the observer's order.
//!
//! **Choices.** Where the null space at the least order has more than one dimension, rows
//! whose terms depend on unmeasured states are first annihilated where that keeps the fault
//! visible (larger sets of rows first, then by row order), and within what remains the
//! direction of greatest sensitivity to the own fault is taken: the leading right singular
//! vector of $v \mapsto \Phi E_i$ on the null space. N is scaled so that its first nonzero
//! entry is 1.
//!
//! **Checks and bounds.** An observer is accepted only if it satisfies eq. 8 to
//! [`Tolerances::eq8`] (relative, column by column, to the size of the terms, so independent
//! of units); otherwise the order fails with [`Why::Residual`], which names the residual and the
//! conditioning, and the search goes on. The work is bounded at scale: the Krylov blocks of
//! the chain are computed once ([`crate::linalg::chain::Krylov`]); solutions of order k are solutions
//! of order k + 1, so the least order with any is found by bisection on the rank; and where
//! every solution is a multiple $c(s)\,b(s)$ of a single one (one output, or two and a
//! decoupled column that reaches them), a structural failure of b settles every higher order.

use super::observer::{
    Attempt, Conditioning, NoObserver, Observer, Reconstruction, Spec, Term, TermStatus,
    Tolerances, Why,
};
use super::polish::{image, mstar_from_phi, polish, snap, snap_null_vector};
use super::verify::{abs_product, column, eq8_residuals, frob, reconstruct};
use crate::linalg::chain::{shift_matrix, Chain, Krylov};
use crate::linalg::nullspace::{null_space_equilibrated, rank_equilibrated, NullSpace};
use crate::model::{Evaluated, Model};
use faer::Mat;
use std::collections::BTreeSet;

/// The least-order observer of fault `fault` on the whole model, undecomposed, or the
/// reasons why there is none up to order n.
///
/// Every solution of order k is one of order k + 1 (shifted down the chain with N = 0), so
/// the orders with only the zero solution come first: the least order with a solution is
/// found by a doubling and bisection search on the rank alone, and only from there on is
/// every order examined in full.
pub fn synthesize_whole(
    model: &Model,
    ev: &Evaluated,
    fault: usize,
    tol: &Tolerances,
) -> Result<Observer, NoObserver> {
    synthesize_spec(model, ev, &Spec::identification(model, fault), tol)
}

/// The least-order observer that does what `spec` asks, or the reasons why there is none up
/// to order n (as [`super::synthesize`], which is the identification spec of one fault).
pub fn synthesize_spec(
    model: &Model,
    ev: &Evaluated,
    spec: &Spec,
    tol: &Tolerances,
) -> Result<Observer, NoObserver> {
    let fault = spec.primary();
    let problem = Problem::new(model, ev, spec, *tol);
    let n = model.n();
    if let Some(output) = problem.unusable_sensor(model) {
        return Err(NoObserver {
            fault,
            attempts: (1..=n)
                .map(|order| Attempt {
                    order,
                    reasons: vec![Why::SensorUnused(output.clone())],
                })
                .collect(),
        });
    }
    let first = problem.least_solvable_order().unwrap_or(n + 1);
    let mut attempts: Vec<Attempt> = (1..first.min(n + 1))
        .map(|order| Attempt {
            order,
            reasons: vec![Why::ZeroSolution],
        })
        .collect();
    let single = problem.single_generator();
    for k in first..=n {
        let (reasons, dim) = match problem.at_order(k) {
            Ok(obs) => return Ok(obs),
            Err(failure) => failure,
        };
        // With a single generator b of least order, every solution c(s)·b of a higher order
        // has the rows of Φ(b) combined (a Toeplitz matrix of c of full column rank): the same
        // row space, annihilated columns and image of the fault, so the same structural
        // verdict. Numerical failures (a residual) may still go at a higher order.
        let settled = single && dim == 1 && reasons.iter().all(Why::is_structural);
        attempts.push(Attempt { order: k, reasons });
        if settled {
            attempts.extend((k + 1..=n).map(|order| Attempt {
                order,
                reasons: vec![Why::MultipleOf(k)],
            }));
            break;
        }
    }
    Err(NoObserver { fault, attempts })
}

/// How a fault reaches an observer of the outputs it may use.
#[derive(Debug, Clone)]
enum Target {
    /// An actuator fault: its column of E.
    Column(Vec<f64>),
    /// A sensor fault of the output with this index among the observer's outputs.
    Output(usize),
    /// A sensor fault of an output the observer may not use.
    Unused,
}

/// The data of one observer's synthesis.
struct Problem<'a> {
    ev: &'a Evaluated,
    fault: usize,
    spec: Spec,
    /// The outputs the observer may use (indices into the model's) and their rows of C.
    outputs: Vec<usize>,
    c: Mat<f64>,
    /// Columns the observer must be decoupled from (faults, unknown inputs).
    others: Vec<Vec<f64>>,
    /// How each fault of the model reaches the observer.
    targets: Vec<Target>,
    output_names: Vec<String>,
    fault_names: Vec<String>,
    /// Nonlinear rows of B with the states they depend on.
    terms: Vec<(usize, Vec<usize>)>,
    /// States of the own fault's regressor and excitation.
    law_states: Vec<usize>,
    state_names: Vec<String>,
    tol: Tolerances,
    /// $K_0 \dots K_n$ of (F, C), shared by every order.
    krylov: Krylov,
    /// Largest over smallest nonzero magnitude in F, for the report of a rejected observer.
    spread: f64,
}

/// A null space with the equations it solves.
#[derive(Clone, Copy)]
struct Space<'s> {
    ns: &'s NullSpace,
    system: &'s Mat<f64>,
}

fn unit(n: usize, r: usize) -> Vec<f64> {
    (0..n).map(|i| if i == r { 1.0 } else { 0.0 }).collect()
}

fn stack(blocks: &[&Mat<f64>], ncols: usize) -> Mat<f64> {
    let nrows = blocks.iter().map(|b| b.nrows()).sum();
    let mut out = Mat::zeros(nrows, ncols);
    let mut at = 0;
    for b in blocks {
        for i in 0..b.nrows() {
            for j in 0..ncols {
                out[(at + i, j)] = b[(i, j)];
            }
        }
        at += b.nrows();
    }
    out
}

/// Largest over smallest magnitude of the nonzero entries of `m` (1 without any).
fn spread(m: &Mat<f64>) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for j in 0..m.ncols() {
        for x in m
            .col_as_slice(j)
            .iter()
            .map(|x| x.abs())
            .filter(|x| *x > 0.0)
        {
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if hi > 0.0 {
        hi / lo
    } else {
        1.0
    }
}

/// The leading right singular vector of `m` (the first unit vector if m has no rows).
fn leading_right_vector(m: &Mat<f64>) -> Vec<f64> {
    match m.svd() {
        Ok(svd) if m.nrows() > 0 => column(&svd.V().to_owned(), 0),
        _ => unit(m.ncols(), 0),
    }
}

impl<'a> Problem<'a> {
    fn new(model: &'a Model, ev: &'a Evaluated, spec: &Spec, tol: Tolerances) -> Self {
        let sensor = |j: usize| model.faults.get(j).and_then(|f| f.sensor);
        let outputs = spec.allowed_outputs(model);
        let c = Mat::from_fn(outputs.len(), ev.c.ncols(), |i, s| ev.c[(outputs[i], s)]);
        let others = spec
            .blind
            .iter()
            .filter(|&&j| sensor(j).is_none() && j < ev.e.ncols())
            .map(|&j| column(&ev.e, j))
            .chain(
                (0..ev.w.ncols())
                    .filter(|j| !spec.unknown_inputs_seen.contains(j))
                    .map(|j| column(&ev.w, j)),
            )
            .collect();
        let targets = (0..ev.e.ncols())
            .map(|j| match sensor(j) {
                Some(o) => outputs
                    .iter()
                    .position(|x| *x == o)
                    .map_or(Target::Unused, Target::Output),
                None => Target::Column(column(&ev.e, j)),
            })
            .collect();
        let terms = model
            .b
            .iter()
            .enumerate()
            .filter(|(r, e)| !e.expr.is_zero() && !spec.without_terms.contains(r))
            .map(|(r, e)| (r, model.state_deps(&e.expr).into_iter().collect()))
            .collect();
        let mut law_states = BTreeSet::new();
        if let Some(law) = spec.identifies.and_then(|f| model.faults.get(f)) {
            law_states.extend(model.state_deps(&law.regressor.expr));
            law_states.extend(model.state_deps(&law.excitation.expr));
        }
        Problem {
            ev,
            fault: spec.primary(),
            spec: spec.clone(),
            krylov: Krylov::new(&ev.f, &c, ev.f.nrows()),
            outputs,
            c,
            law_states: law_states.into_iter().collect(),
            others,
            targets,
            output_names: model.outputs.clone(),
            fault_names: model.faults.iter().map(|f| f.name.clone()).collect(),
            terms,
            state_names: model.states.iter().map(|s| s.name.clone()).collect(),
            tol,
            spread: spread(&ev.f),
        }
    }

    /// The output of a sensor fault the observer must see but may not use, if any.
    fn unusable_sensor(&self, model: &Model) -> Option<String> {
        self.spec
            .sensitive
            .iter()
            .find_map(|&f| match self.targets.get(f) {
                Some(Target::Unused) => model.faults[f].sensor.map(|o| model.outputs[o].clone()),
                _ => None,
            })
    }

    /// The rows of `v ↦` (what fault `f` adds to the residual) at the chain's order: ΦE_f
    /// for an actuator fault; for a sensor fault the unknowns of its output in N and M*, or,
    /// where its constant size is identified, in the last row of M* alone.
    fn sens_rows(&self, chain: &Chain, f: usize) -> Mat<f64> {
        let nv = chain.unknowns();
        match &self.targets[f] {
            Target::Column(w) => chain.column_rows(w),
            Target::Output(j) => {
                let blocks: Vec<usize> = if self.spec.identifies == Some(f) {
                    vec![chain.k]
                } else {
                    (0..=chain.k).collect()
                };
                Mat::from_fn(blocks.len(), nv, |i, c| {
                    if c == blocks[i] * chain.p + j {
                        1.0
                    } else {
                        0.0
                    }
                })
            }
            Target::Unused => Mat::zeros(0, nv),
        }
    }

    fn n(&self) -> usize {
        self.ev.f.nrows()
    }

    /// Whether state s is measured directly (a row of C proportional to e_s).
    fn measured(&self, s: usize) -> bool {
        let c = &self.c;
        (0..c.nrows())
            .any(|i| c[(i, s)] != 0.0 && (0..c.ncols()).all(|j| j == s || c[(i, j)] == 0.0))
    }

    /// Rows of B that may need annihilating: those depending on an unmeasured state.
    fn candidates(&self) -> Vec<usize> {
        self.terms
            .iter()
            .filter(|(_, deps)| deps.iter().any(|&s| !self.measured(s)))
            .map(|(r, _)| *r)
            .collect()
    }

    /// The chain of order k with the chain-end and decoupling rows stacked.
    fn base(&self, k: usize) -> (Chain, Mat<f64>) {
        let chain = Chain::from_krylov(&self.krylov, k);
        let decoupling: Vec<Mat<f64>> = self.others.iter().map(|w| chain.column_rows(w)).collect();
        let mut blocks: Vec<&Mat<f64>> = vec![chain.end_rows()];
        blocks.extend(decoupling.iter());
        let base = stack(&blocks, chain.unknowns());
        (chain, base)
    }

    /// Whether the chain and decoupling equations of order k have a nonzero solution.
    fn solvable(&self, k: usize) -> bool {
        let (_, base) = self.base(k);
        rank_equilibrated(&base, self.tol.rank) < base.ncols()
    }

    /// The least order in 1…n with a nonzero solution; solutions at order k are solutions at
    /// k + 1, so doubling finds an order with one and bisection the least.
    fn least_solvable_order(&self) -> Option<usize> {
        let n = self.n();
        let (mut lo, mut hi) = (0, 1);
        while !self.solvable(hi) {
            if hi >= n {
                return None;
            }
            lo = hi;
            hi = (2 * hi).min(n);
        }
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if self.solvable(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }

    /// The observer of order k, or why there is none with the dimension of the solutions of
    /// the chain and decoupling equations.
    fn at_order(&self, k: usize) -> Result<Observer, (Vec<Why>, usize)> {
        let (chain, base) = self.base(k);
        let nv = chain.unknowns();
        let base_ns = null_space_equilibrated(&base, self.tol.rank);
        if base_ns.basis.ncols() == 0 {
            return Err((vec![Why::ZeroSolution], 0));
        }
        let sens: Vec<Mat<f64>> = self
            .spec
            .sensitive
            .iter()
            .map(|&f| self.sens_rows(&chain, f))
            .collect();
        let mut reasons = Vec::new();
        // With one solution up to scale, annihilating rows leaves it or nothing: it is the
        // only candidate (and the 2^m subsets of m candidate rows need no null space each).
        let subsets = if base_ns.basis.ncols() == 1 {
            vec![Vec::new()]
        } else {
            subsets_largest_first(&self.candidates())
        };
        for subset in subsets {
            // The empty subset adds no rows: its null space is the base one.
            let (ns, system) = if subset.is_empty() {
                (base_ns.clone(), base.clone())
            } else {
                let ann: Vec<Mat<f64>> = subset
                    .iter()
                    .map(|&r| chain.column_rows(&unit(self.n(), r)))
                    .collect();
                let mut all: Vec<&Mat<f64>> = vec![&base];
                all.extend(ann.iter());
                let system = stack(&all, nv);
                (null_space_equilibrated(&system, self.tol.rank), system)
            };
            let space = Space {
                ns: &ns,
                system: &system,
            };
            match self.candidate(&chain, space, &sens, base_ns.basis.ncols(), &subset) {
                Ok(obs) => return Ok(obs),
                Err(why) => reasons.push(why),
            }
        }
        reasons.dedup();
        Err((reasons, base_ns.basis.ncols()))
    }

    /// Whether the solutions of every order are provably the polynomial multiples
    /// $c(s)\,b(s)$ of a single one: their module over $\mathbb{R}[s]$ has rank
    /// p − (normal rank of the transfer from the decoupled columns to y), at most p − 1 when
    /// one of those columns reaches an output (a Markov parameter $C F^t w \ne 0$), so at
    /// most 1 for one output, or two outputs and a visible decoupled column.
    fn single_generator(&self) -> bool {
        let p = self.c.nrows();
        let visible = self.others.iter().any(|w| {
            (0..self.n()).any(|t| {
                let kt = self.krylov.block(t);
                (0..p).any(|j| {
                    let terms = w.iter().enumerate().map(|(r, wr)| wr * kt[(r, j)]);
                    let (h, size) = terms.fold((0.0, 0.0), |(h, s), x| (h + x, s + x.abs()));
                    h.abs() > self.tol.zero * size
                })
            })
        });
        p <= 1 || (p == 2 && visible)
    }

    /// Pick the observer in the null space of `space` and check it; where the space has more
    /// than one dimension, the sparsest one in it ([`Problem::sparsest`]).
    fn candidate(
        &self,
        chain: &Chain,
        space: Space,
        sens: &[Mat<f64>],
        null_dim: usize,
        forced: &[usize],
    ) -> Result<Observer, Why> {
        let first = self.pick(chain, space, sens, null_dim, forced)?;
        if space.ns.basis.ncols() <= 1 {
            return Ok(first);
        }
        Ok(self.sparsest(chain, space, sens, null_dim, forced, first))
    }

    /// The sparsest observer in a space of solutions: zeros imposed one group at a time,
    /// kept wherever an observer remains, until the space has one dimension (or nothing more
    /// can go). First columns of Φ (state by state: an observer of physical states, not of
    /// mixtures such as a_m + 0.4·a_m_dot), then whole outputs (the last back: N and M* keep
    /// the first outputs they can), then single entries of N (the last back) and of M*. The
    /// result is unique in its space, so a rational function of the model's symbols, and the
    /// same choice at every generic point (the order of the groups does not depend on values).
    fn sparsest(
        &self,
        chain: &Chain,
        space: Space,
        sens: &[Mat<f64>],
        null_dim: usize,
        forced: &[usize],
        first: Observer,
    ) -> Observer {
        let (p, nv) = (chain.p, chain.unknowns());
        let dim = space.ns.basis.ncols();
        let select = |cols: Vec<usize>| {
            Mat::from_fn(cols.len(), nv, |a, j| if j == cols[a] { 1.0 } else { 0.0 })
        };
        let of_output = |j: usize| select((0..=chain.k).map(|b| b * p + j).collect());
        let groups = (0..self.n())
            .map(|s| chain.column_rows(&unit(self.n(), s)))
            .chain((0..p).rev().map(of_output))
            .chain((0..p).rev().map(|j| select(vec![j])))
            .chain((p..nv).map(|c| select(vec![c])));
        let (mut system, mut ns, mut best) = (space.system.clone(), space.ns.clone(), first);
        for zeros in groups {
            if ns.basis.ncols() <= 1 {
                break;
            }
            let trial = stack(&[&system, &zeros], nv);
            let tns = null_space_equilibrated(&trial, self.tol.rank);
            if tns.basis.ncols() == ns.basis.ncols() {
                // Already zero on every solution: nothing chosen.
                continue;
            }
            if tns.basis.ncols() == 0 {
                continue;
            }
            let tspace = Space {
                ns: &tns,
                system: &trial,
            };
            if let Ok(obs) = self.pick(chain, tspace, sens, null_dim, forced) {
                best = obs;
                system = trial;
                ns = tns;
            }
        }
        best.sparsest_of = Some(dim);
        best
    }

    /// The observer of the direction that sees every fault it must (greatest sensitivity),
    /// checked.
    fn pick(
        &self,
        chain: &Chain,
        space: Space,
        sens: &[Mat<f64>],
        null_dim: usize,
        forced: &[usize],
    ) -> Result<Observer, Why> {
        let ns = space.ns;
        if ns.basis.ncols() == 0 {
            return Err(Why::NothingLeft(forced.to_vec()));
        }
        let dir = self.direction(ns, sens);
        let z: Vec<f64> = (0..ns.z_basis.nrows())
            .map(|i| (0..dir.len()).map(|j| ns.z_basis[(i, j)] * dir[j]).sum())
            .collect();
        let v: Vec<f64> = z.iter().zip(&ns.col_scale).map(|(z, c)| z * c).collect();
        let mut v = snap_null_vector(space.system, &z, &v, self.tol.zero);
        let Some(first) = v[..chain.p].iter().position(|x| *x != 0.0) else {
            return Err(Why::OnlyShifted);
        };
        let s = v[first];
        v.iter_mut().for_each(|x| *x /= s);
        let v = polish(space.system, &v, first, &self.tol).unwrap_or(v);
        self.observer(chain, &v, ns, null_dim, forced)
    }

    /// In the null space's own coordinates, the direction of greatest sensitivity to the
    /// faults it must see (each fault's rows weighted alike, in equilibrated, unit-free
    /// coordinates); where that direction misses one of them, its own best direction is added,
    /// so that every fault some solution sees is seen.
    fn direction(&self, ns: &NullSpace, sens: &[Mat<f64>]) -> Vec<f64> {
        let on_space = |m: &Mat<f64>| {
            let mz = Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * ns.col_scale[j]);
            let s = &mz * &ns.z_basis;
            let norm = frob(&s);
            if norm > 0.0 {
                Mat::from_fn(s.nrows(), s.ncols(), |i, j| s[(i, j)] / norm)
            } else {
                s
            }
        };
        let blocks: Vec<Mat<f64>> = sens.iter().map(on_space).collect();
        let refs: Vec<&Mat<f64>> = blocks.iter().collect();
        let d = ns.z_basis.ncols();
        let mut dir = leading_right_vector(&stack(&refs, d));
        if blocks.len() > 1 {
            for b in &blocks {
                let seen = (0..b.nrows())
                    .any(|i| (0..d).map(|j| b[(i, j)] * dir[j]).sum::<f64>().abs() > 1e-3);
                if !seen && frob(b) > 0.0 {
                    let own = leading_right_vector(b);
                    dir.iter_mut().zip(&own).for_each(|(x, o)| *x += 0.5 * o);
                }
            }
        }
        dir
    }

    fn observer(
        &self,
        chain: &Chain,
        v: &[f64],
        ns: &NullSpace,
        null_dim: usize,
        forced: &[usize],
    ) -> Result<Observer, Why> {
        let zero = self.tol.zero;
        let phi = snap(&chain.phi(v), &chain.phi_magnitude(v), zero);
        let local_m = mstar_from_phi(&phi, &self.ev.f, &self.c, &chain.m_star(v), &self.tol);
        let (n_vec, mstar) = self.embed(&chain.n_vec(v), &local_m);
        let fstar = shift_matrix(chain.k);
        let gstar = snap(&(&phi * &self.ev.g), &abs_product(&phi, &self.ev.g), zero);
        let eq8 = eq8_residuals(&phi, &n_vec, &fstar, &mstar, &gstar, self.ev);
        // First whether it is an observer at all, so that every later verdict is about one.
        let residual = eq8.max();
        if residual.is_nan() || residual > self.tol.eq8 {
            return Err(Why::Residual(Conditioning {
                residual,
                tolerance: self.tol.eq8,
                condition: 1.0 / ns.smallest_kept,
                spread: self.spread,
            }));
        }
        let sees: Vec<usize> = (0..self.targets.len())
            .filter(|&f| self.seen(f, &phi, &n_vec, &mstar))
            .collect();
        let blind_why = |f: usize| {
            if f != self.fault {
                Why::BlindTo(self.fault_names[f].clone())
            } else if forced.is_empty() {
                Why::Blind
            } else {
                Why::BlindAfter(forced.to_vec())
            }
        };
        if let Some(&f) = self.spec.sensitive.iter().find(|f| !sees.contains(f)) {
            return Err(blind_why(f));
        }
        let (fault_image, entry_row) = self.entry(&phi, &mstar).ok_or_else(|| {
            let output = self.sensor_output(self.fault).unwrap_or_default();
            Why::BiasUnseen(output)
        })?;
        let nonlinear = self.terms(&phi);
        if let Some(t) = nonlinear.iter().find(|t| t.status == TermStatus::Blocking) {
            return Err(Why::Blocking {
                row: t.row,
                states: t
                    .missing
                    .iter()
                    .map(|&s| self.state_names[s].clone())
                    .collect(),
            });
        }
        let reconstruction = self.reconstructions(&phi, &nonlinear);
        Ok(Observer {
            fault: self.fault,
            order: chain.k,
            n: n_vec,
            phi,
            fstar,
            mstar,
            gstar,
            fv: fault_image[entry_row],
            fault_image,
            entry_row,
            nonlinear,
            reconstruction,
            eq8,
            null_dim,
            feasible_dim: ns.basis.ncols(),
            annihilated_by_choice: forced.to_vec(),
            rank_gap: (ns.smallest_kept, ns.largest_dropped),
            sees,
            blind: self.spec.blind.clone(),
            outputs: self.outputs.clone(),
            sparsest_of: None,
        })
    }

    /// N and M* of the observer's outputs as the model's (zeros for the outputs not used).
    fn embed(&self, n_local: &[f64], m_local: &Mat<f64>) -> (Vec<f64>, Mat<f64>) {
        let p = self.ev.c.nrows();
        let mut n = vec![0.0; p];
        let mut m = Mat::zeros(m_local.nrows(), p);
        for (l, &j) in self.outputs.iter().enumerate() {
            n[j] = n_local[l];
            for i in 0..m_local.nrows() {
                m[(i, j)] = m_local[(i, l)];
            }
        }
        (n, m)
    }

    /// The name of the output of a sensor fault.
    fn sensor_output(&self, f: usize) -> Option<String> {
        match self.targets.get(f)? {
            Target::Output(l) => Some(self.output_names[self.outputs[*l]].clone()),
            _ => None,
        }
    }

    /// Whether the residual sees fault `f`: ΦE_f ≠ 0, or the sensor's output in N or M*
    /// (the transfer $N_j - C^{\ast}(sI - F^{\ast})^{-1} M^{\ast}_{:,j}$ is a polynomial in 1/s with
    /// these coefficients).
    fn seen(&self, f: usize, phi: &Mat<f64>, n: &[f64], mstar: &Mat<f64>) -> bool {
        match &self.targets[f] {
            Target::Column(w) => image(phi, w, self.tol.zero).iter().any(|x| *x != 0.0),
            Target::Output(l) => {
                let j = self.outputs[*l];
                n[j] != 0.0 || (0..mstar.nrows()).any(|i| mstar[(i, j)] != 0.0)
            }
            Target::Unused => false,
        }
    }

    /// The image of the reported fault and its first chain row. A sensor fault of constant
    /// size b acts, once $\tilde e = e + c\,b$ absorbs it ($c_1 = N_j$,
    /// $c_{i+1} = -M^{\ast}_{i,j}$), as an actuator fault of the last row with
    /// $f_k = -M^{\ast}_{k,j}$; `None` where that is zero.
    fn entry(&self, phi: &Mat<f64>, mstar: &Mat<f64>) -> Option<(Vec<f64>, usize)> {
        match self.targets.get(self.fault)? {
            Target::Column(w) => {
                let img = image(phi, w, self.tol.zero);
                let row = img.iter().position(|x| *x != 0.0)?;
                Some((img, row))
            }
            Target::Output(l) => {
                let k = mstar.nrows();
                let f = -mstar[(k - 1, self.outputs[*l])];
                let mut img = vec![0.0; k];
                img[k - 1] = f;
                // Only the identification of the size needs the steady effect.
                (f != 0.0 || self.spec.identifies != Some(self.fault)).then_some((img, k - 1))
            }
            Target::Unused => None,
        }
    }

    /// Status of every nonlinear row of B for the observer Φ (entries already snapped).
    fn terms(&self, phi: &Mat<f64>) -> Vec<Term> {
        self.terms
            .iter()
            .map(|(r, deps)| {
                let annihilated = (0..phi.nrows()).all(|i| phi[(i, *r)] == 0.0);
                let missing: Vec<usize> = if annihilated {
                    Vec::new()
                } else {
                    deps.iter()
                        .copied()
                        .filter(|&s| reconstruct(phi, &self.c, s, &self.tol).is_none())
                        .collect()
                };
                let status = match (annihilated, missing.is_empty()) {
                    (true, _) => TermStatus::Annihilated,
                    (false, true) => TermStatus::Admissible,
                    (false, false) => TermStatus::Blocking,
                };
                Term {
                    row: *r,
                    status,
                    depends_on: deps.clone(),
                    missing,
                }
            })
            .collect()
    }

    /// The states that admissible terms and the own fault's identification law need.
    fn reconstructions(&self, phi: &Mat<f64>, terms: &[Term]) -> Vec<Reconstruction> {
        let mut states: Vec<usize> = terms
            .iter()
            .filter(|t| t.status == TermStatus::Admissible)
            .flat_map(|t| t.depends_on.iter().copied())
            .chain(self.law_states.iter().copied())
            .collect();
        states.sort_unstable();
        states.dedup();
        states
            .into_iter()
            .filter_map(|s| {
                reconstruct(phi, &self.c, s, &self.tol).map(|(xstar, y_local)| {
                    let mut y = vec![0.0; self.ev.c.nrows()];
                    for (l, &j) in self.outputs.iter().enumerate() {
                        y[j] = y_local[l];
                    }
                    Reconstruction { state: s, xstar, y }
                })
            })
            .collect()
    }
}

/// Every subset of `items`, larger subsets first, each in lexicographic order; the empty set last.
fn subsets_largest_first(items: &[usize]) -> Vec<Vec<usize>> {
    let m = items.len().min(16);
    let mut all: Vec<Vec<usize>> = (0u32..(1 << m))
        .map(|mask| {
            (0..m)
                .filter(|b| mask & (1 << b) != 0)
                .map(|b| items[b])
                .collect()
        })
        .collect();
    all.sort_by(|a: &Vec<usize>, b: &Vec<usize>| b.len().cmp(&a.len()).then(a.cmp(b)));
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(json: &str) -> (Model, Evaluated) {
        let m = Model::from_json_str(json, "test.json").unwrap_or_else(|e| panic!("{e}"));
        let ev = m
            .evaluate(&m.default_point())
            .unwrap_or_else(|e| panic!("{e}"));
        (m, ev)
    }

    /// An oscillator x1' = x2, x2' = -x1 + d measured twice by the same sensor.
    const TWIN_SENSORS: &str = r#"{
        "name": "twin", "states": [{"name": "x1"}, {"name": "x2"}],
        "outputs": ["y1", "y2"], "C": [[1, 0], [1, 0]],
        "F": [[0, 1], [-1, 0]],
        "faults": [{"name": "d", "enters": "x2", "size": "s", "regressor": "1"}]
    }"#;

    #[test]
    fn a_many_dimensional_solution_space_is_reported_and_resolved_by_sparsity() {
        // By hand: with s = n1 + n2, φ1 = s e1, φ2 = s e2 − (m11 + m12) e1, and the chain end
        // gives m11 + m12 = 0 and m21 + m22 = −s: 6 unknowns, rank 2, a 4-dimensional space.
        // Order 1 only has N = [1, −1] (Φ = 0), blind to d. Dropping the second sensor
        // (n2 = m12 = m22 = 0, so m11 = 0 and m21 = −n1) leaves one observer, on the first
        // sensor alone: N = [1, 0], M* = [[0, 0], [−1, 0]], Φ = I, the fault in row 2 with
        // f_v = 1.
        let (m, ev) = model(TWIN_SENSORS);
        let o =
            synthesize_whole(&m, &ev, 0, &Tolerances::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((o.order, o.null_dim, o.feasible_dim), (2, 4, 1));
        assert_eq!(o.sparsest_of, Some(4));
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(o.n[0], 1.0) && close(o.n[1], 0.0), "N = {:?}", o.n);
        let want_m = [[0.0, 0.0], [-1.0, 0.0]];
        for (i, row) in want_m.iter().enumerate() {
            for (j, w) in row.iter().enumerate() {
                assert!(
                    close(o.mstar[(i, j)], *w),
                    "M*[{i}][{j}] = {}",
                    o.mstar[(i, j)]
                );
            }
        }
        assert!(close(o.phi[(0, 0)], 1.0) && close(o.phi[(1, 1)], 1.0));
        assert!(close(o.phi[(0, 1)], 0.0) && close(o.phi[(1, 0)], 0.0));
        assert!(
            o.entry_row == 1 && close(o.fv, 1.0),
            "v = {}, f_v = {}",
            o.entry_row + 1,
            o.fv
        );
        assert!(o.eq8.max() < 1e-14);
    }

    #[test]
    fn two_faults_in_one_equation_have_no_observer_and_every_order_says_why() {
        let json = r#"{
            "name": "same-row", "states": [{"name": "x1"}, {"name": "x2"}],
            "outputs": ["x1"], "F": [[0, 1], [-1, -0.5]],
            "faults": [
                {"name": "d1", "enters": "x2", "size": "s1", "regressor": "1"},
                {"name": "d2", "enters": "x2", "size": "s2", "regressor": "1"}
            ]
        }"#;
        let (m, ev) = model(json);
        for fault in 0..2 {
            let err = synthesize_whole(&m, &ev, fault, &Tolerances::default())
                .err()
                .unwrap_or_else(|| panic!("fault {fault} has an observer"));
            assert_eq!(err.attempts.len(), 2);
            assert_eq!((err.attempts[0].order, err.attempts[1].order), (1, 2));
        }
    }

    #[test]
    fn a_term_of_an_unmeasured_state_is_admissible_once_phi_spans_it() {
        // x1' = x2 + d, x2' = −x1 + x3 + sign(x3), x3' = −x3, y = x1. By hand: orders 1 and 2
        // have only the zero solution (e1F = e2 and φ2F ∋ e3 leave C's span); at order 3
        // m1 = −1, m2 = −1, m3 = −1 and Φ = [[1,0,0],[1,1,0],[0,1,1]] spans R³, so x3 =
        // xs3 − xs2 + y1 and sign(x3) is admissible.
        let json = r#"{
            "name": "admissible", "states": [{"name": "x1"}, {"name": "x2"}, {"name": "x3"}],
            "outputs": ["x1"], "F": [[0, 1, 0], [-1, 0, 1], [0, 0, -1]],
            "B": [0, "sign(x3)", 0],
            "faults": [{"name": "d", "enters": "x1", "size": "s", "regressor": "1"}]
        }"#;
        let (m, ev) = model(json);
        let o =
            synthesize_whole(&m, &ev, 0, &Tolerances::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(o.order, 3);
        assert_eq!(o.nonlinear[0].status, TermStatus::Admissible);
        let want_phi = [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]];
        for (i, row) in want_phi.iter().enumerate() {
            for (j, w) in row.iter().enumerate() {
                assert!(
                    (o.phi[(i, j)] - w).abs() < 1e-12,
                    "Φ[{i}][{j}] = {}",
                    o.phi[(i, j)]
                );
            }
        }
        let r = &o.reconstruction[0];
        assert_eq!((o.reconstruction.len(), r.state), (1, 2));
        // x3 = xs3 − xs2 + y1 is not the only form (xs1 = y1): check it computes x3 at a point.
        let got = [r.xstar[0], r.xstar[1], r.xstar[2], r.y[0]];
        let x = [0.3, -1.7, 2.9];
        let xs: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| want_phi[i][j] * x[j]).sum())
            .collect();
        let value = got[0] * xs[0] + got[1] * xs[1] + got[2] * xs[2] + got[3] * x[0];
        assert!(
            (value - x[2]).abs() < 1e-12,
            "reconstruction {got:?} gives {value}, not {}",
            x[2]
        );
    }

    #[test]
    fn an_unobservable_state_in_an_unremovable_term_blocks_at_every_order() {
        // As above but x3' = −x3 + x1 and x3 absent from x2': x3 never enters Φ, and sign(x3)
        // in row 2 cannot be annihilated (φ1 = e1 forces e2 into φ2): no observer. By hand:
        // order 1 has no solution (e1F = e2 is not a multiple of C = e1); order 2 has the one
        // Φ = [e1; e2], M* = [0; −1], blocking. With one output every solution of order 3 is
        // a multiple c(s)·b of that one (Φ's rows recombined, e2 still among them), so the
        // search stops there and says so.
        let json = r#"{
            "name": "blocking", "states": [{"name": "x1"}, {"name": "x2"}, {"name": "x3"}],
            "outputs": ["x1"], "F": [[0, 1, 0], [-1, 0, 0], [1, 0, -1]],
            "B": [0, "sign(x3)", 0],
            "faults": [{"name": "d", "enters": "x1", "size": "s", "regressor": "1"}]
        }"#;
        let (m, ev) = model(json);
        let err = synthesize_whole(&m, &ev, 0, &Tolerances::default())
            .err()
            .unwrap_or_else(|| panic!("an observer was found"));
        assert_eq!(err.attempts.len(), 3);
        assert_eq!(err.attempts[0].reasons, vec![Why::ZeroSolution]);
        assert!(
            err.attempts[1]
                .reasons
                .iter()
                .any(|w| w.to_string().contains("row 2 of B is blocking (x3")),
            "{err}"
        );
        assert_eq!(err.attempts[2].reasons, vec![Why::MultipleOf(2)], "{err}");
    }
}
