//! Generates the servo observers twice, as `observers!` does: `servo` in `f64`, and
//! `servo_counted` with `Real = Counted` (every float literal wrapped in `Counted(…)`), so
//! that the same arithmetic runs through the operation-counting type of `src/main.rs`.

use lda_synth::codegen::{generate, render, Options};
use proc_macro2::{Delimiter, Group, Ident, Span, TokenStream, TokenTree};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?).join("../../../models/servo.json");
    println!("cargo::rerun-if-changed={}", model.display());
    let text = std::fs::read_to_string(&model)?;
    let plain = generate(&text, "models/servo.json", &Options::default())?;
    let counted = generate(
        &text,
        "models/servo.json",
        &Options {
            module: Some("servo_counted".into()),
            ..Options::default()
        },
    )?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("servo.rs"), render(&plain)?)?;
    std::fs::write(out.join("servo_counted.rs"), render(&counting(counted))?)?;
    Ok(())
}

/// `crate::Counted` for the type `f64`, `crate::Counted(x)` for every float literal `x`.
fn counting(tokens: TokenStream) -> TokenStream {
    let path = |span: Span| -> Vec<TokenTree> {
        let mut v: Vec<TokenTree> = "crate::Counted"
            .parse::<TokenStream>()
            .map(|t| t.into_iter().collect())
            .unwrap_or_default();
        if let Some(TokenTree::Ident(i)) = v.last_mut() {
            *i = Ident::new("Counted", span);
        }
        v
    };
    tokens
        .into_iter()
        .flat_map(|tt| match tt {
            TokenTree::Group(g) => {
                let mut n = Group::new(g.delimiter(), counting(g.stream()));
                n.set_span(g.span());
                vec![TokenTree::Group(n)]
            }
            TokenTree::Ident(i) if i == "f64" => path(i.span()),
            TokenTree::Literal(l) if is_float(&l.to_string()) => {
                let mut v = path(l.span());
                let inner: TokenStream = std::iter::once(TokenTree::Literal(l)).collect();
                v.push(TokenTree::Group(Group::new(Delimiter::Parenthesis, inner)));
                v
            }
            other => vec![other],
        })
        .collect()
}

fn is_float(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_digit())
        && s.contains(['.', 'e', 'E'])
        && !s.starts_with("0x")
        && s.parse::<f64>().is_ok()
}
