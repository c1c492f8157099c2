//! Files of a run: `trace.csv`, `metrics.json`, and the figures (as Figures 2–7 of the paper:
//! per fault the true size and its estimates over time; plus one overview).

use crate::observer::Variant;
#[cfg(feature = "plot")]
use crate::plot::{chart, overview, Dash, Panel, PlotError, Series};
use crate::simulate::Outcome;
use crate::trace::{Recorder, Sample, Trace};
use lda_synth::Model;
use std::io::Write;
use std::path::Path;

/// Why the output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[cfg(feature = "plot")]
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// JSON could not be written.
    #[error("metrics.json: {0}")]
    Json(#[from] serde_json::Error),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write `metrics.json` and (with the `plot` feature) the figures of a run of `model` into
/// `dir` (created if needed); `trace.csv` is written during the run by a [`CsvRecorder`].
///
/// # Errors
/// A file cannot be written or a figure drawn.
pub fn write(outcome: &Outcome, dir: &Path, model: &Model) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join("metrics.json");
    let text = serde_json::to_string_pretty(&outcome.metrics)?;
    std::fs::write(&path, text + "\n").map_err(io(&path))?;
    #[cfg(feature = "plot")]
    {
        let title = format!(
            "scenario {}: true fault sizes and their estimates",
            outcome.metrics.scenario
        );
        figures(&outcome.trace, &title, dir, model)?;
    }
    #[cfg(not(feature = "plot"))]
    let _ = model;
    Ok(())
}

/// `trace.csv`, one row per recorded sample: t, states, measured outputs, u, true sizes,
/// then per observer run the size estimate, d̂, the residual and the excited flag (1/0),
/// and where the run decides alarms ([`Trace::alarms`]) the alarm flag (1/0).
pub struct CsvRecorder {
    path: std::path::PathBuf,
    w: std::io::BufWriter<std::fs::File>,
    row: String,
    /// Whether the rows have alarm columns (set by `start`).
    alarms: bool,
}

impl CsvRecorder {
    /// Create (or truncate) the file at `path`.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path) -> Result<CsvRecorder, OutputError> {
        let file = std::fs::File::create(path).map_err(io(path))?;
        Ok(CsvRecorder {
            path: path.to_path_buf(),
            w: std::io::BufWriter::with_capacity(1 << 20, file),
            row: String::new(),
            alarms: false,
        })
    }

    /// An I/O error that names the file.
    fn named(&self, e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("{}: {e}", self.path.display()))
    }
}

impl Recorder for CsvRecorder {
    fn start(&mut self, tr: &Trace) -> std::io::Result<()> {
        let mut head: Vec<String> = vec!["t".into()];
        head.extend(tr.states.iter().cloned());
        head.extend(tr.outputs.iter().map(|o| format!("y_{o}")));
        head.extend(tr.inputs.iter().cloned());
        head.extend(tr.faults.iter().map(|f| format!("true_{f}")));
        self.alarms = tr.alarms;
        let columns: &[&str] = if tr.alarms {
            &["size", "d", "r", "excited", "alarm"]
        } else {
            &["size", "d", "r", "excited"]
        };
        for o in &tr.observers {
            for what in columns {
                head.push(format!("{what}_{}_{}", o.variant, o.fault));
            }
        }
        writeln!(self.w, "{}", head.join(",")).map_err(|e| self.named(e))
    }

    fn sample(&mut self, s: &Sample<'_>) -> std::io::Result<()> {
        // The shortest decimals that read back to the same f64 (Żmij; `{:e}` gave the same
        // digits), several
        // times faster, which matters at 20 kHz (3·10⁷ numbers per 30 s run).
        let mut num = zmij::Buffer::new();
        let row = &mut self.row;
        row.clear();
        row.push_str(num.format(s.t));
        for v in s.x.iter().chain(s.y).chain(s.u).chain(s.truth) {
            row.push(',');
            row.push_str(num.format(*v));
        }
        for e in s.estimates {
            for v in [e.size, e.additive, e.residual] {
                row.push(',');
                row.push_str(num.format(v));
            }
            row.push_str(if e.excited { ",1" } else { ",0" });
            if self.alarms {
                row.push_str(if e.alarm { ",1" } else { ",0" });
            }
        }
        row.push('\n');
        let result = self.w.write_all(row.as_bytes());
        result.map_err(|e| self.named(e))
    }

