//! The files of a campaign's output folder, and the merge of shards' folders.
//!
//! - `campaign.json`: the resolved campaign ([`Resolved`]): runs and seed as run, the draws,
//!   content hashes of the campaign file, its scenario and model, and the shard;
//! - `runs.jsonl`: one record per run, in index order;
//! - `summary.json`, `summary.txt`: [`super::summary`], from the records alone;
//! - `rms_rel_<variant>.svg`/`.png`: box plots of rms_rel per fault (feature `plot`).
//!
//! Shards of one campaign merge into the folder one job would have written: the same
//! `runs.jsonl`, `summary.json`, `summary.txt` and figures, byte for byte.

use super::summary::{self, Summary};
use super::{Campaign, CampaignError, Hashes, Shard};
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// `campaign.json`: what a campaign's output folder was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Resolved {
    /// Campaign name.
    pub name: String,
    /// What it studies.
    pub description: String,
    /// The campaign file as named when it ran.
    pub file: String,
    /// Its scenario file.
    pub scenario: String,
    /// Content hashes (FNV-1a 64) of the campaign file, the scenario and its model.
    pub hashes: Hashes,
    /// Number of runs of the whole campaign.
    pub runs: u64,
    /// Campaign seed.
    pub seed: u64,
    /// Every run without faults.
    pub fault_free: bool,
    /// Drawn quantities: key → distribution as written.
    pub draws: IndexMap<String, Value>,
    /// The share run into this folder (`None`: every run, or a merge).
    pub shard: Option<Shard>,
}

impl Resolved {
    /// The resolved form of `c`, run as `shard`.
    pub fn of(c: &Campaign, shard: Option<Shard>) -> Resolved {
        Resolved {
            name: c.name.clone(),
            description: c.description.clone(),
            file: c.file.clone(),
            scenario: c.scenario_file.display().to_string(),
            hashes: c.hashes.clone(),
            runs: c.runs,
            seed: c.seed,
            fault_free: c.fault_free,
            draws: c
                .quantities
                .iter()
                .map(|q| (q.key.clone(), q.distribution.to_json()))
                .collect(),
            shard,
        }
    }

    /// The first field in which `other` is another campaign (paths and shards aside).
    fn differs(&self, other: &Resolved) -> Option<String> {
        let pairs = [
            ("name", json(&self.name), json(&other.name)),
            ("hashes", json(&self.hashes), json(&other.hashes)),
            ("runs", json(&self.runs), json(&other.runs)),
            ("seed", json(&self.seed), json(&other.seed)),
            (
                "fault_free",
                json(&self.fault_free),
                json(&other.fault_free),
            ),
            ("draws", json(&self.draws), json(&other.draws)),
        ];
        pairs
            .into_iter()
            .find(|(_, a, b)| a != b)
            .map(|(f, a, b)| format!("{f} {a} against {b}"))
    }
}

fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> CampaignError + '_ {
    move |e| CampaignError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), CampaignError> {
    std::fs::write(path, text).map_err(io_err(path))
}

/// The folder, inside a campaign's output folder while it is written, where the summary
/// puts the values it does not hold (removed when the summary is written).
const SPILL: &str = ".summary-values";

/// The output files of a campaign, written as its records come: each record goes to
/// `runs.jsonl` and into the summary ([`summary::Accumulator`], which spills to disk), so
/// that no record is held after it is written.
pub struct Writer {
    dir: PathBuf,
    runs: std::io::BufWriter<std::fs::File>,
    summary: summary::Accumulator,
    lines: usize,
}

impl Writer {
    /// Start the files of the campaign `name` in `dir`.
    ///
    /// # Errors
    /// `runs.jsonl` cannot be created.
    pub fn new(dir: &Path, name: &str) -> Result<Writer, CampaignError> {
        Writer::with_chunk(dir, name, summary::CHUNK)
    }

