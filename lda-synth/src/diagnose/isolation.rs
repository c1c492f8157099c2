//! Fault isolation by a bank of residual generators: the fault-signature matrix.
//!
//! A residual generator is a row of Varga's structure matrix: an observer blind to some faults
//! (and to every unknown input) and sensitive to every other one (eq. 8 unchanged, only the
//! decoupling set $\Phi E_j = 0$ changes). Its signature row holds 1 for each fault its
//! residual sees. With single faults, a fault is *detectable* when some residual sees it and
//! *isolable* when, for every other fault, some residual sees exactly one of the two: its
//! column of the signature matrix is nonzero and unlike every other column.
//!
//! The rows come from the model's `"isolation"` section; without one, every row that can exist
//! is tried (every set of faults to be blind to, for up to [`ENUMERATED_UP_TO`] faults; beyond,
//! the diagonal, the one-blind and the detection rows), on each independent part of the model
//! ([`crate::model::parts`]) where it splits: a row seeing faults of two parts adds nothing a
//! pair of rows, one per part, does not (with single faults a fault of one part is told from
//! one of another by any row of its part that sees it), and each row is then synthesised on
//! its part alone ([`crate::synth::decompose::synthesize_spec`]). A scheme is then chosen among the rows
//! that exist: few residuals, low orders, separating every pair that can be separated.
//! Faults that are not isolable get the reason ([`crate::synth::explain`]).

use crate::model::{Evaluated, Model};
use crate::synth::explain::{explain, Explanation};
use crate::synth::{synthesize_spec, NoObserver, Observer, Spec, Tolerances};

/// Every subset of the faults is tried as a blind set up to this many faults (2ⁿ − 1 rows).
pub const ENUMERATED_UP_TO: usize = 6;

/// One residual generator.
#[derive(Debug, Clone)]
pub struct Residual {
    /// Its name (from the model file, or `r_<faults seen>`).
    pub name: String,
    /// What it must do.
    pub spec: Spec,
    /// Its observer, or why there is none.
    pub observer: Result<Observer, NoObserver>,
}

impl Residual {
    /// The faults its residual sees (none without an observer).
    pub fn sees(&self) -> &[usize] {
        self.observer.as_ref().map_or(&[], |o| o.sees.as_slice())
    }
}

/// What the bank can say about one fault.
#[derive(Debug, Clone)]
pub struct Verdict {
    /// The fault (0-based).
    pub fault: usize,
    /// Some residual sees it.
    pub detectable: bool,
    /// Every other fault is told apart from it by some residual.
    pub isolable: bool,
    /// The faults no residual tells it from (0-based).
    pub confused_with: Vec<usize>,
    /// Why it is not detectable (the detection observer's failure) or not isolable (the
    /// failure of the observer blind to every other fault).
    pub why: Option<(NoObserver, Explanation)>,
}

/// The residual generators of a model, their signatures and what they isolate.
#[derive(Debug, Clone)]
pub struct Isolability {
    /// Every residual generator tried.
    pub residuals: Vec<Residual>,
    /// The residuals of the chosen scheme (indices into `residuals`).
    pub scheme: Vec<usize>,
    /// One verdict per fault.
    pub faults: Vec<Verdict>,
}

impl Isolability {
    /// The names of the detectable faults.
    pub fn detectable<'m>(&self, model: &'m Model) -> Vec<&'m str> {
        self.names(model, |v| v.detectable)
    }

    /// The names of the isolable faults.
    pub fn isolable<'m>(&self, model: &'m Model) -> Vec<&'m str> {
        self.names(model, |v| v.isolable)
    }

    /// The isolability matrix: entry (f, g) is true where no residual tells fault f from
    /// fault g (their signatures agree), true on the diagonal. A fault is isolable where its
    /// row is true on the diagonal only, and it is detectable.
    pub fn matrix(&self) -> Vec<Vec<bool>> {
        let nf = self.faults.len();
        let row = |v: &Verdict| -> Vec<bool> {
            (0..nf)
                .map(|g| g == v.fault || v.confused_with.contains(&g))
                .collect()
        };
        self.faults.iter().map(row).collect()
    }

    fn names<'m>(&self, model: &'m Model, keep: impl Fn(&Verdict) -> bool) -> Vec<&'m str> {
        self.faults
            .iter()
            .filter(|v| keep(v))
            .map(|v| model.faults[v.fault].name.as_str())
            .collect()
    }
}

/// The isolability of the faults of `model` at the point `ev`.
///
/// # Parameters
/// - `model`, `ev`: the model and its matrices at the point.
/// - `tol`: the synthesis tolerances.
///
/// # Returns
/// Every residual generator tried (with its observer or why it has none), the chosen scheme
/// and, per fault, whether it is detectable and isolable, with the reason where not.
///
/// # References
/// A. Varga, *Solving Fault Diagnosis Problems*, Springer 2017, ch. 3 (structure matrices).
pub fn isolability(model: &Model, ev: &Evaluated, tol: &Tolerances) -> Isolability {
    let residuals: Vec<Residual> = rows(model)
        .into_iter()
        .map(|(name, spec)| Residual {
            name,
            observer: synthesize_spec(model, ev, &spec, tol),
            spec,
        })
        .collect();
    let nf = model.faults.len();
    let seen = |r: &Residual, f: usize| r.sees().contains(&f);
    let faults = (0..nf)
        .map(|f| {
            let detectable = residuals.iter().any(|r| seen(r, f));
            let confused_with: Vec<usize> = (0..nf)
                .filter(|&g| g != f && !residuals.iter().any(|r| seen(r, f) != seen(r, g)))
                .collect();
            let isolable = detectable && confused_with.is_empty();
            let why = (!isolable)
                .then(|| why_not(model, ev, f, detectable, tol))
                .flatten();
            Verdict {
                fault: f,
                detectable,
                isolable,
                confused_with,
                why,
            }
        })
        .collect();
    let scheme = scheme(&residuals, nf);
    Isolability {
        residuals,
        scheme,
        faults,
    }
}

