//! The run registry's tests: each drives [`Service::handle_at`] with the time given.

use super::*;
use vsj_protocol::PlantState;

fn start(service: &mut Service, run: &str) -> StepReply {
    let request = StepRequest {
        version: VERSION,
        run: run.into(),
        seq: 0,
        t: 0.0,
        dt: 0.01,
        contact: false,
        state: PlantState::zeros(2),
    };
    let bytes = codec::encode(&request, Encoding::Bincode).unwrap();
    match service.handle(run, &bytes, Encoding::Bincode) {
        Answer::Reply(served) => served.reply,
        Answer::Refuse(refusal) => panic!("refused: {}", refusal.error),
    }
}

fn request(run: &str, seq: u64, t: f64, joints: usize) -> StepRequest {
    StepRequest {
        version: VERSION,
        run: run.into(),
        seq,
        t,
        dt: 0.01,
        contact: false,
        state: PlantState::zeros(joints),
    }
}

fn send(service: &mut Service, request: &StepRequest, now: Instant) -> Answer {
    let bytes = codec::encode(request, Encoding::Bincode).unwrap();
    service.handle_at(&request.run.clone(), &bytes, Encoding::Bincode, now)
}

/// The reply's seq and the run's refusal count, or the refusal's code and message.
fn outcome(answer: Answer) -> Result<(u64, u64), (ErrorCode, String)> {
    match answer {
        Answer::Reply(served) => Ok((served.reply.seq, served.refusals)),
        Answer::Refuse(refusal) => Err((refusal.error.code, refusal.error.message)),
    }
}

fn service() -> Service {
    Service::new(Settings::default(), PolicyKind::SoftGrasp).unwrap()
}

#[test]
fn oversized_payloads_are_refused_undecoded_and_the_run_goes_on() {
    let mut service = service();
    let now = Instant::now();
    assert_eq!(
        outcome(send(&mut service, &request("a", 0, 0.0, 2), now)),
        Ok((0, 0))
    );
    // Garbage past the limit: had it been decoded, the code would be `decode`.
    let huge = vec![0xffu8; 64 * 1024 + 1];
    for encoding in [Encoding::Bincode, Encoding::Json] {
        match service.handle_at("a", &huge, encoding, now) {
            Answer::Refuse(refusal) => {
                assert_eq!(refusal.seq, 0);
                assert_eq!(refusal.error.code, ErrorCode::Length, "{}", refusal.error);
                assert!(
                    refusal.error.message.contains("65537 bytes"),
                    "{}",
                    refusal.error
                );
            }
            Answer::Reply(_) => panic!("an oversized payload was accepted"),
        }
    }
    assert_eq!(service.refusals, 2);
    assert_eq!(
        service.run_refusals("a"),
        Some(0),
        "not attributed to the run"
    );
    assert_eq!(
        outcome(send(&mut service, &request("a", 1, 0.01, 2), now)),
        Ok((1, 0))
    );

    // A configured limit applies to well-formed requests too; the limit itself is accepted.
    let valid = codec::encode(&request("b", 0, 0.0, 2), Encoding::Bincode).unwrap();
    let mut small = Service::new(Settings::default(), PolicyKind::SoftGrasp)
        .unwrap()
        .with_limits(Limits {
            max_payload: valid.len() - 1,
            ..Limits::default()
        });
    assert!(matches!(
        outcome(small.handle_at("b", &valid, Encoding::Bincode, now)),
        Err((ErrorCode::Length, _))
    ));
    small.limits.max_payload = valid.len();
    assert!(outcome(small.handle_at("b", &valid, Encoding::Bincode, now)).is_ok());
}

#[test]
fn a_started_run_keeps_its_joint_count() {
    let mut service = service();
    let now = Instant::now();
    assert!(outcome(send(&mut service, &request("a", 0, 0.0, 2), now)).is_ok());
    for joints in [1, 3] {
        let (code, message) = outcome(send(&mut service, &request("a", 1, 0.01, joints), now))
            .expect_err("a changed joint count was accepted");
        assert_eq!(code, ErrorCode::Length);
        assert!(message.contains("started with 2 joints"), "{message}");
    }
    assert_eq!(service.run_refusals("a"), Some(2));
    assert_eq!(
        outcome(send(&mut service, &request("a", 1, 0.01, 2), now)),
        Ok((1, 2))
    );
}

