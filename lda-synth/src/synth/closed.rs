//! The observer of each fault in closed form.
//!
//! The numeric synthesis at a generic point (parameters and signals moved off any special
//! values) fixes the structure: the order k, the rows of B annihilated by choice, and which
//! unknowns of $v = [N, m_1, \dots, m_k]$ are zero. The same equations
//! $\varphi_k F = m_k C$, $\varphi_i E_j = 0$ are then set up over $\mathbb{Q}(\text{atoms})$
//! and solved exactly ([`crate::symbolic::solve`]) with the normalising entry of N equal to 1; Φ follows
//! from the chain $\varphi_1 = NC$, $\varphi_{i+1} = \varphi_i F - m_i C$, and the chain end is
//! verified to vanish identically. B* = ΦB is formed with B's expressions, and the states it
//! needs that are not measured are replaced by their reconstruction from $(x^{\ast}, y)$.

use super::system::SymSystem;
use crate::lang::expr::{signed_sum, Expr};
use crate::model::{Model, Point, Symbol};
use crate::symbolic::budget::{Budget, Exceeded, Meter, Stage};
use crate::symbolic::ratfun::RatFun;
use crate::symbolic::solve::{solve_within, SolveError};
use crate::synth::{NoObserver, Observer};
use std::collections::BTreeSet;

/// Why a closed form could not be derived.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClosedFormError {
    /// The numeric synthesis found no observer at the generic point.
    #[error("no observer at the generic point: {0}")]
    NoObserver(NoObserver),
    /// The model could not be evaluated at the generic point or its operating point.
    #[error("the model cannot be evaluated at the generic point: {0}")]
    Evaluation(String),
    /// The solutions form a space of more than one dimension; the numeric choice in it is
    /// not a rational function of the symbols.
    #[error(
        "the observer is not unique (a {0}-dimensional solution space); no closed form is given"
    )]
    NotUnique(usize),
    /// The exact equations could not be solved with the numeric structure.
    #[error("the exact equations could not be solved: {0}")]
    Solve(SolveError),
    /// The exact work passed its budget ([`Budget`]).
    #[error("{0}")]
    Budget(#[from] Exceeded),
    /// The exact solution does not close the chain (the generic point was not generic).
    #[error("the exact solution does not satisfy eq. 8 identically")]
    NotIdentical,
    /// An entry of the model divides by zero symbolically.
    #[error("an entry of F, G or a fault column divides by zero")]
    DivisionByZero,
    /// The closed form has another order than the observer at the operating point, which is
    /// then a special point of the model (or too badly scaled for the numeric synthesis).
    #[error("the closed form, derived at a generic point, has order {generic}; the observer at the operating point has order {here}{why}")]
    OtherOrder {
        /// The order at the generic point.
        generic: usize,
        /// The order at the operating point.
        here: usize,
        /// Why, starting with `: ` (the entries that vanish here and not in general), or empty.
        why: String,
    },
}

impl From<SolveError> for ClosedFormError {
    fn from(e: SolveError) -> Self {
        match e {
            SolveError::Budget(b) => ClosedFormError::Budget(b),
            other => ClosedFormError::Solve(other),
        }
    }
}

/// One observer with every matrix in closed form.
#[derive(Debug, Clone)]
pub struct ClosedForm {
    /// Index of the fault.
    pub fault: usize,
    /// Order k.
    pub order: usize,
    /// N (p).
    pub n: Vec<RatFun>,
    /// Φ (k × n).
    pub phi: Vec<Vec<RatFun>>,
    /// F* (k × k).
    pub fstar: Vec<Vec<RatFun>>,
    /// M* (k × p).
    pub mstar: Vec<Vec<RatFun>>,
    /// G* (k × m).
    pub gstar: Vec<Vec<RatFun>>,
    /// B* = ΦB as expressions of the states.
    pub bstar_x: Vec<Expr>,
    /// B* as expressions of (x*, y, ρ): `xs_i` for x*_i, output names for y.
    pub bstar: Vec<Expr>,
    /// Each state B* needs that is not an output, as an expression of (x*, y).
    pub reconstruction: Vec<(usize, Expr)>,
    /// The exact work it took, in the units of [`Budget`].
    pub work: u64,
}

