//! `lda campaign`: Monte Carlo campaigns of a scenario ([`lda_runtime::campaign`]), run in
//! parallel with a progress bar into an output folder replaced whole, and the merge of the
//! folders of a campaign's shards.

use crate::failure::{checkpoint, stop_requested, Failure};
use indicatif::{ProgressBar, ProgressStyle};
use lda_runtime::campaign::files::{self, Resolved};
use lda_runtime::campaign::summary::Summary;
use lda_runtime::campaign::{self as runner, Campaign, CampaignError, Hooks, Predictor, Shard};
use lda_runtime::out::staging::{Staging, StagingError};
use lda_runtime::run::simulate::ErrorClass;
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
(box plots) and timing.json.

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
    match lda_runtime::predict::prediction::Trajectory::of_campaign(campaign) {
        Ok(t) => Some(Box::new(t)),
        Err(e) => {
            eprintln!("lda: no prediction beside the runs: {e}");
            None
        }
    }
}

fn failure(e: CampaignError) -> Failure {
    match e.class() {
        ErrorClass::Io => Failure::Io(e.to_string()),
        ErrorClass::Numerical => Failure::Numerical(e.to_string()),
        ErrorClass::Stopped => Failure::Interrupted,
        ErrorClass::Input => Failure::Input(e.to_string()),
    }
}

fn staging_failure(e: StagingError) -> Failure {
    match e {
        StagingError::Io { .. } => Failure::Io(e.to_string()),
        _ => Failure::Input(e.to_string()),
    }
}

fn campaign(file: &Path, args: &CampaignArgs) -> Result<ExitCode, Failure> {
    let started = Instant::now();
    let mut c = Campaign::from_file(file).map_err(failure)?;
    if let Some(n) = args.runs {
        c.set_runs(n).map_err(failure)?;
    }
    if let Some(s) = args.seed {
        c.seed = s;
    }
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let indices = match shard {
        Some(s) => s.indices(c.runs),
        None => (0..c.runs).collect(),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("campaign-out").join(&c.name));
    let staging = Staging::begin(&out, args.force).map_err(staging_failure)?;
    let predictor = predictor(&c);
    let bar = progress_shown().then(|| progress_bar(&c.name, indices.len() as u64));
    let done = |_: u64| {
        if let Some(b) = &bar {
            b.inc(1);
        }
    };
    let hooks = Hooks {
        done: &done,
        stop: &stop_requested,
    };
    let lines = c.run(&indices, predictor.as_deref(), &hooks);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let lines = lines.map_err(failure)?;
    let wall = started.elapsed().as_secs_f64();
    checkpoint()?;
    let summary =
        files::write(staging.path(), &Resolved::of(&c, shard), &lines).map_err(failure)?;
    timing(staging.path(), wall, lines.len())?;
    staging
        .commit(&format!("lda campaign {}", file.display()))
        .map_err(staging_failure)?;
    print!("{}", console(&summary));
    println!(
        "{} runs in {wall:.1} s ({:.2} s per run, {} threads)",
        lines.len(),
        wall / lines.len().max(1) as f64,
        runner::threads()
    );
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<ExitCode, Failure> {
    let started = Instant::now();
    let (resolved, lines) = files::merge(dirs).map_err(failure)?;
    let staging = Staging::begin(out, force).map_err(staging_failure)?;
    let summary = files::write(staging.path(), &resolved, &lines).map_err(failure)?;
    timing(staging.path(), started.elapsed().as_secs_f64(), lines.len())?;
    checkpoint()?;
    staging
        .commit(&format!("lda campaign merge ({} folders)", dirs.len()))
        .map_err(staging_failure)?;
    print!("{}", console(&summary));
    println!("merged {} runs of {} folders", lines.len(), dirs.len());
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// `timing.json`: the wall-clock time, kept out of summary.json.
fn timing(dir: &Path, wall: f64, runs: usize) -> Result<(), Failure> {
    let path = dir.join("timing.json");
    let v = serde_json::json!({
        "wall_s": wall,
        "runs": runs,
        "s_per_run": wall / runs.max(1) as f64,
        "threads": runner::threads(),
    });
    let text = serde_json::to_string_pretty(&v).unwrap_or_default() + "\n";
    std::fs::write(&path, text).map_err(|e| Failure::Io(format!("{}: {e}", path.display())))
}

/// What the console shows: rms_rel of every variant and fault (summary.txt has the rest).
fn console(s: &Summary) -> String {
    let mut out = format!(
        "campaign {}: {} runs, {} stopped\n",
        s.campaign,
        s.runs,
        s.failed.len()
    );
    let pct = |v: Option<f64>| v.map_or("—".into(), |x| format!("{:.3}%", 100.0 * x));
    for (v, faults) in &s.variants {
        for (f, m) in faults {
            if let Some(q) = m.get("rms_rel") {
                out += &format!(
                    "  {v:6} {f}: rms_rel p05 {}, p50 {}, p95 {} ({} not finite)\n",
                    pct(q.p05),
                    pct(q.p50),
                    pct(q.p95),
                    q.non_finite
                );
            }
        }
    }
    out
}

/// Whether progress bars are drawn: on a terminal, not in CI (`CI` set) or with
/// `TERM=dumb` (as `src/run.rs` decides).
fn progress_shown() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
        && std::env::var_os("CI").is_none()
        && std::env::var_os("TERM").is_none_or(|t| t != "dumb")
}

/// A bar of the runs done, with the time left.
fn progress_bar(name: &str, runs: u64) -> ProgressBar {
    let b = ProgressBar::new(runs);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} runs ({elapsed}, {eta} left)")
    {
        b.set_style(style);
    }
    b.set_message(format!("campaign {name}"));
    b
}
