//! The integration tests of the `lda` command line and of the observers compiled into it,
//! end to end, one binary: a module per command (`derive`, `isolability`, `check`,
//! `simulate`, `paper`, `robustness` and `sensors`, `campaign`), the generated observers
//! against the runtime (`generated`), and what cuts across every command: bad input
//! (`errors`), hostile input and runs (`hostile`), the grammar fuzzer of the readers
//! (`fuzz`), the console (`console`) and the documentation's examples (`docs`). `cli` runs
//! the binary. The zero-allocation tests are `tests/allocations.rs`, a binary of its own with
//! a counting global allocator. The tests of `lda replay` are in lda-runtime's (the replay
//! loop against the simulation it replays) and here in `errors` and `hostile`.

mod cli;

mod architecture;

mod campaign;
mod check;
mod console;
mod derive;
mod docs;
mod errors;
mod fuzz;
mod generated;
mod hostile;
mod isolability;
mod paper;
mod robustness;
mod sensors;
mod sensors_along;
mod simulate;
