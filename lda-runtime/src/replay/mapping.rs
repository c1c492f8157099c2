//! The mapping file of a replay: which column of the log (or which expression of columns)
//! is each output, input and signal of the model, the initial state, the true fault sizes
//! where the log has them, the time column, and what to do with gaps. Documented for users
//! in `models/mappings/README.md`.
//!
//! A channel is, in SI units of the model,
//! $$v = \text{scale}\cdot c + \text{offset}$$
//! of a column `c` (`{"column": …}`), of an expression of columns and of `t` (a plain
//! string), or the filtered derivative of another channel, $s/(\tau s+1)$ of it
//! (`{"derivative": …, "filter_s": τ}`; τ = 0: the backward difference; see `channels`).

use crate::run::scenario::Detection;
use indexmap::IndexMap;
use lda_synth::input::error::InputErrorKind as K;
use lda_synth::input::{self, InputLimits};
use lda_synth::lang::expr::Expr;
use lda_synth::InputError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

mod raw {
    use indexmap::IndexMap;
    use serde::Deserialize;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Mapping {
        #[serde(default)]
        pub description: Option<String>,
        #[serde(default)]
        pub time: Option<Spec>,
        #[serde(default)]
        pub timing: Option<super::Timing>,
        #[serde(default)]
        pub detection: Option<crate::run::scenario::raw::Detection>,
        #[serde(default)]
        pub outputs: IndexMap<String, Spec>,
        #[serde(default)]
        pub inputs: IndexMap<String, Spec>,
        #[serde(default)]
        pub signals: IndexMap<String, Spec>,
        #[serde(default)]
        pub initial_state: IndexMap<String, Spec>,
        #[serde(default)]
        pub truth: IndexMap<String, Spec>,
        #[serde(default)]
        pub instances: Option<Vec<Instance>>,
    }

    /// The channel groups of the top level or of an instance.
    #[derive(Default, Clone)]
    pub struct Channels {
        pub outputs: IndexMap<String, Spec>,
        pub inputs: IndexMap<String, Spec>,
        pub signals: IndexMap<String, Spec>,
        pub initial_state: IndexMap<String, Spec>,
        pub truth: IndexMap<String, Spec>,
    }

    macro_rules! channels_of {
        ($r:expr) => {
            raw::Channels {
                outputs: $r.outputs,
                inputs: $r.inputs,
                signals: $r.signals,
                initial_state: $r.initial_state,
                truth: $r.truth,
            }
        };
    }
    pub(super) use channels_of;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Instance {
        pub name: String,
        #[serde(default)]
        pub model: Option<String>,
        #[serde(default)]
        pub prefix: String,
        #[serde(default)]
        pub outputs: IndexMap<String, Spec>,
        #[serde(default)]
        pub inputs: IndexMap<String, Spec>,
        #[serde(default)]
        pub signals: IndexMap<String, Spec>,
        #[serde(default)]
        pub initial_state: IndexMap<String, Spec>,
        #[serde(default)]
        pub truth: IndexMap<String, Spec>,
    }

    /// A channel as the file gives it; read by [`super::spec_de`] (not untagged, so that a
    /// wrong type or field says what a channel may be).
    #[derive(Clone)]
    pub enum Spec {
        Number(f64),
        Text(String),
        Column {
            column: String,
            scale: Option<f64>,
            offset: Option<f64>,
        },
        Expr {
            expr: String,
            scale: Option<f64>,
            offset: Option<f64>,
        },
        Derivative {
            derivative: Box<Spec>,
            filter_s: Option<f64>,
        },
    }
}

/// The one reading of a channel: a number, a string, or an object of exactly one of
/// `column`, `expr`, `derivative` with only the fields that form takes.
mod spec_de {
    use super::raw::Spec;
    use serde::de::{self, Deserializer, MapAccess, Visitor};
    use serde::Deserialize;
    use std::fmt;

