//! `report.md` of `lda paper`: the terms it uses (observer variants, metrics), observers,
//! errata, gains, accuracy with the lag a varying fault is seen with, plant peaks, figures,
//! run time.

use lda_runtime::assess::metrics::{
    fault_metrics, FaultMetrics, FaultTrace, MetricOptions, Window,
};
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::Outcome;
use lda_synth::design::feedback::Complex64;
use lda_synth::design::identify::Source;
use lda_synth::diagnose::check::{self, Reference};
use lda_synth::lang::expr::{BinOp, Expr};
use lda_synth::report::GainsReport;
use lda_synth::symbolic::Atoms;
use lda_synth::synth::correction::CorrectionStatus;
use lda_synth::{Design, Model};
use std::collections::BTreeSet;
use std::fmt::Write;
use std::path::Path;
use std::time::Instant;

/// One scenario run twice: by the generic runtime and by the generated observers.
pub struct Run {
    /// The scenario.
    pub scenario: Scenario,
    /// With the generic runtime observers.
    pub runtime: Outcome,
    /// With the observers `lda-macros` compiled into the binary.
    pub generated: Outcome,
}

/// One run of a sensor set at one rate (exact observers, ideal sensors).
pub struct SensorSetRun {
    /// The model file of the set.
    pub model: String,
    /// Its outputs.
    pub outputs: Vec<String>,
    /// The run.
    pub outcome: Outcome,
}

/// The runs of `lda paper`.
pub struct Runs<'a> {
    /// Both section-5 scenarios.
    pub scenarios: &'a [Run],
    /// The first scenario at lower sample rates.
    pub sweep: &'a [(f64, Outcome)],
    /// The paper's and the industrial sensor set at 1 and 20 kHz.
    pub sensor_sets: &'a [SensorSetRun],
    /// The "Real sensors" section, where the models folder has its files.
    pub real_sensors: Option<&'a str>,
    /// The "Drift-free identification" section, where the models folder has its files.
    pub drift_free: Option<&'a str>,
}

/// The whole report; `dir` is the folder `report.md` is written into: every `*.png` of its
/// run folders is linked, each beside the scenario it belongs to.
pub fn paper(
    model: &Model,
    d: &Design,
    reference: &Path,
    all: &Runs<'_>,
    started: Instant,
    dir: &Path,
) -> Result<String, String> {
    let (runs, sweep) = (all.scenarios, all.sweep);
    let reference = Reference::from_file(reference, model).map_err(|e| e.to_string())?;
    let checked = check::run(model, &reference).map_err(|e| e.to_string())?;
    let folders = figure_folders(dir);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Section 5 of Filaretov, Zuev, Zhirabok, Protsenko (2017), reproduced\n"
    );
    let _ = writeln!(
        out,
        "Produced by `cargo run --release -- paper` from `{}` and `models/scenarios/`. \
         Figures: one folder per scenario (SVG and PNG).\n\n{PRECISION}\n",
        model.file
    );
    variants(&mut out, d, runs);
    glossary(&mut out, d);
    observers(&mut out, model, d);
    errata(&mut out, &checked);
    gains(&mut out, d);
    for r in runs {
        let figures = folders.iter().find(|(n, _)| *n == r.scenario.name);
        accuracy(&mut out, d, &r.scenario, &r.runtime, figures);
    }
    generated(&mut out, runs);
    if let Some(r) = runs.first() {
        rates(&mut out, &r.scenario, &r.runtime, sweep);
    }
    sensor_sets(&mut out, all.sensor_sets);
    for section in [all.drift_free, all.real_sensors].into_iter().flatten() {
        out.push_str(section);
    }
    other_figures(&mut out, d, &folders, runs);
    let _ = writeln!(out, "## Run time\n");
    for r in runs {
        let _ = writeln!(
            out,
            "- {}: {:.2} s for {} s of simulated time (runtime observers), {:.2} s (generated)",
            r.scenario.name,
            r.runtime.metrics.run_time_s,
            r.scenario.duration,
            r.generated.metrics.run_time_s
        );
    }
    let _ = writeln!(
        out,
        "- whole `lda paper`: {:.2} s\n",
        started.elapsed().as_secs_f64()
    );
    Ok(out)
}

/// The precision rule, stated where the report opens.
const PRECISION: &str = "Percentages carry two significant digits (0.0012 %, 0.35 %, 1.3 %, \
     32 %), whole numbers from 100 % on (264 %) and a power of ten from 10⁴ % on (2.6·10⁵ %); \
     absolute errors two significant digits in the fault's unit; `∞` is an estimate that \
     diverged or was not finite. More digits would claim more than a sampled run resolves \
     (see how the errors move with the sample rate below).";

/// Largest |a − b| / max(|a|, |b|) over every estimate of every observer (0 where equal).
fn worst_difference(a: &Outcome, b: &Outcome) -> f64 {
    let mut w = 0.0f64;
    for (oa, ob) in a.trace.observers.iter().zip(&b.trace.observers) {
        for (x, y) in [
            (&oa.size, &ob.size),
            (&oa.additive, &ob.additive),
            (&oa.residual, &ob.residual),
        ] {
            for (p, q) in x.iter().zip(y.iter()) {
                if p != q {
                    w = w.max((p - q).abs() / p.abs().max(q.abs()));
                }
            }
        }
    }
    w
}

