//! The summary of a campaign's runs: quantiles of every drawn value, of every numeric metric
//! of every variant and fault, and of the predictions beside the measurements.
//!
//! The summary is computed from the run records as JSON values (the lines of `runs.jsonl`),
//! walking every numeric field, so that a metric added to `FaultMetrics` later is summarised
//! without a change here. Quantiles are of type 7 (Hyndman and Fan 1996; numpy's default):
//! with the n finite values sorted, x_(1) ≤ … ≤ x_(n), the p-quantile is
//! $x_{(j)} + (h - \lfloor h \rfloor)(x_{(j+1)} - x_{(j)})$ with $h = (n - 1)p$ and
//! $j = \lfloor h \rfloor + 1$. Values that are not finite (`null` in JSON: an infinite error,
//! a settle time that never came) are counted in `non_finite` and left out of every other
//! statistic.

use crate::out::format;
use indexmap::IndexMap;
use serde::Serialize;
use serde_json::Value;
use std::fmt::Write as _;

/// Statistics of one quantity over the runs of a campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    /// Number of finite values.
    pub count: usize,
    /// Number of values that are not finite (or null).
    pub non_finite: usize,
    /// Mean of the finite values (`None`: there is none).
    pub mean: Option<f64>,
    /// Smallest finite value.
    pub min: Option<f64>,
    /// 5 % quantile.
    pub p05: Option<f64>,
    /// 25 % quantile.
    pub p25: Option<f64>,
    /// Median.
    pub p50: Option<f64>,
    /// 75 % quantile.
    pub p75: Option<f64>,
    /// 95 % quantile.
    pub p95: Option<f64>,
    /// Largest finite value.
    pub max: Option<f64>,
}

/// The type-7 `p`-quantile of `sorted` (ascending, finite), 0 ≤ p ≤ 1; NaN if it is empty.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let j = h.floor() as usize;
    match sorted.get(j + 1) {
        Some(next) => sorted[j] + (h - j as f64) * (next - sorted[j]),
        None => sorted[j],
    }
}

impl Stats {
    /// The statistics of `values` (non-finite ones counted apart), in their order.
    pub fn of(values: &[f64]) -> Stats {
        let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let non_finite = values.len() - finite.len();
        let mean = (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64);
        finite.sort_by(f64::total_cmp);
        let q = |p: f64| (!finite.is_empty()).then(|| quantile(&finite, p));
        Stats {
            count: finite.len(),
            non_finite,
            mean,
            min: finite.first().copied(),
            p05: q(0.05),
            p25: q(0.25),
            p50: q(0.5),
            p75: q(0.75),
            p95: q(0.95),
            max: finite.last().copied(),
        }
    }
}

/// A run that stopped (a value stopped being finite).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failed {
    /// Run index.
    pub index: u64,
    /// Why.
    pub failure: String,
}

/// `summary.json`: no times or paths, so that the same runs give the same bytes however
/// they were sharded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Campaign name.
    pub campaign: String,
    /// Runs summarised.
    pub runs: usize,
    /// The runs that stopped, by index.
    pub failed: Vec<Failed>,
    /// Every drawn value, by key (`sensors.I.noise`).
    pub drawn: IndexMap<String, Stats>,
    /// variant → fault → metric (nested fields joined by `.`) → statistics.
    pub variants: IndexMap<String, IndexMap<String, IndexMap<String, Stats>>>,
    /// fault → `predicted_rms_error`, `predicted_rms_rel` (over the exact variant's size) and
    /// `measured_over_predicted` (the exact variant's rms_error over the prediction); empty
    /// without a predictor.
    pub prediction: IndexMap<String, IndexMap<String, Stats>>,
}

/// The variant the predictions are compared with.
pub const PREDICTED_VARIANT: &str = "exact";

/// Every numeric (or null) field of `v`, nested objects joined by `.`, pushed to `out`.
fn walk(v: &Value, prefix: &str, out: &mut Vec<(String, f64)>) {
    let Some(object) = v.as_object() else {
        return;
    };
    for (k, x) in object {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match x {
            Value::Number(n) => out.push((key, n.as_f64().unwrap_or(f64::NAN))),
            Value::Null => out.push((key, f64::NAN)),
            Value::Object(_) => walk(x, &key, out),
            _ => {}
        }
    }
}

