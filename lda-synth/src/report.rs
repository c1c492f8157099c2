//! The reports of an analysis, for `lda derive` and `lda gains` (as JSON for programs, and
//! the values the command line lays out as text). Rows are 1-based here, as in the paper.

use crate::design::analysis::Analysis;
use crate::design::feedback::{open_loop_rows, FeedbackDesign};
use crate::design::{Design, Missing, MissingReason};
use crate::diagnose::robustness::Robustness;
use crate::lang::expr::Expr;
use crate::linalg::nullspace::rows;
use crate::model::Model;
use crate::symbolic::ratfun::RatFun;
use crate::symbolic::Atoms;
use crate::synth::closed::{ClosedForm, ClosedFormError};
use crate::synth::{NoObserver, Observer, TermStatus};
use crate::wire::one_based;
use indexmap::IndexMap;
use serde::Serialize;

/// A matrix as a list of rows.
pub type Rows = Vec<Vec<f64>>;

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
    pub status: TermStatus,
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

/// One observer as numbers at the point.
#[derive(Debug, Clone, Serialize)]
#[allow(non_snake_case)]
pub struct NumericJson {
    /// N.
    pub N: Vec<f64>,
    /// Φ.
    pub Phi: Rows,
    /// F*.
    pub Fstar: Rows,
    /// M*.
    pub Mstar: Rows,
    /// G*.
    pub Gstar: Rows,
    /// B* = ΦB, one expression per observer row, in the model's symbols.
    pub Bstar: Vec<Expr>,
    /// The states B* needs, computed from (x*, y).
    pub reconstruction: Vec<ReconstructionJson>,
    /// First chain row (1-based) where the fault enters: v of section 4.
    #[serde(serialize_with = "one_based")]
    pub entry_row: usize,
    /// f_v.
    pub fv: f64,
    /// ΦE of the own fault.
    pub fault_image: Vec<f64>,
    /// eq. 8 residuals.
    pub eq8_residual: Eq8Json,
    /// Every nonlinear row of B.
    pub nonlinear: Vec<TermJson>,
    /// How the solution was chosen.
    pub choice: ChoiceJson,
}

/// One observer, or the reason there is none.
#[derive(Debug, Clone, Serialize)]
pub struct ObserverJson {
    /// Fault name.
    pub fault: String,
    /// Order k, `null` where none exists up to order n.
    pub order: Option<usize>,
    /// Why there is no observer (one entry per order tried).
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "reason")]
    pub reason: Option<NoObserver>,
    /// What fails, where there is no observer: the condition (a colliding fault, a blocking
    /// term) without which one exists, and states the linear part does not observe.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub explanation: Option<String>,
    /// The matrices at the point.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub numeric: Option<NumericJson>,
    /// Closed forms (with `--symbolic`).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub symbolic: Option<SymbolicJson>,
}

fn reason<S: serde::Serializer>(r: &Option<NoObserver>, s: S) -> Result<S::Ok, S::Error> {
    crate::wire::display_opt(r, s)
}

/// The closed forms of one observer.
#[derive(Debug, Clone, Serialize, Default)]
#[allow(non_snake_case)]
pub struct SymbolicJson {
    /// N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub N_sym: Option<Vec<Expr>>,
    /// Φ.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Phi_sym: Option<Vec<Vec<Expr>>>,
    /// F*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Fstar_sym: Option<Vec<Vec<Expr>>>,
    /// M*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Mstar_sym: Option<Vec<Vec<Expr>>>,
    /// G*.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Gstar_sym: Option<Vec<Vec<Expr>>>,
    /// B* as a function of (x*, y, ρ): `xs_i` = x*_i, output names = measurements.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Bstar_sym: Option<Vec<Expr>>,
    /// B* = ΦB in the states.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Bstar_x_sym: Option<Vec<Expr>>,
    /// `state = expression of (x*, y)` for each state B* needs that is not measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reconstruction_sym: Option<Vec<String>>,
    /// Why there is no closed form.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub symbolic_error: Option<String>,
}

