//! `lda campaign`: Monte Carlo campaigns of a scenario ([`lda_runtime::campaign`]), run in
//! parallel with a progress bar into an output folder replaced whole, and the merge of the
//! folders of a campaign's shards.

use crate::console::campaign::rms_rel;
use crate::console::Console;
use crate::failure::{checkpoint, stop_requested, Failure};
use crate::runs::write_file;
use lda_runtime::campaign::files::{self, Resolved};
use lda_runtime::campaign::summary::Summary;
use lda_runtime::campaign::{threads, Campaign, Hooks, Predictor, Shard, MAX_STEPS};
use lda_runtime::out::staging::Staging;
use lda_runtime::predict::prediction::Trajectory;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// The long help of `lda campaign`.
pub const ABOUT: &str = "\
Runs one scenario many times, drawing sensor imperfections, plant parameters and fault sizes \
run by run, the runs in parallel (all cores; RAYON_NUM_THREADS=N for fewer), and summarises \
every metric over the runs.

The campaign file (JSON; format in models/campaigns/README.md):
  {\"name\": \"…\", \"scenario\": \"../scenarios/….json\", \"runs\": 100, \"seed\": 1,
   \"sensors\": {\"I\": {\"noise\": {\"uniform\": [0.005, 0.02]}}, \"a_g\": {\"quantum\": 4.79e-5}},
   \"parameters\": {\"R\": {\"relative_normal\": 0.01}},
   \"faults\": {\"d3\": {\"size\": {\"uniform\": [0.1, 0.3]}}},
   \"fault_free\": false}
A distribution is a number, {\"uniform\": [lo, hi]}, {\"normal\": [mean, sd]}, \
{\"log_uniform\": [lo, hi]}, {\"relative_normal\": sd} (the scenario's value times \
1 + sd·N(0,1)) or {\"choice\": [a, b, …]}. Sensors may draw noise, bias, drift, quantum and \
delay; parameters are the simulated plant's; a fault's size replaces its constant size in \
the scenario. Run i draws from the campaign seed and i only, so --shard i/n (the runs k with \
k mod n = i − 1) runs the same runs as one job would, and `lda campaign merge` gives the same \
summary.

Writes into DIR (default campaign-out/<name>, replaced whole when everything is written): \
campaign.json (the campaign as run, with content hashes), runs.jsonl (per run: index, seed, \
drawn values, metrics per variant and fault), summary.json and summary.txt (count, mean, \
min, p05, p25, p50, p75, p95, max of every metric; no times), rms_rel_<variant>.svg/.png \
(box plots) and timing.json. Records stream to runs.jsonl and the summary as runs end, so \
memory does not grow with the runs; the quantiles are exact (read back from the values put \
on disk).

Before it starts, a campaign says its runs and the RK4 steps they take; it refuses more \
than --max-steps in all (each run also within the run limits of `lda simulate`).

Exit status: 0 when the summary is written, also where some runs stopped (a value stopped \
being finite: they are listed in summary.txt and counted on the console); 4 when every run \
stopped (the output is written all the same); 2 for bad input (including an --out that \
holds an input of the command); 3 when an output cannot be written; 130 when interrupted.

The format of campaign files in full: models/campaigns/README.md.";

/// `lda campaign FILE …` or `lda campaign merge DIR… --out DIR`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct CampaignArgs {
    #[command(subcommand)]
    merge: Option<MergeCommand>,
    /// Campaign file (JSON), e.g. models/campaigns/servo-encoder-4khz.json; `-` reads
    /// standard input (its scenario is then relative to the current directory).
    #[arg(required = true)]
    file: Option<PathBuf>,
    /// Number of runs, instead of the file's `runs`.
    #[arg(long, value_name = "N")]
    runs: Option<u64>,
    /// Campaign seed, instead of the file's `seed`.
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Run only share i of n (from 1): the runs k with k mod n = i − 1.
    #[arg(long, value_name = "i/n")]
    shard: Option<String>,
    /// Output folder [default: campaign-out/NAME, NAME the campaign's name].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace the output folder even if it holds files lda did not write.
    #[arg(long)]
    force: bool,
    /// Refuse a campaign of more RK4 steps than this, every run together.
    #[arg(long, value_name = "N", default_value_t = MAX_STEPS)]
    max_steps: f64,
}

#[derive(clap::Subcommand, Debug)]
enum MergeCommand {
    /// Merge the output folders of a campaign's shards into the folder one job would write.
    ///
    /// Refuses folders of different campaigns (by campaign.json: name, content hashes, runs,
    /// seed, draws) and runs that are in two folders or in none.
    Merge {
        /// The shards' output folders.
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Replace the output folder even if it holds files lda did not write.
        #[arg(long)]
        force: bool,
    },
}

/// Run `lda campaign`.
pub fn run(args: &CampaignArgs) -> Result<ExitCode, Failure> {
    match (&args.merge, &args.file) {
        (Some(MergeCommand::Merge { dirs, out, force }), _) => merge(dirs, out, *force),
        (None, Some(file)) => campaign(file, args),
        (None, None) => Err(Failure::Input("lda campaign: give a campaign file".into())),
    }
}

/// The analysis's prediction of each run's errors, where there is one.
///
/// The linear analysis along the base scenario's ideal run (without faults for a
/// `fault_free` campaign), combined with each run's drawn sensors; `None` (with a note)
/// where the analysis fails, so that the campaign still runs.
fn predictor(campaign: &Campaign) -> Option<Box<dyn Predictor>> {
    match Trajectory::of_campaign(campaign) {
        Ok(t) => Some(Box::new(t)),
        Err(e) => {
            eprintln!("lda: no prediction beside the runs: {e}");
            None
        }
    }
}

fn campaign(file: &Path, args: &CampaignArgs) -> Result<ExitCode, Failure> {
    let started = Instant::now();
    let mut c = Campaign::from_file(file)?;
    if let Some(n) = args.runs {
        c.set_runs(n)?;
    }
    if let Some(s) = args.seed {
        c.seed = s;
    }
    let shard = args
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(Failure::Input)?;
    let indices = match shard {
        Some(s) => s.indices(c.runs),
        None => (0..c.runs).collect(),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("campaign-out").join(&c.name));
    let work = c.work(indices.len() as u64, args.max_steps)?;
    let staging = Staging::begin(&out, args.force, &c.inputs(file))?;
    eprintln!(
        "lda: campaign {}: {} runs, {:.3e} RK4 steps each, {:.3e} in all (--max-steps {:.3e})",
        c.name, work.runs, work.per_run.steps, work.steps, args.max_steps
    );
    let predictor = predictor(&c);
    let bar = Console::single().count_bar(&format!("campaign {}", c.name), indices.len() as u64);
    let done = |_: u64| {
        if let Some(b) = &bar {
            b.inc(1);
        }
    };
    let hooks = Hooks {
        done: &done,
        stop: &stop_requested,
    };
    let mut writer = files::Writer::new(staging.path(), &c.name)?;
    let ran = c.run_each(&indices, predictor.as_deref(), &hooks, &mut |l| {
        writer.push(&l)
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    ran?;
    let wall = started.elapsed().as_secs_f64();
    checkpoint()?;
    let runs = indices.len();
    let summary = writer.finish(&Resolved::of(&c, shard))?;
    timing(staging.path(), wall, runs)?;
    staging.commit(&format!("lda campaign {}", file.display()))?;
    print!("{}", rms_rel(&summary));
    println!(
        "{runs} runs in {wall:.1} s ({:.2} s per run, {} threads)",
        wall / runs.max(1) as f64,
        threads()
    );
    println!("wrote {}", out.display());
    stopped(&summary, &out)
}

/// Status 4 when every run stopped; a line saying how many did where some did.
fn stopped(summary: &Summary, out: &Path) -> Result<ExitCode, Failure> {
    let (n, runs) = (summary.failed.len(), summary.runs);
    match summary.failed.first() {
        None => Ok(ExitCode::SUCCESS),
        Some(f) if n == runs => Err(Failure::Numerical(format!(
            "every run of the campaign stopped ({n} of {runs}; the first, run {}: {}); \
             the records are in {}",
            f.index,
            f.failure,
            out.display()
        ))),
        Some(_) => {
            println!(
                "{n} of {runs} runs stopped (a value stopped being finite): listed in {}",
                out.join("summary.txt").display()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<ExitCode, Failure> {
    let started = Instant::now();
    let inputs: Vec<(&str, &Path)> = dirs.iter().map(|d| ("shard", d.as_path())).collect();
    let staging = Staging::begin(out, force, &inputs)?;
    let summary = files::merge_into(dirs, staging.path())?;
    timing(
        staging.path(),
        started.elapsed().as_secs_f64(),
        summary.runs,
    )?;
    checkpoint()?;
    staging.commit(&format!("lda campaign merge ({} folders)", dirs.len()))?;
    print!("{}", rms_rel(&summary));
    println!("merged {} runs of {} folders", summary.runs, dirs.len());
    println!("wrote {}", out.display());
    stopped(&summary, out)
}

/// `timing.json`: the wall-clock time, kept out of summary.json.
fn timing(dir: &Path, wall: f64, runs: usize) -> Result<(), Failure> {
    let path = dir.join("timing.json");
    let v = serde_json::json!({
        "wall_s": wall,
        "runs": runs,
        "s_per_run": wall / runs.max(1) as f64,
        "threads": threads(),
    });
    let text = serde_json::to_string_pretty(&v).unwrap_or_default() + "\n";
    write_file(&path, &text)
}
