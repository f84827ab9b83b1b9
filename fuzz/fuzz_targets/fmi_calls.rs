//! FMI call sequences with arbitrary order and arguments, through the exported C ABI in-process.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|sequence: vsj_fuzz::fmi_calls::Sequence| {
    vsj_fuzz::fmi_calls::run_sequence(sequence);
});
