//! What people see on the console: the progress of runs ([`progress`]: the [`Console`] a
//! command creates and hands to what prints) and the text views of every command, one
//! file each. Every number in them is written by the laws of
//! [`lda_runtime::out::format`]; JSON stays numeric.
//!
//! The views take the libraries' values and return text: [`derive`],
//! [`gains`], [`check`], [`isolability`] (its JSON too), [`robustness`], [`sensors`],
//! [`run_summary`] (`lda simulate`, `lda paper`, `summary.txt`), [`campaign`] and
//! [`replay`]; [`poles`] says where a pole lies, [`layout`] lays matrices out.

pub mod campaign;
pub mod check;
pub mod derive;
pub mod gains;
pub mod isolability;
pub mod layout;
pub mod poles;
pub mod progress;
pub mod replay;
pub mod robustness;
pub mod run_summary;
pub mod sensors;

pub use progress::Console;
