//! The nuisance signals of the drift-free law: how a unit sensor bias or a unit initial error
//! of an open-loop row reaches an observer's additive estimate.
//!
//! Along a trajectory the observer with its feedback is linear in its error, so the
//! sensitivity $S = \partial(x^{\ast}, z)/\partial b$ of its state to a constant bias $b$ of
//! output m obeys
//! $$\dot S_i = S_{i+1} + \sum_j \Big(\frac{\partial B^{\ast}_i}{\partial x^{\ast}_j} + P_{x,ij}\Big) S_j + k_{p,i}\ \delta r + k_{i,i} S_z +
//!   M^{\ast}_{im} + \frac{\partial B^{\ast}_i}{\partial y_m} + P_{y,im}, \qquad
//!   \dot S_z = \delta r = N_m - S_1,$$
//! from $S(0) = 0$; for a unit initial error of open-loop row ρ the forcing terms in m drop
//! and $S(0) = e_\rho$. The nuisance signal is the estimate's response, the law applied to
//! $(\delta r, S_z)$: $s = S_z/(f_v T_0)$ (integral scheme) or $T\ \delta r/f_v$. The
//! derivatives of B* are taken here once, with the named expressions that depend on an output
//! written out; `sign` has derivative 0, so a term that switches contributes nothing between
//! its switchings.
//!
//! The design JSON carries `Bstar_dx`, `Bstar_dy` and the list of nuisances; with the
//! observer's own matrices these are the rows above, which [`NuisanceDesign::rows`] (through
//! `ObserverDesign::nuisance_rows`) writes as expressions for the runtime and for generated
//! code alike.

use crate::design::feedback::FeedbackDesign;
use crate::lang::diff::partial;
use crate::lang::expr::{BinOp, Expr};
use crate::wire::one_based;
use indexmap::IndexMap;
use serde::Serialize;
use std::collections::BTreeSet;

/// The matrices of one observer that its nuisance signals are read from, in the observer's
/// names (`xs1 … xsk`, the outputs, the named expressions).
#[derive(Debug, Clone, Copy)]
pub struct ObserverRows<'a> {
    /// The order k.
    pub order: usize,
    /// N (p).
    pub n: &'a [Expr],
    /// M* (k × p).
    pub mstar: &'a [Vec<Expr>],
    /// B* (k).
    pub bstar: &'a [Expr],
    /// The open-loop rows (0-based).
    pub open_loop: &'a [usize],
}

/// What one nuisance signal is the response to.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NuisanceKind {
    /// A unit initial error of an open-loop row (0-based here, 1-based in the JSON).
    Initial {
        /// The row.
        #[serde(serialize_with = "one_based")]
        row: usize,
    },
    /// A unit constant bias of an output.
    Bias {
        /// The output's index in the design's outputs.
        #[serde(skip)]
        output: usize,
        /// Its name (`output` in the JSON).
        #[serde(rename = "output")]
        name: String,
    },
}

pub use crate::model::NuisanceSet;

/// One nuisance signal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Nuisance {
    /// A readable name: `x*3(0)`, `bias a_m_dot`.
    pub name: String,
    /// What it responds to.
    #[serde(flatten)]
    pub kind: NuisanceKind,
}

/// The nuisance signals of one observer and the derivatives of B* they need.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct NuisanceDesign {
    /// The signals, in the order of the law's coefficients ĉ.
    pub signals: Vec<Nuisance>,
    /// ∂B*_i/∂x*_j (k × k).
    #[serde(rename = "Bstar_dx")]
    pub bstar_dx: Vec<Vec<Expr>>,
    /// ∂B*_i/∂y_m (k × p).
    #[serde(rename = "Bstar_dy")]
    pub bstar_dy: Vec<Vec<Expr>>,
}

/// Why the nuisance signals of an observer cannot be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{expr}` has no derivative by {name}")]
pub struct NuisanceError {
    /// The expression.
    pub expr: Expr,
    /// The variable.
    pub name: String,
}

fn name(n: &str) -> Expr {
    Expr::Name(n.to_string())
}

fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    Expr::Bin(op, Box::new(a), Box::new(b))
}

/// The left fold of the terms (0 for none).
fn sum(terms: Vec<Expr>) -> Expr {
    terms
        .into_iter()
        .reduce(|a, b| bin(BinOp::Add, a, b))
        .unwrap_or(Expr::Num(0.0))
}

/// `c·w`, or nothing for a literal zero.
fn times(c: &Expr, w: Expr) -> Option<Expr> {
    match c {
        c if c.is_zero() => None,
        Expr::Num(v) if *v == 1.0 => Some(w),
        c => Some(bin(BinOp::Mul, c.clone(), w)),
    }
}

