//! The structure-aware fuzzer of the readers (models, reference files, scenarios,
//! expressions): valid inputs drawn from each file kind's grammar, mutations that break one
//! rule in a known place, the corpus of seed files, and the harness that runs one case under
//! `catch_unwind` and a deadline. The fuzz test itself (its proptest runners) is the root
//! package's `fuzz` test module; a longer campaign runs there on purpose. The command fuzzer
//! (`commands.rs` runs and classifies, `cmd_inputs.rs` and `cmd_logs.rs` make the cases)
//! runs the `lda` binary on mutated mappings, logs, campaigns, sensor specs and models.

pub mod case;
pub mod cmd_inputs;
pub mod cmd_logs;
pub mod commands;
pub mod corpus;
pub mod expr_gen;
pub mod grammar;
pub mod harness;
pub mod json;
pub mod model_gen;
pub mod model_mut;
pub mod mutate;
pub mod readers;
pub mod reference_gen;
pub mod scenario_gen;