/// The residual generators to try, named.
fn rows(model: &Model) -> Vec<(String, Spec)> {
    let nf = model.faults.len();
    if !model.isolation.is_empty() {
        return model
            .isolation
            .iter()
            .map(|r| {
                (
                    r.name.clone(),
                    Spec::residual(model, &r.blind, r.outputs.clone()),
                )
            })
            .collect();
    }
    let parts = crate::model::parts::parts(model);
    let groups: Vec<Vec<usize>> = match parts.len() {
        1 => vec![(0..nf).collect()],
        _ => parts.into_iter().map(|p| p.faults).collect(),
    };
    let others = |group: &[usize], blind: Vec<usize>| -> Vec<usize> {
        let mut all: Vec<usize> = (0..nf).filter(|f| !group.contains(f)).collect();
        all.extend(blind);
        all.sort_unstable();
        all
    };
    let blind_sets = groups
        .iter()
        .filter(|g| !g.is_empty())
        .flat_map(|g| blind_sets(g).into_iter().map(|b| others(g, b)));
    blind_sets
        .map(|blind| {
            let spec = Spec::residual(model, &blind, None);
            let seen: Vec<&str> = spec
                .sensitive
                .iter()
                .map(|&f| model.faults[f].name.as_str())
                .collect();
            (format!("r_{}", seen.join("_")), spec)
        })
        .collect()
}

/// The sets of `faults` to be blind to: every proper subset for up to [`ENUMERATED_UP_TO`]
/// faults, the most blind (the diagonal) first and the detection row last; beyond, the
/// diagonal, the one-blind and the detection rows.
fn blind_sets(faults: &[usize]) -> Vec<Vec<usize>> {
    let nf = faults.len();
    let pick = |on: &dyn Fn(usize) -> bool| -> Vec<usize> {
        (0..nf).filter(|&b| on(b)).map(|b| faults[b]).collect()
    };
    if nf <= ENUMERATED_UP_TO {
        let mut sets: Vec<Vec<usize>> = (0u32..(1 << nf) - 1)
            .map(|mask| pick(&|b| mask & (1 << b) != 0))
            .collect();
        sets.sort_by(|a: &Vec<usize>, b: &Vec<usize>| b.len().cmp(&a.len()).then(a.cmp(b)));
        return sets;
    }
    let all_but = |f: usize| pick(&|g| g != f);
    (0..nf)
        .map(all_but)
        .chain((0..nf).map(|f| vec![faults[f]]))
        .chain(std::iter::once(Vec::new()))
        .collect()
}

/// Why fault `f` is not detectable (the detection observer) or not isolable (the observer
/// blind to every other fault), explained; `None` if that observer exists after all.
fn why_not(
    model: &Model,
    ev: &Evaluated,
    f: usize,
    detectable: bool,
    tol: &Tolerances,
) -> Option<(NoObserver, Explanation)> {
    let spec = if detectable {
        Spec {
            identifies: None,
            ..Spec::identification(model, f)
        }
    } else {
        Spec::detection(f)
    };
    let failure = synthesize_spec(model, ev, &spec, tol).err()?;
    let explanation = explain(model, ev, &spec, &failure, tol);
    Some((failure, explanation))
}

/// A small scheme: residuals taken greedily, each the one that separates the most pairs of
/// faults (and detects the most faults) not yet separated, lower order first on ties, until
/// nothing more can be separated.
fn scheme(residuals: &[Residual], nf: usize) -> Vec<usize> {
    let seen = |r: usize, f: usize| residuals[r].sees().contains(&f);
    // Items: detecting fault f (f, f); separating f from g (f, g), f < g.
    let mut open: Vec<(usize, usize)> = (0..nf)
        .flat_map(|f| (f..nf).map(move |g| (f, g)))
        .filter(|&(f, g)| (0..residuals.len()).any(|r| covers(seen(r, f), seen(r, g), f == g)))
        .collect();
    let mut chosen = Vec::new();
    while !open.is_empty() {
        let gain = |r: usize| {
            open.iter()
                .filter(|&&(f, g)| covers(seen(r, f), seen(r, g), f == g))
                .count()
        };
        let order = |r: usize| {
            residuals[r]
                .observer
                .as_ref()
                .map_or(usize::MAX, |o| o.order)
        };
        let Some(best) = (0..residuals.len())
            .filter(|r| !chosen.contains(r) && gain(*r) > 0)
            .max_by(|&a, &b| {
                gain(a)
                    .cmp(&gain(b))
                    .then(order(b).cmp(&order(a)))
                    .then(b.cmp(&a))
            })
        else {
            break;
        };
        open.retain(|&(f, g)| !covers(seen(best, f), seen(best, g), f == g));
        chosen.push(best);
    }
    chosen.sort_unstable();
    chosen
}

/// Whether a residual with these two entries detects (f = g) or separates (f ≠ g) the pair.
fn covers(sees_f: bool, sees_g: bool, detection: bool) -> bool {
    if detection {
        sees_f
    } else {
        sees_f != sees_g
    }
}