#[test]
fn time_must_move_forward_within_a_run_and_seq_zero_resets_it() {
    let mut service = service();
    let now = Instant::now();
    assert!(outcome(send(&mut service, &request("a", 0, 0.0, 2), now)).is_ok());
    assert!(outcome(send(&mut service, &request("a", 1, 0.01, 2), now)).is_ok());
    for t in [0.01, 0.005, -1.0] {
        let (code, message) = outcome(send(&mut service, &request("a", 2, t, 2), now))
            .expect_err("time going back was accepted");
        assert_eq!(code, ErrorCode::Sequence);
        assert!(message.contains("time must move forward"), "{message}");
    }
    assert_eq!(
        outcome(send(&mut service, &request("a", 2, 0.02, 2), now)),
        Ok((2, 3))
    );
    // The reset starts time again, and the run's refusal count survives it.
    assert_eq!(
        outcome(send(&mut service, &request("a", 0, 0.0, 2), now)),
        Ok((0, 3))
    );
    assert_eq!(
        outcome(send(&mut service, &request("a", 1, 0.01, 2), now)),
        Ok((1, 3))
    );
}

#[test]
fn every_refusal_is_counted_in_its_run_and_in_the_total() {
    let mut service = service();
    let now = Instant::now();
    assert!(outcome(send(&mut service, &request("a", 0, 0.0, 2), now)).is_ok());
    assert!(outcome(send(&mut service, &request("b", 0, 0.0, 2), now)).is_ok());
    // undecodable: the total only
    assert!(matches!(
        outcome(service.handle_at("a", b"\x01\x00", Encoding::Bincode, now)),
        Err((ErrorCode::Decode, _))
    ));
    // wrong seq and wrong run field, addressed to a's key
    assert!(matches!(
        outcome(send(&mut service, &request("a", 5, 0.01, 2), now)),
        Err((ErrorCode::Sequence, _))
    ));
    let stray = codec::encode(&request("b", 1, 0.01, 2), Encoding::Bincode).unwrap();
    assert!(matches!(
        outcome(service.handle_at("a", &stray, Encoding::Bincode, now)),
        Err((ErrorCode::Run, _))
    ));
    // in b: undecodable JSON (the total only), then a vector of the wrong length (b's too)
    let bytes = serde_json::to_vec(&serde_json::json!({"not": "a request"})).unwrap();
    assert!(matches!(
        outcome(service.handle_at("b", &bytes, Encoding::Json, now)),
        Err((ErrorCode::Decode, _))
    ));
    let mut short = request("b", 1, 0.01, 2);
    short.state.tau_R.pop();
    assert!(matches!(
        outcome(send(&mut service, &short, now)),
        Err((ErrorCode::Length, _))
    ));
    assert_eq!(service.refusals, 5);
    assert_eq!(service.run_refusals("a"), Some(2));
    assert_eq!(service.run_refusals("b"), Some(1));
    assert_eq!(service.served, 2);
    // Both runs still work, and their replies carry their own counts.
    assert_eq!(
        outcome(send(&mut service, &request("a", 1, 0.01, 2), now)),
        Ok((1, 2))
    );
    assert_eq!(
        outcome(send(&mut service, &request("b", 1, 0.01, 2), now)),
        Ok((1, 1))
    );
}

#[test]
fn idle_runs_are_freed_and_must_start_again() {
    let mut service = service().with_limits(Limits {
        idle_timeout: Duration::from_secs(60),
        ..Limits::default()
    });
    let t0 = Instant::now();
    assert!(outcome(send(&mut service, &request("idle", 0, 0.0, 2), t0)).is_ok());
    assert!(outcome(send(&mut service, &request("busy", 0, 0.0, 2), t0)).is_ok());
    // a refused request is activity too
    let later = t0 + Duration::from_secs(50);
    assert!(outcome(send(&mut service, &request("busy", 7, 0.01, 2), later)).is_err());
    assert_eq!(
        service.expire(t0 + Duration::from_secs(60)).idle,
        0,
        "not past the timeout"
    );
    assert_eq!(service.expire(t0 + Duration::from_secs(61)).idle, 1);
    assert_eq!(service.active_runs(), 1);
    assert_eq!(service.run_refusals("idle"), None);
    let (code, message) = outcome(send(
        &mut service,
        &request("idle", 1, 0.01, 2),
        t0 + Duration::from_secs(61),
    ))
    .expect_err("a freed run was continued");
    assert_eq!(code, ErrorCode::Sequence);
    assert!(message.contains("has not started"), "{message}");
    assert_eq!(
        outcome(send(
            &mut service,
            &request("busy", 1, 0.01, 2),
            t0 + Duration::from_secs(61)
        )),
        Ok((1, 1))
    );
    assert_eq!(
        outcome(send(
            &mut service,
            &request("idle", 0, 0.0, 2),
            t0 + Duration::from_secs(61)
        )),
        Ok((0, 0)),
        "a freed run starts afresh, its count with it"
    );
    assert_eq!(service.expire(t0 + Duration::from_secs(200)).idle, 2);
    assert_eq!(service.active_runs(), 0);
}