/// A point of `model` moved off special values: every parameter, signal and state value
/// multiplied by a fixed pseudo-random factor in [0.8, 1.25] (zeros become values in
/// [0.3, 0.9]), so that no entry vanishes or coincides by accident.
pub fn generic_point(model: &Model) -> Point {
    let mut point = model.default_point();
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let names: Vec<(String, f64)> = point.iter().map(|(n, v)| (n.to_string(), v)).collect();
    for (name, v) in names {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let u = (state >> 11) as f64 / (1u64 << 53) as f64;
        let new = if v == 0.0 {
            0.3 + 0.6 * u
        } else {
            v * 0.8 * (1.25f64 / 0.8).powf(u)
        };
        // Setting a known name to a finite value cannot fail.
        let _ = point.set(&name, new);
    }
    point
}

/// The closed forms of a model: its symbolic system and every fault's observer.
#[derive(Debug, Clone)]
pub struct ClosedForms {
    /// The model's matrices over the atoms (which gain the opaque atoms of B).
    pub sys: SymSystem,
    /// One closed form per fault, or why there is none.
    pub forms: Vec<Result<ClosedForm, ClosedFormError>>,
}

/// Σ_l a_l b_l, skipping zeros; each product (and the sum it enters) charged to `meter`.
fn dot<'a>(
    pairs: impl Iterator<Item = (&'a RatFun, &'a RatFun)>,
    meter: &mut Meter,
    stage: Stage,
) -> Result<RatFun, Exceeded> {
    let mut acc = RatFun::zero();
    for (a, b) in pairs.filter(|(a, b)| !a.is_zero() && !b.is_zero()) {
        meter.ratfun_product(a, b, stage)?;
        let t = a.mul(b);
        meter.ratfun_product(&acc, &t, stage)?;
        acc = acc.add(&t);
    }
    Ok(acc)
}

/// Row vector times matrix.
fn row_times(
    row: &[RatFun],
    m: &[Vec<RatFun>],
    meter: &mut Meter,
    stage: Stage,
) -> Result<Vec<RatFun>, Exceeded> {
    let cols = m.first().map_or(0, Vec::len);
    (0..cols)
        .map(|j| dot(row.iter().zip(m.iter().map(|r| &r[j])), meter, stage))
        .collect()
}

/// The linear maps $\varphi_i = v^T P_i^T$ as rows: `maps[i][col]` is the row vector (length n)
/// that unknown `col` contributes to $\varphi_{i+1}$; plus the chain end.
struct SymChain {
    p: usize,
    maps: Vec<Vec<Vec<RatFun>>>,
    end: Vec<Vec<RatFun>>,
}

impl SymChain {
    fn new(sys: &SymSystem, k: usize, meter: &mut Meter) -> Result<SymChain, Exceeded> {
        let p = sys.c.len();
        let nv = p * (k + 1);
        // Unknown col of block b contributes −C[col % p] to φ_{b+1} (b ≥ 1) and +C to φ_1 (b = 0).
        let block = |b: usize| -> Vec<Vec<RatFun>> {
            (0..nv)
                .map(|col| {
                    if col / p == b {
                        let row = &sys.c[col % p];
                        if b == 0 {
                            row.clone()
                        } else {
                            row.iter().map(RatFun::neg).collect()
                        }
                    } else {
                        vec![RatFun::zero(); sys.f.len()]
                    }
                })
                .collect()
        };
        let mut maps = vec![block(0)];
        for i in 1..=k {
            let prev = &maps[i - 1];
            let add = block(i);
            let next: Vec<Vec<RatFun>> = prev
                .iter()
                .zip(&add)
                .map(|(row, extra)| {
                    let prod = row_times(row, &sys.f, meter, Stage::Chain)?;
                    Ok(prod.iter().zip(extra).map(|(a, b)| a.add(b)).collect())
                })
                .collect::<Result<_, Exceeded>>()?;
            if i == k {
                return Ok(SymChain {
                    p,
                    maps,
                    end: transpose(&next),
                });
            }
            maps.push(next);
        }
        unreachable!("the loop returns at i = k")
    }

    /// The k rows $w^T P_i$: unknown col's contribution to $\varphi_i w$.
    fn column_rows(&self, w: &[RatFun], meter: &mut Meter) -> Result<Vec<Vec<RatFun>>, Exceeded> {
        self.maps
            .iter()
            .map(|m| {
                m.iter()
                    .map(|row| dot(row.iter().zip(w), meter, Stage::Chain))
                    .collect()
            })
            .collect()
    }
}

