//! Comparison of derived observers with reference observers (such as the paper's printed
//! O1–O3), entry by entry, at several points of a trajectory.
//!
//! A reference observer is checked twice: against the derived one (every entry of N, Φ, F*,
//! M*, G* and B*), and against eq. 8 on its own. Where the derived observer is unique (a
//! one-dimensional solution space, N normalised), a reference that differs from it cannot
//! satisfy eq. 8, so every difference is an entry to correct. Recorded errata (printed value,
//! corrected value, reason) are checked too: the corrected value must equal the derived one
//! and the corrected reference must satisfy eq. 8.

use crate::input::error::{InputError, InputErrorKind as K};
use crate::input::{self, InputLimits};
use crate::lang::expr::{name_column, Expr};
use crate::linalg::nullspace::rows;
use crate::model::{Model, RawEntry};
use crate::symbolic::ratfun::RatFun;
use crate::synth::closed::{ClosedForm, ClosedForms};
use crate::synth::SymSystem;
use crate::synth::{bstar, eq8_residuals, synthesize_all, Observer, Tolerances};
use faer::Mat;
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Relative tolerance for two entries to count as equal.
pub const ENTRY_RTOL: f64 = 1e-9;
/// Tolerance on the relative eq. 8 residual for a reference observer to satisfy eq. 8.
pub const EQ8_TOL: f64 = 1e-9;

mod raw {
    use crate::model::RawEntry;
    use indexmap::IndexMap;
    use serde::Deserialize;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Reference {
        #[serde(default)]
        pub source: String,
        #[serde(default)]
        pub model: Option<String>,
        #[serde(default, rename = "notes")]
        pub _notes: Vec<String>,
        #[serde(default)]
        pub symbols: IndexMap<String, RawEntry>,
        pub trajectory: Trajectory,
        pub observers: Vec<Observer>,
        #[serde(default)]
        pub errata: Vec<super::Erratum>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Trajectory {
        #[serde(default)]
        pub description: String,
        pub times: Vec<f64>,
        pub values: IndexMap<String, RawEntry>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(non_snake_case)]
    pub struct Observer {
        pub name: String,
        pub fault: String,
        #[serde(default)]
        pub equation: String,
        pub N: Vec<RawEntry>,
        pub Phi: Vec<Vec<RawEntry>>,
        pub Fstar: Vec<Vec<RawEntry>>,
        pub Mstar: Vec<Vec<RawEntry>>,
        pub Gstar: Vec<Vec<RawEntry>>,
        pub Bstar: Vec<RawEntry>,
    }
}

/// A recorded misprint of a reference entry.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Erratum {
    /// Observer name (O1).
    pub observer: String,
    /// Matrix name: N, Phi, Fstar, Mstar, Gstar, Bstar.
    pub matrix: String,
    /// 1-based row.
    pub row: usize,
    /// 1-based column.
    pub col: usize,
    /// The entry as printed.
    pub printed: String,
    /// The corrected entry.
    pub corrected: String,
    /// One line: why.
    pub reason: String,
}

/// A parsed reference entry.
#[derive(Debug, Clone)]
struct RefEntry {
    src: String,
    expr: Expr,
    path: String,
}

/// The matrices of one reference observer (entries as expressions).
#[derive(Debug, Clone)]
struct RefObserver {
    name: String,
    fault: usize,
    equation: String,
    /// (matrix name, rows of entries), in the order N, Phi, Fstar, Mstar, Gstar, Bstar.
    matrices: Vec<(&'static str, Vec<Vec<RefEntry>>)>,
}

/// A validated reference file.
#[derive(Debug, Clone)]
pub struct Reference {
    file: String,
    source: String,
    times: Vec<f64>,
    trajectory: Vec<(String, Expr)>,
    trajectory_description: String,
    observers: Vec<RefObserver>,
    errata: Vec<(Erratum, Expr, Expr)>,
}

/// The names of the compared matrices, in output order.
pub const MATRICES: [&str; 6] = ["N", "Phi", "Fstar", "Mstar", "Gstar", "Bstar"];

impl Reference {
    /// Read and validate a reference file (`-`: standard input) against `model`, within the
    /// default [`InputLimits`].
    pub fn from_file(path: &Path, model: &Model) -> Result<Reference, InputError> {
        Reference::from_file_with(path, model, InputLimits::default())
    }

