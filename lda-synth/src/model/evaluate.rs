//! A model evaluated at a point: the values of its base symbols ([`Point`]), its named
//! expressions in order, then F, G, C and the fault and unknown-input columns ([`Evaluated`]).

use super::suggest::suggestion;
use super::{Entry, Model};
use crate::input::error::{InputError, InputErrorKind, InputErrorKind as K};
use faer::Mat;
use indexmap::IndexMap;

/// Values of the base symbols (parameters, signals, states) at which a model is evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    values: IndexMap<String, f64>,
}

/// A model evaluated at a point.
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// Every symbol's value: parameters, signals, states, then named expressions.
    pub values: IndexMap<String, f64>,
    /// F.
    pub f: Mat<f64>,
    /// G.
    pub g: Mat<f64>,
    /// C.
    pub c: Mat<f64>,
    /// E, one column per fault.
    pub e: Mat<f64>,
    /// W, one column per unknown input.
    pub w: Mat<f64>,
}

impl Model {
    /// The model's operating point: every parameter, signal and state at its file value.
    pub fn default_point(&self) -> Point {
        let values = self
            .parameters
            .iter()
            .chain(&self.signals)
            .map(|q| (q.name.clone(), q.value))
            .chain(self.states.iter().map(|s| (s.name.clone(), s.value)))
            .collect();
        Point { values }
    }

    /// Evaluate named expressions, F, G, C and the fault and unknown-input columns at `point`.
    pub fn evaluate(&self, point: &Point) -> Result<Evaluated, InputError> {
        let mut values = point.values.clone();
        for ne in &self.expressions {
            let v = self.eval_entry(&ne.entry, &values)?;
            values.insert(ne.name.clone(), v);
        }
        let n = self.n();
        let mat = |rows: &[Vec<Entry>], ncols: usize| -> Result<Mat<f64>, InputError> {
            let mut m = Mat::zeros(n, ncols);
            // The literal zeros (most of a large sparse model) are the zeros m starts with.
            for (i, row) in rows.iter().enumerate() {
                for (j, e) in row.iter().enumerate().filter(|(_, e)| !e.expr.is_zero()) {
                    m[(i, j)] = self.eval_entry(e, &values)?;
                }
            }
            Ok(m)
        };
        let columns = |cols: Vec<&Vec<Entry>>| -> Result<Mat<f64>, InputError> {
            let mut m = Mat::zeros(n, cols.len());
            for (j, col) in cols.iter().enumerate() {
                for (i, e) in col.iter().enumerate().filter(|(_, e)| !e.expr.is_zero()) {
                    m[(i, j)] = self.eval_entry(e, &values)?;
                }
            }
            Ok(m)
        };
        let f = mat(&self.f, n)?;
        let g = mat(&self.g, self.inputs.len())?;
        let e = columns(self.faults.iter().map(|f| &f.column).collect())?;
        let w = columns(self.unknown_inputs.iter().map(|d| &d.column).collect())?;
        Ok(Evaluated {
            values,
            f,
            g,
            c: self.c.clone(),
            e,
            w,
        })
    }

    /// Evaluate one entry with `values`; a non-finite result is an error at the entry.
    pub fn eval_entry(&self, e: &Entry, values: &IndexMap<String, f64>) -> Result<f64, InputError> {
        let lookup = |name: &str| values.get(name).copied();
        let v = e
            .expr
            .eval(&lookup)
            .map_err(|err| InputError::at(&self.file, &e.path, K::Invalid(err.to_string())))?;
        if v.is_finite() {
            return Ok(v);
        }
        let used: Vec<String> = e
            .expr
            .names()
            .iter()
            .filter_map(|n| values.get(n).map(|v| format!("{n} = {v}")))
            .collect();
        let detail = if used.is_empty() {
            String::new()
        } else {
            format!(" ({})", used.join(", "))
        };
        Err(InputError::at(
            &self.file,
            &e.path,
            K::NonFinite { value: v, detail },
        ))
    }
}

impl Point {
    /// Set a parameter, signal or state; an unknown name is an error listing the known ones.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), InputErrorKind> {
        if !value.is_finite() {
            return Err(K::NonFinite {
                value,
                detail: String::new(),
            });
        }
        match self.values.get_mut(name) {
            Some(v) => {
                *v = value;
                Ok(())
            }
            None => Err(K::UnknownName {
                name: name.to_string(),
                hint: suggestion(name, self.values.keys().map(String::as_str)),
            }),
        }
    }

    /// The value of a base symbol.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values.get(name).copied()
    }

    /// All base symbols with their values.
    pub fn iter(&self) -> impl Iterator<Item = (&str, f64)> {
        self.values.iter().map(|(k, v)| (k.as_str(), *v))
    }
}
