//! # lda-macros
//!
//! `observers!` turns a model file into its LDA fault-identification observers at compile
//! time: one specialised, allocation-free observer type per fault and a bank that runs them
//! all. The emitted code is the model's arithmetic (straight-line closed forms, parameters
//! folded); the stepping, the sample window, RK4 and the identification law come from the
//! `no_std` crate `lda-kernel`, so it builds for `no_std` targets. The macro is a thin shell
//! over [`lda_synth::codegen::generate`]; `lda derive --emit rust` prints the same code.
//!
//! The calling crate adds the kernel to its dependencies:
//!
//! ```toml
//! [dependencies]
//! lda-macros = { path = "…/lda-macros" }
//! lda-kernel = { path = "…/lda-runtime/kernel" }
//! ```
//!
//! Every generated bank (`servo::Bank`, and `servo::D1` … for one observer each) is an
//! `lda_kernel::Bank`, so it also implements `lda_kernel::ObserverBank`, the interface the
//! generic runtime implements too.
//!
//! ```ignore
//! // The observers of models/servo.json, with the model file's poles and gains.
//! lda_macros::observers!("models/servo.json");
//!
//! // Single precision, two RK4 steps per sample, other poles for d1 and d2, a gain for d3,
//! // in the module `servo_f32`.
//! lda_macros::observers!(
//!     "models/servo.json",
//!     poles(d1 = "-90,-90,-90", d2 = "-50+20i,-50-20i"),
//!     gains(d3 = "100"),
//!     float = f32,
//!     substeps = 2,
//!     module = servo_f32,
//! );
//!
//! // The paper's frozen-coefficient observers, without the Φ̇x correction.
//! lda_macros::observers!("models/servo.json", correction = false, module = servo_frozen);
//! ```
//!
//! ## The generated module
//!
//! The module (`servo` above) documents its own contract, from the model file: rustdoc of the
//! calling crate shows it, and `lda derive MODEL --emit rust` prints it. In short:
//!
//! - **Order and units.** `Bank::step(&y, &u, &signals, dt)` takes the outputs `y`
//!   (`[Real; NY]`, in the order of `OUTPUTS`), the inputs `u` (`[Real; NU]`, `INPUTS`) and
//!   the exogenous signals ρ (`[Real; NR]`, `SIGNALS`); `Bank::with_state` takes a state
//!   estimate `x0` (`[Real; NX]`, `STATES`). `OUTPUT_UNITS`, `INPUT_UNITS`, `SIGNAL_UNITS`,
//!   `STATE_UNITS` give their units and `FAULT_UNITS` those of each estimate's `size`, as the
//!   model file gives them ("unspecified" where it gives none). For the servo: y = (`a_g` rad,
//!   `a_m_dot` rad/s, `I` A), u = (`u` V), ρ = (`q1` rad, `q1_dot` rad/s, `q3` rad, `q3_dot`
//!   rad/s, `q3_ddot` rad/s²).
//! - **Every signal is supplied**, derivatives included: the observers read the declared
//!   derivatives (the servo's `q3_ddot`, the acceleration of joint 3) and never differentiate
//!   a signal themselves.
//! - **Latency.** An estimate comes `LATENCY` (= `lda_kernel::LATENCY`, 3) samples late: the
//!   k-th step after `Bank::new` returns the estimates at sample max(0, k − 3); the first three
//!   steps repeat those of the first sample.
//! - **Start-up and holds.** Every `size` starts at 0 and is held, with `excited == false`,
//!   while its fault's excitation is below `min_excitation`, for `hold_s` after, and where the
//!   division is not finite. `Bank::new` starts the states no output measures at 0; where the
//!   true state is known, `Bank::with_state` avoids the start-up transient.
//! - **dt** is the time since the previous sample in seconds, positive and finite; RK4 takes
//!   `SUBSTEPS` steps of `dt/SUBSTEPS` per sample, which must resolve the fastest closed-loop
//!   pole (the module doc gives the bound).
//!
//! ## A firmware loop
//!
//! The bank is `Copy`, holds no heap and takes fixed-size arrays: a sample interrupt calls
//! `step` once per sample. Here on 300 samples (15 ms at 20 kHz) recorded from a fault-free run
//! of the servo (`lda simulate` of `paper-constant` without its faults), the signals of the
//! other joints computed from their known trajectories:
//!
//! ```
//! // The path is relative to the calling crate's manifest directory.
//! lda_macros::observers!("../models/servo.json");
//!
//! use servo::{Bank, Estimate, FAULTS, FAULT_UNITS, LATENCY, NF, NR, NU, NX, NY};
//! use std::error::Error;
//!
//! /// t, then y = (a_g, a_m_dot, I), then u: one sample a line.
//! const LOG: &str = include_str!(concat!(
//!     env!("CARGO_MANIFEST_DIR"),
//!     "/tests/servo_fault_free.csv"
//! ));
//! /// The sample interval of the log (20 kHz), fixed as a timer interrupt's.
//! const DT: f64 = 5e-5;
//!
//! /// The signals at t, in the order of `servo::SIGNALS`: q1 = sin 0.2t, q1_dot, q3 = sin t,
//! /// q3_dot and the acceleration q3_ddot, which must be supplied too.
//! fn signals(t: f64) -> [f64; NR] {
//!     [(0.2 * t).sin(), 0.2 * (0.2 * t).cos(), t.sin(), t.cos(), -t.sin()]
//! }
//!
//! fn sample(line: &str) -> Result<([f64; NY], [f64; NU]), Box<dyn Error>> {
//!     let v = line
//!         .split(',')
//!         .map(str::parse)
//!         .collect::<Result<Vec<f64>, _>>()?;
//!     match v[..] {
//!         [_t, a_g, a_m_dot, i, u] => Ok(([a_g, a_m_dot, i], [u])),
//!         _ => Err(format!("expected 5 columns: {line}").into()),
//!     }
//! }
//!
//! fn main() -> Result<(), Box<dyn Error>> {
//!     assert_eq!(servo::SIGNALS[4], "q3_ddot");
//!     assert_eq!(servo::SIGNAL_UNITS[4], "rad/s²");
//!     let mut lines = LOG.lines().skip(1);
//!     let (y, u) = sample(lines.next().ok_or("empty log")?)?;
//!     // The run's initial state (a_g_dot and a_m are not measured: `Bank::new` would start
//!     // them at 0), in the order of servo::STATES.
//!     let x0: [f64; NX] = [0.0, 0.5, 0.0, 50.0, 6.8];
//!     let mut bank = Bank::with_state(0.0, &y, &u, &signals(0.0), &x0);
//!     let mut steps = 0;
//!     for (k, line) in (1..).zip(lines) {
//!         let (y, u) = sample(line)?;
//!         let t = k as f64 * DT;
//!         // What the interrupt calls: the estimates of sample k − LATENCY.
//!         let estimates: [Estimate; NF] = bank.step(&y, &u, &signals(t), DT);
//!         for ((e, fault), unit) in estimates.iter().zip(FAULTS).zip(FAULT_UNITS) {
//!             // Fault free and excited (every speed and the current are far from 0): each
//!             // size is computed, and stays near 0 (the paper's faults are 0.02 N·m, 0.2 Ω).
//!             assert!(e.excited, "{fault} held at step {k}");
//!             assert!(e.size.abs() < 1e-5, "{fault} = {} {unit} at step {k}", e.size);
//!         }
//!         steps += 1;
//!     }
//!     assert!(steps > LATENCY && steps == 299);
//!     Ok(())
//! }
//! ```
//!
//! ## Arguments
//!
//! The first argument is the model file, relative to the calling crate's manifest directory
//! (`CARGO_MANIFEST_DIR`; the variable `LDA_MANIFEST_DIR`, when set, takes its place — the
//! UI tests use it). The options follow, separated by commas, each at most once:
//!
//! | option | meaning | default |
//! |---|---|---|
//! | `poles(FAULT = "P1,P2,…", …)` | closed-loop poles per fault (as `lda gains --poles`) | the model file's |
//! | `gains(FAULT = "T0,…", …)` | gains T₀ … T_v per fault (as `lda gains --from-gains`) | the model file's |
//! | `float = f32` / `f64` | floating-point type of the emitted code | `f64` |
//! | `substeps = N` | RK4 steps per sample interval, N ≥ 1 | `1` |
//! | `correction = true` / `false` | emit the Φ̇x correction, or the paper's frozen observer | `true` |
//! | `identification = divide` / `drift_free` | every fault by the drift-free law (`lda_kernel::drift`: the size jointly with the constant nuisance of drifting sensor biases; k + 1 more states per nuisance, fixed sizes), or each by its model file's `identification` | `divide` |
//! | `module = NAME` | name of the emitted module | the model's name |
//!
//! ## Errors
//!
//! A malformed argument is reported at the offending token. A model file that cannot be
//! read or is invalid, a fault without an observer, overrides that do not fit the design —
//! everything `lda derive` would reject — is reported at the path literal, with the message
//! `lda derive` prints for the same file. Editing the model file rebuilds the caller.
#![deny(missing_docs)]