/// The same scenarios with the generated observers: equality and time.
fn generated(out: &mut String, runs: &[Run]) {
    let _ = writeln!(out, "## Generated versus runtime observers\n");
    let _ = writeln!(
        out,
        "Each scenario run again with the observers `lda_macros::observers!` compiled into \
         the binary from the same model file (`lda simulate --observers generated`; files in \
         `<scenario>-generated/`). Observer time is the wall-clock time spent stepping the \
         observers (every variant) over the whole run.\n"
    );
    let _ = writeln!(
        out,
        "| scenario | observer time, runtime (s) | generated (s) | runtime / generated | worst relative difference of size, d̂, r | samples |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    let mut worst = 0.0f64;
    for r in runs {
        let (a, b) = (
            r.runtime.metrics.observer_time_s,
            r.generated.metrics.observer_time_s,
        );
        let w = worst_difference(&r.runtime, &r.generated);
        worst = worst.max(w);
        let _ = writeln!(
            out,
            "| {} | {a:.2} | {b:.2} | {:.1}× | {} | {} |",
            r.scenario.name,
            a / b,
            if w == 0.0 { "0".into() } else { sci(w) },
            r.runtime.trace.t.len()
        );
    }
    let agree = if worst == 0.0 {
        "agree to the last bit at every sample, and every metric above holds for both".to_string()
    } else {
        format!("differ by at most {worst:.1e} (relative)")
    };
    let _ = writeln!(
        out,
        "\nThe two share the observer kernel and evaluate every expression in the same order; \
         in f64 they {agree}.\n"
    );
}

fn list(row: &[Expr]) -> String {
    row.iter()
        .map(Expr::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

fn matrix(out: &mut String, name: &str, rows: &[Vec<Expr>]) {
    let body: Vec<String> = rows.iter().map(|r| format!("[{}]", list(r))).collect();
    let _ = writeln!(out, "- {name} = [{}]", body.join("; "));
}

/// `e` in its shorter printed form: lightly simplified ([`lda_synth::lang::diff::simplify`]) or
/// as the canonical rational function of the model's atoms (which collects `x*y*x` into
/// `x^2*y`).
fn simplest(model: &Model, e: &Expr) -> Expr {
    let light = collect_powers(&lda_synth::lang::diff::simplify(e));
    let mut atoms = Atoms::new(model.declared_names());
    match atoms.ratfun(e).map(|r| atoms.expr(&r)) {
        Some(c) if c.to_string().len() < light.to_string().len() => c,
        _ => light,
    }
}

/// `e` with the repeated factors of each product collected into powers, for printing:
/// `q3_dot*cos(q3)*q3_dot` → `q3_dot^2*cos(q3)` (the chain rule writes such products).
fn collect_powers(e: &Expr) -> Expr {
    fn factors(e: &Expr, out: &mut Vec<Expr>) {
        match e {
            Expr::Bin(BinOp::Mul, a, b) => {
                factors(a, out);
                factors(b, out);
            }
            other => out.push(collect_powers(other)),
        }
    }
    match e {
        Expr::Bin(BinOp::Mul, ..) => {
            let mut all = Vec::new();
            factors(e, &mut all);
            let mut groups: Vec<(Expr, u32)> = Vec::new();
            for f in all {
                // Numbers stay as they are (2*2 is no power worth printing).
                match groups.iter_mut().find(|(x, _)| *x == f) {
                    Some(g) if !matches!(f, Expr::Num(_)) => g.1 += 1,
                    _ => groups.push((f, 1)),
                }
            }
            groups
                .into_iter()
                .map(|(x, k)| match k {
                    1 => x,
                    k => Expr::Bin(BinOp::Pow, Box::new(x), Box::new(Expr::Num(f64::from(k)))),
                })
                .reduce(|a, b| Expr::Bin(BinOp::Mul, Box::new(a), Box::new(b)))
                .unwrap_or(Expr::Num(1.0))
        }
        Expr::Bin(op, a, b) => Expr::Bin(
            *op,
            Box::new(collect_powers(a)),
            Box::new(collect_powers(b)),
        ),
        Expr::Neg(a) => Expr::Neg(Box::new(collect_powers(a))),
        Expr::Call(f, args) => Expr::Call(*f, args.iter().map(collect_powers).collect()),
        other => other.clone(),
    }
}

fn observers(out: &mut String, model: &Model, d: &Design) {
    let _ = writeln!(out, "## The observers (closed forms)\n");
    let _ = writeln!(
        out,
        "x*' = F*x* + G*u + B* + M*y + P_x x* + P_y y + w(r), r = N y − x*₁, with F* the shift \
         matrix; `xs_i` is x*_i, outputs are named as the states they measure.\n"
    );
    for o in &d.observers {
        let _ = writeln!(
            out,
            "### {} — order {}, fault in row v = {}\n",
            o.fault,
            o.order,
            o.entry_row + 1
        );
        let _ = writeln!(out, "- N = [{}]", list(&o.n));
        matrix(out, "Φ", &o.phi);
        matrix(out, "M*", &o.mstar);
        matrix(out, "G*", &o.gstar);
        let _ = writeln!(out, "- B* = [{}]", list(&o.bstar));
        for (s, e) in &o.reconstruction {
            let _ = writeln!(out, "- {s} = {e}");
        }
        match o.correction.status {
            CorrectionStatus::Exact => {
                matrix(out, "P_x", &o.correction.px);
                matrix(out, "P_y", &o.correction.py);
            }
            CorrectionStatus::NoneNeeded => {
                let _ = writeln!(
                    out,
                    "- Φ̇ correction: none needed (Φ is constant along every trajectory, so the \
                     frozen observer is the exact one)"
                );
            }
            CorrectionStatus::Unavailable => {
                let why = o
                    .correction
                    .reason
                    .as_ref()
                    .map_or(String::new(), |r| format!(": {r}"));
                let _ = writeln!(
                    out,
                    "- Φ̇ correction: not computable{why}; the observer is exact only while Φ \
                     stands still"
                );
            }
        }
        let l = &o.identification;
        let from = match l.from {
            Source::Integral => "the integral of the residual, d̂ = z/(f_v T₀)",
            Source::Residual => "the residual, d̂ = T r/f_v",
        };
        let _ = writeln!(
            out,
            "- identification: {} = d̂ / ({}) in {}, d̂ from {from}; held while |{}| < {} and \
             {} s after\n",
            l.size,
            l.regressor,
            if l.unit.is_empty() {
                "the model's units"
            } else {
                &l.unit
            },
            l.excitation,
            l.min_excitation,
            l.hold_s
        );
    }
    if !d.rates.is_empty() {
        let _ = writeln!(
            out,
            "Rates: {}\n",
            d.rates
                .iter()
                .map(|(n, e)| format!("{n} = {}", simplest(model, e)))
                .collect::<Vec<_>>()
                .join("; ")
        );
    }
}

fn errata(out: &mut String, c: &check::CheckOutcome) {
    let _ = writeln!(out, "## Errata of the printed observers (eq. 9–11)\n");
    let _ = writeln!(
        out,
        "| observer | entry | printed | derived | recorded |\n|---|---|---|---|---|"
    );
    for diff in &c.differences {
        let derived = diff
            .derived_sym
            .clone()
            .unwrap_or_else(|| format!("{:?}", diff.derived));
        let _ = writeln!(
            out,
            "| {} | {}[{},{}] | `{}` | `{}` | {} |",
            diff.observer,
            diff.matrix,
            diff.row,
            diff.col,
            diff.printed,
            derived,
            if diff.erratum.is_some() { "yes" } else { "NO" }
        );
    }
    let _ = writeln!(
        out,
        "\nCheck {}: every difference is a recorded erratum and the corrected observers satisfy eq. 8.\n",
        if c.passed { "passed" } else { "FAILED" }
    );
}

fn gains(out: &mut String, d: &Design) {
    let g = GainsReport::new(d);
    let _ = writeln!(out, "## Feedback gains and poles (eq. 22–24, 27)\n");
    let _ = writeln!(
        out,
        "| observer | scheme | T | poles | open-loop rows |\n|---|---|---|---|---|"
    );
    for o in &g.observers {
        let t: Vec<String> = o
            .feedback
            .gains
            .iter()
            .map(|x| format!("{x:.4e}"))
            .collect();
        let p: Vec<String> = o
            .feedback
            .poles
            .iter()
            .map(|p| {
                if p.im == 0.0 {
                    format!("{:.2}", p.re)
                } else {
                    format!("{:.2}{:+.2}i", p.re, p.im)
                }
            })
            .collect();
        let rows: Vec<String> = o
            .open_loop_rows
            .iter()
            .map(|r| (r + 1).to_string())
            .collect();
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            o.fault,
            o.feedback.scheme,
            t.join(", "),
            p.join(", "),
            rows.join(", ")
        );
    }
    let _ = writeln!(out);
}

/// A fraction as a percentage to the report's precision ([`PRECISION`]).
fn pct(x: f64) -> String {
    let p = 100.0 * x;
    if p.is_finite() {
        format!("{} %", two_digits(p))
    } else {
        two_digits(p)
    }
}

/// The decimal exponent of `x` once rounded to two significant digits (9.96 → 1).
fn exponent(x: f64) -> i32 {
    // Read from the formatted number, so that the rounding decides it (log10 of 0.001 may
    // floor to −4).
    let s = format!("{x:.1e}");
    s.rsplit('e')
        .next()
        .and_then(|e| e.parse().ok())
        .unwrap_or(0)
}

/// `p` with two significant digits, whole from 100 on, a power of ten from 10⁴ on.
fn two_digits(p: f64) -> String {
    if p.is_nan() {
        return "—".into();
    }
    if p.is_infinite() {
        return if p > 0.0 { "∞" } else { "−∞" }.into();
    }
    if p == 0.0 {
        return "0".into();
    }
    match exponent(p) {
        e if e >= 4 => sci(p),
        e if e >= 2 => format!("{p:.0}"),
        e => {
            let decimals = (1 - e).max(0) as usize;
            format!("{p:.decimals$}")
        }
    }
}

/// `x` with two significant digits as `m·10ⁿ` (`m` alone for n = 0); `∞` if not finite.
fn sci(x: f64) -> String {
    if !x.is_finite() {
        return two_digits(x);
    }
    let s = format!("{x:.1e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    if e == "0" {
        return m.to_string();
    }
    let sup: String = e
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            '9' => '⁹',
            other => other,
        })
        .collect();
    format!("{m}·10{sup}")
}

