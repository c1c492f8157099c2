//! `lda replay`: the observers on a recorded log (CSV, Parquet, MCAP) through a mapping
//! file, into a folder replaced whole as by `lda simulate`.

use crate::failure::{checkpoint, stop_requested, Failure};
use crate::run::{progress_bar, progress_shown, staging_failure, Designed, Observers};
use indicatif::ProgressBar;
use lda_runtime::observe::bank::VariantBank;
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::out::staging::Staging;
use lda_runtime::replay::channels::{self, InstanceChannels, Time};
use lda_runtime::replay::mapping::Mapping;
use lda_runtime::replay::run::{self, Instance, Options, ReplayError, Summary};
use lda_runtime::replay::sink::SinkFormat;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// The arguments of `lda replay`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model file (JSON) of the instances whose mapping names none, e.g. models/servo.json.
    pub model: PathBuf,
    /// The log: .csv (a header row), .parquet or .mcap.
    pub data: PathBuf,
    /// Mapping file (JSON): which column is each output, input and signal of the model,
    /// the initial state, the true fault sizes, gaps, instances (models/mappings/README.md).
    #[arg(long, value_name = "FILE")]
    pub map: PathBuf,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "replay-out")]
    pub out: PathBuf,
    /// Which observers: the generic runtime (any model) or the servo's observers compiled
    /// into this binary (the model must design the same observers).
    #[arg(long, value_enum, default_value_t = Observers::Runtime)]
    pub observers: Observers,
    /// The observer variants, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "exact")]
    pub variants: Vec<VariantArg>,
    /// RK4 steps of the observers per sample.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub substeps: u32,
    /// The estimates' file format.
    #[arg(long, value_enum, default_value_t = FormatArg::Csv)]
    pub format: FormatArg,
    /// Write no figures.
    #[arg(long)]
    pub no_figures: bool,
    /// Step the instances one after the other, on one thread.
    #[arg(long)]
    pub serial: bool,
    /// Replace the output folder even if it holds files lda did not write.
    #[arg(long)]
    pub force: bool,
}

/// An observer variant, as the command line names it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum VariantArg {
    /// With the Φ̇x correction (the model's identification law).
    Exact,
    /// The paper's observers, Φ frozen.
    Frozen,
    /// Exact, with the drift-free identification law.
    #[value(name = "drift_free")]
    DriftFree,
}

impl From<VariantArg> for Variant {
    fn from(v: VariantArg) -> Variant {
        match v {
            VariantArg::Exact => Variant::Exact,
            VariantArg::Frozen => Variant::Frozen,
            VariantArg::DriftFree => Variant::DriftFree,
        }
    }
}

/// The estimates' format, as the command line names it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// estimates.csv
    Csv,
    /// estimates.parquet
    Parquet,
}