    const FORMS: &str = "a channel: a number (a constant), a string (a column or an \
        expression of columns and t), {\"column\": …} or {\"expr\": …} (each with optional \
        \"scale\" and \"offset\"), or {\"derivative\": <channel>, \"filter_s\": τ}";

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Object {
        #[serde(default)]
        column: Option<String>,
        #[serde(default)]
        expr: Option<String>,
        #[serde(default)]
        derivative: Option<Box<Spec>>,
        #[serde(default)]
        scale: Option<f64>,
        #[serde(default)]
        offset: Option<f64>,
        #[serde(default)]
        filter_s: Option<f64>,
    }

    impl Object {
        fn into_spec(self) -> Result<Spec, String> {
            let Object {
                column,
                expr,
                derivative,
                scale,
                offset,
                filter_s,
            } = self;
            let given = [("column", column.is_some()), ("expr", expr.is_some())];
            let mut forms: Vec<&str> = given.iter().filter(|g| g.1).map(|g| g.0).collect();
            if derivative.is_some() {
                forms.push("derivative");
            }
            if forms.len() > 1 {
                return Err(format!(
                    "`{}` together: give one of them",
                    forms.join("` and `")
                ));
            }
            let only_derivative = |field: &str| {
                format!(
                    "`{field}` belongs to a `derivative` channel, not to `{}`",
                    forms[0]
                )
            };
            match (column, expr, derivative) {
                (Some(column), None, None) if filter_s.is_none() => Ok(Spec::Column {
                    column,
                    scale,
                    offset,
                }),
                (None, Some(expr), None) if filter_s.is_none() => Ok(Spec::Expr {
                    expr,
                    scale,
                    offset,
                }),
                (None, None, Some(d)) if scale.is_none() && offset.is_none() => {
                    Ok(Spec::Derivative {
                        derivative: d,
                        filter_s,
                    })
                }
                (None, None, Some(_)) => Err("`scale` and `offset` do not apply to a \
                    `derivative`: put them on the channel it differentiates"
                    .into()),
                (None, None, None) => Err(format!(
                    "an object channel needs `column`, `expr` \
                    or `derivative`; {FORMS}"
                )),
                _ => Err(only_derivative("filter_s")),
            }
        }
    }

    struct SpecVisitor;

    impl<'de> Visitor<'de> for SpecVisitor {
        type Value = Spec;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str(FORMS)
        }

        fn visit_f64<E: de::Error>(self, v: f64) -> Result<Spec, E> {
            Ok(Spec::Number(v))
        }

        fn visit_i64<E: de::Error>(self, v: i64) -> Result<Spec, E> {
            Ok(Spec::Number(v as f64))
        }

        fn visit_u64<E: de::Error>(self, v: u64) -> Result<Spec, E> {
            Ok(Spec::Number(v as f64))
        }

        fn visit_str<E: de::Error>(self, v: &str) -> Result<Spec, E> {
            Ok(Spec::Text(v.to_string()))
        }

        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Spec, A::Error> {
            let o = Object::deserialize(de::value::MapAccessDeserializer::new(map))?;
            o.into_spec().map_err(de::Error::custom)
        }
    }

    impl<'de> Deserialize<'de> for Spec {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Spec, D::Error> {
            d.deserialize_any(SpecVisitor)
        }
    }
}

/// What happens past a gap in the sample times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum OnGap {
    /// The observers start again on the first sample after the gap, from the initial state
    /// of that sample, as at the start of the log (default).
    #[default]
    Restart,
    /// The observers go on across the gap with the step before it, and their estimates are
    /// held (marked not excited) for `hold_s` after it.
    Hold,
}

/// How the sample times are read.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Timing {
    /// A step longer than this (s) is a gap; absent: ten times the step before it.
    pub gap_s: Option<f64>,
    /// What a gap does.
    pub on_gap: OnGap,
    /// With `hold`: how long the estimates are held after a gap (s).
    pub hold_s: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            gap_s: None,
            on_gap: OnGap::Restart,
            hold_s: 0.1,
        }
    }
}