    /// As [`Writer::new`], the summary's columns holding at most `chunk` values each.
    ///
    /// # Errors
    /// `runs.jsonl` cannot be created.
    pub fn with_chunk(dir: &Path, name: &str, chunk: usize) -> Result<Writer, CampaignError> {
        let path = dir.join("runs.jsonl");
        let file = std::fs::File::create(&path).map_err(io_err(&path))?;
        Ok(Writer {
            dir: dir.to_path_buf(),
            runs: std::io::BufWriter::new(file),
            summary: summary::Accumulator::new(name, Some(dir.join(SPILL)), chunk),
            lines: 0,
        })
    }

    /// Write the next record (in index order): a line of `runs.jsonl`, parsed from its text
    /// for the summary (so that a merge, which has only the text, sums the same numbers).
    ///
    /// # Errors
    /// The line is not a record; a file cannot be written.
    pub fn push(&mut self, line: &str) -> Result<(), CampaignError> {
        use std::io::Write as _;
        self.lines += 1;
        let record: Value = serde_json::from_str(line).map_err(|e| {
            CampaignError::Usage(format!(
                "runs.jsonl: line {}: not a run record: {e}",
                self.lines
            ))
        })?;
        let runs = self.dir.join("runs.jsonl");
        self.runs
            .write_all(line.as_bytes())
            .and_then(|()| self.runs.write_all(b"\n"))
            .map_err(io_err(&runs))?;
        let spill = self.dir.join(SPILL);
        self.summary.push(&record).map_err(io_err(&spill))
    }

    /// Runs written so far, and how many of them stopped.
    pub fn counts(&self) -> (usize, usize) {
        (self.lines, self.summary.stopped())
    }

    /// Bytes of values the summary holds now.
    pub fn held(&self) -> usize {
        self.summary.held()
    }

    /// Finish `runs.jsonl` and write `campaign.json`, `summary.json`, `summary.txt` and the
    /// figures; the summary.
    ///
    /// # Errors
    /// A file cannot be written or read back.
    pub fn finish(self, resolved: &Resolved) -> Result<Summary, CampaignError> {
        use std::io::Write as _;
        let Writer {
            dir,
            mut runs,
            summary,
            ..
        } = self;
        let runs_path = dir.join("runs.jsonl");
        runs.flush().map_err(io_err(&runs_path))?;
        drop(runs);
        let spill = dir.join(SPILL);
        let s = summary.finish();
        let _ = std::fs::remove_dir_all(&spill);
        let s = s.map_err(io_err(&spill))?;
        write_file(&dir.join("campaign.json"), &pretty(resolved))?;
        write_file(&dir.join("summary.json"), &pretty(&s))?;
        write_file(&dir.join("summary.txt"), &summary::text(&s))?;
        #[cfg(feature = "plot")]
        figures(&dir, &s)?;
        Ok(s)
    }
}

/// Write `campaign.json`, `runs.jsonl`, `summary.json`, `summary.txt` and the figures of
/// the records `lines` (in index order) into `dir`; the summary.
///
/// # Errors
/// A line is not a record; a file cannot be written.
pub fn write(dir: &Path, resolved: &Resolved, lines: &[String]) -> Result<Summary, CampaignError> {
    let mut w = Writer::new(dir, &resolved.name)?;
    for l in lines {
        w.push(l)?;
    }
    w.finish(resolved)
}

/// Pretty JSON with a final newline.
fn pretty<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_default() + "\n"
}

