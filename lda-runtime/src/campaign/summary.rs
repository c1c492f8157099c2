//! The summary of a campaign's runs: quantiles of every drawn value, of every numeric metric
//! of every variant and fault, and of the predictions beside the measurements.
//!
//! The summary is computed from the run records as JSON values (the lines of `runs.jsonl`),
//! walking every numeric field, so that a metric added to `FaultMetrics` later is summarised
//! without a change here. Quantiles are of type 7 (Hyndman and Fan 1996; numpy's default):
//! with the n finite values sorted, x_(1) ≤ … ≤ x_(n), the p-quantile is
//! $x_{(j)} + (h - \lfloor h \rfloor)(x_{(j+1)} - x_{(j)})$ with $h = (n - 1)p$ and
//! $j = \lfloor h \rfloor + 1$. Values that are not finite (`null` in JSON: an infinite error,
//! a settle time that never came) are counted in `non_finite` and left out of every other
//! statistic.

use crate::out::format;
use indexmap::IndexMap;
use serde::Serialize;
use serde_json::Value;
use std::fmt::Write as _;

/// Statistics of one quantity over the runs of a campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    /// Number of finite values.
    pub count: usize,
    /// Number of values that are not finite (or null).
    pub non_finite: usize,
    /// Mean of the finite values (`None`: there is none).
    pub mean: Option<f64>,
    /// Smallest finite value.
    pub min: Option<f64>,
    /// 5 % quantile.
    pub p05: Option<f64>,
    /// 25 % quantile.
    pub p25: Option<f64>,
    /// Median.
    pub p50: Option<f64>,
    /// 75 % quantile.
    pub p75: Option<f64>,
    /// 95 % quantile.
    pub p95: Option<f64>,
    /// Largest finite value.
    pub max: Option<f64>,
}

/// The type-7 `p`-quantile of `sorted` (ascending, finite), 0 ≤ p ≤ 1; NaN if it is empty.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let j = h.floor() as usize;
    match sorted.get(j + 1) {
        Some(next) => sorted[j] + (h - j as f64) * (next - sorted[j]),
        None => sorted[j],
    }
}

impl Stats {
    /// The statistics of `values` (non-finite ones counted apart), in their order.
    pub fn of(values: &[f64]) -> Stats {
        let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let non_finite = values.len() - finite.len();
        let mean = (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64);
        finite.sort_by(f64::total_cmp);
        let q = |p: f64| (!finite.is_empty()).then(|| quantile(&finite, p));
        Stats {
            count: finite.len(),
            non_finite,
            mean,
            min: finite.first().copied(),
            p05: q(0.05),
            p25: q(0.25),
            p50: q(0.5),
            p75: q(0.75),
            p95: q(0.95),
            max: finite.last().copied(),
        }
    }
}

/// A run that stopped (a value stopped being finite).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failed {
    /// Run index.
    pub index: u64,
    /// Why.
    pub failure: String,
}

/// `summary.json`: no times or paths, so that the same runs give the same bytes however
/// they were sharded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Campaign name.
    pub campaign: String,
    /// Runs summarised.
    pub runs: usize,
    /// The runs that stopped, by index.
    pub failed: Vec<Failed>,
    /// Every drawn value, by key (`sensors.I.noise`).
    pub drawn: IndexMap<String, Stats>,
    /// variant → fault → metric (nested fields joined by `.`) → statistics.
    pub variants: IndexMap<String, IndexMap<String, IndexMap<String, Stats>>>,
    /// fault → `predicted_rms_error`, `predicted_rms_rel` (over the exact variant's size) and
    /// `measured_over_predicted` (the exact variant's rms_error over the prediction); empty
    /// without a predictor.
    pub prediction: IndexMap<String, IndexMap<String, Stats>>,
}

/// The variant the predictions are compared with.
pub const PREDICTED_VARIANT: &str = "exact";

/// Values by key, in the order keys are first seen.
type Columns = IndexMap<String, Vec<f64>>;

/// Every numeric (or null) field of `v`, nested objects joined by `.`, pushed to `out`.
fn walk(v: &Value, prefix: &str, out: &mut Vec<(String, f64)>) {
    let Some(object) = v.as_object() else {
        return;
    };
    for (k, x) in object {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match x {
            Value::Number(n) => out.push((key, n.as_f64().unwrap_or(f64::NAN))),
            Value::Null => out.push((key, f64::NAN)),
            Value::Object(_) => walk(x, &key, out),
            _ => {}
        }
    }
}

/// Push one run's fields into `columns`; a key a run lacks (or a field that appears late)
/// counts as a non-finite value of that run, so that every column has one value per run.
fn push_run(columns: &mut Columns, fields: Vec<(String, f64)>, run: usize) {
    for (k, x) in fields {
        let col = columns.entry(k).or_insert_with(|| vec![f64::NAN; run]);
        if col.len() == run {
            col.push(x);
        }
    }
    for col in columns.values_mut() {
        col.resize(run + 1, f64::NAN);
    }
}

fn stats(columns: Columns) -> IndexMap<String, Stats> {
    columns
        .into_iter()
        .map(|(k, v)| (k, Stats::of(&v)))
        .collect()
}