#[test]
fn per_run_settings_set_the_next_start_of_that_run_only() {
    let mut service = Service::new(Settings::default(), PolicyKind::SoftGrasp).unwrap();
    let pending = service.pending();
    let fixed = "policy = \"fixed\"\n[fixed]\nmode = \"direct\"\nstiffness = 1234.0\n";
    pending.configure("a", fixed, service.kind()).unwrap();
    assert_eq!(start(&mut service, "a").k_cmd, vec![1234.0; 2]);
    assert_eq!(
        start(&mut service, "b").k_cmd,
        vec![3000.0; 2],
        "another run keeps the defaults"
    );
    assert_eq!(
        start(&mut service, "a").k_cmd,
        vec![3000.0; 2],
        "the settings were consumed by the start"
    );
}

/// A request of a run at rest at joint angles `q` (springs relaxed: theta_d = N q).
fn at_rest(run: &str, seq: u64, q: &[f64]) -> StepRequest {
    let mut r = request(run, seq, seq as f64 * 0.01, q.len());
    r.state.q = q.to_vec();
    r.state.theta_d = q.iter().map(|q| 100.0 * q).collect();
    r
}

fn tau_d(answer: Answer) -> Vec<f64> {
    match answer {
        Answer::Reply(served) => served.reply.tau_d,
        Answer::Refuse(refusal) => panic!("refused: {}", refusal.error),
    }
}

#[test]
fn a_run_served_with_another_runs_state_answers_otherwise() {
    // What the load test's comparison with solo runs relies on: runs that differ only in their
    // first joint angles get different commands once one is served with the other's state.
    let now = Instant::now();
    let (qa, qb) = ([0.0, 0.0], [0.1, 0.0]);
    let mut alone = service();
    tau_d(send(&mut alone, &at_rest("a", 0, &qa), now));
    let a_alone = tau_d(send(&mut alone, &at_rest("a", 1, &qa), now));

    // Interleaved with b, a answers as alone...
    let mut both = service();
    tau_d(send(&mut both, &at_rest("a", 0, &qa), now));
    tau_d(send(&mut both, &at_rest("b", 0, &qb), now));
    assert_eq!(tau_d(send(&mut both, &at_rest("a", 1, &qa), now)), a_alone);
    tau_d(send(&mut both, &at_rest("b", 1, &qb), now));

    // ...but with the two runs' states swapped, it does not.
    let mut swapped = service();
    tau_d(send(&mut swapped, &at_rest("a", 0, &qa), now));
    tau_d(send(&mut swapped, &at_rest("b", 0, &qb), now));
    let a = swapped.runs.remove("a").unwrap();
    let b = swapped.runs.remove("b").unwrap();
    swapped.runs.insert("a".into(), b);
    swapped.runs.insert("b".into(), a);
    let crossed = tau_d(send(&mut swapped, &at_rest("a", 1, &qa), now));
    assert_ne!(
        crossed.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        a_alone.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        "a swapped state went unnoticed: {crossed:?}"
    );
}

