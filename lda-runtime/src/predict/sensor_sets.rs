//! Which sensors to fit: for every subset of candidate outputs, the observers it gives
//! (orders, rows that integrate open loop), the error each estimate is predicted to have
//! under a sensor spec, the minimal sets that identify every fault within a target, and what
//! each sensor of a set needs.
//!
//! The prediction is at the model's operating point ([`crate::predict::prediction::at_point`]) over a
//! horizon, the sizes are the user's (or a scenario's): the set's model is the file with
//! `outputs` replaced. Where the model's poles do not fit a set's observer, the observer gets
//! the model's first pole of that fault (90 rad/s where none) for every pole it needs.

use crate::predict::prediction::at_point;
use crate::sim::sensors::Sensor;
use indexmap::IndexMap;
use lda_synth::diagnose::robustness::{robustness, At, Bias, FaultRobustness, RobustnessOptions};
use lda_synth::input::number::Num;
use lda_synth::model::FeedbackSpec;
use lda_synth::{Analysis, Design, Model, Options};
use num_complex::Complex64;
use serde::Serialize;

/// The most candidates whatever the limit on sets (2ⁿ − 1 sets are derived).
pub const MAX_CANDIDATES: usize = 20;

/// The default limit on the sets derived: 255 (8 candidates), a few seconds for a servo
/// (about 17 ms a set); `--max-sets` raises it.
pub const DEFAULT_MAX_SETS: usize = 255;

/// The number of sets `n` candidates give: 2ⁿ − 1.
pub fn set_count(n: usize) -> u64 {
    if n >= 64 {
        u64::MAX
    } else {
        (1u64 << n) - 1
    }
}

/// Why the sets could not be studied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetsError {
    /// A candidate is not a state of the model.
    #[error("{file}: candidate `{name}` is not a state of the model (candidates are measured states: {states})")]
    NotAState {
        /// Model file.
        file: String,
        /// The candidate.
        name: String,
        /// The states.
        states: String,
    },
    /// A candidate given twice.
    #[error("candidate `{0}` is given twice")]
    Twice(String),
    /// A size for a fault the model does not have.
    #[error(
        "{file}: --sizes names `{name}`, which is not a fault of the model (faults: {faults})"
    )]
    UnknownFault {
        /// Model file.
        file: String,
        /// The name given.
        name: String,
        /// The faults.
        faults: String,
    },
    /// No candidates.
    #[error("no candidates: name the sensors to consider with --candidates Y1,Y2,…")]
    NoCandidates,
    /// More sets than the limit (or than [`MAX_CANDIDATES`] allow).
    #[error("{candidates} candidates give {sets} sets to derive, more than the limit of {max} (--max-sets): name fewer sensors with --candidates Y1,Y2,… ({fit} give at most {max}), or raise --max-sets (each set is one synthesis)")]
    TooManySets {
        /// The number of candidates.
        candidates: usize,
        /// 2ⁿ − 1.
        sets: u64,
        /// The limit.
        max: u64,
        /// The most candidates within the limit.
        fit: usize,
    },
    /// A size that is not a finite number > 0 (a scenario whose fault is 0 throughout).
    #[error("the size of {name} must be a finite number > 0 to compare an error with, got {}", Num(*value))]
    BadSize {
        /// The fault.
        name: String,
        /// The size.
        value: f64,
    },
    /// A fault has no size to compare the error with.
    #[error("no size for fault {0}: give it with --sizes (e.g. {0}=0.02) or a --scenario")]
    NoSize(String),
    /// The model could not be read or analysed with a set.
    #[error("{0}")]
    Model(String),
}

/// One candidate set.
#[derive(Debug, Clone, Serialize)]
pub struct SetReport {
    /// The outputs.
    pub outputs: Vec<String>,
    /// Per fault: the observer's order (`None`: no observer with these outputs).
    pub orders: IndexMap<String, Option<usize>>,
    /// Per fault: the observer rows (1-based) that integrate open loop.
    pub drift_rows: IndexMap<String, Vec<usize>>,
    /// Per fault with an observer: the predicted RMS over the horizon, and relative to the size.
    pub predicted_rms: IndexMap<String, f64>,
    /// `predicted_rms / size`.
    pub relative: IndexMap<String, f64>,
    /// Whether every fault is identified within the target.
    pub meets: bool,
    /// Per fault: where `predicted_rms` holds, `operating point` or `trajectory` (along the
    /// scenario's run, over the samples `lda simulate` counts).
    #[serde(skip_serializing_if = "IndexMap::is_empty")]
    pub predicted_at: IndexMap<String, String>,
    /// Per fault predicted along the trajectory: the operating point's prediction.
    #[serde(skip_serializing_if = "IndexMap::is_empty")]
    pub operating_point_rms: IndexMap<String, f64>,
    /// Per fault with an observer whose error is not predicted: why.
    #[serde(skip_serializing_if = "IndexMap::is_empty")]
    pub not_predicted: IndexMap<String, String>,
    /// What the prediction of this set leaves out.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub left_out: Vec<String>,
}

