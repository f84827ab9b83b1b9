//! The wire protocol of SPEC.md §3 between the orchestrator and any soft-grasp controller: the
//! message types, the `vsj/{run}/...` key expressions, and the two encodings (bincode 2 with
//! fixed-int little-endian, and JSON), chosen by the Zenoh encoding of the payload.
//!
//! - [`schema`]: the one table of the plant-state fields (wire name, FMU output, shape, unit) and
//!   of the command fields, from which the scenario's connections, the orchestrator's wiring and
//!   every length and finiteness check derive;
//! - [`messages`]: the message types;
//! - [`keys`]: every key expression, and the [`keys::Scope`] of runs a controller serves;
//! - [`codec`]: the encodings, with validation;
//! - [`settings`]: the policy names of the per-run settings and scenario files.
//!
//! It validates what it decodes (version, vector lengths, finite numbers) and reports problems
//! with the SPEC's error codes. It does not touch Zenoh: the transport lives in the binaries
//! (`vsj-zenoh` holds the shared Zenoh helpers), and bincode (unmaintained, RUSTSEC-2025-0141)
//! stays behind this crate's API.

#![deny(missing_docs)]

mod bounded;
pub mod codec;
pub mod keys;
pub mod messages;
pub mod schema;
pub mod settings;

pub use codec::{decode_reply, decode_request, encode, Encoding, WireError};
pub use messages::*;
pub use schema::{
    command_field, state_field, Access, CommandField, CommandValues, Role, StateError, StateField,
    ValueKind, COMMAND_FIELDS, STATE_FIELDS,
};
pub use settings::PolicyKind;
