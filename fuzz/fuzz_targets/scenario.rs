//! `vsj_scenario::Scenario::parse` on arbitrary text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(text) = std::str::from_utf8(bytes) {
        vsj_fuzz::scenario::check_text(text);
    }
});
