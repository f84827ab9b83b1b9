//! Invariants of `vsj_protocol::codec` on arbitrary payloads, shared by `wire_bincode` and
//! `wire_json`:
//! - a decode error is an error with one of the SPEC's codes, never a panic;
//! - whatever decodes is finite, re-encodes, and decodes again to the same value bit for bit
//!   (compared through the bincode bytes, so that -0.0 and 0.0 differ);
//! - in bincode, the re-encoding is the payload itself (the encoding is canonical);
//! - `decode_request` and `decode_reply` accept only what their checks promise: version 1, one
//!   entry per joint in every vector, `dt > 0`, and the JSON defaults of an omitted field.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt::Debug;
use vsj_protocol::codec::{decode, Finite};
use vsj_protocol::{
    decode_reply, decode_request, encode, Encoding, ErrorCode, ErrorReply, OptimizerSample,
    StepReply, StepRequest, StiffnessSample, Telemetry, WireError, VERSION,
};

const CODES: [&str; 7] = [
    "decode",
    "version",
    "run",
    "length",
    "non_finite",
    "sequence",
    "internal",
];

std::thread_local! {
    /// Whether the current payload's first error has had its ErrorReply round trip.
    static REPLY_CHECKED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn check_error(e: &WireError) {
    assert!(CODES.contains(&e.code.as_str()), "{e:?}");
    assert!(!e.message.is_empty(), "an error without a message: {e:?}");
    // The ErrorReply the controller would send encodes in both encodings: checked on the first
    // error of each payload (the twelve decodes of one payload mostly fail alike, and four codec
    // calls per error were half of this target's time).
    if REPLY_CHECKED.with(|c| c.replace(true)) {
        return;
    }
    let reply = e.reply(3);
    assert_eq!(reply.version, VERSION);
    for encoding in [Encoding::Bincode, Encoding::Json] {
        let bytes = encode(&reply, encoding).expect("an ErrorReply always encodes");
        let back: ErrorReply = decode(&bytes, encoding).expect("and decodes");
        assert_eq!(back, reply);
    }
    let _ = e.to_string();
}

/// The bincode bytes of a message: equal bytes mean equal values, bit for bit.
fn bits<T: Serialize + Finite>(message: &T) -> Vec<u8> {
    encode(message, Encoding::Bincode).expect("a decoded message is finite, so it encodes")
}

fn float_bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Decodes `payload` as `T`; if it decodes, checks the round trip. Returns the message.
fn round_trip<T>(payload: &[u8], encoding: Encoding) -> Option<T>
where
    T: Serialize + DeserializeOwned + Finite + PartialEq + Debug,
{
    let message: T = match decode(payload, encoding) {
        Ok(m) => m,
        Err(e) => {
            check_error(&e);
            assert!(
                matches!(e.code, ErrorCode::Decode | ErrorCode::NonFinite),
                "plain decode only fails to decode or on a non-finite number: {e:?}"
            );
            return None;
        }
    };
    assert_eq!(message.first_non_finite(), None);
    let again = encode(&message, encoding).expect("what decodes re-encodes");
    if encoding == Encoding::Bincode {
        assert_eq!(
            again, payload,
            "bincode is canonical: re-encoding gives the payload"
        );
    }
    let back: T = decode(&again, encoding).expect("a re-encoded message decodes");
    assert_eq!(
        bits(&back),
        bits(&message),
        "{message:?} changed in a round trip"
    );
    Some(message)
}

fn check_request(payload: &[u8], encoding: Encoding, joints: Option<usize>) {
    match decode_request(payload, encoding, joints) {
        Ok(request) => {
            assert_eq!(request.version, VERSION);
            let n = joints.unwrap_or(request.state.q.len());
            assert!(n > 0);
            for field in &vsj_protocol::STATE_FIELDS {
                if let vsj_protocol::Access::PerJoint { get, .. } = field.access {
                    assert_eq!(get(&request.state).len(), n, "{}", field.wire);
                }
            }
            assert!(request.dt > 0.0 && request.dt.is_finite());
            assert!(request.t.is_finite());
            let plain: StepRequest = decode(payload, encoding).expect("a valid request decodes");
            assert_eq!(bits(&plain), bits(&request));
        }
        Err((seq, e)) => {
            check_error(&e);
            match decode::<StepRequest>(payload, encoding) {
                // It decodes, so the refusal is a check, and the reply carries its seq.
                Ok(plain) => {
                    assert_eq!(seq, plain.seq, "{e:?}");
                    assert!(
                        matches!(
                            e.code,
                            ErrorCode::Version | ErrorCode::Length | ErrorCode::Decode
                        ),
                        "{e:?}"
                    );
                }
                Err(_) => assert_eq!(seq, 0, "an undecodable request is answered with seq 0"),
            }
        }
    }
}

fn check_reply(payload: &[u8], encoding: Encoding, joints: usize) {
    let current_theta_r: Vec<f64> = (0..joints).map(|i| 0.5 + i as f64).collect();
    match decode_reply(payload, encoding, joints, &current_theta_r) {
        Ok(reply) => {
            assert_eq!(reply.version, VERSION);
            for (name, len) in [
                ("tau_d", reply.tau_d.len()),
                ("brake", reply.brake.len()),
                ("tau_r", reply.tau_r.len()),
                ("k_cmd", reply.k_cmd.len()),
                ("k_desired", reply.k_desired.len()),
                ("theta_r_desired", reply.theta_r_desired.len()),
            ] {
                assert_eq!(len, joints, "{name}");
            }
            assert_eq!(reply.first_non_finite(), None);
            // The full form of the reply re-encodes and comes back unchanged.
            let full = encode(&reply, encoding).expect("a valid reply encodes");
            let back = decode_reply(&full, encoding, joints, &[])
                .expect("a re-encoded valid reply is valid without defaults");
            assert_eq!(bits(&back), bits(&reply));
            match encoding {
                Encoding::Bincode => assert_eq!(full, payload),
                Encoding::Json => check_json_defaults(payload, &reply, &current_theta_r),
            }
        }
        Err(e) => check_error(&e),
    }
}

/// Which optional fields a JSON reply carries, read as the codec reads them (`null` is absent;
/// the values themselves are skipped, so invalid UTF-8 in an ignored field is no obstacle).
#[derive(serde::Deserialize)]
struct Present {
    #[serde(default)]
    k_desired: Option<serde::de::IgnoredAny>,
    #[serde(default)]
    theta_r_desired: Option<serde::de::IgnoredAny>,
}

/// An omitted `k_desired` is `k_cmd`, an omitted `theta_r_desired` the current theta_r.
fn check_json_defaults(payload: &[u8], reply: &StepReply, current_theta_r: &[f64]) {
    let present: Present =
        serde_json::from_slice(payload).expect("a reply that decoded has readable fields");
    if present.k_desired.is_none() {
        assert_eq!(float_bits(&reply.k_desired), float_bits(&reply.k_cmd));
    }
    if present.theta_r_desired.is_none() {
        assert_eq!(
            float_bits(&reply.theta_r_desired),
            float_bits(current_theta_r)
        );
    }
}

/// Every check, on one payload in one encoding.
pub fn check_payload(payload: &[u8], encoding: Encoding) {
    REPLY_CHECKED.with(|c| c.set(false));
    round_trip::<StepRequest>(payload, encoding);
    round_trip::<StepReply>(payload, encoding);
    round_trip::<ErrorReply>(payload, encoding);
    round_trip::<StiffnessSample>(payload, encoding);
    round_trip::<Telemetry>(payload, encoding);
    round_trip::<OptimizerSample>(payload, encoding);
    for joints in [None, Some(1), Some(2)] {
        check_request(payload, encoding, joints);
    }
    for joints in [1, 2, 3] {
        check_reply(payload, encoding, joints);
    }
}