/// One value of the model (an output, input, signal, initial state or true size) as the log
/// gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum Spec {
    /// A constant.
    Constant(f64),
    /// `scale · expr + offset`, `expr` an expression of columns and `t`; a plain column is
    /// the expression of its name (or, where the name is no identifier, `Column`).
    Expr {
        /// The expression; its names are columns (before the instance's prefix) or `t`.
        expr: Expr,
        /// Factor to the model's unit.
        scale: f64,
        /// Added after the scale.
        offset: f64,
    },
    /// `scale · column + offset` of a column of any name (e.g. an MCAP topic's field).
    Column {
        /// The column (before the instance's prefix).
        name: String,
        /// Factor to the model's unit.
        scale: f64,
        /// Added after the scale.
        offset: f64,
    },
    /// The filtered derivative of a channel, `s/(τs + 1)`; τ = 0: the backward difference.
    Derivative {
        /// The channel differentiated.
        of: Box<Spec>,
        /// The filter's time constant τ (s).
        filter_s: f64,
    },
}

/// The channels of one model instance.
#[derive(Debug, Clone, Default)]
pub struct Channels {
    /// Per model output, by name.
    pub outputs: IndexMap<String, Located>,
    /// Per model input.
    pub inputs: IndexMap<String, Located>,
    /// Per model signal.
    pub signals: IndexMap<String, Located>,
    /// Per state (optional; others start at the model's value).
    pub initial_state: IndexMap<String, Located>,
    /// Per fault whose true size the log has (optional).
    pub truth: IndexMap<String, Located>,
}

/// A channel with the JSON path it was given at, for messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Located {
    /// The channel.
    pub spec: Spec,
    /// Where in the mapping file (`$.outputs.a_g`).
    pub path: String,
}

/// One model run over the log.
#[derive(Debug, Clone)]
pub struct Instance {
    /// Its name (the output folder); `None` for the one instance of a mapping without
    /// `instances`.
    pub name: Option<String>,
    /// Its model file (absolute or relative to the mapping's folder); `None`: the model
    /// the command names.
    pub model: Option<PathBuf>,
    /// Put before every column name of its channels.
    pub prefix: String,
    /// Its channels.
    pub channels: Channels,
    /// Its JSON path (`$` or `$.instances[2]`).
    pub path: String,
}

/// A mapping file, read and checked.
#[derive(Debug, Clone)]
pub struct Mapping {
    /// The file, for messages.
    pub file: String,
    /// What it says it maps.
    pub description: Option<String>,
    /// The sample time in seconds (default: the column `t`).
    pub time: Located,
    /// Gaps.
    pub timing: Timing,
    /// Alarms, where the mapping gives thresholds.
    pub detection: Option<Detection>,
    /// The model runs, at least one.
    pub instances: Vec<Instance>,
}

impl Mapping {
    /// Read a mapping file.
    ///
    /// # Errors
    /// The file cannot be read, is not JSON of this schema (with the JSON path), has an
    /// expression that does not parse (with its column), a scale, offset or time constant
    /// that is not finite (or a negative time constant), or instances with repeated names.
    pub fn from_file(path: &Path) -> Result<Mapping, InputError> {
        let raw: raw::Mapping = input::read_json_with(path, InputLimits::default())?;
        let file = input::display_name(path);
        let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        Mapping::build(raw, &file, &dir)
    }

    fn build(raw: raw::Mapping, file: &str, dir: &Path) -> Result<Mapping, InputError> {
        let time = match raw.time {
            Some(s) => located(file, s, "$.time".into())?,
            None => Located {
                spec: Spec::Column {
                    name: "t".into(),
                    scale: 1.0,
                    offset: 0.0,
                },
                path: "$.time".into(),
            },
        };
        let timing = raw.timing.unwrap_or_default();
        check_timing(file, &timing)?;
        let shared = raw::channels_of!(raw);
        let base = channels(file, "$", shared.clone())?;
        let instances = match raw.instances {
            None => vec![Instance {
                name: None,
                model: None,
                prefix: String::new(),
                channels: base,
                path: "$".into(),
            }],
            Some(list) => instances(file, dir, &shared, list)?,
        };
        let detection = raw.detection.map(|d| detection(file, d)).transpose()?;
        Ok(Mapping {
            file: file.to_string(),
            description: raw.description,
            time,
            timing,
            detection,
            instances,
        })
    }
}

