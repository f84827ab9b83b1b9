//! Every message type of `vsj-protocol`, decoded from arbitrary bytes as JSON.
#![no_main]

use libfuzzer_sys::fuzz_target;
use vsj_protocol::Encoding;

fuzz_target!(|payload: &[u8]| {
    vsj_fuzz::wire::check_payload(payload, Encoding::Json);
});