/// The metrics of the runs that have them: variant → fault → columns.
fn metric_columns(runs: &[&Value]) -> IndexMap<String, IndexMap<String, Columns>> {
    let mut out: IndexMap<String, IndexMap<String, Columns>> = IndexMap::new();
    let mut seen: IndexMap<(String, String), usize> = IndexMap::new();
    for r in runs {
        let Some(variants) = r["metrics"].as_object() else {
            continue;
        };
        for (v, faults) in variants {
            for (f, m) in faults.as_object().into_iter().flatten() {
                let n = seen.entry((v.clone(), f.clone())).or_insert(0);
                let mut fields = Vec::new();
                walk(m, "", &mut fields);
                let cols = out
                    .entry(v.clone())
                    .or_default()
                    .entry(f.clone())
                    .or_default();
                push_run(cols, fields, *n);
                *n += 1;
            }
        }
    }
    out
}

/// fault → predicted, predicted relative to the exact size, measured over predicted.
fn prediction_columns(runs: &[&Value]) -> IndexMap<String, Columns> {
    let mut out: IndexMap<String, Columns> = IndexMap::new();
    for r in runs {
        let Some(pred) = r["predicted_rms_error"].as_object() else {
            continue;
        };
        for (f, p) in pred {
            let p = p.as_f64().unwrap_or(f64::NAN);
            let m = &r["metrics"][PREDICTED_VARIANT][f];
            let value = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
            let cols = out.entry(f.clone()).or_default();
            let n = cols.values().next().map_or(0, Vec::len);
            let fields = vec![
                ("predicted_rms_error".to_string(), p),
                ("predicted_rms_rel".to_string(), p / value("size")),
                (
                    "measured_over_predicted".to_string(),
                    value("rms_error") / p,
                ),
            ];
            push_run(cols, fields, n);
        }
    }
    out
}

/// The summary of the run records `runs` (the lines of `runs.jsonl`, parsed, in index
/// order) of the campaign `name`.
pub fn summarise(name: &str, runs: &[Value]) -> Summary {
    let mut failed = Vec::new();
    let mut drawn = Columns::new();
    let mut ok: Vec<&Value> = Vec::new();
    for (i, r) in runs.iter().enumerate() {
        let mut fields = Vec::new();
        walk(&r["drawn"], "", &mut fields);
        push_run(&mut drawn, fields, i);
        match r["failure"].as_str() {
            Some(f) => failed.push(Failed {
                index: r["index"].as_u64().unwrap_or(0),
                failure: f.to_string(),
            }),
            None => ok.push(r),
        }
    }
    Summary {
        campaign: name.to_string(),
        runs: runs.len(),
        failed,
        drawn: stats(drawn),
        variants: metric_columns(&ok)
            .into_iter()
            .map(|(v, faults)| (v, faults.into_iter().map(|(f, c)| (f, stats(c))).collect()))
            .collect(),
        prediction: prediction_columns(&ok)
            .into_iter()
            .map(|(f, c)| (f, stats(c)))
            .collect(),
    }
}

/// A quantile for the tables ([`format::four_digits`], aligned), [`format::NONE`] for none.
fn num(v: Option<f64>) -> String {
    v.map_or(format::NONE.into(), format::four_digits)
}

/// One row of a table: name, p05, p50, p95, non-finite count.
fn row(out: &mut String, indent: &str, name: &str, s: &Stats) {
    let _ = writeln!(
        out,
        "{indent}{name:<28} {:>11} {:>11} {:>11} {:>10}",
        num(s.p05),
        num(s.p50),
        num(s.p95),
        s.non_finite
    );
}

fn header(out: &mut String, indent: &str, first: &str) {
    let _ = writeln!(
        out,
        "{indent}{first:<28} {:>11} {:>11} {:>11} {:>10}",
        "p05", "p50", "p95", "non-finite"
    );
}

/// `summary.txt`: per variant a table of fault × metric with p05, p50 and p95.
pub fn text(s: &Summary) -> String {
    let mut out = format!(
        "campaign {}: {} runs, {} stopped\n",
        s.campaign,
        s.runs,
        s.failed.len()
    );
    for f in &s.failed {
        let _ = writeln!(out, "  run {} stopped: {}", f.index, f.failure);
    }
    if !s.drawn.is_empty() {
        out.push_str("\ndrawn\n");
        header(&mut out, "  ", "quantity");
        for (k, st) in &s.drawn {
            row(&mut out, "  ", k, st);
        }
    }
    for (v, faults) in &s.variants {
        let _ = write!(out, "\nvariant {v}\n");
        header(&mut out, "  ", "fault metric");
        for (f, metrics) in faults {
            for (m, st) in metrics {
                row(&mut out, "  ", &format!("{f} {m}"), st);
            }
        }
    }
    if !s.prediction.is_empty() {
        let _ = write!(out, "\nprediction ({PREDICTED_VARIANT} variant)\n");
        header(&mut out, "  ", "fault quantity");
        for (f, q) in &s.prediction {
            for (m, st) in q {
                row(&mut out, "  ", &format!("{f} {m}"), st);
            }
        }
    }
    out
}