#[test]
fn a_run_whose_orchestrator_left_is_freed_after_the_grace_unless_it_goes_on() {
    let mut service = service();
    let grace = service.limits().end_grace;
    let t0 = Instant::now();
    for run in ["ended", "other", "restarted", "returned"] {
        assert!(outcome(send(&mut service, &request(run, 0, 0.0, 2), t0)).is_ok());
    }
    service.run_ended("ended", t0);
    service.run_ended("never-started", t0);
    // The same id started again by another session, whose token withdrawal came late.
    service.run_ended("restarted", t0);
    let step = t0 + Duration::from_millis(10);
    assert!(outcome(send(&mut service, &request("restarted", 1, 0.01, 2), step)).is_ok());
    // A link that dropped and came back: the token is declared again.
    service.run_ended("returned", t0);
    service.run_returned("returned");

    let just_before = t0 + grace - Duration::from_millis(1);
    assert_eq!(service.expire(just_before), Freed::default());
    assert_eq!(
        service.expire(t0 + grace),
        Freed {
            ended: 1,
            ..Freed::default()
        }
    );
    assert_eq!(service.run_refusals("ended"), None);
    let later = t0 + 10 * grace;
    assert_eq!(service.expire(later), Freed::default(), "the others go on");
    assert_eq!(service.active_runs(), 3);
    let status = service.status();
    assert_eq!((status.runs_ended, status.runs_expired), (1, 0));
    assert_eq!(status.active_runs, 3);
    // A freed run must start again.
    let (code, _) = outcome(send(&mut service, &request("ended", 1, 0.01, 2), later))
        .expect_err("a freed run was continued");
    assert_eq!(code, ErrorCode::Sequence);
}

#[test]
fn a_late_withdrawal_still_gets_the_whole_grace() {
    let mut service = service();
    let grace = service.limits().end_grace;
    let t0 = Instant::now();
    assert!(outcome(send(&mut service, &request("silent", 0, 0.0, 2), t0)).is_ok());
    // A link that went silent: the token's lease expires long after the last request.
    let withdrawn = t0 + 5 * grace;
    service.run_ended("silent", withdrawn);
    assert_eq!(
        service.expire(withdrawn + grace - Duration::from_millis(1)),
        Freed::default(),
        "freed before the link had the grace to come back"
    );
    assert_eq!(service.expire(withdrawn + grace).ended, 1);
}

#[test]
fn unused_per_run_settings_expire_with_the_idle_timeout() {
    let mut service = service();
    let pending = service.pending();
    let t0 = Instant::now();
    let fixed = "policy = \"fixed\"\n[fixed]\nmode = \"direct\"\nstiffness = 1234.0\n";
    pending
        .configure_at("late", fixed, service.kind(), t0)
        .unwrap();
    pending
        .configure_at("used", fixed, service.kind(), t0)
        .unwrap();
    assert_eq!(service.status().pending_settings, 2);
    assert_eq!(start(&mut service, "used").k_cmd, vec![1234.0; 2]);
    assert_eq!(pending.len(), 1);
    let timeout = service.limits().idle_timeout;
    assert_eq!(service.expire(t0 + timeout).settings, 0);
    assert_eq!(
        service
            .expire(t0 + timeout + Duration::from_secs(1))
            .settings,
        1
    );
    assert!(pending.is_empty());
    assert_eq!(service.status().settings_expired, 1);
    assert_eq!(
        start(&mut service, "late").k_cmd,
        vec![3000.0; 2],
        "expired settings no longer apply"
    );
}

#[test]
fn shards_share_the_settings_store_and_nothing_else() {
    let first = service();
    let mut second = first.shard();
    let fixed = "policy = \"fixed\"\n[fixed]\nmode = \"direct\"\nstiffness = 1234.0\n";
    first.pending().configure("b", fixed, first.kind()).unwrap();
    assert_eq!(start(&mut second, "b").k_cmd, vec![1234.0; 2]);
    assert_eq!(first.active_runs(), 0);
    assert_eq!(second.active_runs(), 1);
    assert!(first.pending().is_empty());
}

#[test]
fn a_run_is_cheap_only_once_started_and_while_its_last_step_was_below_the_limit() {
    let mut service = service().with_limits(Limits {
        inline_below: Duration::from_micros(100),
        ..Limits::default()
    });
    let now = Instant::now();
    // not started: its first request builds the policy
    assert!(!service.is_cheap("a"));
    service.note_cost("a", Duration::from_micros(1));
    assert!(!service.is_cheap("a"), "a cost noted for a run not held");
    assert!(outcome(send(&mut service, &request("a", 0, 0.0, 2), now)).is_ok());
    assert!(!service.is_cheap("a"), "no cost measured yet");
    service.note_cost("a", Duration::from_micros(99));
    assert!(service.is_cheap("a"));
    service.note_cost("a", Duration::from_micros(100));
    assert!(!service.is_cheap("a"), "the limit itself is not below it");
    service.note_cost("a", Duration::from_micros(5));
    assert!(service.is_cheap("a"));
    assert!(!service.is_cheap("b"));
    // zero sends every step to a worker
    service.limits.inline_below = Duration::ZERO;
    assert!(!service.is_cheap("a"));
}
