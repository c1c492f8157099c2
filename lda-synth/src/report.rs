//! Serialisable reports of a synthesis, for `lda derive --format json` and any program that
//! reads it. Indices are 1-based here, as in the paper.

use crate::expr::{signed_sum, Expr};
use crate::model::{Evaluated, Model};
use crate::synth::{NoObserver, Observer, Reconstruction};
use faer::Mat;
use indexmap::IndexMap;
use serde::Serialize;

/// A matrix as a list of rows.
pub type Rows = Vec<Vec<f64>>;

/// Rows of a faer matrix.
pub fn rows(m: &Mat<f64>) -> Rows {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// The numeric system matrices at the point.
#[derive(Debug, Clone, Serialize)]
#[allow(non_snake_case)]
pub struct Matrices {
    /// F.
    pub F: Rows,
    /// G.
    pub G: Rows,
    /// C.
    pub C: Rows,
    /// E (one column per fault).
    pub E: Rows,
    /// W (one column per unknown input).
    pub W: Rows,
}

/// eq. 8 residuals.
#[derive(Debug, Clone, Serialize)]
pub struct Eq8Json {
    /// C*Φ − NC, relative.
    pub output: f64,
    /// ΦF − F*Φ − M*C, relative.
    pub dynamics: f64,
    /// G* − ΦG, relative.
    pub input: f64,
}

/// One nonlinear row of B.
#[derive(Debug, Clone, Serialize)]
pub struct TermJson {
    /// State row of B, 1-based.
    pub row: usize,
    /// The state whose equation it is in.
    pub state: String,
    /// annihilated, admissible or blocking.
    pub status: &'static str,
    /// States it depends on.
    pub depends_on: Vec<String>,
    /// States it needs that the observer cannot compute.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub missing: Vec<String>,
}

/// A state computed from the observer.
#[derive(Debug, Clone, Serialize)]
pub struct ReconstructionJson {
    /// The state.
    pub state: String,
    /// `a_g_dot = xs2 - 5.05*y1` in the expression language (`xs_i` = x*_i, `y_j` = output j).
    pub expr: String,
    /// Coefficients of x*.
    pub xstar: Vec<f64>,
    /// Coefficients of y.
    pub y: Vec<f64>,
}

/// How the observer was chosen.
#[derive(Debug, Clone, Serialize)]
pub struct ChoiceJson {
    /// Dimension of the null space of the chain and decoupling equations.
    pub null_dim: usize,
    /// Dimension left after the chosen annihilations.
    pub feasible_dim: usize,
    /// Rows of B (1-based) annihilated by choice.
    pub annihilated_by_choice: Vec<usize>,
    /// Smallest singular value kept, relative.
    pub smallest_kept_sv: f64,
    /// Largest singular value dropped, relative.
    pub largest_dropped_sv: f64,
    /// In words.
    pub note: String,
}

/// One observer, or the reason there is none.
#[derive(Debug, Clone, Serialize)]
#[allow(non_snake_case)]
pub struct ObserverJson {
    /// Fault name.
    pub fault: String,
    /// Order k, `null` where none exists up to order n.
    pub order: Option<usize>,
    /// Why there is no observer (one entry per order tried).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub N: Option<Vec<f64>>,
    /// Φ.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Phi: Option<Rows>,
    /// F*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Fstar: Option<Rows>,
    /// M*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Mstar: Option<Rows>,
    /// G*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Gstar: Option<Rows>,
    /// B* = ΦB, one expression per observer row, in the model's symbols.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Bstar: Option<Vec<String>>,
    /// The states B* needs, computed from (x*, y).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reconstruction: Option<Vec<ReconstructionJson>>,
    /// First chain row (1-based) where the fault enters: v of section 4.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub entry_row: Option<usize>,
    /// f_v.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fv: Option<f64>,
    /// ΦE of the own fault.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault_image: Option<Vec<f64>>,
    /// eq. 8 residuals.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eq8_residual: Option<Eq8Json>,
    /// Every nonlinear row of B.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonlinear: Option<Vec<TermJson>>,
    /// How the solution was chosen.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub choice: Option<ChoiceJson>,
    /// Closed forms (with `--symbolic`).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub symbolic: Option<SymbolicJson>,
}

/// The closed forms of one observer, as strings of the expression language.
#[derive(Debug, Clone, Serialize, Default)]
#[allow(non_snake_case)]
pub struct SymbolicJson {
    /// N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub N_sym: Option<Vec<String>>,
    /// Φ.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Phi_sym: Option<Vec<Vec<String>>>,
    /// F*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Fstar_sym: Option<Vec<Vec<String>>>,
    /// M*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Mstar_sym: Option<Vec<Vec<String>>>,
    /// G*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Gstar_sym: Option<Vec<Vec<String>>>,
    /// B* as a function of (x*, y, ρ): `xs_i` = x*_i, output names = measurements.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Bstar_sym: Option<Vec<String>>,
    /// B* = ΦB in the states.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Bstar_x_sym: Option<Vec<String>>,
    /// `state = expression of (x*, y)` for each state B* needs that is not measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reconstruction_sym: Option<Vec<String>>,
    /// Why there is no closed form.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub symbolic_error: Option<String>,
}

impl SymbolicJson {
    /// The closed form of one observer, or the reason there is none.
    pub fn new(
        model: &Model,
        atoms: &crate::symbolic::Atoms,
        cf: &Result<crate::symbolic::closed::ClosedForm, crate::symbolic::closed::ClosedFormError>,
    ) -> Self {
        let cf = match cf {
            Ok(cf) => cf,
            Err(e) => {
                return SymbolicJson {
                    symbolic_error: Some(e.to_string()),
                    ..Default::default()
                }
            }
        };
        let show = |rows: &[Vec<crate::symbolic::ratfun::RatFun>]| -> Vec<Vec<String>> {
            rows.iter()
                .map(|r| r.iter().map(|x| atoms.show(x)).collect())
                .collect()
        };
        SymbolicJson {
            N_sym: Some(cf.n.iter().map(|x| atoms.show(x)).collect()),
            Phi_sym: Some(show(&cf.phi)),
            Fstar_sym: Some(show(&cf.fstar)),
            Mstar_sym: Some(show(&cf.mstar)),
            Gstar_sym: Some(show(&cf.gstar)),
            Bstar_sym: Some(cf.bstar.iter().map(|e| e.to_string()).collect()),
            Bstar_x_sym: Some(cf.bstar_x.iter().map(|e| e.to_string()).collect()),
            reconstruction_sym: Some(
                cf.reconstruction
                    .iter()
                    .map(|(s, e)| format!("{} = {e}", model.states[*s].name))
                    .collect(),
            ),
            symbolic_error: None,
        }
    }
}

/// The report of `lda derive`.
#[derive(Debug, Clone, Serialize)]
pub struct DeriveReport {
    /// Model name.
    pub model: String,
    /// State names, in order.
    pub states: Vec<String>,
    /// Output names, in order.
    pub outputs: Vec<String>,
    /// Input names, in order.
    pub inputs: Vec<String>,
    /// Every symbol's value at the point.
    pub point: IndexMap<String, f64>,
    /// F, G, C, E, W at the point.
    pub matrices: Matrices,
    /// One entry per fault.
    pub observers: Vec<ObserverJson>,
    /// Everything a runtime needs: feedback, identification law, Φ̇ correction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design: Option<crate::design::Design>,
}

impl DeriveReport {
    /// Add the closed form of every observer (`lda derive --symbolic`).
    pub fn add_symbolic(&mut self, model: &Model) {
        let Some(mut sys) = crate::symbolic::SymSystem::of(model) else {
            for o in &mut self.observers {
                o.symbolic = Some(SymbolicJson {
                    symbolic_error: Some("an entry divides by zero".into()),
                    ..Default::default()
                });
            }
            return;
        };
        let forms = crate::symbolic::closed::closed_forms(model, &mut sys);
        for (o, cf) in self.observers.iter_mut().zip(&forms) {
            o.symbolic = Some(SymbolicJson::new(model, &sys.atoms, cf));
        }
    }

    /// Build the report of a synthesis.
    pub fn new(model: &Model, ev: &Evaluated, results: &[Result<Observer, NoObserver>]) -> Self {
        let names = |v: &[crate::model::Variable]| v.iter().map(|s| s.name.clone()).collect();
        DeriveReport {
            model: model.name.clone(),
            states: names(&model.states),
            outputs: model.outputs.clone(),
            inputs: names(&model.inputs),
            point: ev.values.clone(),
            matrices: Matrices {
                F: rows(&ev.f),
                G: rows(&ev.g),
                C: rows(&ev.c),
                E: rows(&ev.e),
                W: rows(&ev.w),
            },
            observers: results.iter().map(|r| observer_json(model, r)).collect(),
            design: None,
        }
    }
}

fn observer_json(model: &Model, r: &Result<Observer, NoObserver>) -> ObserverJson {
    let o = match r {
        Ok(o) => o,
        Err(e) => {
            return ObserverJson {
                fault: model.faults[e.fault].name.clone(),
                order: None,
                reason: Some(e.to_string()),
                N: None,
                Phi: None,
                Fstar: None,
                Mstar: None,
                Gstar: None,
                Bstar: None,
                reconstruction: None,
                entry_row: None,
                fv: None,
                fault_image: None,
                eq8_residual: None,
                nonlinear: None,
                choice: None,
                symbolic: None,
            }
        }
    };
    let state = |s: usize| model.states[s].name.clone();
    ObserverJson {
        fault: model.faults[o.fault].name.clone(),
        order: Some(o.order),
        reason: None,
        N: Some(o.n.clone()),
        Phi: Some(rows(&o.phi)),
        Fstar: Some(rows(&o.fstar)),
        Mstar: Some(rows(&o.mstar)),
        Gstar: Some(rows(&o.gstar)),
        Bstar: Some(bstar(model, &o.phi).iter().map(|e| e.to_string()).collect()),
        reconstruction: Some(
            o.reconstruction
                .iter()
                .map(|r| ReconstructionJson {
                    state: state(r.state),
                    expr: format!("{} = {}", state(r.state), reconstruction_expr(r)),
                    xstar: r.xstar.clone(),
                    y: r.y.clone(),
                })
                .collect(),
        ),
        entry_row: Some(o.entry_row + 1),
        fv: Some(o.fv),
        fault_image: Some(o.fault_image.clone()),
        eq8_residual: Some(Eq8Json {
            output: o.eq8.output,
            dynamics: o.eq8.dynamics,
            input: o.eq8.input,
        }),
        nonlinear: Some(
            o.nonlinear
                .iter()
                .map(|t| TermJson {
                    row: t.row + 1,
                    state: state(t.row),
                    status: t.status.as_str(),
                    depends_on: t.depends_on.iter().map(|&s| state(s)).collect(),
                    missing: t.missing.iter().map(|&s| state(s)).collect(),
                })
                .collect(),
        ),
        choice: Some(choice_json(o)),
        symbolic: None,
    }
}

fn choice_json(o: &Observer) -> ChoiceJson {
    let note = if o.feasible_dim <= 1 {
        "unique up to the scaling of N".to_string()
    } else {
        format!(
            "the solutions form a {}-dimensional space; the direction of greatest sensitivity to the fault was taken",
            o.feasible_dim
        )
    };
    ChoiceJson {
        null_dim: o.null_dim,
        feasible_dim: o.feasible_dim,
        annihilated_by_choice: o.annihilated_by_choice.iter().map(|r| r + 1).collect(),
        smallest_kept_sv: o.rank_gap.0,
        largest_dropped_sv: o.rank_gap.1,
        note,
    }
}

/// Σ coefficient · term over nonzero coefficients, as an expression (0 when empty).
pub fn linear_combination(terms: impl IntoIterator<Item = (f64, Expr)>) -> Expr {
    signed_sum(terms.into_iter().filter(|(c, _)| *c != 0.0).map(|(c, e)| {
        let mag = c.abs();
        (c < 0.0, (mag != 1.0).then_some(Expr::Num(mag)), e)
    }))
}

/// B* = ΦB, row by row, as expressions of the model's symbols with Φ's numbers.
pub fn bstar(model: &Model, phi: &Mat<f64>) -> Vec<Expr> {
    (0..phi.nrows())
        .map(|i| {
            linear_combination(
                model
                    .b
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| !b.expr.is_zero())
                    .map(|(r, b)| (phi[(i, r)], b.expr.clone())),
            )
        })
        .collect()
}

