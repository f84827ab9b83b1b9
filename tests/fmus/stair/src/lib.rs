//! `stair.so`: the FMI 2.0 Co-Simulation FMU of [`test_fmu_models::Stair2`], a counter that asks to
//! end the simulation at its `end_time` (`cargo xtask test-fmus` packages it).
//!
//! It holds no code of its own: everything about FMI is in `fmu-kit`, everything about the model is
//! in `test-fmu-models`, and this crate only puts the two together with `fmu_kit::export_fmi2!`.

#![deny(missing_docs)]

fmu_kit::export_fmi2!(test_fmu_models::Stair2);
