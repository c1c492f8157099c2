//! The model file as written (the schema of `models/README.md`), before validation: what
//! serde reads, every name and expression still unchecked.

use indexmap::IndexMap;
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub source: String,
    pub states: Vec<Variable>,
    #[serde(default)]
    pub inputs: Vec<Variable>,
    pub outputs: Vec<String>,
    #[serde(rename = "C", default)]
    pub c: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    pub parameters: IndexMap<String, Quantity>,
    #[serde(default)]
    pub signals: IndexMap<String, Quantity>,
    #[serde(default)]
    pub expressions: IndexMap<String, Named>,
    #[serde(rename = "F")]
    pub f: Vec<Vec<Entry>>,
    #[serde(rename = "G", default)]
    pub g: Vec<Vec<Entry>>,
    #[serde(rename = "B", default)]
    pub b: Option<Vec<Entry>>,
    pub faults: Vec<Fault>,
    #[serde(default)]
    pub unknown_inputs: Vec<Disturbance>,
    #[serde(default)]
    pub isolation: Vec<Residual>,
    #[serde(default)]
    pub notes: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Residual {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub blind: Vec<String>,
    #[serde(default)]
    pub outputs: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variable {
    pub name: String,
    #[serde(default)]
    pub unit: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub value: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quantity {
    pub value: f64,
    #[serde(default)]
    pub unit: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub note: String,
    #[serde(default)]
    pub derivative: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Named {
    pub expr: Entry,
    #[serde(default)]
    pub unit: String,
    #[serde(default)]
    pub description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub enters: Option<String>,
    #[serde(default)]
    pub column: Option<Vec<Entry>>,
    #[serde(default)]
    pub sensor: Option<String>,
    #[serde(default)]
    pub outputs: Option<Vec<String>>,
    pub size: String,
    #[serde(default)]
    pub unit: String,
    pub regressor: Entry,
    #[serde(default)]
    pub poles: Option<Vec<Entry>>,
    #[serde(default)]
    pub gains: Option<Vec<f64>>,
    #[serde(default)]
    pub excitation: Option<Entry>,
    #[serde(default)]
    pub min_excitation: Option<f64>,
    #[serde(default)]
    pub hold_s: Option<f64>,
    #[serde(default)]
    pub identification: Option<String>,
    #[serde(default)]
    pub tracking_s: Option<f64>,
    #[serde(default)]
    pub nuisances: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub enters: Option<String>,
    #[serde(default)]
    pub column: Option<Vec<Entry>>,
}

/// A matrix entry: a JSON number or an expression string.
#[derive(Deserialize, Clone, Debug)]
#[serde(try_from = "serde_json::Value")]
pub struct Entry(pub String);

impl TryFrom<serde_json::Value> for Entry {
    type Error = String;
    fn try_from(v: serde_json::Value) -> Result<Self, String> {
        match v {
            serde_json::Value::Number(n) => Ok(Entry(n.to_string())),
            serde_json::Value::String(s) => Ok(Entry(s)),
            other => Err(format!(
                "expected a number or an expression string, found {other}"
            )),
        }
    }
}
