//! `lda simulate` on the model library: every scenario identifies its faults; plant-model
//! mismatch; input faults; sensor faults.

mod input_faults;
mod library;
mod mismatch;
mod sensor_faults;
