//! `lda simulate` and `lda paper`: runs of scenarios, with a progress bar on long runs.

use crate::report;
use indicatif::{ProgressBar, ProgressStyle};
use lda_runtime::output;
use lda_runtime::scenario::Scenario;
use lda_runtime::simulate::{run_with, runtime_banks, Outcome};
use lda_synth::design::design;
use lda_synth::Model;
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

/// Run `scenario` and write its files into `out`.
pub fn simulate(scenario: &Path, out: &Path, observers: Observers) -> Result<ExitCode, String> {
    let s = Scenario::from_file(scenario).map_err(|e| e.to_string())?;
    let outcome = run_one(&s, observers)?;
    write(&s, &outcome, out)?;
    println!("{}", summary(&outcome));
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// Load the model of a scenario, design its observers and run it with `observers`.
pub fn run_one(s: &Scenario, observers: Observers) -> Result<Outcome, String> {
    let model = Model::from_file(&s.model).map_err(|e| e.to_string())?;
    let d =
        design(&model, &model.default_point(), &[]).map_err(|e| format!("{}: {e}", model.file))?;
    let mut banks = match observers {
        Observers::Runtime => runtime_banks(s, &d).map_err(|e| e.to_string())?,
        Observers::Generated => crate::generated::banks(s, &d)?,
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
    let outcome = run_with(s, &model, &mut banks, &mut progress).map_err(|e| e.to_string())?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(outcome)
}

/// Write the files of a run (the model gives the units of the fault sizes).
pub fn write(s: &Scenario, outcome: &Outcome, out: &Path) -> Result<(), String> {
    let model = Model::from_file(&s.model).map_err(|e| e.to_string())?;
    let units: Vec<(String, String)> = model
        .faults
        .iter()
        .map(|f| (f.size.clone(), f.unit.clone()))
        .collect();
    output::write(outcome, out, &units).map_err(|e| e.to_string())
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

/// `lda paper`: everything of section 5 into `out`.
pub fn paper(models: &Path, out: &Path) -> Result<ExitCode, String> {
    let started = Instant::now();
    let model_path = models.join("servo.json");
    let model = Model::from_file(&model_path)
        .map_err(|e| format!("{e} (run from the repository root, or give --models DIR)"))?;
    let mut runs = Vec::new();
    for name in ["paper-constant", "paper-variable"] {
        let path = models.join("scenarios").join(format!("{name}.json"));
        let s = Scenario::from_file(&path).map_err(|e| e.to_string())?;
        let outcome = run_one(&s, Observers::Runtime)?;
        write(&s, &outcome, &out.join(&s.name))?;
        println!("{}", summary(&outcome));
        let generated = run_one(&s, Observers::Generated)?;
        let g = out.join(format!("{}-generated", s.name));
        write(&s, &generated, &g)?;
        println!("{}", summary(&generated));
        runs.push((s, outcome, generated));
    }
    let sweep = sample_rate_sweep(&runs[0].0)?;
    let runs: Vec<report::Run> = runs
        .into_iter()
        .map(|(scenario, runtime, generated)| report::Run {
            scenario,
            runtime,
            generated,
        })
        .collect();
    let text = report::paper(
        &model,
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
fn sample_rate_sweep(base: &Scenario) -> Result<Vec<(f64, Outcome)>, String> {
    let mut out = Vec::new();
    for rate in [1000.0, 2000.0, 4000.0, 10000.0] {
        if rate >= base.sample_rate {
            continue;
        }
        let mut s = base.clone();
        s.sample_rate = rate;
        s.plant_step = base.plant_step.max(1.0 / rate).min(1e-4);
        s.variants = vec![lda_runtime::observer::Variant::Exact];
        out.push((rate, run_one(&s, Observers::Runtime)?));
    }
    Ok(out)
}
