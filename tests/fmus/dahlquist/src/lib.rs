//! `dahlquist.so`: the FMI 3.0 Co-Simulation FMU of [`test_fmu_models::Dahlquist`]. Everything
//! about FMI is in `test-fmu-kit`; everything about the model is in `test-fmu-models`.

test_fmu_kit::export_fmi3!(test_fmu_models::Dahlquist);
