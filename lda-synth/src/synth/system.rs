//! A model's system matrices over $\mathbb{Q}(\text{atoms})$, the starting point of its
//! closed forms: F, G, C and the fault and unknown-input columns as rational functions of the
//! model's symbols.

use crate::model::{Entry, Model};
use crate::symbolic::ratfun::RatFun;
use crate::symbolic::{decimal, Atoms};

/// The closed forms of a model's symbols: its atoms, F, G, C and fault columns.
#[derive(Debug, Clone)]
pub struct SymSystem {
    /// The atoms.
    pub atoms: Atoms,
    /// F (n × n).
    pub f: Vec<Vec<RatFun>>,
    /// G (n × m).
    pub g: Vec<Vec<RatFun>>,
    /// C (p × n).
    pub c: Vec<Vec<RatFun>>,
    /// E, one column per fault.
    pub e: Vec<Vec<RatFun>>,
    /// W, one column per unknown input.
    pub w: Vec<Vec<RatFun>>,
}

impl SymSystem {
    /// The system matrices of `model` as rational functions; `None` if an entry divides by zero.
    pub fn of(model: &Model) -> Option<SymSystem> {
        let mut atoms = Atoms::new(model.declared_names());
        // The zero entries (most of a model of many parts) without a look at the expression.
        let mut one = |e: &Entry| match e.expr.is_zero() {
            true => Some(RatFun::zero()),
            false => atoms.ratfun(&e.expr),
        };
        let mut conv = |rows: &[&Vec<Entry>]| -> Option<Vec<Vec<RatFun>>> {
            rows.iter()
                .map(|r| r.iter().map(&mut one).collect())
                .collect()
        };
        let f = conv(&model.f.iter().collect::<Vec<_>>())?;
        let g = conv(&model.g.iter().collect::<Vec<_>>())?;
        // The columns by reference: a copy of each would copy the whole model's entries.
        let e = conv(&model.faults.iter().map(|f| &f.column).collect::<Vec<_>>())?;
        let w = conv(
            &model
                .unknown_inputs
                .iter()
                .map(|d| &d.column)
                .collect::<Vec<_>>(),
        )?;
        let c = (0..model.c.nrows())
            .map(|i| {
                (0..model.c.ncols())
                    .map(|j| match model.c[(i, j)] {
                        0.0 => Some(RatFun::zero()),
                        x => decimal(x).map(RatFun::constant),
                    })
                    .collect()
            })
            .collect::<Option<Vec<Vec<RatFun>>>>()?;
        let n = model.n();
        let g = if g.is_empty() { vec![Vec::new(); n] } else { g };
        Some(SymSystem {
            atoms,
            f,
            g,
            c,
            e,
            w,
        })
    }
}