/// A variant's name for the tables: `drift-free` for `drift_free`.
fn variant_label(name: &str) -> String {
    name.replace('_', "-")
}

/// The unit of fault `f`'s size, from its identification law.
fn unit_of<'a>(d: &'a Design, f: &str) -> &'a str {
    d.observers
        .iter()
        .find(|o| o.fault == f)
        .map(|o| o.identification.unit.as_str())
        .filter(|u| !u.is_empty())
        .unwrap_or("model units")
}

/// What a metric is measured in.
#[derive(Clone, Copy)]
enum Unit {
    /// Percent of the fault's size.
    OfSize,
    /// Percent of the fault's active samples.
    OfActive,
    /// Seconds.
    Seconds,
    /// The fault's own unit.
    Fault,
}

impl Unit {
    fn label(self, d: &Design, fault: &str) -> String {
        match self {
            Unit::OfSize => "% of size".into(),
            Unit::OfActive => "% of active samples".into(),
            Unit::Seconds => "s".into(),
            Unit::Fault => unit_of(d, fault).into(),
        }
    }
}

type Get = fn(&FaultMetrics) -> String;

/// The rows of a scenario's table: metric, unit, value. Each is defined in the glossary.
const ROWS: [(&str, Unit, Get); 8] = [
    ("size", Unit::Fault, |x| sci(x.size)),
    ("rms_rel", Unit::OfSize, |x| pct(x.rms_rel)),
    ("max_rel", Unit::OfSize, |x| pct(x.max_rel)),
    ("crosstalk", Unit::OfSize, |x| pct(x.crosstalk)),
    ("fault_free_rel", Unit::OfSize, |x| pct(x.fault_free_rel)),
    ("excluded_fraction", Unit::OfActive, |x| {
        pct(x.excluded_fraction)
    }),
    ("settle_s", Unit::Seconds, |x| {
        x.settle_s.map_or("never".into(), |s| format!("{s:.3}"))
    }),
    ("rms_error", Unit::Fault, |x| sci(x.rms_error)),
];

