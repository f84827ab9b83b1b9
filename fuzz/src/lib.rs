//! Shared checks of the cargo-fuzz targets in `fuzz_targets/`: each target is a thin
//! `fuzz_target!` over one function here. See docs/fuzzing.md.
//!
//! A panic anywhere aborts the process under libFuzzer, even one that the FMU's
//! `catch_unwind` would turn into fmi2Error, so a panic inside the FMU is found too.

pub mod fmi;
pub mod fmi_calls;
pub mod fmu_state;
pub mod scenario;
pub mod wire;
