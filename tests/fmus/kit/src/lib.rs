//! The FMI layer of the test FMUs under `tests/fmus`: FMI 2.0 and FMI 3.0 Co-Simulation over any
//! [`test_fmu_models::Model`], as the Reference-FMUs' `fmi2Functions.c`/`fmi3Functions.c` are
//! over their `model.c`.
//!
//! The state machine is a table ([`machine`]); every get and set is checked against the model's
//! variable table ([`instance`]); each exported function is a short call into safe code, wrapped so
//! that no panic crosses the C ABI ([`abi`]); saved states are only ever read after they are found
//! in their instance's own list. A cdylib exports one model with [`export_fmi2!`] or
//! [`export_fmi3!`]. It contains no model.

pub mod abi;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod logger;
pub mod machine;

/// For the export macros.
pub use fmi_sys as sys;
pub use test_fmu_models as models;