mod args;

use proc_macro::TokenStream;
use std::path::{Path, PathBuf};

/// The observers of a model file as a module; see the [crate documentation](crate).
#[proc_macro]
pub fn observers(input: TokenStream) -> TokenStream {
    let args::Args { path, mut options } = syn::parse_macro_input!(input as args::Args);
    let file = path.value();
    let (full, base) = resolve(&file);
    // Read as `lda derive` reads (regular files only, size limit), named as written.
    let text = match lda_synth::input::read_text(&full, lda_synth::InputLimits::default()) {
        Ok(text) => text,
        Err(mut e) => {
            let looked = searched(&file, &full, &base);
            e.location.file = file;
            return error(&path, format!("{e}\n{looked}"));
        }
    };
    let full = std::fs::canonicalize(&full).unwrap_or(full);
    options.include_path = Some(full.display().to_string());
    match lda_synth::codegen::generate(&text, &file, &options) {
        Ok(tokens) => tokens.into(),
        Err(e) => error(&path, e),
    }
}

/// The directory a relative model path is read against, and the variable that named it.
struct Base {
    var: Option<&'static str>,
    dir: PathBuf,
}

/// `file` against `LDA_MANIFEST_DIR`, else `CARGO_MANIFEST_DIR` (absolute paths stay), and
/// the base it was joined to.
fn resolve(file: &str) -> (PathBuf, Base) {
    let base = ["LDA_MANIFEST_DIR", "CARGO_MANIFEST_DIR"]
        .into_iter()
        .find_map(|var| {
            std::env::var_os(var).map(|dir| Base {
                var: Some(var),
                dir: PathBuf::from(dir),
            })
        })
        .unwrap_or(Base {
            var: None,
            dir: PathBuf::new(),
        });
    (base.dir.join(Path::new(file)), base)
}

/// Where the model file `file`, read as `full`, was looked for.
fn searched(file: &str, full: &Path, base: &Base) -> String {
    let dir = full.parent().unwrap_or(Path::new(""));
    let against = match base.var {
        _ if Path::new(file).is_absolute() => " (an absolute path)".to_string(),
        Some(var) => format!(": the path is relative to {var} = `{}`", base.dir.display()),
        None => ": the path is relative to the compiler's working directory (neither \
                 LDA_MANIFEST_DIR nor CARGO_MANIFEST_DIR is set)"
            .to_string(),
    };
    format!(
        "looked in the directory `{}` for `{}`{against}",
        dir.display(),
        full.display()
    )
}

fn error(path: &syn::LitStr, msg: impl std::fmt::Display) -> TokenStream {
    syn::Error::new(path.span(), msg)
        .into_compile_error()
        .into()
}