/// The quantities of one table (the drawn values, one variant's fault, one fault's
/// prediction), streamed run by run: a key a run lacks (or a field that appears late)
/// counts as a non-finite value of that run, so that every column has one value per run.
#[derive(Debug, Default)]
struct Group {
    runs: usize,
    columns: IndexMap<String, Column>,
}

impl Group {
    fn push(&mut self, fields: Vec<(String, f64)>, spill: &mut Spill) {
        for (k, x) in fields {
            let col = self
                .columns
                .entry(k)
                .or_insert_with(|| Column::new(spill.next_file()));
            // A key met twice in one run keeps its first value.
            if col.last_run != Some(self.runs) {
                col.last_run = Some(self.runs);
                col.push(x, spill);
            }
        }
        self.runs += 1;
    }

    fn stats(self, spill: &Spill) -> Result<IndexMap<String, Stats>, std::io::Error> {
        let runs = self.runs;
        self.columns
            .into_iter()
            .map(|(k, c)| Ok((k, c.stats(runs, spill)?)))
            .collect()
    }

    fn held(&self) -> usize {
        self.columns.values().map(|c| c.held.capacity() * 8).sum()
    }
}

/// One quantity's finite values: their count and sum in run order, the values themselves
/// in memory up to [`Spill::chunk`] and beyond that in sorted runs of that length on disk.
#[derive(Debug)]
struct Column {
    file: Option<std::path::PathBuf>,
    last_run: Option<usize>,
    finite: usize,
    sum: f64,
    held: Vec<f64>,
    /// Lengths of the sorted runs on disk, in file order.
    spilled: Vec<usize>,
}

impl Column {
    fn new(file: Option<std::path::PathBuf>) -> Column {
        Column {
            file,
            last_run: None,
            finite: 0,
            // The neutral element of f64's `Sum` (−0.0 in current Rust), so that the mean is
            // bit for bit the one of summing the values at once.
            sum: std::iter::empty::<f64>().sum(),
            held: Vec::new(),
            spilled: Vec::new(),
        }
    }

    fn push(&mut self, x: f64, spill: &mut Spill) {
        if !x.is_finite() {
            return;
        }
        self.finite += 1;
        self.sum += x;
        self.held.push(x);
        if self.held.len() >= spill.chunk {
            if let Some(file) = &self.file {
                spill.error = spill.error.take().or_else(|| {
                    self.held.sort_by(f64::total_cmp);
                    append(file, &self.held).err()
                });
                self.spilled.push(self.held.len());
                self.held.clear();
            }
        }
    }

    fn stats(mut self, runs: usize, spill: &Spill) -> Result<Stats, std::io::Error> {
        let n = self.finite;
        let mean = (n > 0).then(|| self.sum / n as f64);
        self.held.sort_by(f64::total_cmp);
        let at = |ranks: &[usize]| -> Result<Vec<f64>, std::io::Error> {
            match (&self.file, self.spilled.is_empty()) {
                (Some(file), false) => ranked(file, &self.spilled, &self.held, ranks, spill),
                _ => Ok(ranks.iter().map(|&r| self.held[r]).collect()),
            }
        };
        let quantiles = [0.05, 0.25, 0.5, 0.75, 0.95];
        let mut ranks = vec![0, n.saturating_sub(1)];
        for p in quantiles {
            let (j, _) = position(n, p);
            ranks.extend([j, (j + 1).min(n.saturating_sub(1))]);
        }
        let mut s = Stats {
            count: n,
            non_finite: runs - n,
            mean,
            min: None,
            p05: None,
            p25: None,
            p50: None,
            p75: None,
            p95: None,
            max: None,
        };
        if n == 0 {
            return Ok(s);
        }
        let v = at(&ranks)?;
        let q = |k: usize, p: f64| {
            let (j, frac) = position(n, p);
            let (a, b) = (v[2 + 2 * k], v[3 + 2 * k]);
            // As `quantile`: the next value only where there is one.
            Some(if j + 1 < n { a + frac * (b - a) } else { a })
        };
        s.min = Some(v[0]);
        s.max = Some(v[1]);
        s.p05 = q(0, 0.05);
        s.p25 = q(1, 0.25);
        s.p50 = q(2, 0.5);
        s.p75 = q(3, 0.75);
        s.p95 = q(4, 0.95);
        Ok(s)
    }
}