/// `$.detection` by the scenario files' rule; `false_alarm` needs a run to set thresholds
/// from, which a replay has not.
fn detection(
    file: &str,
    raw: crate::run::scenario::raw::Detection,
) -> Result<Detection, InputError> {
    if raw.false_alarm.is_some() {
        let m = "a replay takes `thresholds` (per fault), not `false_alarm`".into();
        return Err(invalid(file, "$.detection.false_alarm", m));
    }
    let err = |path: &str, m: String| invalid(file, path, m);
    crate::run::scenario::detection(raw, &err)
}

/// The names an instance may have: a folder of the output beside `replay.json` and
/// `summary.txt`, on any file system.
fn check_name(
    file: &str,
    path: &str,
    name: &str,
    taken: &std::collections::HashSet<String>,
) -> Result<(), InputError> {
    let ok_char = |c: char| c.is_alphanumeric() || matches!(c, '_' | '-' | '.');
    let reason = if name.is_empty() || name.len() > 64 {
        Some("must be 1 to 64 bytes long")
    } else if !name.chars().all(ok_char) {
        Some("may hold only letters, digits, `_`, `-` and `.`")
    } else if name.starts_with(['.', '-']) {
        Some("may not start with `.` or `-`")
    } else if ["replay.json", "summary.txt"].contains(&name.to_lowercase().as_str()) {
        Some("is the name of a file of the output folder")
    } else if taken.contains(&name.to_lowercase()) {
        Some("names a second instance (names are compared ignoring case, as some file systems do)")
    } else {
        None
    };
    match reason {
        None => Ok(()),
        Some(r) => Err(invalid(
            file,
            path,
            format!("`{name}` cannot name an instance's folder: it {r}"),
        )),
    }
}

fn invalid(file: &str, path: &str, message: String) -> InputError {
    InputError::at(file, path, K::Invalid(message))
}

fn check_timing(file: &str, t: &Timing) -> Result<(), InputError> {
    if let Some(g) = t.gap_s.filter(|g| !(g.is_finite() && *g > 0.0)) {
        return Err(invalid(
            file,
            "$.timing.gap_s",
            format!("must be > 0, got {}", lda_synth::input::number::Num(g)),
        ));
    }
    if !(t.hold_s.is_finite() && t.hold_s >= 0.0) {
        let m = format!(
            "must be ≥ 0, got {}",
            lda_synth::input::number::Num(t.hold_s)
        );
        return Err(invalid(file, "$.timing.hold_s", m));
    }
    Ok(())
}

/// The instances, each with the top level's channels under its own.
fn instances(
    file: &str,
    dir: &Path,
    shared: &raw::Channels,
    list: Vec<raw::Instance>,
) -> Result<Vec<Instance>, InputError> {
    if list.is_empty() {
        return Err(invalid(file, "$.instances", "is empty".into()));
    }
    let mut out: Vec<Instance> = Vec::new();
    // Lower-cased: names are compared ignoring case.
    let mut names = std::collections::HashSet::new();
    for (i, inst) in list.into_iter().enumerate() {
        let path = format!("$.instances[{i}]");
        check_name(file, &format!("{path}.name"), &inst.name, &names)?;
        names.insert(inst.name.to_lowercase());
        let mut all = channels(file, "$", shared.clone())?;
        let (name, model, prefix) = (inst.name.clone(), inst.model.clone(), inst.prefix.clone());
        let own = channels(file, &path, raw::channels_of!(inst))?;
        merge(&mut all, own);
        out.push(Instance {
            name: Some(name),
            model: model.map(|m| dir.join(m)),
            prefix,
            channels: all,
            path,
        });
    }
    Ok(out)
}

fn merge(all: &mut Channels, own: Channels) {
    all.outputs.extend(own.outputs);
    all.inputs.extend(own.inputs);
    all.signals.extend(own.signals);
    all.initial_state.extend(own.initial_state);
    all.truth.extend(own.truth);
}

fn channels(file: &str, at: &str, raw: raw::Channels) -> Result<Channels, InputError> {
    let group = |name: &str, m: IndexMap<String, raw::Spec>| {
        m.into_iter()
            .map(|(k, s)| {
                let path = format!("{at}.{name}.{k}");
                Ok((k, located(file, s, path)?))
            })
            .collect::<Result<IndexMap<_, _>, InputError>>()
    };
    Ok(Channels {
        outputs: group("outputs", raw.outputs)?,
        inputs: group("inputs", raw.inputs)?,
        signals: group("signals", raw.signals)?,
        initial_state: group("initial_state", raw.initial_state)?,
        truth: group("truth", raw.truth)?,
    })
}