/// What one sensor of a set needs for every fault to meet its share of the target.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Requirement {
    /// The largest σ of noise and quantisation together (∞: any; 0: not even ideal suffices).
    pub noise_max: f64,
    /// The same as a quantisation step alone, σ·√12.
    pub quantum_max: f64,
    /// The largest constant bias.
    pub bias_max: f64,
}

/// The study.
#[derive(Debug, Clone, Serialize)]
pub struct Sets {
    /// Candidate outputs.
    pub candidates: Vec<String>,
    /// Target: the RMS error over the horizon relative to each fault's size.
    pub target: f64,
    /// Horizon (s) and sample rate (Hz).
    pub horizon_s: f64,
    /// Sample rate of the sensors.
    pub sample_rate: f64,
    /// Fault sizes.
    pub sizes: IndexMap<String, f64>,
    /// Every set, smallest first.
    pub sets: Vec<SetReport>,
    /// The sets that meet the target with no smaller set inside them that does.
    pub minimal: Vec<Vec<String>>,
    /// Per set (outputs joined by `,`): what each of its sensors needs.
    pub requirements: IndexMap<String, IndexMap<String, Requirement>>,
}

/// What the study is asked.
#[derive(Debug, Clone)]
pub struct Question<'a> {
    /// The model file's text and name.
    pub text: &'a str,
    /// Its name in messages.
    pub file: &'a str,
    /// Candidate outputs (states).
    pub candidates: &'a [String],
    /// The sensor spec.
    pub spec: &'a IndexMap<String, Sensor>,
    /// Target (0.05: 5 %).
    pub target: f64,
    /// Sizes by fault.
    pub sizes: &'a IndexMap<String, f64>,
    /// Sample rate and horizon.
    pub options: RobustnessOptions,
    /// The most sets to derive ([`DEFAULT_MAX_SETS`]).
    pub max_sets: usize,
    /// A scenario of the model: the set of the model file's own outputs is then predicted
    /// along its run ([`crate::predict::prediction::Trajectory`]), at its sample rate.
    pub scenario: Option<&'a crate::run::scenario::Scenario>,
}

/// Every non-empty subset of the candidates, studied.
///
/// # Errors
/// A candidate that is not a state, too many candidates, a fault without a size, a model
/// that cannot be analysed.
pub fn study(q: &Question) -> Result<Sets, SetsError> {
    study_with(q, &mut |_, _| {})
}

/// As [`study`], calling `progress(0, total)` once the question is checked (before the
/// first set) and `progress(done, total)` after each set.
///
/// # Errors
/// As [`study`].
pub fn study_with(q: &Question, progress: &mut dyn FnMut(usize, usize)) -> Result<Sets, SetsError> {
    let base = Model::from_json_str(q.text, q.file).map_err(|e| SetsError::Model(e.to_string()))?;
    check(&base, q)?;
    let n = q.candidates.len();
    let mut sets = Vec::new();
    let mut robust = Vec::new();
    let mut masks: Vec<u32> = (1..(1u32 << n)).collect();
    masks.sort_by_key(|m| (m.count_ones(), *m));
    progress(0, masks.len());
    for mask in &masks {
        let outputs: Vec<String> = (0..n)
            .filter(|i| mask & (1 << i) != 0)
            .map(|i| q.candidates[i].clone())
            .collect();
        let (report, r) = one_set(q, &base, outputs)?;
        sets.push(report);
        robust.push(r);
        progress(sets.len(), masks.len());
    }
    let meets: Vec<bool> = sets.iter().map(|s| s.meets).collect();
    let minimal = masks
        .iter()
        .zip(&sets)
        .enumerate()
        .filter(|(i, (m, _))| {
            meets[*i]
                && !masks
                    .iter()
                    .enumerate()
                    .any(|(j, o)| j != *i && meets[j] && *o & **m == *o)
        })
        .map(|(_, (_, s))| s.outputs.clone())
        .collect();
    let requirements = sets
        .iter()
        .zip(&robust)
        .map(|(s, r)| (s.outputs.join(","), requirements(q, s, r)))
        .collect();
    Ok(Sets {
        candidates: q.candidates.to_vec(),
        target: q.target,
        horizon_s: q.options.horizon_s,
        sample_rate: q.options.sample_rate,
        sizes: q.sizes.clone(),
        sets,
        minimal,
        requirements,
    })
}

