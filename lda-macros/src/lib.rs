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
    let full = resolve(&file);
    // Read as `lda derive` reads (regular files only, size limit), named as written.
    let text = match lda_synth::input::read_text(&full, lda_synth::InputLimits::default()) {
        Ok(text) => text,
        Err(mut e) => {
            e.location.file = file;
            return error(&path, e);
        }
    };
    let full = std::fs::canonicalize(&full).unwrap_or(full);
    options.include_path = Some(full.display().to_string());
    match lda_synth::codegen::generate(&text, &file, &options) {
        Ok(tokens) => tokens.into(),
        Err(e) => error(&path, e),
    }
}

/// `file` against `LDA_MANIFEST_DIR`, else `CARGO_MANIFEST_DIR` (absolute paths stay).
fn resolve(file: &str) -> PathBuf {
    let base = std::env::var_os("LDA_MANIFEST_DIR")
        .or_else(|| std::env::var_os("CARGO_MANIFEST_DIR"))
        .map(PathBuf::from)
        .unwrap_or_default();
    base.join(Path::new(file))
}

fn error(path: &syn::LitStr, msg: impl std::fmt::Display) -> TokenStream {
    syn::Error::new(path.span(), msg)
        .into_compile_error()
        .into()
}