    fn finish(&mut self) -> std::io::Result<()> {
        let result = self.w.flush().and_then(|()| self.w.get_ref().sync_all());
        result.map_err(|e| self.named(e))
    }
}

/// The panel of one fault: each chosen variant's estimate, then the true size on top.
#[cfg(feature = "plot")]
fn fault_panel<'a>(tr: &'a Trace, j: usize, unit: &str, variants: &[Variant]) -> Panel<'a> {
    let fault = &tr.faults[j];
    let mut series = Vec::new();
    for (i, o) in tr
        .observers
        .iter()
        .filter(|o| &o.fault == fault)
        .enumerate()
    {
        if !variants.contains(&o.variant) {
            continue;
        }
        series.push(Series {
            label: format!("estimate, {} observer", o.variant),
            t: &tr.t,
            y: &o.size,
            color: i + 1,
            dash: if o.variant == Variant::Frozen {
                Dash::Dashed
            } else {
                Dash::Solid
            },
            width: 2,
        });
    }
    if tr.truth[j].is_empty() {
        return panel(fault, unit, variants, series);
    }
    series.push(Series {
        label: "true size".into(),
        t: &tr.t,
        y: &tr.truth[j],
        color: 0,
        dash: Dash::Solid,
        width: 1,
    });
    panel(fault, unit, variants, series)
}

#[cfg(feature = "plot")]
fn panel<'a>(fault: &str, unit: &str, variants: &[Variant], series: Vec<Series<'a>>) -> Panel<'a> {
    Panel {
        title: format!(
            "fault {fault}: {}",
            variants
                .iter()
                .map(|v| v.name())
                .collect::<Vec<_>>()
                .join(" and ")
        ),
        x_label: "time t, s".into(),
        y_label: format!("size of {fault}, {unit}"),
        series,
        shade: Vec::new(),
    }
}

/// Whether the `variant` estimate of fault j stays within 5 times the fault's size, so that
/// it can share the axes with the true size without flattening it.
#[cfg(feature = "plot")]
fn on_scale(tr: &Trace, j: usize, variant: Variant) -> bool {
    if tr.truth[j].is_empty() {
        return true;
    }
    let size = tr.truth[j].iter().fold(0.0f64, |a, v| a.max(v.abs()));
    tr.observers
        .iter()
        .filter(|o| o.fault == tr.faults[j] && o.variant == variant)
        .all(|o| {
            o.size
                .iter()
                .all(|v| v.is_finite() && v.abs() <= 5.0 * size.max(f64::MIN_POSITIVE))
        })
}

/// The figures of a trace of `model` into `dir`: per fault `fault_<f>` (and
/// `fault_<f>_<variant>` for a variant off the true size's scale), and `overview` titled
/// `title`. A fault whose row of [`Trace::truth`] is empty is drawn without its true size.
///
/// # Errors
/// A figure cannot be drawn or written.
#[cfg(feature = "plot")]
pub fn figures(tr: &Trace, title: &str, dir: &Path, model: &Model) -> Result<(), OutputError> {
    let unit = |j: usize| {
        model
            .faults
            .get(j)
            .map(|f| format!("{} ({})", f.unit, f.size))
            .unwrap_or_default()
    };
    let mut variants: Vec<Variant> = Vec::new();
    for o in &tr.observers {
        if !variants.contains(&o.variant) {
            variants.push(o.variant);
        }
    }
    let mut panels = Vec::new();
    for j in 0..tr.faults.len() {
        // The variants on the true size's scale share a figure; each other one has its own
        // (`fault_d1_frozen`, …), so that none flattens the others. The first variant stays
        // in the shared figure where none is on scale.
        let (mut near, far): (Vec<Variant>, Vec<Variant>) =
            variants.iter().partition(|&&v| on_scale(tr, j, v));
        let far: Vec<Variant> = match (near.is_empty(), far.split_first()) {
            (true, Some((first, rest))) => {
                near.push(*first);
                rest.to_vec()
            }
            _ => far,
        };
        let stem = dir.join(format!("fault_{}", tr.faults[j]));
        let panel = fault_panel(tr, j, &unit(j), &near);
        chart(&stem, &panel)?;
        for v in &far {
            let own = dir.join(format!("fault_{}_{}", tr.faults[j], v.name()));
            chart(&own, &fault_panel(tr, j, &unit(j), &[*v]))?;
        }
        panels.push(panel);
    }
    overview(&dir.join("overview"), title, &panels)?;
    Ok(())
}