    /// Read and validate a reference file (`-`: standard input) against `model` within
    /// `limits`.
    pub fn from_file_with(
        path: &Path,
        model: &Model,
        limits: InputLimits,
    ) -> Result<Reference, InputError> {
        let file = input::display_name(path);
        let raw: raw::Reference = input::read_json_with(path, limits)?;
        RefBuilder {
            file: &file,
            model,
            aliases: Vec::new(),
        }
        .build(raw)
    }
}

struct RefBuilder<'a> {
    file: &'a str,
    model: &'a Model,
    aliases: Vec<(String, Expr)>,
}

impl RefBuilder<'_> {
    fn err(&self, path: impl Into<String>, kind: K) -> InputError {
        InputError::at(self.file, path, kind)
    }

    /// Parse `src` and resolve its names: model symbols, aliases, and `extra`.
    fn expr(&self, src: &str, path: &str, extra: &[&str]) -> Result<Expr, InputError> {
        let e = Expr::parse(src).map_err(|e| {
            self.err(path, K::Parse(e.message.clone()))
                .with_column(e.column)
        })?;
        for name in e.names() {
            let known = self.model.symbol(&name).is_some()
                || self.aliases.iter().any(|(a, _)| *a == name)
                || extra.contains(&name.as_str());
            if !known {
                let column = name_column(src, &name).unwrap_or(1);
                let known = self
                    .model
                    .symbol_names()
                    .chain(self.aliases.iter().map(|(a, _)| a.as_str()))
                    .chain(extra.iter().copied());
                let hint = crate::model::suggestion(&name, known);
                return Err(self
                    .err(path, K::UnknownName { hint, name })
                    .with_column(column));
            }
        }
        let aliases = &self.aliases;
        Ok(e.substitute(&|n| aliases.iter().find(|(a, _)| a == n).map(|(_, x)| x.clone())))
    }

    fn build(mut self, raw: raw::Reference) -> Result<Reference, InputError> {
        if let Some(name) = &raw.model {
            if *name != self.model.name {
                return Err(self.err(
                    "$.model",
                    K::Invalid(format!(
                        "the reference is for the model `{name}`, not `{}`",
                        self.model.name
                    )),
                ));
            }
        }
        for (name, e) in &raw.symbols {
            let x = self.expr(&e.0, &format!("$.symbols.{name}"), &[])?;
            self.aliases.push((name.clone(), x));
        }
        let trajectory = self.trajectory(&raw.trajectory)?;
        if raw.observers.is_empty() {
            return Err(self.err(
                "$.observers",
                K::Invalid("give at least one observer to check".into()),
            ));
        }
        let observers = raw
            .observers
            .iter()
            .enumerate()
            .map(|(i, o)| self.observer(o, i))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, o) in observers.iter().enumerate() {
            if observers[..i].iter().any(|p| p.name == o.name) {
                return Err(self.err(
                    format!("$.observers[{i}].name"),
                    K::Duplicate(o.name.clone()),
                ));
            }
        }
        let errata = raw
            .errata
            .iter()
            .enumerate()
            .map(|(i, e)| self.erratum(e, i, &observers))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Reference {
            file: self.file.to_string(),
            source: raw.source,
            times: raw.trajectory.times.clone(),
            trajectory,
            trajectory_description: raw.trajectory.description.clone(),
            observers,
            errata,
        })
    }

    fn trajectory(&self, t: &raw::Trajectory) -> Result<Vec<(String, Expr)>, InputError> {
        if t.times.is_empty() {
            return Err(self.err(
                "$.trajectory.times",
                K::Invalid("give at least one time".into()),
            ));
        }
        let point = self.model.default_point();
        t.values
            .iter()
            .map(|(name, e)| {
                let path = format!("$.trajectory.values.{name}");
                if point.get(name).is_none() {
                    return Err(self.err(
                        &path,
                        K::UnknownName {
                            name: name.clone(),
                            hint: "; trajectory values set signals, states or parameters".into(),
                        },
                    ));
                }
                Ok((name.clone(), self.expr(&e.0, &path, &["t"])?))
            })
            .collect()
    }

    fn observer(&self, o: &raw::Observer, i: usize) -> Result<RefObserver, InputError> {
        let path = format!("$.observers[{i}]");
        let fault = self
            .model
            .faults
            .iter()
            .position(|f| f.name == o.fault)
            .ok_or_else(|| {
                self.err(
                    format!("{path}.fault"),
                    K::UnknownName {
                        name: o.fault.clone(),
                        hint: crate::model::suggestion(
                            &o.fault,
                            self.model.faults.iter().map(|f| f.name.as_str()),
                        ),
                    },
                )
            })?;
        let (k, n, p, m) = (
            o.Phi.len(),
            self.model.n(),
            self.model.p(),
            self.model.inputs.len(),
        );
        if k == 0 {
            return Err(self.err(
                format!("{path}.Phi"),
                K::Invalid(
                    "Phi needs at least one row: its number of rows is the observer's order".into(),
                ),
            ));
        }
        let as_col = |v: &[RawEntry]| v.iter().map(|e| vec![e.clone()]).collect::<Vec<_>>();
        let specs: [(&'static str, Vec<Vec<RawEntry>>, usize, usize); 6] = [
            ("N", vec![o.N.clone()], 1, p),
            ("Phi", o.Phi.clone(), k, n),
            ("Fstar", o.Fstar.clone(), k, k),
            ("Mstar", o.Mstar.clone(), k, p),
            ("Gstar", o.Gstar.clone(), k, m),
            ("Bstar", as_col(&o.Bstar), k, 1),
        ];
        let matrices = specs
            .into_iter()
            .map(|(name, rows, nr, nc)| {
                Ok((name, self.matrix(&rows, &format!("{path}.{name}"), nr, nc)?))
            })
            .collect::<Result<_, InputError>>()?;
        Ok(RefObserver {
            name: o.name.clone(),
            fault,
            equation: o.equation.clone(),
            matrices,
        })
    }

    fn matrix(
        &self,
        rows: &[Vec<RawEntry>],
        path: &str,
        nr: usize,
        nc: usize,
    ) -> Result<Vec<Vec<RefEntry>>, InputError> {
        let order_note = if path.ends_with(".N") || path.ends_with(".Phi") {
            String::new()
        } else {
            format!(" (the order {nr} is the number of rows of Phi)")
        };
        let dim = |found: String| {
            self.err(
                path,
                K::Dimension {
                    expected: format!("{nr} × {nc}{order_note}"),
                    found,
                },
            )
        };
        if rows.len() != nr {
            return Err(dim(format!("{} rows", rows.len())));
        }
        rows.iter()
            .enumerate()
            .map(|(i, row)| {
                if row.len() != nc {
                    return Err(dim(format!("{} entries in row {}", row.len(), i + 1)));
                }
                row.iter()
                    .enumerate()
                    .map(|(j, e)| {
                        let at = if nc == 1 && path.ends_with("Bstar") {
                            format!("{path}[{i}]")
                        } else {
                            format!("{path}[{i}][{j}]")
                        };
                        let at = if path.ends_with(".N") {
                            format!("{path}[{j}]")
                        } else {
                            at
                        };
                        Ok(RefEntry {
                            src: e.0.clone(),
                            expr: self.expr(&e.0, &at, &[])?,
                            path: at,
                        })
                    })
                    .collect()
            })
            .collect()
    }

    fn erratum(
        &self,
        e: &Erratum,
        i: usize,
        observers: &[RefObserver],
    ) -> Result<(Erratum, Expr, Expr), InputError> {
        let path = format!("$.errata[{i}]");
        let obs = observers
            .iter()
            .find(|o| o.name == e.observer)
            .ok_or_else(|| {
                self.err(
                    format!("{path}.observer"),
                    K::UnknownName {
                        name: e.observer.clone(),
                        hint: String::new(),
                    },
                )
            })?;
        let entry = obs
            .matrices
            .iter()
            .find(|(m, _)| *m == e.matrix)
            .and_then(|(_, rows)| rows.get(e.row.wrapping_sub(1)))
            .and_then(|r| r.get(e.col.wrapping_sub(1)));
        if entry.is_none() {
            return Err(self.err(
                &path,
                K::Invalid(format!(
                    "{} of {} has no entry ({}, {}); matrices are {}",
                    e.matrix,
                    e.observer,
                    e.row,
                    e.col,
                    MATRICES.join(", ")
                )),
            ));
        }
        let printed = self.expr(&e.printed, &format!("{path}.printed"), &[])?;
        let corrected = self.expr(&e.corrected, &format!("{path}.corrected"), &[])?;
        Ok((e.clone(), printed, corrected))
    }
}