fn transpose(m: &[Vec<RatFun>]) -> Vec<Vec<RatFun>> {
    let cols = m.first().map_or(0, Vec::len);
    (0..cols)
        .map(|j| m.iter().map(|r| r[j].clone()).collect())
        .collect()
}

fn unit(n: usize, r: usize) -> Vec<RatFun> {
    (0..n)
        .map(|i| {
            if i == r {
                RatFun::one()
            } else {
                RatFun::zero()
            }
        })
        .collect()
}

/// The closed form of the observer whose numeric form (at a generic point) is `obs`, within
/// the default [`Budget`].
pub fn closed_form(
    model: &Model,
    sys: &mut SymSystem,
    obs: &Observer,
) -> Result<ClosedForm, ClosedFormError> {
    closed_form_within(model, sys, obs, &mut Budget::default().meter())
}

/// As [`closed_form`], the work counted on `meter`.
pub fn closed_form_within(
    model: &Model,
    sys: &mut SymSystem,
    obs: &Observer,
    meter: &mut Meter,
) -> Result<ClosedForm, ClosedFormError> {
    if obs.feasible_dim > 1 {
        return Err(ClosedFormError::NotUnique(obs.feasible_dim));
    }
    let (k, n) = (obs.order, model.n());
    let chain = SymChain::new(sys, k, meter)?;
    let p = chain.p;
    let mut rows: Vec<Vec<RatFun>> = chain.end.clone();
    let others = obs.blind.iter().filter_map(|&j| sys.e.get(j)).chain(&sys.w);
    for w in others {
        rows.extend(chain.column_rows(w, meter)?);
    }
    for &r in &obs.annihilated_by_choice {
        rows.extend(chain.column_rows(&unit(n, r), meter)?);
    }
    // The numeric solution's support; the normalising unknown is N's first nonzero entry.
    let numeric: Vec<f64> = obs
        .n
        .iter()
        .copied()
        .chain(
            (0..k)
                .flat_map(|i| (0..p).map(move |j| (i, j)))
                .map(|(i, j)| obs.mstar[(i, j)]),
        )
        .collect();
    let support: Vec<usize> = (0..numeric.len()).filter(|&c| numeric[c] != 0.0).collect();
    let norm = support
        .first()
        .copied()
        .filter(|&c| c < p)
        .ok_or(ClosedFormError::NotIdentical)?;
    let unknowns: Vec<usize> = support.iter().copied().filter(|&c| c != norm).collect();
    let a: Vec<Vec<RatFun>> = rows
        .iter()
        .map(|r| unknowns.iter().map(|&c| r[c].clone()).collect())
        .collect();
    let b: Vec<RatFun> = rows.iter().map(|r| r[norm].neg()).collect();
    let sol = solve_within(&a, &b, meter)?;
    let mut v = vec![RatFun::zero(); p * (k + 1)];
    v[norm] = RatFun::one();
    for (x, &c) in sol.x.into_iter().zip(&unknowns) {
        v[c] = x;
    }
    let n_vec: Vec<RatFun> = v[..p].to_vec();
    let mstar: Vec<Vec<RatFun>> = (0..k)
        .map(|i| v[(i + 1) * p..(i + 2) * p].to_vec())
        .collect();
    let phi = phi_of(sys, &n_vec, &mstar, meter)?;
    let end: Vec<RatFun> = row_times(&phi[k - 1], &sys.f, meter, Stage::Chain)?
        .iter()
        .zip(row_times(&mstar[k - 1], &sys.c, meter, Stage::Chain)?)
        .map(|(a, b)| a.sub(&b))
        .collect();
    if end.iter().any(|x| !x.is_zero()) {
        return Err(ClosedFormError::NotIdentical);
    }
    let gstar: Vec<Vec<RatFun>> = phi
        .iter()
        .map(|row| row_times(row, &sys.g, meter, Stage::Chain))
        .collect::<Result<_, _>>()?;
    let fstar = (0..k)
        .map(|i| {
            (0..k)
                .map(|j| {
                    if j == i + 1 {
                        RatFun::one()
                    } else {
                        RatFun::zero()
                    }
                })
                .collect()
        })
        .collect();
    let bstar_x: Vec<Expr> = phi
        .iter()
        .map(|row| bstar_row(model, sys, row))
        .collect::<Option<_>>()
        .ok_or(ClosedFormError::DivisionByZero)?;
    let reconstruction = reconstructions(model, sys, obs, &phi, meter)?;
    let bstar = bstar_x
        .iter()
        .map(|e| substitute_states(model, e, &reconstruction))
        .collect();
    Ok(ClosedForm {
        fault: obs.fault,
        order: k,
        n: n_vec,
        phi,
        fstar,
        mstar,
        gstar,
        bstar_x,
        bstar,
        reconstruction,
        work: meter.spent(),
    })
}

