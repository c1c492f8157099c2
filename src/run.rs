//! `lda simulate` and `lda paper`: runs of scenarios, with a progress bar on long runs.

use crate::report;
use indicatif::{ProgressBar, ProgressStyle};
use lda_runtime::observer::Variant;
use lda_runtime::output;
use lda_runtime::scenario::Scenario;
use lda_runtime::simulate::{run_with, runtime_banks, Outcome};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// Which observers a run steps.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Observers {
    /// The generic runtime, which reads any model.
    Runtime,
    /// The servo model's observers compiled into this binary by `lda-macros`.
    Generated,
}

/// A model with its observers designed at its operating point.
pub struct Designed {
    /// The model.
    pub model: Model,
    /// Its observers.
    pub design: Design,
}

impl Designed {
    /// Read `path` and design its observers.
    pub fn load(path: &Path) -> Result<Designed, String> {
        let model = Model::from_file(path).map_err(|e| e.to_string())?;
        let design = Analysis::of(&model)
            .and_then(|a| Design::new(&a))
            .map_err(|e| e.to_string())?;
        Ok(Designed { model, design })
    }
}

/// Run `scenario` and write its files into `out`.
pub fn simulate(scenario: &Path, out: &Path, observers: Observers) -> Result<ExitCode, String> {
    let s = Scenario::from_file(scenario).map_err(|e| e.to_string())?;
    let m = Designed::load(&s.model)?;
    let outcome = run_one(&s, &m, observers)?;
    output::write(&outcome, out, &m.model).map_err(|e| e.to_string())?;
    println!("{}", summary(&outcome));
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// Run `s` on its designed model with `observers`.
pub fn run_one(s: &Scenario, m: &Designed, observers: Observers) -> Result<Outcome, String> {
    let mut banks = match observers {
        Observers::Runtime => runtime_banks(s, &m.design).map_err(|e| e.to_string())?,
        Observers::Generated => crate::generated::banks(s, &m.design)?,
    };
    let started = Instant::now();
    let mut bar: Option<ProgressBar> = None;
    let mut progress = |f: f64| {
        if bar.is_none() && started.elapsed().as_secs_f64() > 1.0 {
            let b = ProgressBar::new(1000);
            if let Ok(style) =
                ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({elapsed})")
            {
                b.set_style(style);
            }
            b.set_message(s.name.clone());
            bar = Some(b);
        }
        if let Some(b) = &bar {
            b.set_position((f * 1000.0) as u64);
        }
    };
    let outcome = run_with(s, &m.model, &mut banks, &mut progress).map_err(|e| e.to_string())?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(outcome)
}

/// One line per variant and fault: rms_rel, max_rel, crosstalk.
pub fn summary(o: &Outcome) -> String {
    let mut lines = vec![format!(
        "scenario {}: run time {:.2} s (observers {:.2} s), peak current {:.2} A, peak voltage {:.2} V",
        o.metrics.scenario,
        o.metrics.run_time_s,
        o.metrics.observer_time_s,
        o.metrics.plant.peak_current,
        o.metrics.plant.peak_voltage
    )];
    for (v, faults) in &o.metrics.variants {
        for (f, m) in faults {
            lines.push(format!(
                "  {v:6} {f}: rms_rel {:.3}%, max_rel {:.3}%, crosstalk {:.3}%, excluded {:.1}%, settle {}",
                100.0 * m.rms_rel,
                100.0 * m.max_rel,
                100.0 * m.crosstalk,
                100.0 * m.excluded_fraction,
                m.settle_s.map_or("—".into(), |s| format!("{s:.3} s"))
            ));
        }
    }
    lines.join("\n")
}

/// Whether `a` and `b` name the same file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// `lda paper`: everything of section 5 into `out`.
pub fn paper(models: &Path, out: &Path) -> Result<ExitCode, String> {
    let started = Instant::now();
    let model_path = models.join("servo.json");
    let servo = Designed::load(&model_path)
        .map_err(|e| format!("{e} (run from the repository root, or give --models DIR)"))?;
    let mut runs = Vec::new();
    for name in ["paper-constant", "paper-variable"] {
        let path = models.join("scenarios").join(format!("{name}.json"));
        let s = Scenario::from_file(&path).map_err(|e| e.to_string())?;
        let other;
        let m = if same_file(&s.model, &model_path) {
            &servo
        } else {
            other = Designed::load(&s.model)?;
            &other
        };
        let outcome = run_one(&s, m, Observers::Runtime)?;
        output::write(&outcome, &out.join(&s.name), &m.model).map_err(|e| e.to_string())?;
        println!("{}", summary(&outcome));
        let generated = run_one(&s, m, Observers::Generated)?;
        let g = out.join(format!("{}-generated", s.name));
        output::write(&generated, &g, &m.model).map_err(|e| e.to_string())?;
        println!("{}", summary(&generated));
        runs.push(report::Run {
            scenario: s,
            runtime: outcome,
            generated,
        });
    }
    let first = &runs[0].scenario;
    let sweep = if same_file(&first.model, &model_path) {
        sample_rate_sweep(first, &servo)?
    } else {
        sample_rate_sweep(first, &Designed::load(&first.model)?)?
    };
    let text = report::paper(
        &servo.model,
        &servo.design,
        &models.join("servo.paper.json"),
        &runs,
        &sweep,
        started,
    )?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let path = out.join("report.md");
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// The exact observers of a scenario at lower sample rates (plant step unchanged).
fn sample_rate_sweep(base: &Scenario, m: &Designed) -> Result<Vec<(f64, Outcome)>, String> {
    let mut out = Vec::new();
    for rate in [1000.0, 2000.0, 4000.0, 10000.0] {
        if rate >= base.sample_rate {
            continue;
        }
        let mut s = base.clone();
        s.sample_rate = rate;
        s.plant_step = base.plant_step.max(1.0 / rate).min(1e-4);
        s.variants = vec![Variant::Exact];
        out.push((rate, run_one(&s, m, Observers::Runtime)?));
    }
    Ok(out)
}