/// One entry that differs between the reference and the derived observer.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// Observer name.
    pub observer: String,
    /// Matrix name.
    pub matrix: String,
    /// 1-based row.
    pub row: usize,
    /// 1-based column.
    pub col: usize,
    /// The reference entry as written.
    pub printed: String,
    /// Its value at each point.
    pub printed_values: Vec<f64>,
    /// The derived value at each point.
    pub derived: Vec<f64>,
    /// The derived entry in closed form (where the observer has one).
    pub derived_sym: Option<String>,
    /// The printed and derived entries are equal as rational functions of the symbols
    /// (`null` where either is not a rational function of them or there is no closed form).
    pub symbolic_equal: Option<bool>,
    /// The reference as written violates eq. 8 and the derived observer is the only
    /// solution, so this entry must change for eq. 8 to hold.
    pub violates_eq8: bool,
    /// The recorded erratum, if any.
    pub erratum: Option<ErratumMatch>,
}

/// A recorded erratum and whether its correction is right.
#[derive(Debug, Clone, Serialize)]
pub struct ErratumMatch {
    /// The corrected entry.
    pub corrected: String,
    /// Why.
    pub reason: String,
    /// The corrected value equals the derived value at every point and, where both have
    /// closed forms, identically.
    pub matches: bool,
}