/// `xs2 - 5.05*y1`: a reconstruction in the names `xs_i` (x*_i) and `y_j`.
pub fn reconstruction_expr(r: &Reconstruction) -> Expr {
    let names: Vec<String> = (1..=r.y.len()).map(|j| format!("y{j}")).collect();
    reconstruction_in(r, &names)
}

/// A reconstruction in the names `xs_i` (x*_i) and the given output names.
pub fn reconstruction_in(r: &Reconstruction, outputs: &[String]) -> Expr {
    let xs = r
        .xstar
        .iter()
        .enumerate()
        .map(|(i, c)| (*c, Expr::Name(format!("xs{}", i + 1))));
    let ys =
        r.y.iter()
            .zip(outputs)
            .map(|(c, n)| (*c, Expr::Name(n.clone())));
    let scale = r
        .xstar
        .iter()
        .chain(&r.y)
        .fold(0.0f64, |a, c| a.max(c.abs()));
    linear_combination(xs.chain(ys).map(|(c, e)| (clean(c, scale), e)))
}

/// Round away floating dust for display: |c| below 1e-12 of the largest coefficient becomes 0,
/// and c within 1e-12 of ±1 becomes ±1.
fn clean(c: f64, scale: f64) -> f64 {
    if c.abs() < 1e-12 * scale {
        0.0
    } else if (c.abs() - 1.0).abs() < 1e-12 {
        c.signum()
    } else {
        c
    }
}