impl SymbolicJson {
    /// The closed form of one observer, or the reason there is none.
    pub fn new(model: &Model, atoms: &Atoms, cf: &Result<ClosedForm, ClosedFormError>) -> Self {
        let cf = match cf {
            Ok(cf) => cf,
            Err(e) => return SymbolicJson::error(e.to_string()),
        };
        let rows = |m: &[Vec<RatFun>]| -> Vec<Vec<Expr>> {
            m.iter()
                .map(|r| r.iter().map(|x| atoms.expr(x)).collect())
                .collect()
        };
        SymbolicJson {
            N_sym: Some(cf.n.iter().map(|x| atoms.expr(x)).collect()),
            Phi_sym: Some(rows(&cf.phi)),
            Fstar_sym: Some(rows(&cf.fstar)),
            Mstar_sym: Some(rows(&cf.mstar)),
            Gstar_sym: Some(rows(&cf.gstar)),
            Bstar_sym: Some(cf.bstar.clone()),
            Bstar_x_sym: Some(cf.bstar_x.clone()),
            reconstruction_sym: Some(
                cf.reconstruction
                    .iter()
                    .map(|(s, e)| format!("{} = {e}", model.states[*s].name))
                    .collect(),
            ),
            symbolic_error: None,
        }
    }

    fn error(message: String) -> Self {
        SymbolicJson {
            symbolic_error: Some(message),
            ..Default::default()
        }
    }
}

/// The JSON of `lda derive --format json`: the report's fields, then `robustness` where it was
/// computed, serialised in one pass (a model of many parts has a large report: no
/// intermediate tree).
#[derive(Debug, Serialize)]
pub struct DeriveJson<'a> {
    /// The report.
    #[serde(flatten)]
    pub report: &'a DeriveReport,
    /// The robustness section, if it could be computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robustness: Option<&'a Robustness>,
}

/// `value` as the text [`serde_json::to_string_pretty`] writes, byte for byte, written faster:
/// a line break and its indentation in one piece, and the numbers 0 and 1 without formatting
/// (the report of a model of many parts lists Φ, M* and F over every state: mostly zeros).
pub fn to_json_pretty<T: Serialize + ?Sized>(value: &T) -> serde_json::Result<String> {
    let mut out = Vec::with_capacity(4096);
    let mut ser = serde_json::Serializer::with_formatter(&mut out, Pretty::default());
    value.serialize(&mut ser)?;
    // The serializer writes UTF-8 only; an error here would be its bug, reported as one.
    String::from_utf8(out).map_err(|e| serde::ser::Error::custom(e.to_string()))
}

/// serde_json's `PrettyFormatter` with its indent of two spaces (the same output).
#[derive(Default)]
struct Pretty {
    level: usize,
    has_value: bool,
}

/// A comma, a line break and the indentation of the levels up to 64, sliced (from 1 where
/// no comma is due).
const BREAK: [u8; 130] = {
    let mut b = [b' '; 130];
    b[0] = b',';
    b[1] = b'\n';
    b
};

impl Pretty {
    fn line<W: ?Sized + std::io::Write>(&self, w: &mut W, comma: bool) -> std::io::Result<()> {
        let from = usize::from(!comma);
        match BREAK.get(from..2 * self.level + 2) {
            Some(s) => w.write_all(s),
            None => {
                w.write_all(&BREAK[from..2])?;
                (0..self.level).try_for_each(|_| w.write_all(b"  "))
            }
        }
    }

    fn open<W: ?Sized + std::io::Write>(&mut self, w: &mut W, c: &[u8]) -> std::io::Result<()> {
        self.level += 1;
        self.has_value = false;
        w.write_all(c)
    }

    fn close<W: ?Sized + std::io::Write>(&mut self, w: &mut W, c: &[u8]) -> std::io::Result<()> {
        self.level = self.level.saturating_sub(1);
        if self.has_value {
            self.line(w, false)?;
        }
        w.write_all(c)
    }
}

impl serde_json::ser::Formatter for Pretty {
    fn write_f64<W: ?Sized + std::io::Write>(&mut self, w: &mut W, x: f64) -> std::io::Result<()> {
        match x {
            0.0 if x.is_sign_positive() => w.write_all(b"0.0"),
            1.0 => w.write_all(b"1.0"),
            _ => serde_json::ser::CompactFormatter.write_f64(w, x),
        }
    }