/// "Observer variants": exact, frozen, drift-free, and what the runs show of them.
fn variants(out: &mut String, d: &Design, runs: &[Run]) {
    let _ = writeln!(out, "## Observer variants\n");
    let _ = writeln!(
        out,
        "Each observer runs in up to three variants, the columns of the scenario tables. They \
         differ in one term of the observer equation and in how the size is taken from the \
         additive estimate d̂.\n"
    );
    let _ = writeln!(
        out,
        "**exact** — ẋ* = F*x* + G*u + B* + M*y + P_x x* + P_y y + w(r). Eq. 8 makes \
         Φẋ = F*Φx + M*y + G*u + B* hold at every instant, but Φ = Φ(ρ(t)) moves along a \
         trajectory and d(Φx)/dt = Φẋ + Φ̇x. Where every row of Φ̇ is a combination of the rows \
         of Φ and C, Φ̇ = P_x Φ + P_y C, the term Φ̇x equals P_x x* + P_y y (up to P_x e) and is \
         added: the fault-free error then obeys ė = (F* + P_x)e − w(r) along any trajectory, so \
         a zero error stays zero. P_x and P_y are derived in closed form (listed per observer \
         below, with the rates of the signals they use). The size is the divide law: d̂/ψ_f, \
         ψ_f the regressor passed through the closed loop's own lag, the division held while \
         the excitation is too small.\n"
    );
    let mut moving = Vec::new();
    let mut constant = Vec::new();
    let mut unavailable = Vec::new();
    for o in &d.observers {
        match o.correction.status {
            CorrectionStatus::Exact => {
                let (names, signals) = moving_atoms(d, &o.phi);
                moving.push(format!(
                    "for {} Φ holds {}, which vary with {}",
                    o.fault,
                    names.join(", "),
                    signals.join(", ")
                ));
            }
            CorrectionStatus::NoneNeeded => constant.push(o.fault.clone()),
            CorrectionStatus::Unavailable => unavailable.push(o.fault.clone()),
        }
    }
    let mut cases = Vec::new();
    if !moving.is_empty() {
        cases.push(format!(
            "{}: once these signals move, the frozen observer carries the unmodelled Φ̇x and \
             its estimate is wrong",
            moving.join("; ")
        ));
    }
    if !constant.is_empty() {
        cases.push(format!(
            "for {} Φ is constant, so frozen and exact are the same observer",
            constant.join(", ")
        ));
    }
    if !unavailable.is_empty() {
        cases.push(format!(
            "for {} Φ moves but Φ̇x cannot be computed from (x*, y): exact is frozen there",
            unavailable.join(", ")
        ));
    }
    let _ = writeln!(
        out,
        "**frozen** — the paper's O1–O3 as printed (eq. 9–11, errata corrected): the same \
         observer without P_x x* + P_y y, built on the coefficients frozen at each instant. It \
         omits Φ̇x, so it is exact only where Φ is constant. Here {}.{}\n",
        cases.join("; "),
        frozen_finding(d, runs)
    );
    let nuisances: Vec<String> = d
        .observers
        .iter()
        .map(|o| {
            let names: Vec<&str> = o.nuisance.signals.iter().map(|n| n.name.as_str()).collect();
            if names.is_empty() {
                format!("{}: none (the divide law)", o.fault)
            } else {
                format!("{}: {}", o.fault, names.join(", "))
            }
        })
        .collect();
    let _ = writeln!(
        out,
        "**drift-free** (`drift_free` in files) — the exact observer, its size estimated \
         jointly with constant nuisances by the drift-free law (`lda_kernel::drift`): \
         d̂(t) = θ·ψ_f(t) + Σ c_i s_i(t), where s_i is the observer's own response, propagated \
         beside it, to a unit bias of a sensor or a unit initial error of an open-loop row. θ \
         and the c_i follow by recursive least squares that lets θ move (on the law's time \
         scale τ) and never forgets the c_i, held while unexcited; the size is \
         (d̂ − Σ ĉ_i s_i)/ψ_f. A constant sensor bias is removed, because the regressor changes \
         sign at reversals and s_i does not; a random walk (integrated white noise) is no \
         constant nuisance and is not removed. The nuisances of this design: {}.\n",
        nuisances.join("; ")
    );
}