/// One box plot per variant: rms_rel of every fault, with the median prediction.
#[cfg(feature = "plot")]
fn figures(dir: &Path, s: &Summary) -> Result<(), CampaignError> {
    use crate::out::plot::{box_plot, BoxStats};
    for (variant, faults) in &s.variants {
        let boxes: Vec<BoxStats> = faults
            .iter()
            .filter_map(|(f, m)| {
                let q = m.get("rms_rel")?;
                let marker = (variant == summary::PREDICTED_VARIANT)
                    .then(|| s.prediction.get(f)?.get("predicted_rms_rel")?.p50)
                    .flatten();
                Some(BoxStats {
                    label: f.clone(),
                    p05: q.p05?,
                    p25: q.p25?,
                    p50: q.p50?,
                    p75: q.p75?,
                    p95: q.p95?,
                    marker,
                })
            })
            .collect();
        let title = format!(
            "{}: rms_rel per fault, {variant} observers, {} runs",
            s.campaign, s.runs
        );
        let stem = dir.join(format!("rms_rel_{variant}"));
        box_plot(&stem, &title, "rms error / fault size", &boxes).map_err(|e| {
            CampaignError::Io {
                path: stem.display().to_string(),
                message: e.to_string(),
            }
        })?;
    }
    Ok(())
}

/// The longest line a shard's `runs.jsonl` may have (a record is a few kB).
const MAX_LINE: u64 = 1 << 20;

/// One shard's folder, open: its campaign and the next record of its `runs.jsonl`.
struct ShardDir {
    dir: PathBuf,
    resolved: Resolved,
    file: PathBuf,
    reader: std::io::BufReader<std::fs::File>,
    line: usize,
    /// The next record: run index and line.
    head: Option<(u64, String)>,
}

fn read_shard(dir: &Path) -> Result<ShardDir, CampaignError> {
    let campaign = dir.join("campaign.json");
    let limits = lda_synth::input::InputLimits::default();
    let text = lda_synth::input::read_text(&campaign, limits).map_err(|e| {
        CampaignError::Usage(format!(
            "{e}; is {} a campaign's output folder?",
            dir.display()
        ))
    })?;
    let resolved: Resolved = serde_json::from_str(&text).map_err(|e| {
        CampaignError::Usage(format!(
            "{}: not a campaign.json of lda: {e}",
            campaign.display()
        ))
    })?;
    let file = dir.join("runs.jsonl");
    let f = std::fs::File::open(&file)
        .map_err(|e| CampaignError::Usage(format!("{}: {e}", file.display())))?;
    if !f.metadata().is_ok_and(|m| m.is_file()) {
        return Err(CampaignError::Usage(format!(
            "{}: not a regular file",
            file.display()
        )));
    }
    Ok(ShardDir {
        dir: dir.to_path_buf(),
        resolved,
        file,
        reader: std::io::BufReader::new(f),
        line: 0,
        head: None,
    })
}

impl ShardDir {
    /// Read the next record into `head` (`None` at the end), checked against `campaign`.
    fn advance(&mut self, campaign: &Resolved) -> Result<(), CampaignError> {
        use std::io::{BufRead as _, Read as _};
        let before = self.head.take().map(|(i, _)| i);
        loop {
            let mut line = String::new();
            let at = |n: usize| format!("{}: line {n}", self.file.display());
            let n = (&mut self.reader)
                .take(MAX_LINE + 1)
                .read_line(&mut line)
                .map_err(|e| CampaignError::Usage(format!("{}: {e}", at(self.line + 1))))?;
            if n == 0 {
                return Ok(());
            }
            self.line += 1;
            if n as u64 > MAX_LINE {
                return Err(CampaignError::Usage(format!(
                    "{}: longer than {MAX_LINE} bytes: not a run record",
                    at(self.line)
                )));
            }
            let line = line.trim_end_matches(['\n', '\r']);
            if line.trim().is_empty() {
                continue;
            }
            let i = check_record(line, campaign)
                .map_err(|m| CampaignError::Usage(format!("{}: {m}", at(self.line))))?;
            if let Some(b) = before.filter(|&b| i <= b) {
                return Err(CampaignError::Usage(format!(
                    "{}: run {i} after run {b}: the records of a shard are in index order",
                    at(self.line)
                )));
            }
            self.head = Some((i, line.to_string()));
            return Ok(());
        }
    }
}

