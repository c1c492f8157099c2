//! `observers!`: placeholder, filled in by the macro work.
#![deny(missing_docs)]
use proc_macro::TokenStream;

/// Placeholder.
#[proc_macro]
pub fn observers(_input: TokenStream) -> TokenStream {
    TokenStream::new()
}