/// The type-7 position of the `p`-quantile among `n` values: the index j and h − ⌊h⌋.
fn position(n: usize, p: f64) -> (usize, f64) {
    let h = (n.saturating_sub(1)) as f64 * p;
    let j = h.floor() as usize;
    (j, h - j as f64)
}

/// Append `values` (f64, little-endian) to `file`.
fn append(file: &std::path::Path, values: &[f64]) -> Result<(), std::io::Error> {
    use std::io::Write as _;
    let mut f = std::io::BufWriter::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(file)?,
    );
    for v in values {
        f.write_all(&v.to_le_bytes())?;
    }
    f.flush()
}

/// The values of ascending `ranks` (repeats allowed) among the sorted runs of `file`
/// (lengths `runs`) and the sorted `held`: a k-way merge, one small buffer per run.
fn ranked(
    file: &std::path::Path,
    runs: &[usize],
    held: &[f64],
    ranks: &[usize],
    spill: &Spill,
) -> Result<Vec<f64>, std::io::Error> {
    let f = std::fs::File::open(file)?;
    let mut cursors: Vec<Cursor> = Vec::with_capacity(runs.len() + 1);
    let mut start = 0u64;
    for &len in runs {
        cursors.push(Cursor::disk(start, len, spill.buffer));
        start += 8 * len as u64;
    }
    cursors.push(Cursor::memory(held));
    let mut heap = std::collections::BinaryHeap::new();
    for (k, c) in cursors.iter_mut().enumerate() {
        if let Some(v) = c.next(&f)? {
            heap.push(std::cmp::Reverse((Key(v), k)));
        }
    }
    let mut order: Vec<(usize, usize)> = ranks.iter().copied().enumerate().collect();
    order.sort_by_key(|&(_, r)| r);
    let mut out = vec![f64::NAN; ranks.len()];
    let (mut rank, mut next) = (0usize, 0usize);
    while let Some(std::cmp::Reverse((Key(v), k))) = heap.pop() {
        while next < order.len() && order[next].1 == rank {
            out[order[next].0] = v;
            next += 1;
        }
        if next == order.len() {
            break;
        }
        rank += 1;
        if let Some(w) = cursors[k].next(&f)? {
            heap.push(std::cmp::Reverse((Key(w), k)));
        }
    }
    Ok(out)
}

/// f64 ordered by `total_cmp`, as the values are sorted.
#[derive(Debug, Clone, Copy)]
struct Key(f64);

impl PartialEq for Key {
    fn eq(&self, other: &Self) -> bool {
        self.0.total_cmp(&other.0).is_eq()
    }
}
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Key {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// A reader of one sorted run: on disk (offset, values left, a small buffer) or in memory.
struct Cursor<'a> {
    offset: u64,
    left: usize,
    buffer: Vec<f64>,
    capacity: usize,
    memory: &'a [f64],
}

impl<'a> Cursor<'a> {
    fn disk(offset: u64, left: usize, capacity: usize) -> Cursor<'a> {
        Cursor {
            offset,
            left,
            buffer: Vec::new(),
            capacity: capacity.max(1),
            memory: &[],
        }
    }

    fn memory(values: &'a [f64]) -> Cursor<'a> {
        Cursor {
            offset: 0,
            left: 0,
            buffer: Vec::new(),
            capacity: 1,
            memory: values,
        }
    }

    fn next(&mut self, f: &std::fs::File) -> Result<Option<f64>, std::io::Error> {
        if let Some((first, rest)) = self.memory.split_first() {
            self.memory = rest;
            return Ok(Some(*first));
        }
        if self.buffer.is_empty() && self.left > 0 {
            let take = self.left.min(self.capacity);
            let mut bytes = vec![0u8; 8 * take];
            read_at(f, &mut bytes, self.offset)?;
            self.offset += bytes.len() as u64;
            self.left -= take;
            // Reversed, so that `pop` gives them in order.
            self.buffer = bytes
                .chunks_exact(8)
                .rev()
                .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
                .collect();
        }
        Ok(self.buffer.pop())
    }
}

#[cfg(unix)]
fn read_at(f: &std::fs::File, buf: &mut [u8], offset: u64) -> Result<(), std::io::Error> {
    std::os::unix::fs::FileExt::read_exact_at(f, buf, offset)
}