/// The atoms of `phi` that vary with a signal, and those signals (through named
/// expressions, e.g. H of q3).
fn moving_atoms(d: &Design, phi: &[Vec<Expr>]) -> (Vec<String>, Vec<String>) {
    let used: BTreeSet<String> = phi.iter().flatten().flat_map(Expr::names).collect();
    let mut names = Vec::new();
    let mut signals = BTreeSet::new();
    for n in &used {
        let of = signals_of(d, n);
        if !of.is_empty() {
            names.push(n.clone());
            signals.extend(of);
        }
    }
    (names, signals.into_iter().collect())
}

/// The signals `name` depends on: itself if a signal, else through the named expressions.
fn signals_of(d: &Design, name: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut seen = BTreeSet::new();
    let mut todo = vec![name.to_string()];
    // The expressions are acyclic (validated), and `seen` stops a revisit all the same.
    while let Some(n) = todo.pop() {
        if !seen.insert(n.clone()) {
            continue;
        }
        if d.signals.contains(&n) {
            found.insert(n);
        } else if let Some(e) = d.expressions.get(&n) {
            todo.extend(e.names());
        }
    }
    found
}

/// The frozen observers' failure where Φ moves, measured in every scenario.
fn frozen_finding(d: &Design, runs: &[Run]) -> String {
    let mut parts = Vec::new();
    for o in d
        .observers
        .iter()
        .filter(|o| o.correction.status == CorrectionStatus::Exact)
    {
        for r in runs {
            let v = &r.runtime.metrics.variants;
            let get = |var: Variant| v.get(var.name()).and_then(|m| m.get(&o.fault));
            if let (Some(e), Some(f)) = (get(Variant::Exact), get(Variant::Frozen)) {
                parts.push(format!(
                    "in `{}` the frozen {} has rms_rel {} against {} for the exact one",
                    r.scenario.name,
                    o.fault,
                    pct(f.rms_rel),
                    pct(e.rms_rel)
                ));
            }
        }
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!(" The main finding: {}.", parts.join("; "))
    }
}

/// "Metrics": every metric the tables print, as `lda_runtime::assess::metrics` computes it.
fn glossary(out: &mut String, d: &Design) {
    let o = MetricOptions::default();
    let _ = writeln!(out, "## Metrics\n");
    let units: Vec<String> = d
        .observers
        .iter()
        .map(|x| {
            format!(
                "{} in {} ({})",
                x.fault,
                unit_of(d, &x.fault),
                x.identification.size
            )
        })
        .collect();
    let _ = writeln!(
        out,
        "Per fault and variant, from the recorded samples (`lda_runtime::assess::metrics`). A fault is \
         *active* inside its windows [start, end) of the scenario. A sample is *counted* when it \
         is active, the observer is excited (its division is not held, see identification \
         below) and it lies not within {} s after the onset or end of any fault of the run (the \
         transient of a switching is not steady-state accuracy). The *error* is \
         |estimate − true size|; a non-finite estimate makes it ∞. The fault's unit: {}.\n",
        o.settle_exclusion,
        units.join(", ")
    );
    let entries = [
        (
            "size",
            "fault's unit",
            "the largest |true size| over the fault's active samples (the amplitude of a \
             sinusoidal fault); every relative metric divides by it (0/0 is 0, x/0 is ∞)"
                .to_string(),
        ),
        (
            "rms_error",
            "fault's unit",
            "the root mean square of the error over the counted samples".into(),
        ),
        (
            "max_error",
            "fault's unit",
            "the largest error over the counted samples".into(),
        ),
        ("rms_rel", "% of size", "`rms_error` / `size`".into()),
        ("max_rel", "% of size", "`max_error` / `size`".into()),
        (
            "crosstalk",
            "% of size",
            format!(
                "the largest |estimate| while this fault is absent and another one is active, \
                 over samples that are excited and not within {} s after any transition (this \
                 fault's own end included, so the estimate has that long to decay), divided by \
                 `size`: how much of the other faults the estimate sees; the time before the \
                 first onset and times without any fault are not crosstalk",
                o.settle_exclusion
            ),
        ),
        (
            "excluded_fraction",
            "% of active samples",
            "the share of the fault's active samples that are not counted (near a transition, \
             or unexcited): what the error metrics leave out"
                .into(),
        ),
        (
            "settle_s",
            "s",
            format!(
                "per window, the time from the onset to the first excited sample from which \
                 every excited sample of the window has an error within {} % of `size`; the \
                 worst window; `never` where a window ends outside the band (no exclusion \
                 applies here)",
                two_digits(100.0 * o.settle_band)
            ),
        ),
        (
            "fault_free_max",
            "fault's unit",
            "the largest |estimate| over the excited samples before the first onset of any \
             fault"
                .into(),
        ),
        (
            "fault_free_rel",
            "% of size",
            "`fault_free_max` / `size`".into(),
        ),
    ];
    for (name, unit, what) in entries {
        let _ = writeln!(out, "- `{name}` ({unit}): {what}.");
    }
    let _ = writeln!(out);
}