impl NuisanceDesign {
    /// The nuisances `set` of an observer with the rows B* (in `xs1 … xsk`, the outputs and
    /// the named expressions `named`, in evaluation order) and the correction's P_y `py`: an
    /// output is read where N, M*, ∂B*/∂y or P_y has a nonzero entry in its column, and its
    /// bias drifts where that entry is in an open-loop row.
    ///
    /// # Errors
    /// A term of B* without a derivative.
    pub fn new(
        od: ObserverRows<'_>,
        outputs: &[String],
        named: &IndexMap<String, Expr>,
        py: &[Vec<Expr>],
        set: NuisanceSet,
    ) -> Result<NuisanceDesign, NuisanceError> {
        let k = od.order;
        let inline = output_dependent(&used_by(named, od.bstar), outputs);
        let b: Vec<Expr> = od
            .bstar
            .iter()
            .map(|e| e.substitute(&|n| inline.get(n).cloned()))
            .collect();
        // A row without the name has the derivative 0, which `partial` would find by walking
        // it: with many outputs (parts of a model side by side) most rows name few of them.
        let d = |e: &Expr, names: &BTreeSet<String>, v: &str| match names.contains(v) {
            false => Ok(Expr::Num(0.0)),
            true => partial(e, v).ok_or_else(|| NuisanceError {
                expr: e.clone(),
                name: v.to_string(),
            }),
        };
        let xs: Vec<String> = (1..=k).map(|i| format!("xs{i}")).collect();
        let jac = |vars: &[String]| -> Result<Vec<Vec<Expr>>, NuisanceError> {
            b.iter()
                .map(|e| {
                    let names = e.names();
                    vars.iter().map(|v| d(e, &names, v)).collect()
                })
                .collect()
        };
        let (bstar_dx, bstar_dy) = (jac(&xs)?, jac(outputs)?);
        let in_rows = |rows: &[Vec<Expr>], m: usize, r: usize| {
            rows.get(r)
                .and_then(|x| x.get(m))
                .is_some_and(|e| !e.is_zero())
        };
        let forces = |m: usize, r: usize| {
            in_rows(od.mstar, m, r) || in_rows(&bstar_dy, m, r) || in_rows(py, m, r)
        };
        let open = od.open_loop;
        let drifts = |m: usize| open.iter().any(|&r| forces(m, r));
        let reads =
            |m: usize| od.n.get(m).is_some_and(|e| !e.is_zero()) || (0..k).any(|r| forces(m, r));
        let initial = open
            .iter()
            .filter(|_| set == NuisanceSet::All)
            .map(|&row| Nuisance {
                name: format!("x*{}(0)", row + 1),
                kind: NuisanceKind::Initial { row },
            });
        let chosen = |m: usize| match set {
            NuisanceSet::Drifting => drifts(m),
            NuisanceSet::All => reads(m),
        };
        let biases = (0..outputs.len()).filter(|&m| chosen(m)).map(|m| Nuisance {
            name: format!("bias {}", outputs[m]),
            kind: NuisanceKind::Bias {
                output: m,
                name: outputs[m].clone(),
            },
        });
        Ok(NuisanceDesign {
            signals: initial.chain(biases).collect(),
            bstar_dx,
            bstar_dy,
        })
    }
}

/// The named expressions that `rows` use, directly or through others, in evaluation order:
/// one pass backwards, since each uses only earlier ones. Only these can be inlined into
/// the rows, and a model of many parts has many more.
fn used_by(named: &IndexMap<String, Expr>, rows: &[Expr]) -> IndexMap<String, Expr> {
    let mut used: BTreeSet<String> = rows.iter().flat_map(Expr::names).collect();
    let mut out: Vec<(&String, &Expr)> = Vec::new();
    for (n, e) in named.iter().rev() {
        if used.contains(n) {
            used.extend(e.names());
            out.push((n, e));
        }
    }
    out.into_iter()
        .rev()
        .map(|(n, e)| (n.clone(), e.clone()))
        .collect()
}

/// The named expressions whose value depends on an output, written out in base names.
fn output_dependent(named: &IndexMap<String, Expr>, outputs: &[String]) -> IndexMap<String, Expr> {
    let mut map: IndexMap<String, Expr> = IndexMap::new();
    for (n, e) in named {
        let inlined = e.substitute(&|m| map.get(m).cloned());
        if inlined.names().iter().any(|m| outputs.contains(m)) {
            map.insert(n.clone(), inlined);
        }
    }
    map
}

impl NuisanceDesign {
    /// The right-hand side of nuisance signal `i`'s sensitivity (k rows of x*, then z) and
    /// its δr, in the observer's names and the sensitivity's own `state` (k + 1 names, z
    /// last), for the observer `od` with feedback `fb` and the correction terms P_x, P_y it
    /// runs with. `None` for no such signal.
    pub fn rows(
        &self,
        od: ObserverRows<'_>,
        fb: &FeedbackDesign,
        (px, py): (&[Vec<Expr>], &[Vec<Expr>]),
        i: usize,
        state: &[String],
    ) -> Option<(Vec<Expr>, Expr)> {
        let k = od.order;
        let nu = self.signals.get(i)?;
        if state.len() != k + 1 {
            return None;
        }
        let bias = match nu.kind {
            NuisanceKind::Bias { output, .. } => Some(output),
            NuisanceKind::Initial { .. } => None,
        };
        let s = |j: usize| name(&state[j]);
        let dr = match bias.and_then(|m| od.n.get(m)).filter(|e| !e.is_zero()) {
            Some(nm) => bin(BinOp::Sub, nm.clone(), s(0)),
            None => Expr::Neg(Box::new(s(0))),
        };
        let entry =
            |rows: &[Vec<Expr>], r: usize, c: usize| rows.get(r).and_then(|x| x.get(c)).cloned();
        let rows = (0..k)
            .map(|r| {
                let mut t: Vec<Expr> = Vec::new();
                if r + 1 < k {
                    t.push(s(r + 1));
                }
                for j in 0..k {
                    for m in [self.bstar_dx.as_slice(), px] {
                        t.extend(entry(m, r, j).and_then(|c| times(&c, s(j))));
                    }
                }
                if let Some(m) = bias {
                    for rows in [od.mstar, self.bstar_dy.as_slice(), py] {
                        t.extend(entry(rows, r, m).filter(|e| !e.is_zero()));
                    }
                }
                for (g, w) in [
                    (fb.feedback.kp.get(r), dr.clone()),
                    (fb.feedback.ki.get(r), s(k)),
                ] {
                    if let Some(&g) = g.filter(|g| **g != 0.0) {
                        t.push(bin(BinOp::Mul, Expr::Num(g), w));
                    }
                }
                sum(t)
            })
            .chain([dr.clone()])
            .collect();
        Some((rows, dr))
    }
}