#[cfg(not(unix))]
fn read_at(f: &std::fs::File, buf: &mut [u8], offset: u64) -> Result<(), std::io::Error> {
    use std::io::{Read as _, Seek as _};
    let mut f = f;
    f.seek(std::io::SeekFrom::Start(offset))?;
    f.read_exact(buf)
}

/// Where the columns put the values they do not hold.
#[derive(Debug)]
struct Spill {
    dir: Option<std::path::PathBuf>,
    files: usize,
    chunk: usize,
    buffer: usize,
    error: Option<std::io::Error>,
}

impl Spill {
    fn next_file(&mut self) -> Option<std::path::PathBuf> {
        let dir = self.dir.as_ref()?;
        self.files += 1;
        Some(dir.join(format!("{}.f64", self.files)))
    }
}

/// The values a column holds in memory before it sorts them to disk, by default.
pub const CHUNK: usize = 4096;

/// The summary of a campaign's run records, fed one record at a time in index order.
///
/// With a spill folder, every column holds at most `chunk` values (8 bytes each) and puts
/// the rest in sorted runs on disk; the quantiles are then read by a merge of those runs,
/// exactly the values a sort of every run's value gives. What it holds is bounded by the
/// number of columns (fixed by the campaign: its draws, variants, faults and metrics) and
/// `chunk`, not by the number of runs, apart from the runs that stopped, whose failures the
/// summary lists. Without a spill folder every value is held.
#[derive(Debug)]
pub struct Accumulator {
    name: String,
    runs: usize,
    failed: Vec<Failed>,
    drawn: Group,
    variants: IndexMap<String, IndexMap<String, Group>>,
    prediction: IndexMap<String, Group>,
    spill: Spill,
}

impl Accumulator {
    /// A summary of the campaign `name` whose columns spill into the folder `spill` (made
    /// if needed; the caller removes it) past `chunk` values, or hold everything (`None`).
    pub fn new(name: &str, spill: Option<std::path::PathBuf>, chunk: usize) -> Accumulator {
        Accumulator {
            name: name.to_string(),
            runs: 0,
            failed: Vec::new(),
            drawn: Group::default(),
            variants: IndexMap::new(),
            prediction: IndexMap::new(),
            spill: Spill {
                dir: spill,
                files: 0,
                chunk: chunk.max(1),
                buffer: (chunk / 64).clamp(1, 512),
                error: None,
            },
        }
    }

    /// Bytes of values the columns hold now (what grows with the runs without a spill).
    pub fn held(&self) -> usize {
        let groups = self.variants.values().flat_map(|f| f.values());
        let groups = groups.chain(self.prediction.values());
        self.drawn.held() + groups.map(Group::held).sum::<usize>()
    }

