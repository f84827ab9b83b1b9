//! `dahlquist.so`: the FMI 3.0 Co-Simulation FMU of [`test_fmu_models::Dahlquist`]. Everything
//! about FMI is in `fmu-kit`; everything about the model is in `test-fmu-models`.

fmu_kit::export_fmi3!(test_fmu_models::Dahlquist);