/// The sub-folders of `dir` with their `*.png` files, both sorted by name. A folder that
/// cannot be read is left out: the report then links nothing of it.
fn figure_folders(dir: &Path) -> Vec<(String, Vec<String>)> {
    let names = |p: &Path| -> Vec<(String, bool)> {
        std::fs::read_dir(p)
            .map(|it| {
                it.flatten()
                    .map(|e| {
                        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
                        (e.file_name().to_string_lossy().into_owned(), is_dir)
                    })
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut folders: Vec<(String, Vec<String>)> = names(dir)
        .into_iter()
        .filter(|(_, is_dir)| *is_dir)
        .map(|(folder, _)| {
            let mut pngs: Vec<String> = names(&dir.join(&folder))
                .into_iter()
                .filter(|(n, is_dir)| !is_dir && n.ends_with(".png"))
                .map(|(n, _)| n)
                .collect();
            pngs.sort();
            (folder, pngs)
        })
        .filter(|(_, pngs)| !pngs.is_empty())
        .collect();
    folders.sort();
    folders
}

/// A link target relative to `report.md`, in angle brackets where it has a space.
fn href(folder: &str, file: &str) -> String {
    let path = format!("{folder}/{file}");
    if path.contains([' ', '(', ')']) {
        format!("<{path}>")
    } else {
        path
    }
}

/// A one-line caption from a figure's file stem: `overview`, `fault_d1`, `fault_d1_frozen`.
fn caption(d: &Design, stem: &str) -> String {
    if stem == "overview" {
        return "every fault: its true size and the estimates".into();
    }
    if let Some(rest) = stem.strip_prefix("fault_") {
        // The longest fault name the stem starts with, then the variant drawn alone.
        let fault = d
            .observers
            .iter()
            .map(|o| o.fault.as_str())
            .filter(|f| rest == *f || rest.starts_with(&format!("{f}_")))
            .max_by_key(|f| f.len());
        if let Some(f) = fault {
            return match rest[f.len()..].strip_prefix('_') {
                None => {
                    format!("fault {f}: true size and the estimates of the variants on its scale")
                }
                Some(v) => format!(
                    "fault {f}: the {} estimate alone, off the true size's scale",
                    variant_label(v)
                ),
            };
        }
    }
    stem.replace('_', " ")
}

/// Every figure of one folder: the overview shown, each figure linked with its caption.
fn figure_list(out: &mut String, d: &Design, folder: &str, pngs: &[String]) {
    for f in pngs {
        let stem = f.strip_suffix(".png").unwrap_or(f);
        if stem == "overview" {
            let _ = writeln!(out, "![{}]({})\n", caption(d, stem), href(folder, f));
        }
    }
    for f in pngs {
        let stem = f.strip_suffix(".png").unwrap_or(f);
        let _ = writeln!(out, "- [{stem}]({}): {}", href(folder, f), caption(d, stem));
    }
    let _ = writeln!(out);
}

/// The figures of the folders that are no scenario's own (the generated observers' runs, …).
fn other_figures(out: &mut String, d: &Design, folders: &[(String, Vec<String>)], runs: &[Run]) {
    let others: Vec<&(String, Vec<String>)> = folders
        .iter()
        .filter(|(f, _)| !runs.iter().any(|r| r.scenario.name == *f))
        .collect();
    if others.is_empty() {
        return;
    }
    let _ = writeln!(out, "## Figures of the other runs\n");
    for (folder, pngs) in others {
        let what = runs
            .iter()
            .find(|r| folder.strip_suffix("-generated") == Some(r.scenario.name.as_str()))
            .map_or(String::new(), |r| {
                format!(
                    ": `{}` with the generated observers (equal to the runtime's, see above)",
                    r.scenario.name
                )
            });
        let _ = writeln!(out, "`{folder}/`{what}\n");
        figure_list(out, d, folder, pngs);
    }
}

/// The lag of one fault's estimate: predicted from the poles, and measured.
struct Lag {
    fault: String,
    poles: Vec<Complex64>,
    /// τ = Σ 1/|p| (s).
    tau: f64,
    /// rms_rel of the true size delayed by τ, over the counted samples of the run.
    predicted: f64,
    /// rms_rel of the exact observer.
    measured: f64,
}

/// The first moment of 1/P(s) for the poles p_i: τ = P'(0)/P(0) = Σ −1/p_i (the real part;
/// conjugate pairs sum to a real number).
fn lag_of(poles: &[Complex64]) -> f64 {
    poles.iter().map(|p| (-1.0 / p).re).sum()
}

/// `y` at time `tq` by linear interpolation in the samples `(t, y)` (held at the ends).
fn at(t: &[f64], y: &[f64], tq: f64) -> f64 {
    let i = t.partition_point(|&x| x <= tq);
    match (i.checked_sub(1), y.get(i)) {
        (None, _) => y.first().copied().unwrap_or(0.0),
        (Some(k), None) => y.get(k).copied().unwrap_or(0.0),
        (Some(k), Some(&b)) => {
            let a = y[k];
            let w = (tq - t[k]) / (t[i] - t[k]);
            a + (b - a) * w
        }
    }
}

/// The lag each exact observer's estimate has behind its fault, predicted from the poles of
/// `d` and measured in `o`: the true size delayed by τ is scored by the metrics code over
/// the samples the measured metric counts (same windows, transitions, excited flags).
fn lags(s: &Scenario, o: &Outcome, d: &Design) -> Vec<Lag> {
    let g = GainsReport::new(d);
    let tr = &o.trace;
    let n = tr.t.len();
    // Faults whose rows fit the trace; a fault left out here would not exclude the samples
    // after its transitions, so every fault with an exact observer enters (τ = 0 without
    // poles: no lag).
    let rows: Vec<(
        usize,
        &lda_runtime::run::trace::ObserverTrace,
        Vec<Complex64>,
    )> = tr
        .faults
        .iter()
        .enumerate()
        .filter_map(|(j, f)| {
            let ob = tr
                .observers
                .iter()
                .find(|ob| ob.variant == Variant::Exact && ob.fault == *f)?;
            let poles = g
                .observers
                .iter()
                .find(|e| e.fault == *f)
                .map_or(Vec::new(), |e| e.feedback.poles.clone());
            (tr.truth.get(j)?.len() == n && ob.excited.len() == n).then_some((j, ob, poles))
        })
        .collect();
    let delayed: Vec<Vec<f64>> = rows
        .iter()
        .map(|(j, _, poles)| {
            let tau = lag_of(poles);
            tr.t.iter()
                .map(|&t| at(&tr.t, &tr.truth[*j], t - tau))
                .collect()
        })
        .collect();
    let traces: Vec<FaultTrace> = rows
        .iter()
        .zip(&delayed)
        .map(|((j, ob, _), est)| FaultTrace {
            name: &tr.faults[*j],
            windows: s
                .faults
                .iter()
                .filter(|f| f.fault == tr.faults[*j])
                .map(|f| Window {
                    start: f.start,
                    end: f.end,
                })
                .collect(),
            truth: &tr.truth[*j],
            estimate: est,
            excited: &ob.excited,
        })
        .collect();
    // The options `lda_runtime::run::simulate` scores every run with.
    let predicted = fault_metrics(&tr.t, &traces, &MetricOptions::default());
    rows.iter()
        .zip(predicted)
        .filter_map(|((j, _, poles), p)| {
            let f = &tr.faults[*j];
            let measured = o.metrics.variants.get(Variant::Exact.name())?.get(f)?;
            Some(Lag {
                fault: f.clone(),
                poles: poles.clone(),
                tau: lag_of(poles),
                predicted: p.rms_rel,
                measured: measured.rms_rel,
            })
        })
        .collect()
}

/// The lag paragraph of a scenario whose faults vary (nothing where the lag costs nothing).
fn lag_section(out: &mut String, s: &Scenario, o: &Outcome, d: &Design) {
    let lags = lags(s, o, d);
    if !lags.iter().any(|l| l.predicted > 0.0) {
        return;
    }
    let _ = writeln!(
        out,
        "**Lag of a varying fault.** The additive estimate d̂ follows the fault d through \
         1/P(s), P the closed loop's characteristic polynomial with P(0) = 1 (eq. 20; T/(s + T) \
         for the proportional scheme), and the size divides it by the regressor passed through \
         the same lag, so a size θ that varies is seen late by the first moment of that lag, \
         τ = P'(0) = Σ 1/|p_i| over the poles (T_v of the integral scheme, 1/T of the \
         proportional one): an error of about τ·dθ/dt, for a sinusoid of amplitude A and \
         angular rate ω an RMS of A·ωτ/√2 over whole periods. \"Lag alone\" scores the true size \
         delayed by τ, θ(t − τ), with the metrics code over the samples the measured `rms_rel` \
         counts:\n"
    );
    let _ = writeln!(
        out,
        "| fault | poles | τ (ms) | lag alone: rms_rel (% of size) | exact: rms_rel (% of size) | lag / measured |\n|---|---|---|---|---|---|"
    );
    for l in &lags {
        let poles: Vec<String> = l.poles.iter().map(|p| pole(*p)).collect();
        let ratio = if l.measured > 0.0 {
            pct(l.predicted / l.measured)
        } else {
            "—".into()
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {ratio} |",
            l.fault,
            poles.join(", "),
            two_digits(1e3 * l.tau),
            pct(l.predicted),
            pct(l.measured)
        );
    }
    let _ = writeln!(
        out,
        "\nWhere the ratio is near 100 %, the error of the exact observer is the lag the \
         placed poles imply; faster poles shorten it, at the price of more noise.\n"
    );
}

/// A pole as the gains table prints it.
fn pole(p: Complex64) -> String {
    if p.im == 0.0 {
        format!("{:.2}", p.re)
    } else {
        format!("{:.2}{:+.2}i", p.re, p.im)
    }
}

/// The section of scenario `s`: its figures (the PNG files of its folder, none where the
/// folder is missing), then its accuracy table.
fn accuracy(
    out: &mut String,
    d: &Design,
    s: &Scenario,
    o: &Outcome,
    figures: Option<&(String, Vec<String>)>,
) {
    let m = &o.metrics;
    let _ = writeln!(out, "## Scenario `{}`\n\n{}\n", s.name, s.description);
    if let Some((folder, pngs)) = figures {
        figure_list(out, d, folder, pngs);
    }
    let variants: Vec<&String> = m.variants.keys().collect();
    let mut head = String::from("| fault | metric | unit |");
    let mut rule = String::from("|---|---|---|");
    for v in &variants {
        let _ = write!(head, " {} |", variant_label(v));
        rule.push_str("---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    let faults: Vec<&String> = m
        .variants
        .values()
        .next()
        .map(|f| f.keys().collect())
        .unwrap_or_default();
    for f in &faults {
        for (name, unit, get) in &ROWS {
            let mut line = format!("| {f} | `{name}` | {} |", unit.label(d, f));
            for v in &variants {
                let cell = m.variants[*v].get(*f).map_or("—".into(), get);
                let _ = write!(line, " {cell} |");
            }
            let _ = writeln!(out, "{line}");
        }
    }
    let _ = writeln!(out);
    lag_section(out, s, o, d);
    if let Some(p) = &m.plant.servo {
        let _ = writeln!(
            out,
            "Plant: peak current {:.2} A, peak amplifier output {:.2} V (input {:.4} V), tracking error rms {} rad, max {} rad.\n",
            p.peak_current, p.peak_voltage, p.peak_u, sci(p.tracking_rms), sci(p.tracking_max)
        );
    }
}

/// The paper's sensors against the industrial set, by rate.
fn sensor_sets(out: &mut String, sets: &[SensorSetRun]) {
    let _ = writeln!(out, "## Sensor sets\n");
    let _ = writeln!(
        out,
        "The section-5 trajectory and constant faults, exact observers, ideal sensors, with the \
         paper's sensors (joint angle, motor speed, current: `a_g, a_m_dot, I`) and with the set \
         an industrial drive has (joint encoder, motor encoder, current: `a_g, a_m, I`, \
         `models/servo-encoder.json`, its scenarios in `models/scenarios/`), whose cascade \
         takes the motor speed from a backward difference of the motor encoder: `rms_rel` and \
         `crosstalk` of each fault (see Metrics).\n"
    );
    let first = sets.first().map(|r| r.model.as_str());
    if sets.iter().all(|r| Some(r.model.as_str()) == first) {
        let _ = writeln!(
            out,
            "The models folder holds no `scenarios/servo-encoder*.json`: only the paper's set ran.\n"
        );
    }
    let rows = sets.iter().map(|r| {
        let cells = format!(
            "`{}` | `{}` | {} | {}",
            r.outputs.join(", "),
            r.model,
            r.outcome.metrics.sample_rate,
            step(r.outcome.metrics.plant_step)
        );
        (cells, &r.outcome)
    });
    exact_table(
        out,
        "outputs | model | sample rate (Hz) | plant step (s)",
        rows,
    );
}

/// A plant step with at most three significant digits: `5e-5`, `8.33e-5`.
fn step(h: f64) -> String {
    let s = format!("{h:.2e}");
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
        }
        _ => s,
    }
}

/// A table of the exact observers' rms_rel and crosstalk per fault (the faults of the first
/// row), one row per run, after the row's own `cells` under the header `first`.
fn exact_table<'a>(
    out: &mut String,
    first: &str,
    rows: impl Iterator<Item = (String, &'a Outcome)>,
) {
    let exact = |o: &'a Outcome| o.metrics.variants.get(Variant::Exact.name());
    let mut rows = rows.peekable();
    let faults: Vec<String> = rows
        .peek()
        .and_then(|(_, o)| exact(o))
        .map(|f| f.keys().cloned().collect())
        .unwrap_or_default();
    let mut head = format!("| {first} |");
    let mut rule = "|---".repeat(first.split('|').count()) + "|";
    for f in &faults {
        let _ = write!(head, " {f} `rms_rel` (%) | {f} `crosstalk` (%) |");
        rule.push_str("---|---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    for (cells, o) in rows {
        let mut line = format!("| {cells} |");
        for f in &faults {
            match exact(o).and_then(|m| m.get(f)) {
                Some(m) => {
                    let _ = write!(line, " {} | {} |", pct(m.rms_rel), pct(m.crosstalk));
                }
                None => line.push_str(" — | — |"),
            }
        }
        let _ = writeln!(out, "{line}");
    }
    let _ = writeln!(out);
}

/// Accuracy of the exact observers against the sample rate of the sensors.
fn rates(out: &mut String, s: &Scenario, o: &Outcome, sweep: &[(f64, Outcome)]) {
    let _ = writeln!(out, "## Sample rate\n");
    let _ = writeln!(
        out,
        "Scenario `{}`, exact observers, each row at the sample rate and plant step it ran \
         with. O1 integrates the sampled motor speed open loop into c·i_g/H·a_m (≈ 7·10³ per \
         rad), so the interpolation error of the speed at its kinks (friction at reversals, \
         sticking, fault switchings) becomes a gear-friction offset; the other observers are \
         far less sensitive.\n",
        s.name
    );
    let all = sweep.iter().map(|(_, o)| o).chain([o]).map(|o| {
        let m = &o.metrics;
        let cells = format!(
            "{} | {} | {}",
            m.sample_rate,
            1e3 / m.sample_rate,
            step(m.plant_step)
        );
        (cells, o)
    });
    exact_table(
        out,
        "sample rate (Hz) | sample interval (ms) | plant step (s)",
        all,
    );
}