/// Check one record of `campaign` (its index, its seed, what it drew, its numbers); its
/// run index, or what is wrong, naming the JSON path.
fn check_record(line: &str, campaign: &Resolved) -> Result<u64, String> {
    let v: Value = serde_json::from_str(line).map_err(|e| format!("not a run record: {e}"))?;
    let Some(object) = v.as_object() else {
        return Err("not a run record: not a JSON object".into());
    };
    let known = [
        "index",
        "seed",
        "drawn",
        "metrics",
        "predicted_rms_error",
        "failure",
    ];
    if let Some(k) = object.keys().find(|k| !known.contains(&k.as_str())) {
        return Err(format!("$.{k}: not a field of a run record"));
    }
    let Some(i) = v["index"].as_u64() else {
        return Err("$.index: a run record without an index".into());
    };
    let runs = campaign.runs;
    if i >= runs {
        return Err(format!(
            "$.index: run {i} is not one of the campaign's {runs} runs"
        ));
    }
    let seed = super::draw::run_seed(campaign.seed, i);
    if v["seed"].as_u64() != Some(seed) {
        return Err(format!(
            "$.seed: {} is not run {i}'s seed {seed} (campaign seed {})",
            v["seed"], campaign.seed
        ));
    }
    if !v["failure"].is_string() && !v["failure"].is_null() {
        return Err("$.failure: must be a string".into());
    }
    let mut drawn = Vec::new();
    numbers(&v["drawn"], "$.drawn", &mut drawn)?;
    for (path, x) in &drawn {
        let key = &path["$.drawn.".len()..];
        if !campaign.draws.contains_key(key) {
            return Err(format!("{path}: the campaign draws no `{key}`"));
        }
        if !x.is_some_and(f64::is_finite) {
            return Err(format!("{path}: a drawn value must be a finite number"));
        }
    }
    if let Some(k) = campaign
        .draws
        .keys()
        .find(|k| !drawn.iter().any(|(p, _)| p["$.drawn.".len()..] == **k))
    {
        return Err(format!("$.drawn.{k}: missing"));
    }
    for field in ["metrics", "predicted_rms_error"] {
        numbers(&v[field], &format!("$.{field}"), &mut Vec::new())?;
    }
    Ok(i)
}

/// Every leaf of the object `v` (absent: none) by JSON path: a number, or `null` (how a
/// non-finite value is written); anything else (a `"NaN"` string, a flag) is refused.
fn numbers(v: &Value, path: &str, out: &mut Vec<(String, Option<f64>)>) -> Result<(), String> {
    let object = match v {
        Value::Null => return Ok(()),
        Value::Object(o) => o,
        _ => return Err(format!("{path}: must be an object")),
    };
    for (k, x) in object {
        let p = format!("{path}.{k}");
        match x {
            Value::Number(n) => match n.as_f64().filter(|f| f.is_finite()) {
                Some(f) => out.push((p, Some(f))),
                None => return Err(format!("{p}: {n} is not a finite number")),
            },
            Value::Null => out.push((p, None)),
            Value::Object(_) => numbers(x, &p, out)?,
            other => {
                return Err(format!(
                    "{p}: {other} is not a number (non-finite values are written as null)"
                ))
            }
        }
    }
    Ok(())
}

/// The shards of one campaign, open to be merged.
pub struct Merge {
    shards: Vec<ShardDir>,
    resolved: Resolved,
}

impl Merge {
    /// Open the output folders of a campaign's shards.
    ///
    /// # Errors
    /// A folder is not a campaign's output; the folders are of different campaigns (by
    /// name, content hashes, runs, seed, draws).
    pub fn open(dirs: &[PathBuf]) -> Result<Merge, CampaignError> {
        let shards = dirs
            .iter()
            .map(|d| read_shard(d))
            .collect::<Result<Vec<_>, _>>()?;
        let Some(first) = shards.first() else {
            return Err(CampaignError::Usage("merge: no folder given".into()));
        };
        for s in &shards[1..] {
            if let Some(d) = first.resolved.differs(&s.resolved) {
                return Err(CampaignError::Usage(format!(
                    "{} and {} are of different campaigns ({d}); merge the shards of one campaign",
                    first.dir.display(),
                    s.dir.display()
                )));
            }
        }
        let resolved = Resolved {
            shard: None,
            ..first.resolved.clone()
        };
        Ok(Merge { shards, resolved })
    }

