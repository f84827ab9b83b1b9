//! The VSJ space manipulator as an FMI 2.0 Co-Simulation FMU (`vsj_space_manipulator.so`).
//!
//! A thin FMI layer over `vsj-dynamics`: the state machine is a table ([`machine`]), value
//! references come from one table ([`variables`], held against `modelDescription.xml`), saved
//! states are checksummed ([`fmu_state`]), and every exported function ([`exports`]) is a short
//! call into safe code ([`instance`]) wrapped so that no panic crosses the C ABI. It holds no
//! global state, so instances are independent. It contains no physics.

#![deny(missing_docs)]

pub mod exports;
pub mod fmu_state;
pub mod instance;
pub mod logger;
pub mod machine;
pub mod variables;
