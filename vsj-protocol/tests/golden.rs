//! The worked example of docs/wire-format.md, decoded from the document's own hex block.

use vsj_protocol::codec::{decode, encode, Encoding};
use vsj_protocol::{decode_reply, OptimizerStats, StepReply};

fn golden_bytes() -> Vec<u8> {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/wire-format.md"
    ))
    .unwrap();
    let start = doc.find("```hex\n").expect("hex block") + 7;
    let end = start + doc[start..].find("```").unwrap();
    doc[start..end]
        .split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).unwrap())
        .collect()
}

#[test]
fn the_documented_bytes_decode_and_re_encode_identically() {
    let bytes = golden_bytes();
    assert_eq!(bytes.len(), 163);
    let expected = StepReply {
        version: 1,
        seq: 7,
        tau_d: vec![0.5, -0.25],
        brake: vec![true, false],
        tau_r: vec![0.0, 1.5],
        k_cmd: vec![3000.0, 1250.0],
        k_desired: vec![3000.0, 1250.0],
        theta_r_desired: vec![27.5, 10.0],
        stats: Some(OptimizerStats {
            fitness: 0.125,
            generations: 5,
            evaluations: 80,
            solve_us: 950,
        }),
    };
    let decoded: StepReply = decode(&bytes, Encoding::Bincode).unwrap();
    assert_eq!(decoded, expected);
    assert_eq!(
        decode_reply(&bytes, Encoding::Bincode, 2, &[0.0, 0.0]).unwrap(),
        expected
    );
    assert_eq!(encode(&expected, Encoding::Bincode).unwrap(), bytes);
}