fn located(file: &str, raw: raw::Spec, path: String) -> Result<Located, InputError> {
    let spec = spec(file, raw, &path)?;
    Ok(Located { spec, path })
}

fn spec(file: &str, raw: raw::Spec, path: &str) -> Result<Spec, InputError> {
    let finite = |v: Option<f64>, default: f64, what: &str| -> Result<f64, InputError> {
        match v {
            None => Ok(default),
            Some(v) if v.is_finite() => Ok(v),
            Some(v) => Err(invalid(
                file,
                &format!("{path}.{what}"),
                format!("must be finite, got {v}"),
            )),
        }
    };
    let parse = |src: &str, p: String| {
        Expr::parse(src)
            .map_err(|e| InputError::at(file, p, K::Parse(e.message.clone())).with_column(e.column))
    };
    Ok(match raw {
        raw::Spec::Number(v) => Spec::Constant(finite(Some(v), 0.0, "")?),
        raw::Spec::Text(s) => Spec::Expr {
            expr: parse(&s, path.to_string())?,
            scale: 1.0,
            offset: 0.0,
        },
        raw::Spec::Column {
            column,
            scale,
            offset,
        } => Spec::Column {
            name: column,
            scale: finite(scale, 1.0, "scale")?,
            offset: finite(offset, 0.0, "offset")?,
        },
        raw::Spec::Expr {
            expr,
            scale,
            offset,
        } => Spec::Expr {
            expr: parse(&expr, format!("{path}.expr"))?,
            scale: finite(scale, 1.0, "scale")?,
            offset: finite(offset, 0.0, "offset")?,
        },
        raw::Spec::Derivative {
            derivative,
            filter_s,
        } => {
            let tau = finite(filter_s, 0.0, "filter_s")?;
            if tau < 0.0 {
                let m = format!("must be ≥ 0, got {}", lda_synth::input::number::Num(tau));
                return Err(invalid(file, &format!("{path}.filter_s"), m));
            }
            Spec::Derivative {
                of: Box::new(spec(file, *derivative, &format!("{path}.derivative"))?),
                filter_s: tau,
            }
        }
    })
}

impl Mapping {
    /// Every fault of `$.detection.thresholds` one of `faults` (those of the instances'
    /// models).
    ///
    /// # Errors
    /// A threshold names no fault, with a suggestion.
    pub fn check_thresholds<'a>(
        &self,
        faults: impl IntoIterator<Item = &'a str> + Clone,
    ) -> Result<(), InputError> {
        let Some(d) = &self.detection else {
            return Ok(());
        };
        for f in d.thresholds.keys() {
            if !faults.clone().into_iter().any(|g| g == f) {
                let hint = lda_synth::model::suggestion(f, faults.clone().into_iter());
                let m = format!("`{f}` is not a fault of the instances' models{hint}");
                return Err(invalid(
                    &self.file,
                    &format!("$.detection.thresholds.{f}"),
                    m,
                ));
            }
        }
        Ok(())
    }
}

impl Spec {
    /// Every name it reads, `t` included (the time's own columns), into `out`.
    pub fn names(&self, out: &mut Vec<String>) {
        match self {
            Spec::Constant(_) => {}
            Spec::Column { name, .. } => out.push(name.clone()),
            Spec::Expr { expr, .. } => out.extend(expr.names()),
            Spec::Derivative { of, .. } => of.names(out),
        }
    }

    /// The column names it reads (before any prefix), `t` excluded, into `out`.
    pub fn columns(&self, out: &mut Vec<String>) {
        match self {
            Spec::Constant(_) => {}
            Spec::Column { name, .. } if name != "t" => out.push(name.clone()),
            Spec::Column { .. } => {}
            Spec::Expr { expr, .. } => out.extend(expr.names().into_iter().filter(|n| n != "t")),
            Spec::Derivative { of, .. } => of.columns(out),
        }
    }
}
