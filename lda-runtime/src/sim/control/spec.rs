//! The one place that names the kinds of controller: a scenario's `$.controller` read into
//! a [`ControllerSpec`], and the controller it builds for a model.

use super::controller::{Controller, ControllerError, Kind, RawController, SpecError};
use super::expressions::ExpressionsSpec;
use super::servo::{Servo, ServoGains};
use lda_synth::Model;

/// The controller of a scenario, as configured.
#[derive(Debug, Clone)]
pub enum ControllerSpec {
    /// The cascade servo of section 5 (`"kind": "servo"` or no `kind`).
    Servo(ServoGains),
    /// `open_loop` or `expressions`.
    Expressions(ExpressionsSpec),
}

impl ControllerSpec {
    /// The controller for `model`, run every `dt` seconds.
    ///
    /// # Errors
    /// The model lacks what the controller reads.
    pub fn build(
        &self,
        model: &Model,
        dt: f64,
    ) -> Result<Box<dyn Controller + Send>, ControllerError> {
        match self {
            ControllerSpec::Servo(g) => Ok(Box::new(Servo::new(model, g)?)),
            ControllerSpec::Expressions(s) => Ok(Box::new(s.build(model, dt)?)),
        }
    }

    /// The kind, as written in files.
    pub fn kind(&self) -> &'static str {
        match self {
            ControllerSpec::Servo(_) => "servo",
            ControllerSpec::Expressions(s) if s.open_loop => "open_loop",
            ControllerSpec::Expressions(_) => "expressions",
        }
    }
}

impl RawController {
    /// The validated spec: the fields fit the kind, expressions parse.
    ///
    /// # Errors
    /// The path below `$.controller`, the message and, in an expression, the column.
    pub fn spec(self) -> Result<ControllerSpec, SpecError> {
        let kind = self.kind.unwrap_or(Kind::Servo);
        self.only_fields_of(kind)?;
        match kind {
            Kind::Servo => {
                let missing = |f: &str| {
                    let m = format!("missing field `{f}` (the servo controller needs reference, reference_dot, reference_ddot, kp, kd and kc)");
                    (String::new(), m, None)
                };
                let need = |v: Option<String>, f: &str| v.ok_or_else(|| missing(f));
                let num = |v: Option<f64>, f: &str| v.ok_or_else(|| missing(f));
                let gains = ServoGains {
                    reference: need(self.reference, "reference")?,
                    reference_dot: need(self.reference_dot, "reference_dot")?,
                    reference_ddot: need(self.reference_ddot, "reference_ddot")?,
                    kp: num(self.kp, "kp")?,
                    kd: num(self.kd, "kd")?,
                    kc: num(self.kc, "kc")?,
                };
                gains
                    .validate()
                    .map_err(|(f, m, c)| (format!(".{f}"), m, c))?;
                Ok(ControllerSpec::Servo(gains))
            }
            Kind::OpenLoop | Kind::Expressions => Ok(ControllerSpec::Expressions(
                ExpressionsSpec::parse(self, kind == Kind::OpenLoop)?,
            )),
        }
    }

    /// Fields of another kind are refused, naming the kind they belong to.
    fn only_fields_of(&self, kind: Kind) -> Result<(), SpecError> {
        use Kind::*;
        let fields: [(&str, bool, &[Kind]); 11] = [
            ("reference", self.reference.is_some(), &[Servo]),
            ("reference_dot", self.reference_dot.is_some(), &[Servo]),
            ("reference_ddot", self.reference_ddot.is_some(), &[Servo]),
            ("kp", self.kp.is_some(), &[Servo]),
            ("kd", self.kd.is_some(), &[Servo]),
            ("kc", self.kc.is_some(), &[Servo]),
            (
                "constants",
                !self.constants.is_empty(),
                &[OpenLoop, Expressions],
            ),
            (
                "references",
                !self.references.is_empty(),
                &[OpenLoop, Expressions],
            ),
            ("u", !self.u.is_empty(), &[OpenLoop, Expressions]),
            ("states", !self.states.is_empty(), &[Expressions]),
            ("values", !self.values.is_empty(), &[Expressions]),
        ];
        let wrong = fields
            .iter()
            .find(|(_, given, owners)| *given && !owners.contains(&kind));
        match wrong {
            None => Ok(()),
            Some((f, _, owners)) => {
                let names: Vec<&str> = owners.iter().map(|k| k.name()).collect();
                Err((
                    format!(".{f}"),
                    format!(
                        "is a field of a controller of kind {}, not of kind {}",
                        names.join(" or "),
                        kind.name()
                    ),
                    None,
                ))
            }
        }
    }
}
