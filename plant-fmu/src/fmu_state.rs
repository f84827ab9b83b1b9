//! Saved FMU states and their serialized form.
//!
//! Layout of a serialized state (all integers little-endian):
//! `magic "VSJSTATE" (8) | format version u32 | GUID length u32 | GUID bytes |
//!  payload length u64 | payload (bincode 2, fixed-int LE) | CRC-32 (IEEE) of everything before`.
//! A buffer whose magic, version, GUID, lengths or checksum do not match is refused, so a single
//! flipped byte anywhere is detected.

use crate::machine::State;
use crate::variables::GUID;
use serde::{Deserialize, Serialize};
use vsj_dynamics::plant::{Inputs, Snapshot};
use vsj_dynamics::Params;

/// The first 8 bytes of every serialized state.
pub const MAGIC: &[u8; 8] = b"VSJSTATE";
/// Version 2 (this one) adds the adjustment motors' stop modes and the motors' peak torques;
/// version 1 states (written before them) are refused, never misread.
pub const FORMAT_VERSION: u32 = 2;
/// Largest payload accepted when decoding, bytes.
const PAYLOAD_LIMIT: usize = 1 << 20;

/// Everything an instance needs to resume exactly where it was.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateRecord {
    /// the state-machine state
    pub machine: State,
    /// the parameters
    pub params: Params,
    /// the inputs as last set
    pub inputs: Inputs,
    /// the plant's state, once initialized
    pub plant: Option<Snapshot>,
    /// s
    pub start_time: f64,
    /// s
    pub stop_time: Option<f64>,
    /// whether the plant asked to end the simulation
    pub terminate_simulation: bool,
}

const BINCODE: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
    bincode::config::Limit<PAYLOAD_LIMIT>,
> = bincode::config::standard()
    .with_fixed_int_encoding()
    .with_little_endian()
    .with_limit::<PAYLOAD_LIMIT>();

/// The serialized form of `record`, in the layout above.
pub fn serialize(record: &StateRecord) -> Result<Vec<u8>, String> {
    let payload = bincode::serde::encode_to_vec(record, BINCODE).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(payload.len() + 64);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(GUID.len() as u32).to_le_bytes());
    out.extend_from_slice(GUID.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "truncated state: {what} runs past the end of the {}-byte buffer",
                self.bytes.len()
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }
}

/// The record in `bytes`, refused (with the reason) unless every part of the layout matches.
pub fn deserialize(bytes: &[u8]) -> Result<StateRecord, String> {
    let mut r = Reader { bytes, at: 0 };
    if r.take(MAGIC.len(), "magic")? != MAGIC {
        return Err("not a serialized state of this FMU (bad magic)".into());
    }
    let version = r.u32("format version")?;
    if version != FORMAT_VERSION {
        let why = if version < FORMAT_VERSION {
            "it was saved by an older build of this FMU, whose state lacks the adjustment motors' \
             stop modes and peak torques"
        } else {
            "it was saved by a newer build of this FMU"
        };
        return Err(format!(
            "state format version {version} is not supported (expected {FORMAT_VERSION}): {why}"
        ));
    }
    let guid_len = r.u32("GUID length")? as usize;
    let guid = r.take(guid_len, "GUID")?;
    if guid != GUID.as_bytes() {
        return Err(format!(
            "state belongs to another model (GUID {})",
            String::from_utf8_lossy(guid)
        ));
    }
    let payload_len = r.u64("payload length")?;
    if payload_len > PAYLOAD_LIMIT as u64 {
        return Err(format!(
            "state payload of {payload_len} bytes exceeds the {PAYLOAD_LIMIT}-byte limit"
        ));
    }
    let payload = r.take(payload_len as usize, "payload")?;
    let body_end = r.at;
    let crc = r.u32("checksum")?;
    if r.at != bytes.len() {
        return Err(format!("state has {} trailing bytes", bytes.len() - r.at));
    }
    if crc32fast::hash(&bytes[..body_end]) != crc {
        return Err("state checksum mismatch: the buffer is corrupt".into());
    }
    let (record, used): (StateRecord, usize) = bincode::serde::decode_from_slice(payload, BINCODE)
        .map_err(|e| format!("state payload is malformed: {e}"))?;
    if used != payload.len() {
        return Err("state payload has trailing bytes".into());
    }
    Ok(record)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> StateRecord {
        StateRecord {
            machine: State::StepComplete,
            params: Params::default(),
            inputs: Inputs::start(2),
            plant: None,
            start_time: 0.0,
            stop_time: Some(5.0),
            terminate_simulation: false,
        }
    }

    #[test]
    fn round_trips() {
        let bytes = serialize(&record()).unwrap();
        assert_eq!(deserialize(&bytes).unwrap(), record());
    }

    #[test]
    fn every_single_flipped_byte_is_refused() {
        let bytes = serialize(&record()).unwrap();
        for i in 0..bytes.len() {
            for bit in [0x01u8, 0x80] {
                let mut corrupt = bytes.clone();
                corrupt[i] ^= bit;
                assert!(
                    deserialize(&corrupt).is_err(),
                    "flip at byte {i} went undetected"
                );
            }
        }
    }

    #[test]
    fn truncation_and_other_versions_are_refused() {
        let bytes = serialize(&record()).unwrap();
        for n in 0..bytes.len() {
            assert!(deserialize(&bytes[..n]).is_err(), "truncated to {n}");
        }
        for (version, why) in [(1u32, "older build"), (3, "newer build")] {
            let mut other = bytes.clone();
            other[8..12].copy_from_slice(&version.to_le_bytes());
            let body = other.len() - 4;
            let crc = crc32fast::hash(&other[..body]);
            other[body..].copy_from_slice(&crc.to_le_bytes());
            let err = deserialize(&other).unwrap_err();
            assert!(
                err.contains(&format!("version {version} ")) && err.contains(why),
                "{err}"
            );
        }
    }
}