/// One reference observer's verdict.
#[derive(Debug, Clone, Serialize)]
pub struct ObserverCheck {
    /// Observer name.
    pub observer: String,
    /// Fault name.
    pub fault: String,
    /// Equation number in the source.
    pub equation: String,
    /// Order of the reference observer.
    pub order: usize,
    /// Order of the derived observer (`null` if none).
    pub derived_order: Option<usize>,
    /// The derived observer is the only solution (one-dimensional solution space).
    pub derived_unique: bool,
    /// Largest relative eq. 8 residual of the reference as written, over the points.
    pub printed_eq8: f64,
    /// The same with the recorded errata applied.
    pub corrected_eq8: f64,
    /// Entries that differ.
    pub differences: usize,
}

/// The result of `lda check`.
#[derive(Debug, Clone, Serialize)]
pub struct CheckOutcome {
    /// Reference file.
    pub reference: String,
    /// Where the reference comes from.
    pub source: String,
    /// The trajectory in words.
    pub trajectory: String,
    /// Times of the points.
    pub times: Vec<f64>,
    /// Per observer.
    pub observers: Vec<ObserverCheck>,
    /// Every differing entry.
    pub differences: Vec<Difference>,
    /// Recorded errata that match no difference.
    pub unused_errata: Vec<Erratum>,
    /// Every difference is a recorded, correct erratum, nothing is left unused, and every
    /// corrected reference satisfies eq. 8.
    pub passed: bool,
}

/// Numeric values of one observer's matrices, in the order of [`MATRICES`].
type Values = Vec<Vec<Vec<f64>>>;

fn eval(e: &Expr, values: &IndexMap<String, f64>) -> f64 {
    e.eval(&|n| values.get(n).copied()).unwrap_or(f64::NAN)
}

fn to_mat(rows: &[Vec<f64>]) -> Mat<f64> {
    let nc = rows.first().map_or(0, Vec::len);
    Mat::from_fn(rows.len(), nc, |i, j| rows[i][j])
}

fn derived_values(model: &Model, o: &Observer, values: &IndexMap<String, f64>) -> Values {
    let b: Vec<Vec<f64>> = bstar(model, &o.phi)
        .iter()
        .map(|e| vec![eval(e, values)])
        .collect();
    vec![
        vec![o.n.clone()],
        rows(&o.phi),
        rows(&o.fstar),
        rows(&o.mstar),
        rows(&o.gstar),
        b,
    ]
}

