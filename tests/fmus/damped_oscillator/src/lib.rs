//! `damped_oscillator.so`: the FMI 2.0 Co-Simulation FMU of [`test_fmu_models::Oscillator`]. Everything
//! about FMI is in `fmu-kit`; everything about the model is in `test-fmu-models`.

fmu_kit::export_fmi2!(test_fmu_models::Oscillator);
