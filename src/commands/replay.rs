//! `lda replay`: the observers on a recorded log (CSV, Parquet, MCAP) through a mapping
//! file, into a folder replaced whole as by `lda simulate`.

use crate::console::replay::summary;
use crate::console::Console;
use crate::failure::{checkpoint, Failure};
use crate::runs::{generated, write_file, Designed, Observers};
use lda_runtime::observe::bank::VariantBank;
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::out::staging::Staging;
use lda_runtime::replay::channels::{self, InstanceChannels, Time};
use lda_runtime::replay::mapping::Mapping;
use lda_runtime::replay::run::{self as replaying, Instance, Options, ReplayError, GROUP};
use lda_runtime::replay::sink::SinkFormat;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The arguments of `lda replay`.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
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
    /// The most model instances a mapping may run (each group of 64 is one pass over the
    /// log).
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub max_instances: usize,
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
pub fn run(a: &ReplayArgs) -> Result<ExitCode, Failure> {
    let variants = variants(&a.variants)?;
    let mapping = Mapping::from_file(&a.map).map_err(Failure::input)?;
    instance_count(&mapping, a.max_instances)?;
    let columns = channels::columns(&mapping);
    // Opened here once to check it, then again for each pass over it.
    let source = lda_runtime::replay::open(&a.data, &columns).map_err(Failure::input)?;
    drop(source);
    let mut plan = Plan::new(a, &variants, &mapping, &columns)?;
    let time = Time::new(&mapping, &columns);
    let count = mapping.instances.len();
    if count > GROUP {
        eprintln!(
            "replaying {count} instances in {} passes over the log, {GROUP} at a time",
            count.div_ceil(GROUP)
        );
    }
    let (log, map, model) = (a.data.as_path(), a.map.as_path(), a.model.as_path());
    let mut inputs = vec![("log", log), ("mapping", map), ("model", model)];
    let models = mapping.instances.iter().filter_map(|i| i.model.as_deref());
    inputs.extend(models.map(|m| ("instance's model", m)));
    let staging = Staging::begin(&a.out, a.force, &inputs)?;
    let file = a.data.display().to_string();
    let mut progress = Console::single().read_progress(&file);
    let options = Options {
        timing: mapping.timing,
        format: match a.format {
            FormatArg::Csv => SinkFormat::Csv,
            FormatArg::Parquet => SinkFormat::Parquet,
        },
        detection: mapping.detection.clone(),
        figures: !a.no_figures,
        parallel: !a.serial,
        group: GROUP,
        named: a.out.clone(),
        progress: &mut |n, f| progress.tick(n, f),
    };
    let mut open = || lda_runtime::replay::open(&a.data, &columns);
    let replayed = replaying::replay(
        &file,
        &mut open,
        &time,
        count,
        &mut |i| plan.build(i),
        staging.path(),
        options,
    );
    progress.done();
    let replayed = replayed?;
    checkpoint()?;
    let text = summary(&replayed, &file);
    write_file(&staging.path().join("summary.txt"), &(text.clone() + "\n"))?;
    staging.commit(&format!("lda replay {}", a.data.display()))?;
    println!("{text}");
    println!("wrote {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

/// The variants of the command line, each once (each names its own estimate columns).
fn variants(given: &[VariantArg]) -> Result<Vec<Variant>, Failure> {
    let mut out: Vec<Variant> = Vec::with_capacity(given.len());
    for &v in given {
        let v = Variant::from(v);
        if out.contains(&v) {
            return Err(Failure::Input(format!(
                "--variants: `{}` is listed twice (each variant names its own estimate columns)",
                v.name()
            )));
        }
        out.push(v);
    }
    Ok(out)
}

/// The mapping's instances within `--max-instances`, refused before anything is done.
fn instance_count(mapping: &Mapping, max: usize) -> Result<(), Failure> {
    let n = mapping.instances.len();
    if n > max {
        return Err(Failure::Input(format!(
            "{}: $.instances: {n} instances, more than --max-instances {max} (each group of \
             {GROUP} is one pass over the log); raise --max-instances to run them",
            mapping.file
        )));
    }
    Ok(())
}

/// The mapping's instances: their models designed once each and their channels compiled
/// (so that every input error is found before the run); their banks are made when their
/// pass builds them.
struct Plan<'a> {
    args: &'a ReplayArgs,
    variants: &'a [Variant],
    designed: HashMap<PathBuf, Designed>,
    /// Per instance: its model file, name and channels (taken when it is built).
    pending: Vec<(PathBuf, Option<String>, Option<InstanceChannels>)>,
}

impl<'a> Plan<'a> {
    fn new(
        a: &'a ReplayArgs,
        variants: &'a [Variant],
        mapping: &Mapping,
        columns: &[String],
    ) -> Result<Plan<'a>, Failure> {
        let mut designed: HashMap<PathBuf, Designed> = HashMap::new();
        let mut pending = Vec::with_capacity(mapping.instances.len());
        for inst in &mapping.instances {
            let path = inst.model.clone().unwrap_or_else(|| a.model.clone());
            if !designed.contains_key(&path) {
                let m = Designed::load(&path)?;
                banks(a, variants, &path, &m)?; // the banks fit: checked once per model
                designed.insert(path.clone(), m);
            }
            let Some(m) = designed.get(&path) else {
                continue;
            };
            let channels = InstanceChannels::new(&mapping.file, inst, &m.model, columns)
                .map_err(Failure::input)?;
            pending.push((path, inst.name.clone(), Some(channels)));
        }
        let faults: Vec<&str> = designed
            .values()
            .flat_map(|m| m.model.faults.iter().map(|f| f.name.as_str()))
            .collect();
        mapping
            .check_thresholds(faults.iter().copied())
            .map_err(Failure::input)?;
        Ok(Plan {
            args: a,
            variants,
            designed,
            pending,
        })
    }

    /// Instance `i`, once.
    fn build(&mut self, i: usize) -> Result<Instance, ReplayError> {
        let refuse = |m: String| ReplayError::Instance {
            index: i,
            message: m,
        };
        let (path, name, channels) = self
            .pending
            .get_mut(i)
            .ok_or_else(|| refuse("no such instance".into()))?;
        let channels = channels
            .take()
            .ok_or_else(|| refuse("built twice".into()))?;
        let m = self
            .designed
            .get(path.as_path())
            .ok_or_else(|| refuse("its model was not designed".into()))?;
        let banks = banks(self.args, self.variants, path.as_path(), m)
            .map_err(|e| refuse(e.to_string()))?;
        Ok(Instance {
            name: name.clone(),
            model: m.model.clone(),
            channels,
            banks,
        })
    }
}

/// The banks of one instance's `variants`, the runtime's or the ones compiled in.
fn banks(
    a: &ReplayArgs,
    variants: &[Variant],
    path: &Path,
    m: &Designed,
) -> Result<Vec<VariantBank>, Failure> {
    let substeps = a.substeps as usize;
    match a.observers {
        Observers::Generated => generated::banks_for(
            variants,
            (substeps, "the command line", "--substeps"),
            path,
            &m.design,
        ),
        Observers::Runtime => variants
            .iter()
            .map(|&v| {
                let bank = RuntimeBank::new(&m.design, v, substeps).map_err(Failure::input)?;
                Ok(VariantBank::new(v, bank))
            })
            .collect(),
    }
}
