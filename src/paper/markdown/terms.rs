//! The terms the report uses, defined where it opens: the observer variants its tables
//! compare (with what the runs show of them) and every metric they print.

use super::names::unit_of;
use crate::paper::study::ScenarioRuns;
use lda_runtime::assess::metrics::MetricOptions;
use lda_runtime::observe::observer::Variant;
use lda_runtime::out::format::percent;
use lda_synth::lang::expr::Expr;
use lda_synth::synth::correction::CorrectionStatus;
use lda_synth::Design;
use std::collections::BTreeSet;
use std::fmt::Write;

/// "Observer variants": exact, frozen, drift-free, and what the runs show of them.
pub(super) fn variants(out: &mut String, d: &Design, runs: &[ScenarioRuns]) {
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
    let _ = writeln!(
        out,
        "**frozen** — the paper's O1–O3 as printed (eq. 9–11, errata corrected): the same \
         observer without P_x x* + P_y y, built on the coefficients frozen at each instant. It \
         omits Φ̇x, so it is exact only where Φ is constant. Here {}.{}\n",
        frozen_cases(d).join("; "),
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

/// Where the frozen observer differs from the exact one, by observer: where Φ moves (and
/// with which signals), where it is constant, where Φ̇x cannot be computed.
fn frozen_cases(d: &Design) -> Vec<String> {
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
    cases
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
fn frozen_finding(d: &Design, runs: &[ScenarioRuns]) -> String {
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
                    percent(f.rms_rel),
                    percent(e.rms_rel)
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
pub(super) fn glossary(out: &mut String, d: &Design) {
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
    for (name, unit, what) in metric_entries(&o) {
        let _ = writeln!(out, "- `{name}` ({unit}): {what}.");
    }
    let _ = writeln!(out);
}

/// Every metric of the tables: name, unit, definition.
fn metric_entries(o: &MetricOptions) -> [(&'static str, &'static str, String); 10] {
    [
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
                 every excited sample of the window has an error within {} of `size`; the \
                 worst window; `never` where a window ends outside the band (no exclusion \
                 applies here)",
                percent(o.settle_band)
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
    ]
}
