//! Command-line arguments and the commands they run.

use crate::failure::Failure;
use crate::text;
use clap::{Parser, Subcommand, ValueEnum};
use lda_synth::diagnose::check::{self, Reference};
use lda_synth::model::feedback::{self, FeedbackSpec};
use lda_synth::model::Symbol;
use lda_synth::report::{DeriveReport, GainsReport};
use lda_synth::{Analysis, Design, Model, Options, Point};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The description of `lda`, the same for `lda`, `lda -h` and `lda --help`; it names every
/// subcommand (tests/it/console.rs checks it against the list of commands).
pub const ABOUT: &str = "\
Fault identification for actuators by the logic-dynamic approach (LDA) of Filaretov, Zuev, \
Zhirabok and Protsenko (2017). From an actuator model file (models/README.md): `derive` the \
least-order diagnostic observer of every fault, find which faults a bank of residuals \
detects and isolates (`isolability`), `check` observers against reference (e.g. \
the paper's printed) observers, place their residual-feedback `gains`, `simulate` a scenario \
(plant, sensors, controller, observers), reproduce section 5 end to end with `paper`, predict \
what real sensors do to the estimates (`robustness`), choose the sensors to fit (`sensors`), \
run Monte Carlo `campaign`s, and `replay` the observers over a recorded log.";

#[derive(Parser, Debug)]
#[command(name = "lda", version, about = ABOUT, long_about = None, after_help = EXIT_STATUS)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The exit statuses, for `--help`.
const EXIT_STATUS: &str = "\
Exit status: 0 success; 1 `lda check` found a difference that is not a recorded erratum; \
2 bad input (a file, an option, a scenario beyond the limits); 3 an output could not be \
written; 4 a numerical failure (a value of a run stopped being finite); 130 interrupted \
(SIGINT/SIGTERM: the output folder is left as it was).";

