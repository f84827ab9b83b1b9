//! FMU state deserialisation through `fmi2DeSerializeFMUstate`, then `fmi2SetFMUstate` and use.
//! The first byte picks the form of the rest: even, the raw serialized state; odd, a bincode
//! payload that the harness wraps in a valid envelope (magic, version, GUID, length, CRC-32),
//! so that mutations reach the payload decoder and the restore checks behind the checksum.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    vsj_fuzz::fmu_state::check_input(data);
});