    /// Add the next run record (a line of `runs.jsonl`, parsed).
    ///
    /// # Errors
    /// The spill folder cannot be written.
    pub fn push(&mut self, r: &Value) -> Result<(), std::io::Error> {
        if let Some(dir) = &self.spill.dir {
            if self.spill.files == 0 {
                std::fs::create_dir_all(dir)?;
            }
        }
        let mut fields = Vec::new();
        walk(&r["drawn"], "", &mut fields);
        self.drawn.push(fields, &mut self.spill);
        self.runs += 1;
        match r["failure"].as_str() {
            Some(f) => self.failed.push(Failed {
                index: r["index"].as_u64().unwrap_or(0),
                failure: f.to_string(),
            }),
            None => {
                self.push_metrics(r);
                self.push_prediction(r);
            }
        }
        match self.spill.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    fn push_metrics(&mut self, r: &Value) {
        let Some(variants) = r["metrics"].as_object() else {
            return;
        };
        for (v, faults) in variants {
            for (f, m) in faults.as_object().into_iter().flatten() {
                let mut fields = Vec::new();
                walk(m, "", &mut fields);
                let group = self.variants.entry(v.clone()).or_default();
                group
                    .entry(f.clone())
                    .or_default()
                    .push(fields, &mut self.spill);
            }
        }
    }

    /// fault → predicted, predicted relative to the exact size, measured over predicted.
    fn push_prediction(&mut self, r: &Value) {
        let Some(pred) = r["predicted_rms_error"].as_object() else {
            return;
        };
        for (f, p) in pred {
            let p = p.as_f64().unwrap_or(f64::NAN);
            let m = &r["metrics"][PREDICTED_VARIANT][f];
            let value = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
            let fields = vec![
                ("predicted_rms_error".to_string(), p),
                ("predicted_rms_rel".to_string(), p / value("size")),
                (
                    "measured_over_predicted".to_string(),
                    value("rms_error") / p,
                ),
            ];
            let group = self.prediction.entry(f.clone()).or_default();
            group.push(fields, &mut self.spill);
        }
    }

    /// Runs that stopped so far.
    pub fn stopped(&self) -> usize {
        self.failed.len()
    }

    /// The summary of the records pushed.
    ///
    /// # Errors
    /// A spilled run cannot be read back.
    pub fn finish(self) -> Result<Summary, std::io::Error> {
        let spill = self.spill;
        let variants = self
            .variants
            .into_iter()
            .map(|(v, faults)| {
                let faults = faults
                    .into_iter()
                    .map(|(f, g)| Ok((f, g.stats(&spill)?)))
                    .collect::<Result<_, std::io::Error>>()?;
                Ok((v, faults))
            })
            .collect::<Result<_, std::io::Error>>()?;
        let prediction = self
            .prediction
            .into_iter()
            .map(|(f, g)| Ok((f, g.stats(&spill)?)))
            .collect::<Result<_, std::io::Error>>()?;
        Ok(Summary {
            campaign: self.name,
            runs: self.runs,
            failed: self.failed,
            drawn: self.drawn.stats(&spill)?,
            variants,
            prediction,
        })
    }
}

/// The summary of the run records `runs` (the lines of `runs.jsonl`, parsed, in index
/// order) of the campaign `name`, every value held.
pub fn summarise(name: &str, runs: &[Value]) -> Summary {
    let mut acc = Accumulator::new(name, None, CHUNK);
    for r in runs {
        // Nothing spills, so nothing fails.
        let _ = acc.push(r);
    }
    acc.finish().unwrap_or_else(|_| Summary {
        campaign: name.to_string(),
        runs: 0,
        failed: Vec::new(),
        drawn: IndexMap::new(),
        variants: IndexMap::new(),
        prediction: IndexMap::new(),
    })
}

/// A quantile for the tables ([`format::four_digits`], aligned), [`format::NONE`] for none.
fn num(v: Option<f64>) -> String {
    v.map_or(format::NONE.into(), format::four_digits)
}

/// One row of a table: name, p05, p50, p95, non-finite count.
fn row(out: &mut String, indent: &str, name: &str, s: &Stats) {
    let _ = writeln!(
        out,
        "{indent}{name:<28} {:>11} {:>11} {:>11} {:>10}",
        num(s.p05),
        num(s.p50),
        num(s.p95),
        s.non_finite
    );
}

fn header(out: &mut String, indent: &str, first: &str) {
    let _ = writeln!(
        out,
        "{indent}{first:<28} {:>11} {:>11} {:>11} {:>10}",
        "p05", "p50", "p95", "non-finite"
    );
}

/// `summary.txt`: per variant a table of fault × metric with p05, p50 and p95.
pub fn text(s: &Summary) -> String {
    let mut out = format!(
        "campaign {}: {} runs, {} stopped\n",
        s.campaign,
        s.runs,
        s.failed.len()
    );
    for f in &s.failed {
        let _ = writeln!(out, "  run {} stopped: {}", f.index, f.failure);
    }
    if !s.drawn.is_empty() {
        out.push_str("\ndrawn\n");
        header(&mut out, "  ", "quantity");
        for (k, st) in &s.drawn {
            row(&mut out, "  ", k, st);
        }
    }
    for (v, faults) in &s.variants {
        let _ = write!(out, "\nvariant {v}\n");
        header(&mut out, "  ", "fault metric");
        for (f, metrics) in faults {
            for (m, st) in metrics {
                row(&mut out, "  ", &format!("{f} {m}"), st);
            }
        }
    }
    if !s.prediction.is_empty() {
        let _ = write!(out, "\nprediction ({PREDICTED_VARIANT} variant)\n");
        header(&mut out, "  ", "fault quantity");
        for (f, q) in &s.prediction {
            for (m, st) in q {
                row(&mut out, "  ", &format!("{f} {m}"), st);
            }
        }
    }
    out
}
