//! Command-line arguments (clap) and the dispatch to the [`crate::commands`] they run.

use crate::commands::{self, AnalysisArgs, Format};
use crate::failure::Failure;
use crate::runs::{Observers, RunArgs};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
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
run Monte Carlo `campaign`s, and `replay` the observers over a recorded log; `glossary` \
explains the terms they print.";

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
(SIGINT/SIGTERM: the output folder is left as it was).

The terms the outputs print (N, Φ, F*, v, f_v, admissible, held, rms_rel, …): `lda glossary`.";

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
        #[arg(long, value_enum, default_value_t = Observers::Runtime)]
        observers: Observers,
        /// Write every N-th recorded sample to trace.csv (the first included); the metrics,
        /// figures and summary still come from every recorded sample, unchanged by N.
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        trace_every: u32,
        #[command(flatten)]
        run: RunArgs,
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
        #[arg(long, value_name = "N", default_value_t = commands::paper::TRACE_EVERY, value_parser = clap::value_parser!(u32).range(1..))]
        trace_every: u32,
        #[command(flatten)]
        run: RunArgs,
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
        /// A scenario whose fault schedule gives the sizes (--sizes wins), whose sensors are
        /// the spec without --spec, and along whose run (at its sample rate, its controller
        /// reading the sensors) the set of the model's own outputs is predicted.
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
        /// The most candidate sets to derive (n candidates give 2ⁿ − 1); more are refused.
        #[arg(long, value_name = "N", default_value_t = lda_runtime::predict::sensor_sets::DEFAULT_MAX_SETS)]
        max_sets: usize,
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
    #[command(long_about = commands::campaign::ABOUT)]
    Campaign(commands::campaign::CampaignArgs),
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
    Replay(commands::replay::ReplayArgs),
    /// The terms the outputs print: N, Φ, F*, M*, the chain row v and f_v, admissible and
    /// annihilated terms, the feedback, regressor, excitation and held samples, the variants
    /// (exact, frozen, drift-free), every metric and the sensor results.
    Glossary {
        /// Print only the entries whose term contains this (any case), e.g. `f_v`, `held`.
        term: Option<String>,
    },
}

/// Code `lda derive --emit` prints.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum Emit {
    /// The module `lda_macros::observers!` expands to.
    Rust,
}

impl Cli {
    /// Whether the command stages an output folder and checks for a stop between its pieces
    /// of work ([`crate::failure::checkpoint`]); the others end at the first signal.
    pub fn checks_for_a_stop(&self) -> bool {
        matches!(
            self.command,
            Command::Simulate { .. }
                | Command::Paper { .. }
                | Command::Campaign(_)
                | Command::Replay(_)
        )
    }
}

/// Run the parsed command; `Err` is a message for the user and its exit status.
pub fn run(cli: Cli) -> Result<ExitCode, Failure> {
    match cli.command {
        Command::Derive {
            model,
            emit: Some(Emit::Rust),
            ..
        } => commands::derive::emit_rust(&model),
        Command::Derive {
            model,
            set,
            format,
            symbolic,
            emit: None,
        } => commands::derive::run(&model, &set, format, symbolic),
        Command::Check {
            model,
            reference,
            format,
        } => commands::check::run(&model, &reference, format),
        Command::Isolability { model, set, format } => {
            commands::isolability::run(&model, &set, format)
        }
        Command::Gains {
            model,
            poles,
            from_gains,
            format,
        } => commands::gains::run(&model, &poles, &from_gains, format),
        Command::Simulate {
            scenario,
            out,
            observers,
            trace_every,
            run,
        } => commands::simulate::run(&scenario, &out, observers, &run, trace_every),
        Command::Paper {
            out,
            models,
            trace_every,
            run,
        } => commands::paper::run(&models, &out, &run, trace_every),
        Command::Robustness {
            model,
            sensors,
            analysis,
            format,
        } => commands::robustness::run(&model, sensors.as_deref(), &analysis, format),
        Command::Sensors {
            model,
            candidates,
            spec,
            target,
            sizes,
            scenario,
            max_sets,
            analysis,
            format,
        } => commands::sensors::run(&commands::sensors::Args {
            model: &model,
            candidates,
            spec: spec.as_deref(),
            target: &target,
            sizes: sizes.as_deref(),
            scenario: scenario.as_deref(),
            max_sets,
            options: analysis.options()?,
            rate_given: analysis.rate_given(),
            format,
        }),
        Command::Campaign(args) => commands::campaign::run(&args),
        Command::Replay(args) => commands::replay::run(&args),
        Command::Glossary { term } => commands::glossary::run(term.as_deref()),
    }
}