/// Relative eq. 8 residual of numeric observer matrices, B* included.
fn eq8_of(model: &Model, ev: &crate::model::Evaluated, v: &Values) -> f64 {
    let phi = to_mat(&v[1]);
    let lin = eq8_residuals(
        &phi,
        &v[0][0],
        &to_mat(&v[2]),
        &to_mat(&v[3]),
        &to_mat(&v[4]),
        ev,
    )
    .max();
    let want = bstar(model, &phi);
    let bres = v[5]
        .iter()
        .zip(&want)
        .map(|(got, w)| {
            let w = eval(w, &ev.values);
            let scale = got[0].abs().max(w.abs());
            if got[0] == w {
                0.0
            } else if scale > 0.0 {
                (got[0] - w).abs() / scale
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max);
    lin.max(bres)
}

fn equal(a: f64, b: f64, colscale: f64) -> bool {
    (a - b).abs() <= ENTRY_RTOL * a.abs().max(b.abs()) + 1e-12 * colscale
}

/// Values of one entry over the points: (printed, derived, corrected, erratum's printed).
#[derive(Default)]
struct Track {
    printed: Vec<f64>,
    derived: Vec<f64>,
    corrected: Vec<f64>,
    erratum_printed: Vec<f64>,
    colscale: Vec<f64>,
}

/// Compare every reference observer with the derived ones at every point of the trajectory.
pub fn run(model: &Model, reference: &Reference) -> Result<CheckOutcome, InputError> {
    let mut tracks: IndexMap<(usize, usize, usize, usize), Track> = IndexMap::new();
    let mut checks: Vec<ObserverCheck> = reference
        .observers
        .iter()
        .map(|o| ObserverCheck {
            observer: o.name.clone(),
            fault: model.faults[o.fault].name.clone(),
            equation: o.equation.clone(),
            order: o.matrices[1].1.len(),
            derived_order: None,
            derived_unique: true,
            printed_eq8: 0.0,
            corrected_eq8: 0.0,
            differences: 0,
        })
        .collect();
    for &t in &reference.times {
        let ev = point_at(model, reference, t)?;
        let derived = synthesize_all(model, &ev, &Tolerances::default());
        for (oi, ro) in reference.observers.iter().enumerate() {
            let printed = reference_values(reference, ro, &ev.values, t)?;
            let (corrected, erratum_printed) = apply_errata(reference, ro, &printed, &ev.values);
            let check = &mut checks[oi];
            check.printed_eq8 = check.printed_eq8.max(eq8_of(model, &ev, &printed));
            check.corrected_eq8 = check.corrected_eq8.max(eq8_of(model, &ev, &corrected));
            let Ok(obs) = &derived[ro.fault] else {
                continue;
            };
            check.derived_order = Some(obs.order);
            check.derived_unique &= obs.feasible_dim == 1;
            if obs.order != check.order {
                continue;
            }
            let d = derived_values(model, obs, &ev.values);
            for (mi, p) in printed.iter().enumerate() {
                for (i, row) in p.iter().enumerate() {
                    for j in 0..row.len() {
                        let colscale = (0..p.len())
                            .map(|r| p[r][j].abs().max(d[mi][r][j].abs()))
                            .fold(0.0, f64::max);
                        let tr = tracks.entry((oi, mi, i, j)).or_default();
                        tr.printed.push(p[i][j]);
                        tr.derived.push(d[mi][i][j]);
                        tr.corrected.push(corrected[mi][i][j]);
                        tr.erratum_printed.push(erratum_printed[mi][i][j]);
                        tr.colscale.push(colscale);
                    }
                }
            }
        }
    }
    let mut sym = Symbolic::new(model);
    let mut differences: Vec<Difference> = Vec::new();
    for (&(oi, mi, i, j), tr) in &mut tracks {
        let comparison = sym.compare(reference, oi, mi, i, j);
        comparison.zero_out(tr);
        let numeric_differs =
            (0..tr.printed.len()).any(|l| !equal(tr.printed[l], tr.derived[l], tr.colscale[l]));
        if numeric_differs || comparison.equal == Some(false) {
            differences.push(difference(reference, oi, mi, i, j, tr, comparison));
        }
    }
    for c in &mut checks {
        c.differences = differences
            .iter()
            .filter(|d| d.observer == c.observer)
            .count();
        for d in differences.iter_mut().filter(|d| d.observer == c.observer) {
            d.violates_eq8 = c.printed_eq8 > EQ8_TOL && c.derived_unique;
        }
    }
    let unused_errata: Vec<Erratum> = reference
        .errata
        .iter()
        .filter(|(e, _, _)| !differences.iter().any(|d| same_entry(d, e)))
        .map(|(e, _, _)| e.clone())
        .collect();
    let passed = differences
        .iter()
        .all(|d| d.erratum.as_ref().is_some_and(|e| e.matches))
        && unused_errata.is_empty()
        && checks
            .iter()
            .all(|c| c.corrected_eq8 <= EQ8_TOL && c.derived_order == Some(c.order));
    Ok(CheckOutcome {
        reference: reference.file.clone(),
        source: reference.source.clone(),
        trajectory: reference.trajectory_description.clone(),
        times: reference.times.clone(),
        observers: checks,
        differences,
        unused_errata,
        passed,
    })
}

fn difference(
    reference: &Reference,
    oi: usize,
    mi: usize,
    i: usize,
    j: usize,
    tr: &Track,
    sym: Comparison,
) -> Difference {
    let ro = &reference.observers[oi];
    let (name, rows) = &ro.matrices[mi];
    let all = |a: &[f64], b: &[f64]| (0..a.len()).all(|l| equal(a[l], b[l], tr.colscale[l]));
    let erratum = reference
        .errata
        .iter()
        .find(|(e, _, _)| {
            e.observer == ro.name && e.matrix == *name && e.row == i + 1 && e.col == j + 1
        })
        .map(|(e, _, _)| ErratumMatch {
            corrected: e.corrected.clone(),
            reason: e.reason.clone(),
            matches: all(&tr.corrected, &tr.derived)
                && all(&tr.erratum_printed, &tr.printed)
                && sym.corrected_equal != Some(false),
        });
    Difference {
        observer: ro.name.clone(),
        matrix: name.to_string(),
        row: i + 1,
        col: j + 1,
        printed: rows[i][j].src.clone(),
        printed_values: tr.printed.clone(),
        derived: tr.derived.clone(),
        derived_sym: sym.derived,
        symbolic_equal: sym.equal,
        violates_eq8: false,
        erratum,
    }
}

fn same_entry(d: &Difference, e: &Erratum) -> bool {
    d.observer == e.observer && d.matrix == e.matrix && d.row == e.row && d.col == e.col
}

/// The reference entries of one observer evaluated at a point; a non-finite value is an error.
fn reference_values(
    reference: &Reference,
    ro: &RefObserver,
    values: &IndexMap<String, f64>,
    t: f64,
) -> Result<Values, InputError> {
    ro.matrices
        .iter()
        .map(|(_, rows)| {
            rows.iter()
                .map(|r| {
                    r.iter()
                        .map(|e| finite(eval(&e.expr, values), &reference.file, &e.path, t))
                        .collect()
                })
                .collect()
        })
        .collect()
}

fn finite(v: f64, file: &str, path: &str, t: f64) -> Result<f64, InputError> {
    if v.is_finite() {
        return Ok(v);
    }
    Err(InputError::at(
        file,
        path,
        K::NonFinite {
            value: v,
            detail: format!(" t = {t} of the trajectory"),
        },
    ))
}

/// The model evaluated at time t of the reference trajectory.
fn point_at(
    model: &Model,
    reference: &Reference,
    t: f64,
) -> Result<crate::model::Evaluated, InputError> {
    let mut point = model.default_point();
    let base: IndexMap<String, f64> = point
        .iter()
        .map(|(k, v)| (k.to_string(), v))
        .chain([("t".to_string(), t)])
        .collect();
    for (name, e) in &reference.trajectory {
        let path = format!("$.trajectory.values.{name}");
        let v = finite(eval(e, &base), &reference.file, &path, t)?;
        point
            .set(name, v)
            .map_err(|kind| InputError::at(&reference.file, &path, kind))?;
    }
    model.evaluate(&point).map_err(|mut e| {
        if let K::NonFinite { detail, .. } = &mut e.kind {
            detail.push_str(&format!(" t = {t} of the trajectory of {}", reference.file));
        }
        e
    })
}

/// The printed values with the recorded corrections put in, and the errata's own printed
/// values (equal to the transcription where the erratum is recorded faithfully).
fn apply_errata(
    reference: &Reference,
    ro: &RefObserver,
    printed: &Values,
    values: &IndexMap<String, f64>,
) -> (Values, Values) {
    let mut corrected = printed.clone();
    let mut erratum_printed = printed.clone();
    for (e, p, c) in reference
        .errata
        .iter()
        .filter(|(e, _, _)| e.observer == ro.name)
    {
        let Some(mi) = MATRICES.iter().position(|m| *m == e.matrix) else {
            continue;
        };
        let (r, col) = (e.row.wrapping_sub(1), e.col.wrapping_sub(1));
        if let Some(x) = corrected[mi].get_mut(r).and_then(|row| row.get_mut(col)) {
            *x = eval(c, values);
        }
        if let Some(x) = erratum_printed[mi]
            .get_mut(r)
            .and_then(|row| row.get_mut(col))
        {
            *x = eval(p, values);
        }
    }
    (corrected, erratum_printed)
}

/// The closed forms of the derived observers, for comparing entries as expressions.
struct Symbolic {
    sys: Option<SymSystem>,
    forms: Vec<Option<ClosedForm>>,
}

/// One entry compared as expressions.
struct Comparison {
    derived: Option<String>,
    equal: Option<bool>,
    corrected_equal: Option<bool>,
    /// Which of (derived, printed, corrected) are zero in closed form.
    zero: [bool; 3],
}

impl Comparison {
    /// Entries that are zero in closed form are compared as exact zeros: the numeric
    /// synthesis leaves rounding (1e-12 where Φ is 0) that no relative tolerance accepts.
    fn zero_out(&self, tr: &mut Track) {
        let [derived, printed, corrected] = self.zero;
        for (zero, values) in [
            (derived, &mut tr.derived),
            (printed, &mut tr.printed),
            (corrected, &mut tr.corrected),
        ] {
            if zero {
                values.iter_mut().for_each(|v| *v = 0.0);
            }
        }
    }
}

impl Symbolic {
    fn new(model: &Model) -> Self {
        match ClosedForms::of(model, &Tolerances::default()) {
            Some(c) => Symbolic {
                sys: Some(c.sys),
                forms: c.forms.into_iter().map(Result::ok).collect(),
            },
            None => Symbolic {
                sys: None,
                forms: Vec::new(),
            },
        }
    }

    /// The derived entry of matrix `mi` (in [`MATRICES`] order) at (i, j) of fault `fault`.
    fn derived(&mut self, fault: usize, mi: usize, i: usize, j: usize) -> Option<RatFun> {
        let cf = self.forms.get(fault)?.as_ref()?;
        let pick = |m: &[Vec<RatFun>]| m.get(i).and_then(|r| r.get(j)).cloned();
        match MATRICES[mi] {
            "N" => cf.n.get(j).cloned(),
            "Phi" => pick(&cf.phi),
            "Fstar" => pick(&cf.fstar),
            "Mstar" => pick(&cf.mstar),
            "Gstar" => pick(&cf.gstar),
            _ => {
                let e = cf.bstar_x.get(i)?.clone();
                self.sys.as_mut()?.atoms.ratfun(&e)
            }
        }
    }

    fn compare(
        &mut self,
        reference: &Reference,
        oi: usize,
        mi: usize,
        i: usize,
        j: usize,
    ) -> Comparison {
        let ro = &reference.observers[oi];
        let (name, rows) = &ro.matrices[mi];
        let derived = self.derived(ro.fault, mi, i, j);
        let Some(sys) = self.sys.as_mut() else {
            return Comparison {
                derived: None,
                equal: None,
                corrected_equal: None,
                zero: [false; 3],
            };
        };
        let printed = sys.atoms.ratfun(&rows[i][j].expr);
        let corrected = reference
            .errata
            .iter()
            .find(|(e, _, _)| {
                e.observer == ro.name && e.matrix == *name && e.row == i + 1 && e.col == j + 1
            })
            .and_then(|(_, _, c)| sys.atoms.ratfun(c));
        let eq = |a: &Option<RatFun>| match (a, &derived) {
            (Some(a), Some(d)) => Some(a.equals(d)),
            _ => None,
        };
        let zero = |r: &Option<RatFun>| r.as_ref().is_some_and(RatFun::is_zero);
        Comparison {
            equal: eq(&printed),
            corrected_equal: eq(&corrected),
            zero: [zero(&derived), zero(&printed), zero(&corrected)],
            derived: derived.as_ref().map(|d| sys.atoms.show(d)),
        }
    }
}
