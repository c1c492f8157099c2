//! The arguments of `observers!`: a path literal, then `name = value` or `name(...)` options.

use lda_synth::codegen::{Float, Options};
use lda_synth::model::feedback::{parse_gains, parse_poles, FeedbackSpec};
use syn::ext::IdentExt;
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{Ident, LitStr, Token};

/// Every option, in the order the documentation lists them.
const OPTIONS: &str = "`poles(FAULT = \"P1,P2,…\", …)`, `gains(FAULT = \"T0,…\", …)`, \
                       `float = f32|f64`, `substeps = N`, `correction = true|false`, \
                       `identification = divide|drift_free`, `module = NAME`";

/// The parsed macro input.
pub struct Args {
    /// The model file as written.
    pub path: LitStr,
    /// The generator options (without `include_path`, which the caller sets).
    pub options: Options,
}

impl Parse for Args {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        if input.is_empty() {
            return Err(input.error(format!(
                "expected the path of a model file, e.g. `observers!(\"models/servo.json\")`, \
                 optionally followed by options: {OPTIONS}"
            )));
        }
        let path: LitStr = input.parse()?;
        let mut options = Options::default();
        let mut seen: Vec<String> = Vec::new();
        let mut faults: Vec<String> = Vec::new();
        while !input.is_empty() {
            input.parse::<Token![,]>()?;
            if input.is_empty() {
                break; // trailing comma
            }
            let name: Ident = input.call(Ident::parse_any)?;
            let key = name.to_string();
            if seen.contains(&key) {
                return Err(syn::Error::new(
                    name.span(),
                    format!("duplicate option `{key}`"),
                ));
            }
            match key.as_str() {
                "poles" | "gains" => {
                    if !input.peek(syn::token::Paren) {
                        return Err(input.error(format!(
                            "expected `{key}(FAULT = \"…\", …)`, e.g. `{key}(d1 = \"{}\")`",
                            if key == "poles" {
                                "-90,-90,-90"
                            } else {
                                "1.372e-6,3.704e-4,0.033"
                            }
                        )));
                    }
                    let content;
                    syn::parenthesized!(content in input);
                    let items = Punctuated::<FaultList, Token![,]>::parse_terminated(&content)?;
                    if items.is_empty() {
                        return Err(syn::Error::new(
                            name.span(),
                            format!("`{key}(...)` needs at least one `FAULT = \"…\"`"),
                        ));
                    }
                    for item in items {
                        let fault = item.fault.to_string();
                        if faults.contains(&fault) {
                            return Err(syn::Error::new(
                                item.fault.span(),
                                format!("fault `{fault}` is given poles or gains more than once"),
                            ));
                        }
                        let list = item.list.value();
                        let prefix = format!("{key} {fault}={list}");
                        let ov = if key == "poles" {
                            parse_poles(&list).map(FeedbackSpec::Poles)
                        } else {
                            parse_gains(&list).map(FeedbackSpec::Gains)
                        }
                        .map_err(|e| syn::Error::new(item.list.span(), format!("{prefix}: {e}")))?;
                        faults.push(fault.clone());
                        options.feedback.push((fault, ov));
                    }
                }
                "float" => {
                    input.parse::<Token![=]>()?;
                    let v: Ident = input.call(Ident::parse_any).map_err(|e| {
                        syn::Error::new(e.span(), "expected `f32` or `f64` for `float`")
                    })?;
                    options.float = match v.to_string().as_str() {
                        "f32" => Float::F32,
                        "f64" => Float::F64,
                        other => {
                            return Err(syn::Error::new(
                                v.span(),
                                format!("expected `f32` or `f64` for `float`, found `{other}`"),
                            ))
                        }
                    };
                }
                "substeps" => {
                    input.parse::<Token![=]>()?;
                    let v: syn::LitInt = input.parse().map_err(|e| {
                        syn::Error::new(
                            e.span(),
                            "expected an integer ≥ 1 for `substeps` (RK4 steps per sample interval)",
                        )
                    })?;
                    let n: usize = v.base10_parse()?;
                    if n == 0 {
                        return Err(syn::Error::new(
                            v.span(),
                            "`substeps` must be at least 1 (RK4 steps per sample interval)",
                        ));
                    }
                    options.substeps = n;
                }
                "correction" => {
                    input.parse::<Token![=]>()?;
                    let v: syn::LitBool = input.parse().map_err(|e| {
                        syn::Error::new(e.span(), "expected `true` or `false` for `correction`")
                    })?;
                    options.correction = v.value;
                }
                "identification" => {
                    input.parse::<Token![=]>()?;
                    let v: Ident = input.call(Ident::parse_any).map_err(|e| {
                        syn::Error::new(
                            e.span(),
                            "expected `divide` or `drift_free` for `identification`",
                        )
                    })?;
                    options.drift_free = match v.to_string().as_str() {
                        "drift_free" => true,
                        "divide" => false,
                        other => {
                            return Err(syn::Error::new(
                                v.span(),
                                format!("expected `divide` or `drift_free` for `identification`, found `{other}`"),
                            ))
                        }
                    };
                }
                "module" => {
                    input.parse::<Token![=]>()?;
                    let v: Ident = input.parse().map_err(|e| {
                        syn::Error::new(
                            e.span(),
                            "expected a module name (an identifier) for `module`",
                        )
                    })?;
                    options.module = Some(v.to_string());
                }
                _ => {
                    return Err(syn::Error::new(
                        name.span(),
                        format!("unknown option `{key}`; the options are {OPTIONS}"),
                    ))
                }
            }
            seen.push(key);
        }
        Ok(Args { path, options })
    }
}

/// `FAULT = "list"` inside `poles(...)` or `gains(...)`.
struct FaultList {
    fault: Ident,
    list: LitStr,
}

impl Parse for FaultList {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let fault: Ident = input.call(Ident::parse_any)?;
        input.parse::<Token![=]>()?;
        let list: LitStr = input.parse().map_err(|e| {
            syn::Error::new(
                e.span(),
                format!("expected a string for fault `{fault}`, e.g. `{fault} = \"-90,-90,-90\"`"),
            )
        })?;
        Ok(FaultList { fault, list })
    }
}