    /// The campaign merged (no shard).
    pub fn resolved(&self) -> &Resolved {
        &self.resolved
    }

    /// Hand every record to `sink` in index order, reading each shard a record at a time.
    ///
    /// # Errors
    /// A record is wrong (file, line, JSON path); a run is in two folders, or in none;
    /// the sink's error.
    pub fn each(
        mut self,
        sink: &mut dyn FnMut(&str) -> Result<(), CampaignError>,
    ) -> Result<(), CampaignError> {
        for s in &mut self.shards {
            s.advance(&self.resolved)?;
        }
        let runs = self.resolved.runs;
        let mut gaps = Gaps::default();
        let mut expected = 0;
        loop {
            let next = self
                .shards
                .iter()
                .enumerate()
                .filter_map(|(k, s)| s.head.as_ref().map(|(i, _)| (*i, k)))
                .min();
            let Some((i, k)) = next else {
                break;
            };
            if let Some(other) = self
                .shards
                .iter()
                .skip(k + 1)
                .find(|s| s.head.as_ref().is_some_and(|(j, _)| *j == i))
            {
                return Err(CampaignError::Usage(format!(
                    "run {i} is in both {} and {}: merge each shard once",
                    self.shards[k].dir.display(),
                    other.dir.display()
                )));
            }
            gaps.add(expected, i);
            expected = i + 1;
            if let Some((_, line)) = &self.shards[k].head {
                sink(line)?;
            }
            self.shards[k].advance(&self.resolved)?;
        }
        gaps.add(expected, runs);
        gaps.check(runs)
    }
}

/// The runs in none of the folders: how many, and the first few.
#[derive(Default)]
struct Gaps {
    count: u64,
    first: Vec<u64>,
}

impl Gaps {
    fn add(&mut self, from: u64, to: u64) {
        self.count += to.saturating_sub(from);
        let room = 9usize.saturating_sub(self.first.len()) as u64;
        self.first.extend(from..to.min(from.saturating_add(room)));
    }

    fn check(&self, runs: u64) -> Result<(), CampaignError> {
        if self.count == 0 {
            return Ok(());
        }
        let shown: Vec<String> = self.first.iter().take(8).map(u64::to_string).collect();
        Err(CampaignError::Usage(format!(
            "{} of the campaign's {runs} runs are in none of the folders (runs {}{}); merge every shard",
            self.count,
            shown.join(", "),
            if self.count > 8 { ", …" } else { "" }
        )))
    }
}

/// Read the output folders of a campaign's shards; the resolved campaign (no shard) and
/// every record, in index order (every record held: [`merge_into`] streams).
///
/// # Errors
/// As [`Merge::each`].
pub fn merge(dirs: &[PathBuf]) -> Result<(Resolved, Vec<String>), CampaignError> {
    let m = Merge::open(dirs)?;
    let resolved = m.resolved().clone();
    let mut lines = Vec::new();
    m.each(&mut |l| {
        lines.push(l.to_string());
        Ok(())
    })?;
    Ok((resolved, lines))
}

/// Merge the output folders of a campaign's shards into `dir`, a record at a time; the
/// summary.
///
/// # Errors
/// As [`Merge::each`]; a file cannot be written.
pub fn merge_into(dirs: &[PathBuf], dir: &Path) -> Result<Summary, CampaignError> {
    let m = Merge::open(dirs)?;
    let resolved = m.resolved().clone();
    let mut w = Writer::new(dir, &resolved.name)?;
    m.each(&mut |l| w.push(l))?;
    w.finish(&resolved)
}
