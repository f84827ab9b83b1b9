//! Round trips and refusals of both encodings.

use proptest::prelude::*;
use vsj_protocol::codec::{decode, encode, Encoding};
use vsj_protocol::*;

mod common;
use common::request;

#[test]
fn requests_round_trip_in_both_encodings() {
    for encoding in [Encoding::Bincode, Encoding::Json] {
        let r = request(2);
        let bytes = encode(&r, encoding).unwrap();
        assert_eq!(decode_request(&bytes, encoding, Some(2)).unwrap(), r);
    }
    let json = String::from_utf8(encode(&request(2), Encoding::Json).unwrap()).unwrap();
    assert!(json.contains("\"tau_R\""), "{json}");
}

#[test]
fn bad_requests_get_the_spec_codes() {
    let code = |payload: &[u8], enc| decode_request(payload, enc, Some(2)).unwrap_err().1.code;
    assert_eq!(
        code(b"\x01\x02garbage", Encoding::Bincode),
        ErrorCode::Decode
    );
    assert_eq!(code(b"{not json", Encoding::Json), ErrorCode::Decode);
    let good = encode(&request(2), Encoding::Bincode).unwrap();
    assert_eq!(
        code(&good[..good.len() - 3], Encoding::Bincode),
        ErrorCode::Decode,
        "truncated"
    );
    let mut trailing = good.clone();
    trailing.push(0);
    assert_eq!(
        code(&trailing, Encoding::Bincode),
        ErrorCode::Decode,
        "trailing bytes"
    );
    let mut v2 = request(2);
    v2.version = 2;
    assert_eq!(
        code(&encode(&v2, Encoding::Bincode).unwrap(), Encoding::Bincode),
        ErrorCode::Version
    );
    let wrong_len = encode(&request(3), Encoding::Bincode).unwrap();
    assert_eq!(code(&wrong_len, Encoding::Bincode), ErrorCode::Length);
    let mut ragged = request(2);
    ragged.state.tau_R.pop();
    let err = decode_request(
        &encode(&ragged, Encoding::Json).unwrap(),
        Encoding::Json,
        None,
    )
    .unwrap_err();
    assert_eq!(err.1.code, ErrorCode::Length);
    assert!(err.1.message.contains("tau_R"));
    assert_eq!(err.0, 3, "a decodable request keeps its seq");
    // non-finite numbers: NaN inside bincode, null in JSON
    let mut nan = request(2);
    nan.state.qd[1] = f64::NAN;
    assert_eq!(
        encode(&nan, Encoding::Bincode).unwrap_err().code,
        ErrorCode::NonFinite
    );
    let mut raw = encode(&request(2), Encoding::Bincode).unwrap();
    let at = raw.len() - 8; // energy, the last f64
    raw[at..].copy_from_slice(&f64::INFINITY.to_le_bytes());
    let err = decode_request(&raw, Encoding::Bincode, Some(2))
        .unwrap_err()
        .1;
    assert_eq!(err.code, ErrorCode::NonFinite);
    assert!(err.message.contains("energy"), "{}", err.message);
    let json = String::from_utf8(encode(&request(2), Encoding::Json).unwrap())
        .unwrap()
        .replace("\"base_omega\":-0.125", "\"base_omega\":null");
    assert_eq!(code(json.as_bytes(), Encoding::Json), ErrorCode::Decode);
}

#[test]
fn json_replies_may_omit_the_optional_fields_and_ignore_unknown_ones() {
    let json = br#"{"version":1,"seq":9,"tau_d":[0,0],"brake":[true,false],"tau_r":[0,0],"k_cmd":[2000,2500],"extra":{"x":1}}"#;
    let reply = decode_reply(json, Encoding::Json, 2, &[1.0, 2.0]).unwrap();
    assert_eq!(reply.k_desired, vec![2000.0, 2500.0]);
    assert_eq!(reply.theta_r_desired, vec![1.0, 2.0]);
    assert_eq!(reply.stats, None);
    let short = br#"{"version":1,"seq":9,"tau_d":[0],"brake":[true,false],"tau_r":[0,0],"k_cmd":[2000,2500]}"#;
    assert_eq!(
        decode_reply(short, Encoding::Json, 2, &[0.0, 0.0])
            .unwrap_err()
            .code,
        ErrorCode::Length
    );
}

#[test]
fn telemetry_ends_with_the_run_refusal_count() {
    let state = request(2).state;
    let command = StepReply {
        version: VERSION,
        seq: 3,
        tau_d: vec![0.5; 2],
        brake: vec![false; 2],
        tau_r: vec![0.0; 2],
        k_cmd: vec![3000.0; 2],
        k_desired: vec![3000.0; 2],
        theta_r_desired: vec![0.0; 2],
        stats: None,
    };
    let telemetry = Telemetry {
        version: VERSION,
        run: "default".into(),
        seq: 3,
        t: 0.03,
        state: state.clone(),
        command: command.clone(),
        refusals: 0x0102_0304_0506_0708,
    };
    let bytes = encode(&telemetry, Encoding::Bincode).unwrap();
    let mut head = VERSION.to_le_bytes().to_vec();
    head.extend(7u64.to_le_bytes());
    head.extend(b"default");
    head.extend(3u64.to_le_bytes());
    head.extend(0.03f64.to_le_bytes());
    head.extend(encode(&state, Encoding::Bincode).unwrap());
    head.extend(encode(&command, Encoding::Bincode).unwrap());
    assert_eq!(
        bytes[..head.len()],
        head[..],
        "the earlier fields are unchanged"
    );
    assert_eq!(bytes[head.len()..], 0x0102_0304_0506_0708u64.to_le_bytes());
    for encoding in [Encoding::Bincode, Encoding::Json] {
        let bytes = encode(&telemetry, encoding).unwrap();
        assert_eq!(decode::<Telemetry>(&bytes, encoding).unwrap(), telemetry);
    }
}