#[derive(Subcommand, Debug)]
enum Command {
    /// Derive the least-order observer of every fault at the model's operating point.
    ///
    /// Prints per fault: the order k, N, Φ, F*, M*, G*, B* = ΦB with the reconstruction of
    /// the states it needs, the chain row v where the fault enters with f_v, the status of
    /// every nonlinear term (annihilated / admissible / blocking) and the eq. 8 residuals.
    /// A fault without an observer up to order n gets the reason at each order.
    Derive {
        /// Model file (JSON), e.g. models/servo.json; `-` reads standard input.
        model: PathBuf,
        /// Override a parameter, signal or state value at the operating point (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Output format: text for people, json for programs.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
        /// Also give every matrix in closed form, in the model's symbols (JSON: `Phi_sym`, …).
        #[arg(long)]
        symbolic: bool,
        /// Print instead the Rust code `lda_macros::observers!` emits for this model,
        /// formatted (with the model file's poles and gains, f64, one RK4 step per sample).
        #[arg(long, value_enum, value_name = "LANG", conflicts_with_all = ["set", "symbolic", "format"])]
        emit: Option<Emit>,
    },
    /// Which faults a bank of residual generators detects and isolates.
    ///
    /// Each residual generator is an LDA observer blind to some faults (and every unknown
    /// input) and sensitive to the others: a row of the structure matrix. The rows come from
    /// the model's `isolation` section, or else every set of faults to be blind to is tried
    /// (up to 6 faults; beyond, the diagonal, one-blind and detection rows). Prints the
    /// fault-signature matrix (order and outputs used per row), a small scheme that separates
    /// every pair that can be separated, the detectable and isolable faults, and for each
    /// other fault why: the failing condition (a colliding fault, a blocking nonlinear term)
    /// and the order an observer would have without it, and states no observer can compute
    /// because the linear part does not observe them. JSON: `isolability.detectable`,
    /// `isolability.isolable`, `isolability.residuals[].signature`.
    Isolability {
        /// Model file (JSON); `-` reads standard input.
        model: PathBuf,
        /// Override a parameter, signal or state value at the operating point (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Output format: text for people, json for programs.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Place the residual-feedback gains of every observer (paper section 4, eq. 19–24).
    ///
    /// With the fault entering chain row v, the integral scheme w_n = (T_n/T_0) r (n < v),
    /// w_v = (T_v/T_0) r + (1/T_0)∫r gives the closed-loop polynomial
    /// T_0 s^(v+1) + T_1 s^v + … + T_v s + 1, so v+1 poles fix T_0 … T_v; a first-order
    /// observer given one pole or gain uses the proportional w = T r (pole −T). Defaults come
    /// from the `poles` or `gains` of each fault in the model file. Prints poles, gains, the
    /// feedback rows [k_p, k_i] and the rows left open loop.
    Gains {
        /// Model file (JSON); `-` reads standard input.
        model: PathBuf,
        /// Closed-loop poles for a fault, e.g. `d1=-90,-90,-90` or `d2=-50+20i,-50-20i` (repeatable).
        #[arg(long = "poles", value_name = "FAULT=P1,P2,…")]
        poles: Vec<String>,
        /// Gains for a fault, e.g. `d1=1.372e-6,3.704e-4,0.033` or `d3=100`; prints the poles they imply (repeatable).
        #[arg(long = "from-gains", value_name = "FAULT=T0,T1,…")]
        from_gains: Vec<String>,
        /// Output format: text for people, json for programs.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Run one scenario: plant, sampled sensors, controller and every observer.
    ///
    /// Before it starts, the run's samples, RK4 steps and memory are checked against the
    /// limits (--max-samples, --max-steps, --max-memory). It stops with status 4 at the first
    /// value that is not finite, naming it and the time. DIR is replaced whole when every
    /// file is written (an earlier output of lda, or an empty or new folder; else --force),
    /// and left as it was if the run fails or is interrupted.
    ///
    /// Writes into DIR: trace.csv (time, states, measured outputs, u, true fault sizes,
    /// and per observer the size estimate, d̂, the residual and the excited flag),
    /// metrics.json (per variant and fault: rms/max error, relative errors, excluded
    /// fraction, crosstalk, settling time, fault-free maximum; plant peaks, run time) and
    /// the figures `fault_<name>.svg`/`.png` and `overview.svg`/`.png`, and summary.txt
    /// (what this command prints, with a PLANT–MODEL MISMATCH line where the scenario's
    /// `plant` differs from its `model`).
    ///
    /// The scenario's controller may be the section-5 servo cascade (`"kind": "servo"`),
    /// `open_loop` (u of t) or `expressions` (u from the measured outputs, for any model);
    /// its sensors may add noise, bias, drift, quantization, delay and saturation under a
    /// `seed` (models/scenarios/README.md). A progress bar is drawn on a terminal only (not
    /// in a pipe, with CI set or TERM=dumb).
    Simulate {
        /// Scenario file (JSON), e.g. models/scenarios/paper-constant.json; `-` reads standard
        /// input (its `model` is then relative to the current directory).
        scenario: PathBuf,
        /// Output folder.
        #[arg(long, value_name = "DIR", default_value = "out")]
        out: PathBuf,
        /// Which observers to run: the generic runtime (any model), or the servo model's
        /// observers compiled into this binary by lda-macros (the scenario's model must
        /// design the same observers).
        #[arg(long, value_enum, default_value_t = crate::run::Observers::Runtime)]
        observers: crate::run::Observers,
        /// Write every N-th recorded sample to trace.csv (the first included); the metrics,
        /// figures and summary still come from every recorded sample, unchanged by N.
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        trace_every: u32,
        #[command(flatten)]
        run: crate::run::RunArgs,
    },
    /// The paper end to end: derive O1–O3, check them against the printed ones (errata),
    /// place the gains, run both section-5 scenarios, compare the paper's sensors with an
    /// industrial set (servo-encoder, 1 and 20 kHz), write figures and DIR/report.md.
    ///
    /// DIR is replaced whole at the end, as by `lda simulate`. Writes per scenario
    /// DIR/<scenario>/ (trace.csv, metrics.json, figures, summary.txt of the runtime
    /// observers) and DIR/<scenario>-generated/ (metrics.json, summary.txt and
    /// comparison.json: the worst difference of the generated observers' estimates from
    /// the runtime's; no second trace). Progress: on a terminal one overall bar over every
    /// run; elsewhere one line per finished run on stderr.
    Paper {
        /// Output folder (one sub-folder per scenario, plus report.md).
        #[arg(long, value_name = "DIR", default_value = "paper-out")]
        out: PathBuf,
        /// Folder holding servo.json, servo.paper.json, servo-encoder.json and scenarios/.
        #[arg(long, value_name = "DIR", default_value = "models")]
        models: PathBuf,
        /// Write every N-th recorded sample to the trace.csv files. The default 10 keeps the
        /// output under 800 MB (2 kHz rows of the 20 kHz runs, about 50 MB per scenario
        /// against 480 MB at 1); metrics, figures and report.md come from every sample
        /// whatever N is. Give 1 for the full trace (e.g. to replay it to the last bit).
        #[arg(long, value_name = "N", default_value_t = crate::run::PAPER_TRACE_EVERY, value_parser = clap::value_parser!(u32).range(1..))]
        trace_every: u32,
        #[command(flatten)]
        run: crate::run::RunArgs,
    },
    /// What real sensors do to each fault-size estimate, from each observer's linear error
    /// dynamics at the model's operating point.
    ///
    /// Per fault and output: a constant bias gives an offset (its gain) or, through a row
    /// that integrates the output open loop, a DRIFT (its rate per unit bias, naming the
    /// row); white noise of σ per sample gives a stationary RMS (ZOH and the discrete
    /// Lyapunov equation) or a random walk; one sample of delay acts as the bias −ẏ·Δt; and a
    /// plant parameter 1 % larger than the model's gives an offset or drift. Quantisation of
    /// step q counts as noise of σ = q/√12. With --sensors, the predicted error of every
    /// estimate for that spec (JSON with a `sensors` map as in scenario files, e.g.
    /// models/sensors/servo-realistic.json; outputs not in the spec are ideal).
    Robustness {
        /// Model file (JSON); `-` reads standard input.
        model: PathBuf,
        /// Sensor spec (JSON with a `sensors` map: noise, bias, drift, quantum or bits+range,
        /// delay per output).
        #[arg(long, value_name = "FILE")]
        sensors: Option<PathBuf>,
        #[command(flatten)]
        analysis: AnalysisArgs,
        /// Output format: text for people, json for programs.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Which sensors to fit: every subset of the candidate outputs, with its observers'
    /// orders and open-loop rows, each estimate's predicted RMS error under a sensor spec
    /// (as `lda robustness`, at the operating point, over --horizon), the minimal sets that
    /// identify every fault within --target, and what each sensor of a set needs (the largest
    /// noise σ, quantum and bias, the others at spec).
    ///
    /// The fault sizes come from --sizes or a --scenario's fault schedule. A set's model is
    /// the file with `outputs` replaced; where the file's poles do not fit a set's observer,
    /// it gets the fault's first pole (90 rad/s where none) for every pole it needs.
    Sensors {
        /// Model file (JSON).
        model: PathBuf,
        /// Candidate outputs, states of the model (default: every state).
        #[arg(long, value_delimiter = ',', value_name = "Y1,Y2,…")]
        candidates: Vec<String>,
        /// Sensor spec (JSON with a `sensors` map), e.g. models/sensors/servo-realistic.json.
        #[arg(long, value_name = "FILE")]
        spec: Option<PathBuf>,
        /// Largest RMS error relative to each fault's size, e.g. `5%` or `0.05`.
        #[arg(long, default_value = "5%")]
        target: String,
        /// Fault sizes, e.g. `d1=0.02,d2=0.02,d3=0.2`.
        #[arg(long, value_name = "FAULT=SIZE,…")]
        sizes: Option<String>,
        /// A scenario whose fault schedule gives the sizes (--sizes wins).
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
        #[command(flatten)]
        analysis: AnalysisArgs,
        /// Output format: text for people, json for programs.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Compare derived observers with reference observers written as expressions.
    ///
    /// At every time point of the reference file's trajectory, derives the observers,
    /// evaluates the reference entries, checks each reference observer against eq. 8 on its
    /// own, and lists every entry that differs. Exit status 0 when every difference is a
    /// recorded erratum (and the corrected reference satisfies eq. 8), 1 otherwise, 2 on bad input.
    Check {
        /// Model file (JSON); `-` reads standard input.
        model: PathBuf,
        /// Reference observers (JSON), e.g. models/servo.paper.json; `-` reads standard input.
        #[arg(long, value_name = "FILE")]
        reference: PathBuf,
        /// Output format: text for people, json for programs.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Monte Carlo campaigns of a scenario (models/campaigns/README.md); `campaign merge` joins shards.
    #[command(long_about = crate::campaign::ABOUT)]
    Campaign(crate::campaign::CampaignArgs),
    /// Run the observers over a recorded log: CSV, Parquet or MCAP (ROS 2 / Foxglove).
    ///
    /// A mapping file (--map, models/mappings/README.md) names, for each output, input and
    /// signal of the model, its column (or topic field) with a unit scale and offset, or an
    /// expression of columns, or a filtered derivative; optionally the initial state, the
    /// true fault sizes, alarm thresholds, what a gap does, and several model instances
    /// (the joints of an arm) run in one pass. The log streams through in constant memory;
    /// the observers take the actual step between time stamps; a duplicated or backwards
    /// time stamp is an error naming its row.
    ///
    /// Writes into DIR (or DIR/NAME per instance): estimates.csv or .parquet (t, the true
    /// sizes the log has, per observer size_, d_, r_, excited_ and with thresholds alarm_, then the
    /// start and held flags), metrics.json where the log has true sizes, the figures of
    /// `lda simulate`, and DIR/replay.json and summary.txt (samples, steps, gaps, rate).
    Replay(crate::replay::Args),
}

/// The sample rate and horizon of the sensor analysis.
#[derive(clap::Args, Debug)]
struct AnalysisArgs {
    /// Sample rate of the sensors (Hz).
    #[arg(long, value_name = "HZ", default_value_t = 20_000.0)]
    sample_rate: f64,
    /// Horizon of drifts and random walks (s).
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    horizon: f64,
}

impl AnalysisArgs {
    fn options(&self) -> Result<lda_synth::diagnose::robustness::RobustnessOptions, String> {
        for (v, what) in [
            (self.sample_rate, "--sample-rate"),
            (self.horizon, "--horizon"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{what} {v}: must be a finite number > 0"));
            }
        }
        Ok(lda_synth::diagnose::robustness::RobustnessOptions {
            sample_rate: self.sample_rate,
            horizon_s: self.horizon,
            ..Default::default()
        })
    }
}

/// Code `lda derive --emit` prints.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum Emit {
    /// The module `lda_macros::observers!` expands to.
    Rust,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum Format {
    Text,
    Json,
}

/// Run the parsed command; `Err` is a message for the user and its exit status.
pub fn run(cli: Cli) -> Result<ExitCode, Failure> {
    match cli.command {
        Command::Derive {
            model,
            emit: Some(Emit::Rust),
            ..
        } => Ok(emit_rust(&model)?),
        Command::Derive {
            model,
            set,
            format,
            symbolic,
            emit: None,
        } => Ok(derive(&model, &set, format, symbolic)?),
        Command::Check {
            model,
            reference,
            format,
        } => Ok(check_cmd(&model, &reference, format)?),
        Command::Isolability { model, set, format } => Ok(isolability_cmd(&model, &set, format)?),
        Command::Gains {
            model,
            poles,
            from_gains,
            format,
        } => Ok(gains(&model, &poles, &from_gains, format)?),
        Command::Simulate {
            scenario,
            out,
            observers,
            trace_every,
            run,
        } => crate::run::simulate(&scenario, &out, observers, &run, trace_every),
        Command::Paper {
            out,
            models,
            trace_every,
            run,
        } => crate::run::paper(&models, &out, &run, trace_every),
        Command::Robustness {
            model,
            sensors,
            analysis,
            format,
        } => Ok(crate::robustness::command(
            &model,
            sensors.as_deref(),
            &analysis.options()?,
            format == Format::Json,
        )?),
        Command::Sensors {
            model,
            candidates,
            spec,
            target,
            sizes,
            scenario,
            analysis,
            format,
        } => {
            let args = crate::sensor_sets::Args {
                model: &model,
                candidates,
                spec: spec.as_deref(),
                target: &target,
                sizes: sizes.as_deref(),
                scenario: scenario.as_deref(),
                options: analysis.options()?,
                json: format == Format::Json,
            };
            Ok(crate::sensor_sets::command(&args)?)
        }
        Command::Campaign(args) => crate::campaign::run(&args),
        Command::Replay(args) => crate::replay::command(&args),
    }
}

fn parse_set(model: &Model, point: &mut Point, arg: &str) -> Result<(), String> {
    let (name, value) = arg
        .split_once('=')
        .ok_or_else(|| format!("--set {arg}: expected NAME=VALUE"))?;
    let (name, value) = (name.trim(), value.trim());
    if name.is_empty() {
        return Err(format!("--set {arg}: expected NAME=VALUE"));
    }
    if let Some(Symbol::Input(_)) = model.symbol(name) {
        return Err(format!(
            "--set {arg}: `{name}` is an input of {}; the observers do not depend on its value",
            model.file
        ));
    }
    let v: f64 = value
        .parse()
        .map_err(|_| format!("--set {arg}: `{value}` is not a number"))?;
    if let Some(Symbol::Expression(_)) = model.symbol(name) {
        return Err(format!(
            "--set {arg}: `{name}` is a named expression of {}; set the parameters, signals or states it depends on",
            model.file
        ));
    }
    point
        .set(name, v)
        .map_err(|kind| format!("--set {arg}: {kind} (model {})", model.file))
}

fn isolability_cmd(path: &Path, set: &[String], format: Format) -> Result<ExitCode, String> {
    let model = Model::from_file(path).map_err(|e| e.to_string())?;
    let mut point = model.default_point();
    for arg in set {
        parse_set(&model, &mut point, arg)?;
    }
    let out = crate::isolability::run(&model, &point, format == Format::Json)?;
    println!("{}", out.trim_end());
    Ok(ExitCode::SUCCESS)
}

fn json<T: serde::Serialize>(value: &T) -> Result<String, String> {
    serde_json::to_string_pretty(value).map_err(|e| format!("cannot write JSON: {e}"))
}

/// `lda derive MODEL --emit rust`: the macro's expansion, formatted.
fn emit_rust(path: &Path) -> Result<ExitCode, String> {
    let model = Model::from_file(path).map_err(|e| e.to_string())?;
    // As the macro: the model file's bytes are included, so that editing it rebuilds (there
    // is no file to include for standard input).
    let include_path = if lda_synth::input::is_stdin(path) {
        None
    } else {
        let full = std::fs::canonicalize(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Some(full.display().to_string())
    };
    let options = lda_synth::codegen::Options {
        include_path,
        ..Default::default()
    };
    let tokens = lda_synth::codegen::generate_model(&model, &options).map_err(|e| e.to_string())?;
    print!(
        "{}",
        lda_synth::codegen::render(&tokens).map_err(|e| e.to_string())?
    );
    Ok(ExitCode::SUCCESS)
}

fn derive(path: &Path, set: &[String], format: Format, symbolic: bool) -> Result<ExitCode, String> {
    let model = Model::from_file(path).map_err(|e| e.to_string())?;
    let mut point = model.default_point();
    for arg in set {
        parse_set(&model, &mut point, arg)?;
    }
    let analysis = Analysis::new(&model, point, Options::default()).map_err(|e| e.to_string())?;
    let design = Design::new(&analysis).map_err(|e| e.to_string())?;
    text::warn_misfits(&model, &design);
    let at = lda_synth::diagnose::robustness::At {
        point: analysis.point().clone(),
        inputs: model.inputs.iter().map(|u| u.value).collect(),
    };
    let opts = lda_synth::diagnose::robustness::RobustnessOptions::default();
    let robust = lda_synth::diagnose::robustness::robustness(&model, &design, &at, &opts);
    let report = DeriveReport::new(&analysis, Some(design), symbolic);
    match format {
        Format::Json => {
            let mut v =
                serde_json::to_value(&report).map_err(|e| format!("cannot write JSON: {e}"))?;
            if let (Some(obj), Ok(r)) = (v.as_object_mut(), &robust) {
                let r = serde_json::to_value(r).map_err(|e| format!("cannot write JSON: {e}"))?;
                obj.insert("robustness".into(), r);
            }
            println!("{}", json(&v)?);
        }
        Format::Text => {
            print!("{}", text::derive(&model, &report));
            print!("{}", crate::robustness::derive_section(&robust));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `FAULT=list` options as feedback overrides.
fn overrides(poles: &[String], gains: &[String]) -> Result<Vec<(String, FeedbackSpec)>, String> {
    let split = |opt: &str, arg: &str| -> Result<(String, String), String> {
        match arg.split_once('=') {
            Some((f, list)) if !f.trim().is_empty() => Ok((f.trim().to_string(), list.to_string())),
            _ => Err(format!(
                "{opt} {arg}: expected FAULT=LIST, e.g. d1=-90,-90,-90"
            )),
        }
    };
    let mut out: Vec<(String, FeedbackSpec)> = Vec::new();
    let mut given: Vec<(String, String)> = Vec::new();
    let mut once = |f: &str, what: String| match given.iter().find(|(g, _)| g == f) {
        Some((_, first)) => Err(format!(
            "{first} and {what}: two feedbacks for fault {f}; give one"
        )),
        None => {
            given.push((f.to_string(), what));
            Ok(())
        }
    };
    for arg in poles {
        let (f, list) = split("--poles", arg)?;
        once(&f, format!("--poles {arg}"))?;
        let p = feedback::parse_poles(&list).map_err(|e| format!("--poles {arg}: {e}"))?;
        out.push((f, FeedbackSpec::Poles(p)));
    }
    for arg in gains {
        let (f, list) = split("--from-gains", arg)?;
        once(&f, format!("--from-gains {arg}"))?;
        let g = feedback::parse_gains(&list).map_err(|e| format!("--from-gains {arg}: {e}"))?;
        out.push((f, FeedbackSpec::Gains(g)));
    }
    Ok(out)
}

fn gains(
    path: &Path,
    poles: &[String],
    from: &[String],
    format: Format,
) -> Result<ExitCode, String> {
    let model = Model::from_file(path).map_err(|e| e.to_string())?;
    let options = Options {
        feedback: overrides(poles, from)?,
        ..Default::default()
    };
    let analysis =
        Analysis::new(&model, model.default_point(), options).map_err(|e| e.to_string())?;
    let d = Design::new(&analysis).map_err(|e| e.to_string())?;
    text::warn_misfits(&model, &d);
    let report = GainsReport::new(&d);
    match format {
        Format::Json => {
            let mut v =
                serde_json::to_value(&report).map_err(|e| format!("cannot write JSON: {e}"))?;
            mark_poles(&mut v, &report);
            println!("{}", json(&v)?);
        }
        Format::Text => print!("{}", text::gains(&report)),
    }
    Ok(ExitCode::SUCCESS)
}

/// Beside each observer's `poles` in the JSON of `lda gains`: `pole_status`, one of
/// `stable`, `marginal` (on the imaginary axis, within [`text::MARGINAL_RTOL`]) or `unstable`
/// per pole, and `marginal`: whether any pole is on the imaginary axis.
fn mark_poles(v: &mut serde_json::Value, report: &GainsReport) {
    let Some(entries) = v.get_mut("observers").and_then(|o| o.as_array_mut()) else {
        return;
    };
    for (entry, o) in entries.iter_mut().zip(&report.observers) {
        let status: Vec<text::PoleStatus> = o
            .feedback
            .poles
            .iter()
            .map(|p| text::pole_status(*p))
            .collect();
        let marginal = status.contains(&text::PoleStatus::Marginal);
        if let Some(obj) = entry.as_object_mut() {
            obj.insert(
                "pole_status".into(),
                status.iter().map(|s| s.name()).collect::<Vec<_>>().into(),
            );
            obj.insert("marginal".into(), marginal.into());
        }
    }
}

fn check_cmd(model: &Path, reference: &Path, format: Format) -> Result<ExitCode, String> {
    if lda_synth::input::is_stdin(model) && lda_synth::input::is_stdin(reference) {
        return Err(
            "the model and the --reference file cannot both be `-` (standard input)".into(),
        );
    }
    let model = Model::from_file(model).map_err(|e| e.to_string())?;
    let reference = Reference::from_file(reference, &model).map_err(|e| e.to_string())?;
    let outcome = check::run(&model, &reference).map_err(|e| e.to_string())?;
    match format {
        Format::Json => println!("{}", json(&outcome)?),
        Format::Text => print!("{}", text::check(&outcome)),
    }
    Ok(if outcome.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
