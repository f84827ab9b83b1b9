//! The soft-grasp controller as an FMI 2.0 Co-Simulation FMU (`vsj_controller.so`), so that any
//! FMI master (fmpy, SSP tools such as libcosim or Ecos) can close the loop around our plant FMU.
//!
//! Its inputs are the plant's outputs that the controller reads (every field of the wire
//! `PlantState`, under the plant FMU's names, and `contact`); its outputs are the commands. With
//! `transport = "embedded"` (the default) the policy runs inside the FMU; with `"zenoh"` each
//! communication point sends one StepRequest to a running controller (`controller-svc`, or a
//! Python one) and outputs its reply.
//!
//! - [`variables`]: the variable table, derived from `vsj_protocol::schema`;
//! - [`model`]: when a command is computed (direct feedthrough, one per communication point);
//! - [`runtime`]: the two transports.
//!
//! The FMI layer (state machine, checks, the C ABI) is `fmu-kit`; the policies are
//! `controller-svc`'s; the Zenoh client is `vsj_zenoh::step`. Nothing here is physics or control.

#![deny(missing_docs)]

pub mod model;
pub mod runtime;
pub mod variables;

pub use model::ControllerModel;

fmu_kit::export_fmi2!(crate::model::ControllerModel);
