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
use std::collections::HashMap;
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

/// The records of `lines` parsed, as the summary reads them (from the text, so that a
/// merge, which has only the text, sums the same numbers).
fn parse_lines(lines: &[String], file: &str) -> Result<Vec<Value>, CampaignError> {
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| {
                CampaignError::Usage(format!("{file}: line {}: not a run record: {e}", i + 1))
            })
        })
        .collect()
}

/// Write `campaign.json`, `runs.jsonl`, `summary.json`, `summary.txt` and the figures of
/// the records `lines` (in index order) into `dir`; the summary.
///
/// # Errors
/// A file cannot be written.
pub fn write(dir: &Path, resolved: &Resolved, lines: &[String]) -> Result<Summary, CampaignError> {
    let records = parse_lines(lines, "runs.jsonl")?;
    let s = summary::summarise(&resolved.name, &records);
    write_file(&dir.join("campaign.json"), &pretty(resolved))?;
    let mut runs = lines.join("\n");
    if !runs.is_empty() {
        runs.push('\n');
    }
    write_file(&dir.join("runs.jsonl"), &runs)?;
    write_file(&dir.join("summary.json"), &pretty(&s))?;
    write_file(&dir.join("summary.txt"), &summary::text(&s))?;
    #[cfg(feature = "plot")]
    figures(dir, &s)?;
    Ok(s)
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

/// One shard's folder, read.
struct ShardDir {
    dir: PathBuf,
    resolved: Resolved,
    lines: Vec<String>,
}

fn read_shard(dir: &Path) -> Result<ShardDir, CampaignError> {
    let campaign = dir.join("campaign.json");
    let text = std::fs::read_to_string(&campaign).map_err(|e| {
        CampaignError::Usage(format!(
            "{}: {e}; is {} a campaign's output folder?",
            campaign.display(),
            dir.display()
        ))
    })?;
    let resolved: Resolved = serde_json::from_str(&text).map_err(|e| {
        CampaignError::Usage(format!(
            "{}: not a campaign.json of lda: {e}",
            campaign.display()
        ))
    })?;
    let runs = dir.join("runs.jsonl");
    let text = std::fs::read_to_string(&runs)
        .map_err(|e| CampaignError::Usage(format!("{}: {e}", runs.display())))?;
    Ok(ShardDir {
        dir: dir.to_path_buf(),
        resolved,
        lines: text.lines().map(str::to_string).collect(),
    })
}

/// The run index of record `line` (line `n` of `file`), checked against `runs`.
fn index_of(line: &str, file: &Path, n: usize, runs: u64) -> Result<u64, CampaignError> {
    let at = || format!("{}: line {n}", file.display());
    let v: Value = serde_json::from_str(line)
        .map_err(|e| CampaignError::Usage(format!("{}: not a run record: {e}", at())))?;
    let i = v["index"]
        .as_u64()
        .ok_or_else(|| CampaignError::Usage(format!("{}: a run record without an index", at())))?;
    if i >= runs {
        return Err(CampaignError::Usage(format!(
            "{}: run {i} is not one of the campaign's {runs} runs",
            at()
        )));
    }
    Ok(i)
}

/// Read the output folders of a campaign's shards; the resolved campaign (no shard) and
/// every record, in index order.
///
/// # Errors
/// A folder is not a campaign's output; the folders are of different campaigns; a run is
/// in two folders, or in none.
pub fn merge(dirs: &[PathBuf]) -> Result<(Resolved, Vec<String>), CampaignError> {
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
    let runs = first.resolved.runs;
    let mut by_index: HashMap<u64, (usize, String)> = HashMap::new();
    for (k, s) in shards.iter().enumerate() {
        let file = s.dir.join("runs.jsonl");
        for (n, line) in s
            .lines
            .iter()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let i = index_of(line, &file, n + 1, runs)?;
            if let Some((other, _)) = by_index.insert(i, (k, line.clone())) {
                return Err(CampaignError::Usage(format!(
                    "run {i} is in both {} and {}: merge each shard once",
                    shards[other].dir.display(),
                    s.dir.display()
                )));
            }
        }
    }
    missing(&by_index, runs)?;
    let mut lines = Vec::with_capacity(by_index.len());
    for i in 0..runs {
        if let Some((_, line)) = by_index.remove(&i) {
            lines.push(line);
        }
    }
    let resolved = Resolved {
        shard: None,
        ..first.resolved.clone()
    };
    Ok((resolved, lines))
}

/// Every run of `0..runs` is in `by_index`; else the count and the first few missing.
fn missing<T>(by_index: &HashMap<u64, T>, runs: u64) -> Result<(), CampaignError> {
    let absent: Vec<u64> = (0..runs).filter(|i| !by_index.contains_key(i)).collect();
    if absent.is_empty() {
        return Ok(());
    }
    let first: Vec<String> = absent.iter().take(8).map(u64::to_string).collect();
    Err(CampaignError::Usage(format!(
        "{} of the campaign's {runs} runs are in none of the folders (runs {}{}); merge every shard",
        absent.len(),
        first.join(", "),
        if absent.len() > 8 { ", …" } else { "" }
    )))
}