/// Φ from N and M* by the chain.
fn phi_of(
    sys: &SymSystem,
    n_vec: &[RatFun],
    mstar: &[Vec<RatFun>],
    meter: &mut Meter,
) -> Result<Vec<Vec<RatFun>>, Exceeded> {
    let mut phi = vec![row_times(n_vec, &sys.c, meter, Stage::Chain)?];
    for m in &mstar[..mstar.len() - 1] {
        let last = &phi[phi.len() - 1];
        let next: Vec<RatFun> = row_times(last, &sys.f, meter, Stage::Chain)?
            .iter()
            .zip(row_times(m, &sys.c, meter, Stage::Chain)?)
            .map(|(a, b)| a.sub(&b))
            .collect();
        phi.push(next);
    }
    Ok(phi)
}

/// Σ_r Φ_r B_r as an expression.
fn bstar_row(model: &Model, sys: &SymSystem, row: &[RatFun]) -> Option<Expr> {
    let terms = row
        .iter()
        .zip(&model.b)
        .filter(|(_, b)| !b.expr.is_zero())
        .map(|(c, b)| (c.clone(), b.expr.clone()));
    Some(combination(sys, terms))
}

/// Σ c_i·e_i with unit coefficients dropped and negative ones subtracted (0 when empty).
fn combination(sys: &SymSystem, terms: impl IntoIterator<Item = (RatFun, Expr)>) -> Expr {
    signed_sum(
        terms
            .into_iter()
            .filter(|(c, _)| !c.is_zero())
            .map(|(c, e)| {
                let negative = sys.atoms.show(&c).starts_with('-');
                let mag = if negative { c.neg() } else { c };
                (negative, (!mag.is_one()).then(|| sys.atoms.expr(&mag)), e)
            }),
    )
}

/// The states B* needs, except those that are outputs themselves, in closed form.
fn reconstructions(
    model: &Model,
    sys: &mut SymSystem,
    obs: &Observer,
    phi: &[Vec<RatFun>],
    meter: &mut Meter,
) -> Result<Vec<(usize, Expr)>, ClosedFormError> {
    let mut out = Vec::new();
    for rec in &obs.reconstruction {
        if model.outputs.contains(&model.states[rec.state].name) {
            continue;
        }
        // Unknowns: the α_i and β_j the numeric reconstruction uses.
        let xs: Vec<usize> = (0..rec.xstar.len())
            .filter(|&i| rec.xstar[i] != 0.0)
            .collect();
        let ys: Vec<usize> = (0..rec.y.len()).filter(|&j| rec.y[j] != 0.0).collect();
        let a: Vec<Vec<RatFun>> = (0..model.n())
            .map(|col| {
                xs.iter()
                    .map(|&i| phi[i][col].clone())
                    .chain(ys.iter().map(|&j| sys.c[j][col].clone()))
                    .collect()
            })
            .collect();
        let b = unit(model.n(), rec.state);
        let sol = solve_within(&a, &b, meter)?;
        let names = xs
            .iter()
            .map(|i| format!("xs{}", i + 1))
            .chain(ys.iter().map(|&j| model.outputs[j].clone()));
        let terms = sol.x.into_iter().zip(names.map(Expr::Name));
        out.push((rec.state, combination(sys, terms)));
    }
    Ok(out)
}

/// Replace each reconstructed state by its expression, inlining named expressions that
/// depend on such a state.
pub fn substitute_states(model: &Model, e: &Expr, rec: &[(usize, Expr)]) -> Expr {
    let replaced: BTreeSet<usize> = rec.iter().map(|(s, _)| *s).collect();
    e.substitute(&|name| match model.symbol(name) {
        Some(Symbol::State(s)) => rec.iter().find(|(r, _)| *r == s).map(|(_, x)| x.clone()),
        Some(Symbol::Expression(i)) => {
            let def = &model.expressions[i].entry.expr;
            let deps = model.state_deps(def);
            (!deps.is_disjoint(&replaced)).then(|| substitute_states(model, def, rec))
        }
        _ => None,
    })
}
