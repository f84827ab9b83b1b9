//! The wire protocol of SPEC.md §3 between the orchestrator and any soft-grasp controller: the
//! message types, the `vsj/{run}/...` key expressions, and the two encodings (bincode 2 with
//! fixed-int little-endian, and JSON), chosen by the Zenoh encoding of the payload.
//!
//! It validates what it decodes (version, vector lengths, finite numbers) and reports problems
//! with the SPEC's error codes. It does not touch Zenoh: the transport lives in the binaries, and
//! bincode (unmaintained, RUSTSEC-2025-0141) stays behind this crate's API.

pub mod codec;
pub mod keys;
pub mod messages;

pub use codec::{decode_reply, decode_request, encode, Encoding, WireError};
pub use messages::*;