    fn begin_array<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.open(w, b"[")
    }

    fn end_array<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.close(w, b"]")
    }

    fn begin_array_value<W: ?Sized + std::io::Write>(
        &mut self,
        w: &mut W,
        first: bool,
    ) -> std::io::Result<()> {
        self.line(w, !first)
    }

    fn end_array_value<W: ?Sized + std::io::Write>(&mut self, _: &mut W) -> std::io::Result<()> {
        self.has_value = true;
        Ok(())
    }

    fn begin_object<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.open(w, b"{")
    }

    fn end_object<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.close(w, b"}")
    }

    fn begin_object_key<W: ?Sized + std::io::Write>(
        &mut self,
        w: &mut W,
        first: bool,
    ) -> std::io::Result<()> {
        self.line(w, !first)
    }

    fn begin_object_value<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        w.write_all(b": ")
    }

    fn end_object_value<W: ?Sized + std::io::Write>(&mut self, _: &mut W) -> std::io::Result<()> {
        self.has_value = true;
        Ok(())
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
    pub design: Option<Design>,
}

impl DeriveReport {
    /// The report of an analysis with its design; with `symbolic`, every observer's closed
    /// form as well.
    pub fn new(analysis: &Analysis, design: Option<Design>, symbolic: bool) -> Self {
        let model = analysis.model();
        let ev = &analysis.evaluated;
        let names = |v: &[crate::model::Variable]| v.iter().map(|s| s.name.clone()).collect();
        // The outputs' names in reconstructions, made once (not once per observer).
        let y: Vec<String> = (1..=model.p()).map(|j| format!("y{j}")).collect();
        // Only with `symbolic` are the closed forms asked for (and derived, if the design
        // has not needed them).
        let closed = |i: usize| match symbolic.then(|| analysis.symbolic()) {
            None => None,
            Some(None) => Some(SymbolicJson::error("an entry divides by zero".into())),
            Some(Some(s)) => Some(SymbolicJson::new(
                model,
                &s.closed.sys.atoms,
                &s.closed.forms[i],
            )),
        };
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
            observers: analysis
                .observers
                .iter()
                .enumerate()
                .map(|(i, r)| ObserverJson {
                    fault: model.faults[i].name.clone(),
                    order: r.as_ref().ok().map(|o| o.order),
                    reason: r.as_ref().err().cloned(),
                    explanation: analysis.explanation(i),
                    numeric: r.as_ref().ok().map(|o| numeric_json(model, o, &y)),
                    symbolic: closed(i),
                })
                .collect(),
            design,
        }
    }
}

/// One observer's numbers; `y` names the outputs `y1 … yp`.
fn numeric_json(model: &Model, o: &Observer, y: &[String]) -> NumericJson {
    let state = |s: usize| model.states[s].name.clone();
    NumericJson {
        N: o.n.clone(),
        Phi: rows(&o.phi),
        Fstar: rows(&o.fstar),
        Mstar: rows(&o.mstar),
        Gstar: rows(&o.gstar),
        Bstar: o.bstar(model),
        reconstruction: o
            .reconstruction
            .iter()
            .map(|r| ReconstructionJson {
                state: state(r.state),
                expr: format!("{} = {}", state(r.state), r.expr(y)),
                xstar: r.xstar.clone(),
                y: r.y.clone(),
            })
            .collect(),
        entry_row: o.entry_row,
        fv: o.fv,
        fault_image: o.fault_image.clone(),
        eq8_residual: Eq8Json {
            output: o.eq8.output,
            dynamics: o.eq8.dynamics,
            input: o.eq8.input,
        },
        nonlinear: o
            .nonlinear
            .iter()
            .map(|t| TermJson {
                row: t.row + 1,
                state: state(t.row),
                status: t.status,
                depends_on: t.depends_on.iter().map(|&s| state(s)).collect(),
                missing: t.missing.iter().map(|&s| state(s)).collect(),
            })
            .collect(),
        choice: choice_json(o),
    }
}