fn check(base: &Model, q: &Question) -> Result<(), SetsError> {
    let n = q.candidates.len();
    if n == 0 {
        return Err(SetsError::NoCandidates);
    }
    let max = set_count(MAX_CANDIDATES).min(q.max_sets as u64);
    if set_count(n) > max {
        let fit = (0..=MAX_CANDIDATES)
            .rev()
            .find(|&k| set_count(k) <= max)
            .unwrap_or(0);
        return Err(SetsError::TooManySets {
            candidates: n,
            sets: set_count(n),
            max,
            fit,
        });
    }
    let states: Vec<&str> = base.states.iter().map(|s| s.name.as_str()).collect();
    if let Some(c) = q.candidates.iter().find(|c| !states.contains(&c.as_str())) {
        return Err(SetsError::NotAState {
            file: q.file.to_string(),
            name: c.clone(),
            states: states.join(", "),
        });
    }
    let twice = (0..n).find(|&i| q.candidates[..i].contains(&q.candidates[i]));
    if let Some(i) = twice {
        return Err(SetsError::Twice(q.candidates[i].clone()));
    }
    let faults: Vec<&str> = base.faults.iter().map(|f| f.name.as_str()).collect();
    if let Some(name) = q.sizes.keys().find(|k| !faults.contains(&k.as_str())) {
        return Err(SetsError::UnknownFault {
            file: q.file.to_string(),
            name: name.clone(),
            faults: faults.join(", "),
        });
    }
    if let Some((name, &value)) = q.sizes.iter().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
        return Err(SetsError::BadSize {
            name: name.clone(),
            value,
        });
    }
    match base.faults.iter().find(|f| !q.sizes.contains_key(&f.name)) {
        Some(f) => Err(SetsError::NoSize(f.name.clone())),
        None => Ok(()),
    }
}

/// The model with `outputs`, designed, and its robustness.
fn one_set(
    q: &Question,
    base: &Model,
    outputs: Vec<String>,
) -> Result<(SetReport, IndexMap<String, FaultRobustness>), SetsError> {
    let model = with_outputs(q, &outputs)?;
    let design = design(&model, base)?;
    let r = robustness(&model, &design, &At::operating(&model), &q.options)
        .map_err(|e| SetsError::Model(e.to_string()))?;
    let mut report = SetReport {
        outputs,
        orders: IndexMap::new(),
        drift_rows: IndexMap::new(),
        predicted_rms: IndexMap::new(),
        relative: IndexMap::new(),
        meets: true,
        predicted_at: IndexMap::new(),
        operating_point_rms: IndexMap::new(),
        not_predicted: IndexMap::new(),
        left_out: Vec::new(),
    };
    for f in &model.faults {
        let od = design.observer(&f.name);
        report.orders.insert(f.name.clone(), od.map(|o| o.order));
        let rows = od
            .map(|o| o.open_loop.iter().map(|r| r.row + 1).collect())
            .unwrap_or_default();
        report.drift_rows.insert(f.name.clone(), rows);
        let Some(fr) = r.faults.get(&f.name) else {
            report.meets = false;
            continue;
        };
        let p = at_point(fr, q.spec, q.options.horizon_s);
        let rel = p.rms / q.sizes[&f.name].abs();
        report.meets &= rel <= q.target;
        report.predicted_rms.insert(f.name.clone(), p.rms);
        report.relative.insert(f.name.clone(), rel);
        report
            .predicted_at
            .insert(f.name.clone(), "operating point".into());
    }
    for (f, why) in &r.not_computed {
        report.not_predicted.insert(f.clone(), why.clone());
    }
    let own = {
        let (mut a, mut b) = (base.outputs.clone(), report.outputs.clone());
        a.sort();
        b.sort();
        a == b
    };
    match q.scenario {
        Some(sc) if own => along(q, sc, &model, &design, &mut report),
        _ => report.left_out.push(
            "quantisation counted as white noise; the closed loop at the operating point".into(),
        ),
    }
    Ok((report, r.faults))
}

