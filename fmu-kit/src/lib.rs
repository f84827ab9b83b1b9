//! The FMI layer of our FMUs that are not the plant: FMI 2.0 and FMI 3.0 Co-Simulation over any
//! [`model::Model`], as the Reference-FMUs' `fmi2Functions.c`/`fmi3Functions.c` are over their
//! `model.c`. It serves the shipped controller FMU (`vsj_controller`) and the test FMUs of
//! `tests/fmus`. The plant FMU (`plant-fmu`) has its own layer, written before this one.
//!
//! - [`model`]: what a model declares (its [`model::Info`] and variable table) and the trait the
//!   layer calls; [`description`] writes its `modelDescription.xml` from that table;
//! - [`machine`]: the state machine as a table;
//! - [`instance`]: one instance in safe Rust: every get and set checked against the table;
//! - [`abi`], [`fmi2`], [`fmi3`]: each exported function is a short call into safe code, wrapped
//!   so that no panic crosses the C ABI; saved states are only ever read after they are found in
//!   their instance's own list. A cdylib exports one model with [`export_fmi2!`] or
//!   [`export_fmi3!`].
//!
//! It contains no model.

#![deny(missing_docs)]

pub mod abi;
pub mod description;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod logger;
pub mod machine;
pub mod model;

/// For the export macros.
pub use fmi_sys as sys;