/// Run `lda replay`.
pub fn command(a: &Args) -> Result<ExitCode, Failure> {
    inputs_outside(a)?;
    let mapping = Mapping::from_file(&a.map).map_err(|e| e.to_string())?;
    let columns = channels::columns(&mapping);
    let mut source = lda_runtime::replay::open(&a.data, &columns).map_err(|e| e.to_string())?;
    let instances = instances(a, &mapping, &columns)?;
    let mut time = Time::new(&mapping, &columns);
    let staging = Staging::begin(&a.out, a.force).map_err(staging_failure)?;
    let file = a.data.display().to_string();
    let mut progress = Progress::new(&file);
    let options = Options {
        timing: mapping.timing,
        format: match a.format {
            FormatArg::Csv => SinkFormat::Csv,
            FormatArg::Parquet => SinkFormat::Parquet,
        },
        detection: mapping.detection.clone(),
        figures: !a.no_figures,
        parallel: !a.serial,
        progress: &mut |n, f| progress.tick(n, f),
    };
    let summary = run::replay(
        &file,
        source.as_mut(),
        &mut time,
        instances,
        staging.path(),
        options,
    );
    progress.done();
    let summary = summary.map_err(failure)?;
    checkpoint()?;
    let text = describe(&summary, &file);
    let path = staging.path().join("summary.txt");
    std::fs::write(&path, text.clone() + "\n")
        .map_err(|e| Failure::Io(format!("{}: {e}", path.display())))?;
    staging
        .commit(&format!("lda replay {}", a.data.display()))
        .map_err(staging_failure)?;
    println!("{text}");
    println!("wrote {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

/// The log and the mapping are not inside the output folder, which the replay replaces.
fn inputs_outside(a: &Args) -> Result<(), Failure> {
    let Ok(out) = a.out.canonicalize() else {
        return Ok(()); // not there yet: nothing in it
    };
    for (what, path) in [("log", &a.data), ("mapping", &a.map)] {
        if path.canonicalize().is_ok_and(|p| p.starts_with(&out)) {
            return Err(Failure::Input(format!(
                "{}: the {what} is inside the output folder {}, which lda replay replaces whole; \
                 choose another --out",
                path.display(),
                a.out.display()
            )));
        }
    }
    Ok(())
}

fn failure(e: ReplayError) -> Failure {
    match e {
        ReplayError::Io { .. } | ReplayError::Output(_) => Failure::Io(e.to_string()),
        ReplayError::Stopped => Failure::Interrupted,
        _ => Failure::Input(e.to_string()),
    }
}

/// The mapping's instances with their models (each designed once), channels and banks.
fn instances(a: &Args, mapping: &Mapping, columns: &[String]) -> Result<Vec<Instance>, Failure> {
    let mut designed: HashMap<PathBuf, Designed> = HashMap::new();
    let variants: Vec<Variant> = a.variants.iter().map(|&v| v.into()).collect();
    let mut out = Vec::new();
    for inst in &mapping.instances {
        let path = inst.model.clone().unwrap_or_else(|| a.model.clone());
        if !designed.contains_key(&path) {
            designed.insert(path.clone(), Designed::load(&path)?);
        }
        let Some(m) = designed.get(&path) else {
            continue;
        };
        let channels = InstanceChannels::new(&mapping.file, inst, &m.model, columns)
            .map_err(|e| e.to_string())?;
        out.push(Instance {
            name: inst.name.clone(),
            model: m.model.clone(),
            channels,
            banks: banks(a, &variants, &path, m)?,
        });
    }
    Ok(out)
}

fn banks(
    a: &Args,
    variants: &[Variant],
    path: &Path,
    m: &Designed,
) -> Result<Vec<VariantBank>, Failure> {
    let substeps = a.substeps as usize;
    match a.observers {
        Observers::Generated => Ok(crate::generated::banks_for(
            variants,
            (substeps, "the command line", "--substeps"),
            path,
            &m.design,
        )?),
        Observers::Runtime => variants
            .iter()
            .map(|&v| {
                let bank = RuntimeBank::new(&m.design, v, substeps).map_err(|e| e.to_string())?;
                Ok(VariantBank::new(v, bank))
            })
            .collect(),
    }
}

/// What the replay did, for people: the log's timing, then per instance and observer.
fn describe(s: &Summary, file: &str) -> String {
    let mut lines = vec![format!(
        "replay of {file}: {} samples, t {} … {} s, step {} … {} s ({} rate changes), {} gaps; \
         {:.2} s, {:.3e} samples/s",
        s.samples,
        s.t_first,
        s.t_last,
        s.dt_min,
        s.dt_max,
        s.rate_changes,
        s.gap_count,
        s.run_time_s,
        s.samples_per_s
    )];
    for g in s.gaps.iter().take(5) {
        lines.push(format!(
            "  gap of {:.6} s before row {} (t = {} s)",
            g.length_s, g.row, g.t
        ));
    }
    for i in &s.instances {
        let name = i.name.as_deref().unwrap_or("observers");
        lines.push(format!(
            "  {name}: {} start(s), {} samples held, observers {:.2} s",
            i.starts, i.held_samples, i.observer_time_s
        ));
        for (v, faults) in &i.metrics {
            for (f, m) in faults {
                lines.push(format!(
                    "    {v} {f}: rms_rel {:.3}%, max_rel {:.3}%, excluded {:.1}%",
                    100.0 * m.rms_rel,
                    100.0 * m.max_rel,
                    100.0 * m.excluded_fraction
                ));
            }
        }
    }
    lines.join("\n")
}

/// A progress bar of the log read, with the samples per second, on a terminal only.
struct Progress {
    bar: Option<ProgressBar>,
    label: String,
    started: Instant,
    show: bool,
}

impl Progress {
    fn new(file: &str) -> Progress {
        Progress {
            bar: None,
            label: format!("replay {file}"),
            started: Instant::now(),
            show: progress_shown(),
        }
    }

    fn tick(&mut self, samples: u64, fraction: Option<f64>) -> bool {
        let elapsed = self.started.elapsed().as_secs_f64();
        if self.show && self.bar.is_none() && elapsed > 0.5 {
            self.bar = Some(progress_bar(&self.label));
        }
        if let Some(b) = &self.bar {
            b.set_position((fraction.unwrap_or(0.0) * 1000.0) as u64);
            let rate = samples as f64 / elapsed.max(1e-9);
            b.set_message(format!("{}: {samples} samples, {rate:.3e}/s", self.label));
        }
        !stop_requested()
    }

    fn done(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