/// The set's prediction along the scenario's run, in place of the operating point's.
fn along(
    q: &Question,
    sc: &crate::run::scenario::Scenario,
    model: &Model,
    design: &Design,
    report: &mut SetReport,
) {
    let traj = match crate::predict::prediction::Trajectory::of(sc, model, design) {
        Ok(t) => t,
        Err(e) => {
            report.left_out.push(format!(
                "not along the scenario ({e}): at the operating point"
            ));
            return;
        }
    };
    report.meets = report.relative.len() == model.faults.len();
    for (f, rms) in traj.predict(q.spec) {
        let Some(size) = q.sizes.get(&f) else {
            continue;
        };
        if !rms.is_finite() {
            report.not_predicted.insert(
                f.clone(),
                "the linear response is unbounded along the run (an open-loop row or an unstable loop)".into(),
            );
            report.meets = false;
            continue;
        }
        if let Some(old) = report.predicted_rms.insert(f.clone(), rms) {
            report.operating_point_rms.insert(f.clone(), old);
        }
        let rel = rms / size.abs();
        report.relative.insert(f.clone(), rel);
        report.meets &= rel <= q.target;
        report.predicted_at.insert(f.clone(), "trajectory".into());
    }
    for (f, why) in traj.not_predicted(q.spec) {
        report.meets = false;
        report.not_predicted.insert(f, why);
    }
    report.left_out.extend(traj.left_out(q.spec));
}

fn with_outputs(q: &Question, outputs: &[String]) -> Result<Model, SetsError> {
    let mut v: serde_json::Value =
        serde_json::from_str(q.text).map_err(|e| SetsError::Model(format!("{}: {e}", q.file)))?;
    if let Some(obj) = v.as_object_mut() {
        obj.insert("outputs".into(), serde_json::json!(outputs));
        obj.remove("C");
    }
    let text = v.to_string();
    let name = format!("{} with outputs [{}]", q.file, outputs.join(", "));
    Model::from_json_str(&text, &name).map_err(|e| SetsError::Model(e.to_string()))
}

/// The design with the model's feedback where it fits, else the default poles.
fn design(model: &Model, base: &Model) -> Result<Design, SetsError> {
    let err = |e: lda_synth::design::analysis::DesignError| SetsError::Model(e.to_string());
    let analysis = Analysis::new(model, model.default_point(), Options::default()).map_err(err)?;
    // A misfit leaves its fault without feedback: the default poles then, as for an error.
    if let Ok(d) = Design::new(&analysis) {
        if d.observers.iter().all(|o| o.feedback_misfit().is_none()) {
            return Ok(d);
        }
    }
    let mut feedback = Vec::new();
    for o in analysis.observers.iter().flatten() {
        let f = &model.faults[o.fault];
        let w = first_pole(base, &f.name);
        let count = if o.order == 1 { 1 } else { o.entry_row + 2 };
        feedback.push((
            f.name.clone(),
            FeedbackSpec::Poles(vec![Complex64::new(-w, 0.0); count]),
        ));
    }
    let options = Options {
        feedback,
        ..Options::default()
    };
    let analysis = Analysis::new(model, model.default_point(), options).map_err(err)?;
    Design::new(&analysis).map_err(err)
}

/// |first pole| of `fault` in the model file, 90 where it gives gains or nothing.
fn first_pole(base: &Model, fault: &str) -> f64 {
    match base.fault(fault).and_then(|f| f.feedback.as_ref()) {
        Some(FeedbackSpec::Poles(p)) => p.first().map_or(90.0, |p| p.norm()),
        _ => 90.0,
    }
}

/// Per sensor of the set: the largest noise and bias that keep every fault within an
/// equal share of the target, target/√m in quadrature for each of its m sensors (so that
/// all m at their limits together meet the target).
fn requirements(
    q: &Question,
    s: &SetReport,
    r: &IndexMap<String, FaultRobustness>,
) -> IndexMap<String, Requirement> {
    let t = q.options.horizon_s;
    let share = q.target / (s.outputs.len() as f64).sqrt();
    let limit = |allowed: f64, per: f64| {
        if per == 0.0 {
            f64::INFINITY
        } else {
            allowed / per
        }
    };
    s.outputs
        .iter()
        .map(|y| {
            let mut need = Requirement {
                noise_max: f64::INFINITY,
                quantum_max: f64::INFINITY,
                bias_max: f64::INFINITY,
            };
            for (f, fr) in r {
                let Some(e) = fr.outputs.get(y) else { continue };
                let allowed = share * q.sizes[f].abs();
                let drift = matches!(e.bias, Bias::Drift { .. });
                let per_bias = e.bias.after(t) / if drift { 3f64.sqrt() } else { 1.0 };
                need.noise_max = need.noise_max.min(limit(allowed, e.noise.rms_over(t)));
                need.bias_max = need.bias_max.min(limit(allowed, per_bias));
            }
            need.quantum_max = need.noise_max * 12f64.sqrt();
            (y.clone(), need)
        })
        .collect()
}
