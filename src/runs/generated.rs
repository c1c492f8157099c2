//! The servo observers compiled into this binary by `lda_macros::observers!` from
//! `models/servo.json` (the three variants), as banks for the run loop
//! ([`super::Observers::Generated`]).

use crate::failure::Failure;
use lda_runtime::observe::bank::{generated, VariantBank};
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

mod exact {
    lda_macros::observers!("models/servo.json", module = servo);
}

mod frozen {
    lda_macros::observers!("models/servo.json", correction = false, module = servo);
}

mod drift_free {
    lda_macros::observers!(
        "models/servo.json",
        identification = drift_free,
        module = servo
    );
}

/// The design of the model the generated code was compiled from.
fn compiled_design() -> Result<Design, Failure> {
    let text = String::from_utf8_lossy(exact::servo::MODEL_SOURCE);
    let model = Model::from_json_str(&text, exact::servo::MODEL_FILE).map_err(Failure::input)?;
    let analysis = Analysis::of(&model).map_err(Failure::input)?;
    Design::new(&analysis).map_err(Failure::input)
}

/// The generated banks for the scenario's variants, if the scenario's model designs the
/// same observers as the model compiled in and its discretisation matches.
pub fn banks(s: &Scenario, runtime: &Design) -> Result<Vec<VariantBank>, Failure> {
    let substeps = (s.observer_substeps, s.file.as_str(), "observer_substeps");
    banks_for(&s.variants, substeps, &s.model, runtime)
}

/// The generated banks of `variants` for the model at `model` whose observers are
/// `runtime`; `substeps`: the observer substeps asked for, where they were asked (a file or
/// an option) and by what name, for the message that refuses them.
pub fn banks_for(
    variants: &[Variant],
    substeps: (usize, &str, &str),
    model: &Path,
    runtime: &Design,
) -> Result<Vec<VariantBank>, Failure> {
    if compiled_design()? != *runtime {
        return Err(Failure::Input(format!(
            "--observers generated: this binary's observers were compiled from {}, and the \
             observers of {} differ from them; use --observers runtime (or rebuild after \
             editing {})",
            exact::servo::MODEL_FILE,
            model.display(),
            exact::servo::MODEL_FILE
        )));
    }
    let (n, place, name) = substeps;
    if n != exact::servo::SUBSTEPS {
        return Err(Failure::Input(format!(
            "--observers generated: {place}: {name} is {n}, the generated observers take {}; use --observers runtime",
            exact::servo::SUBSTEPS
        )));
    }
    Ok(variants
        .iter()
        .map(|&v| match v {
            Variant::Exact => generated::<exact::servo::Cores>(v),
            Variant::Frozen => generated::<frozen::servo::Cores>(v),
            Variant::DriftFree => generated::<drift_free::servo::Cores>(v),
        })
        .collect())
}
