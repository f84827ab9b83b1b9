//! Invariants of FMU state deserialisation, through the same path as `fmi2DeSerializeFMUstate`:
//! - the exported function accepts exactly what `fmu_state::deserialize` accepts, and a refusal
//!   is fmi2Error with a logged message and no state handed out;
//! - an accepted buffer is canonical: serializing the state again, directly or through
//!   `fmi2SerializedFMUstateSize`/`fmi2SerializeFMUstate`, gives the same bytes;
//! - `fmi2SetFMUstate` either refuses (Error, Terminated) or leaves the instance in the saved
//!   machine state, where it is usable: its variables read, a doStep returns a status, and
//!   after a reset it initializes and steps like a fresh one.

use crate::fmi::{self, ERROR, OK};
use fmi_sys::fmi2::*;
use std::ptr::null_mut;
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::fmu_state::{self, FORMAT_VERSION, MAGIC};
use vsj_space_manipulator::machine::{Call, State};
use vsj_space_manipulator::variables::{Kind, GUID, VARIABLES};

/// `payload` in a valid envelope: magic, version, GUID, length and CRC-32 all correct.
pub fn envelope(payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 80);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(GUID.len() as u32).to_le_bytes());
    out.extend_from_slice(GUID.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast_hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// CRC-32 (IEEE), bitwise: the harness does not share the FMU's implementation.
fn crc32fast_hash(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// The instance state in which the buffer is deserialized, from bits 1-2 of the mode byte.
unsafe fn drive_to(c: fmi2Component, which: u8) {
    unsafe {
        match which & 3 {
            0 => {}
            1 => assert_eq!(fmi2EnterInitializationMode(c), OK),
            2 => fmi::initialize(c),
            _ => {
                fmi::initialize(c);
                assert_eq!(fmi2Terminate(c), OK);
            }
        }
    }
}

fn real_refs() -> Vec<fmi2ValueReference> {
    VARIABLES
        .iter()
        .filter(|v| v.kind == Kind::Real)
        .map(|v| v.vr)
        .collect()
}

/// Uses an instance that a saved state was just restored into.
unsafe fn exercise(c: fmi2Component, machine: State) {
    unsafe {
        assert_eq!(fmi::machine_state(c), machine);
        let vrs = real_refs();
        let mut values = vec![0.0; vrs.len()];
        let read = fmi2GetReal(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr());
        if Call::GetReal.is_allowed_in(machine) {
            assert_eq!(
                read, OK,
                "a restored {machine:?} instance reads its variables"
            );
        } else {
            assert_eq!(read, ERROR);
        }
        if fmi::machine_state(c) == State::StepComplete {
            let t = fmi::current_time(c);
            let before = fmi::errors_logged();
            match fmi2DoStep(c, t, 0.01, 0) {
                OK => {
                    assert_eq!(fmi::current_time(c).to_bits(), (t + 0.01).to_bits());
                    let read = fmi2GetReal(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr());
                    assert_eq!(read, OK);
                }
                ERROR => {
                    assert_eq!(fmi::machine_state(c), State::Terminated);
                    assert!(fmi::errors_logged() > before, "a silent doStep error");
                }
                other => panic!("doStep returned {other}"),
            }
        }
        // Whatever was restored, a reset gives a fresh instance.
        assert_eq!(fmi2Reset(c), OK);
        assert_eq!(fmi::machine_state(c), State::Instantiated);
        fmi::initialize(c);
        assert_eq!(fmi2DoStep(c, 0.0, 0.01, 0), OK);
    }
}

/// The fuzz input: a mode byte, then the buffer or the payload (see `fuzz_targets/fmu_state.rs`).
pub fn check_input(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let bytes = if mode & 1 == 1 {
        envelope(rest)
    } else {
        rest.to_vec()
    };
    let direct = fmu_state::deserialize(&bytes);
    if let Ok(record) = &direct {
        let again = fmu_state::serialize(record).expect("a decoded state serializes");
        assert_eq!(again, bytes, "an accepted state is canonical");
    }
    let c = fmi::instantiate("fuzz-state", mode & 0x80 != 0);
    unsafe {
        drive_to(c, mode >> 1);
        let mut state: fmi2FMUstate = null_mut();
        let before = fmi::errors_logged();
        let status = fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut state);
        match &direct {
            Err(_) => {
                assert_eq!(status, ERROR);
                assert!(state.is_null(), "a refused buffer handed out a state");
                assert!(fmi::errors_logged() > before, "a silent refusal");
                assert_eq!(fmi::machine_state(c), State::Terminated);
            }
            Ok(record) => {
                assert_eq!(status, OK);
                assert!(!state.is_null());
                let mut size = 0usize;
                assert_eq!(fmi2SerializedFMUstateSize(c, state, &mut size), OK);
                assert_eq!(size, bytes.len());
                let mut out = vec![0u8; size];
                assert_eq!(
                    fmi2SerializeFMUstate(c, state, out.as_mut_ptr().cast(), size),
                    OK
                );
                assert_eq!(out, bytes);
                let before = fmi::errors_logged();
                match fmi2SetFMUstate(c, state) {
                    OK => exercise(c, record.machine),
                    ERROR => {
                        assert_eq!(fmi::machine_state(c), State::Terminated);
                        assert!(fmi::errors_logged() > before, "a silent refusal");
                    }
                    other => panic!("fmi2SetFMUstate returned {other}"),
                }
                assert_eq!(fmi2FreeFMUstate(c, &mut state), OK);
                assert!(state.is_null());
            }
        }
        fmi2FreeInstance(c);
    }
}