fn choice_json(o: &Observer) -> ChoiceJson {
    let note = if let (Some(d), true) = (o.sparsest_of, o.feasible_dim <= 1) {
        format!(
            "the solutions form a {d}-dimensional space; the sparsest observer in it was taken \
             (columns of Φ, then outputs and entries of N and M* set to zero while an observer \
             remained), unique up to the scaling of N"
        )
    } else if o.feasible_dim <= 1 {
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

/// The gains of one observer, as `lda gains` reports them.
#[derive(Debug, Clone, Serialize)]
pub struct GainsEntry {
    /// Fault name.
    pub fault: String,
    /// Order k.
    pub order: usize,
    /// Row v − 1 (0-based) where the fault enters.
    #[serde(serialize_with = "one_based")]
    pub entry_row: usize,
    /// Scheme, poles, gains, feedback rows, integral row, stability.
    #[serde(flatten)]
    pub feedback: FeedbackDesign,
    /// Rows without feedback (0-based).
    #[serde(serialize_with = "one_based_all")]
    pub open_loop_rows: Vec<usize>,
}

fn one_based_all<S: serde::Serializer>(v: &[usize], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(|r| r + 1))
}

/// The report of `lda gains`.
#[derive(Debug, Clone, Serialize)]
pub struct GainsReport {
    /// Model name.
    pub model: String,
    /// One entry per observer with a feedback design.
    pub observers: Vec<GainsEntry>,
    /// Faults without an observer or without poles/gains, with the reason.
    pub missing: Vec<Missing>,
}

impl GainsReport {
    /// The gains part of a design.
    pub fn new(d: &Design) -> GainsReport {
        let mut missing = d.missing.clone();
        let mut observers = Vec::new();
        for o in &d.observers {
            let Some(f) = &o.feedback else {
                let reason = o.feedback_misfit().map_or(MissingReason::NoFeedback, |m| {
                    MissingReason::FeedbackMisfit(m.clone())
                });
                missing.push(Missing {
                    fault: o.fault.clone(),
                    reason,
                });
                continue;
            };
            observers.push(GainsEntry {
                fault: o.fault.clone(),
                order: o.order,
                entry_row: o.entry_row,
                feedback: f.clone(),
                open_loop_rows: open_loop_rows(o.order, &f.feedback),
            });
        }
        GainsReport {
            model: d.model.clone(),
            observers,
            missing,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::to_json_pretty;
    use serde_json::json;

    /// The fast writer against serde_json's own pretty printer, on values that exercise every
    /// rule: empty and nested containers, depth past the indentation kept in one piece, the
    /// numbers written without formatting next to their neighbours (-0, 1e-320, 1 − ε), and
    /// strings that need escapes.
    #[test]
    fn pretty_json_is_serde_json_pretty() {
        let mut deep = json!([0.0]);
        for i in 0..70 {
            deep = json!({ format!("k{i}"): [deep, [], {}] });
        }
        let values = [
            json!(null),
            json!([]),
            json!({}),
            json!([[], {}, [[]], {"a": {}}]),
            json!([
                0.0,
                -0.0,
                1.0,
                -1.0,
                1e-320,
                0.999_999_999_999_999_9,
                2.5e300,
                7
            ]),
            json!({"s": "a\"b\\c\n\u{1}é", "t": true, "f": false, "n": null}),
            json!({"rows": [[1.0, 0.0], [0.0, 1.0]], "x": {"y": [{"z": 0.0}]}}),
            deep,
        ];
        for v in &values {
            let ours = to_json_pretty(v).map_err(|e| e.to_string());
            let theirs = serde_json::to_string_pretty(v).map_err(|e| e.to_string());
            assert_eq!(ours, theirs, "{v}");
        }
        // f64 values go through Serialize for f64, not serde_json::Value: NaN is null there.
        let floats = vec![0.0, -0.0, 1.0, f64::NAN, f64::INFINITY, 0.1];
        let ours = to_json_pretty(&floats).map_err(|e| e.to_string());
        assert_eq!(
            ours,
            serde_json::to_string_pretty(&floats).map_err(|e| e.to_string())
        );
        assert!(ours.is_ok_and(|s| s.contains("  -0.0,\n  1.0,\n  null,")));
    }

    /// An expression is written as the string it prints as, also where it is a zero or a
    /// name written without `Display` (and -0, which prints with its sign, through it).
    #[test]
    fn expressions_are_written_as_they_print() {
        use crate::lang::expr::Expr;
        let exprs = [
            Expr::Num(0.0),
            Expr::Num(-0.0),
            Expr::Num(2.5),
            Expr::Name("a_g_dot_0".into()),
            Expr::Neg(Box::new(Expr::Name("x".into()))),
        ];
        let ours = to_json_pretty(&exprs).map_err(|e| e.to_string());
        let quoted: Vec<String> = exprs.iter().map(|e| format!("  \"{e}\"")).collect();
        assert_eq!(ours, Ok(format!("[\n{}\n]", quoted.join(",\n"))));
        assert_eq!(
            quoted[..4],
            ["  \"0\"", "  \"-0\"", "  \"2.5\"", "  \"a_g_dot_0\""]
        );
    }
}