#[test]
fn encodings_follow_the_zenoh_mime_type() {
    assert_eq!(Encoding::from_mime("application/json"), Encoding::Json);
    assert_eq!(
        Encoding::from_mime("application/json;charset=utf-8"),
        Encoding::Json
    );
    assert_eq!(
        Encoding::from_mime("application/octet-stream"),
        Encoding::Bincode
    );
    assert_eq!(Encoding::from_mime("zenoh/bytes"), Encoding::Bincode);
    assert_eq!(Encoding::Json.mime(), "application/json");
}

proptest! {
    #[test]
    fn samples_round_trip(seq in any::<u64>(), t in -1e6f64..1e6, k in proptest::collection::vec(1.0f64..1e4, 1..6)) {
        let s = StiffnessSample { version: VERSION, run: "r".into(), seq, t, k_actual: k.clone(), k_desired: k };
        for enc in [Encoding::Bincode, Encoding::Json] {
            let back: StiffnessSample = decode(&encode(&s, enc).unwrap(), enc).unwrap();
            prop_assert_eq!(&back, &s);
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = decode_request(&bytes, Encoding::Bincode, Some(2));
        let _ = decode_request(&bytes, Encoding::Json, Some(2));
        let _ = decode_reply(&bytes, Encoding::Bincode, 2, &[0.0, 0.0]);
    }
}

#[test]
fn the_finiteness_check_names_the_first_bad_field_of_every_message() {
    use common::{announcement, telemetry};
    use vsj_protocol::codec::Finite;
    let reply = || StepReply {
        stats: Some(OptimizerStats {
            fitness: 1.0,
            generations: 1,
            evaluations: 1,
            solve_us: 1,
        }),
        ..telemetry(2).command
    };
    assert_eq!(reply().first_non_finite(), None);
    let mut bad = reply();
    bad.k_cmd[1] = f64::INFINITY;
    bad.theta_r_desired[0] = f64::NAN;
    assert_eq!(bad.first_non_finite().as_deref(), Some("k_cmd[1]"));
    let mut bad = reply();
    bad.stats.as_mut().unwrap().fitness = f64::NAN;
    assert_eq!(bad.first_non_finite().as_deref(), Some("stats.fitness"));

    let mut req = request(2);
    assert_eq!(req.first_non_finite(), None);
    req.state.theta_r[1] = f64::NAN;
    assert_eq!(req.first_non_finite().as_deref(), Some("theta_r[1]"));
    req.dt = f64::NEG_INFINITY;
    assert_eq!(req.first_non_finite().as_deref(), Some("dt"));

    let sample = StiffnessSample {
        version: VERSION,
        run: "r".into(),
        seq: 0,
        t: 0.0,
        k_actual: vec![1.0, 2.0],
        k_desired: vec![1.0, f64::NAN],
    };
    assert_eq!(sample.first_non_finite().as_deref(), Some("k_desired[1]"));

    let optimizer = OptimizerSample {
        t: 0.0,
        best_fitness: f64::INFINITY,
        generations: 0,
        evaluations: 0,
        solve_us: 0,
    };
    assert_eq!(
        optimizer.first_non_finite().as_deref(),
        Some("best_fitness")
    );

    let telemetry = Telemetry {
        command: bad,
        ..telemetry(2)
    };
    assert_eq!(
        telemetry.first_non_finite().as_deref(),
        Some("stats.fitness")
    );

    let case = || announcement(CasePhase::Finished);
    assert_eq!(case().first_non_finite(), None);
    let mut bad = case();
    bad.geometry.as_mut().unwrap().k_max = Some(f64::NAN);
    bad.impact.as_mut().unwrap().fy = f64::NAN;
    assert_eq!(bad.first_non_finite().as_deref(), Some("geometry.k_max"));
    bad.geometry.as_mut().unwrap().link_b[1] = f64::NAN;
    assert_eq!(
        bad.first_non_finite().as_deref(),
        Some("geometry.link_b[1]")
    );
    bad.geometry = None;
    assert_eq!(bad.first_non_finite().as_deref(), Some("impact.fy"));
    bad.impact = None;
    bad.final_state.as_mut().unwrap().q[0] = f64::NAN;
    assert_eq!(bad.first_non_finite().as_deref(), Some("q[0]"));
    bad.final_t = Some(f64::INFINITY);
    assert_eq!(bad.first_non_finite().as_deref(), Some("final_t"));
}
