//! A run's state over its life, through the built binary and real Zenoh on loopback: freed when its
//! orchestrator's token goes away, or after the idle timeout without one; unused per-run settings
//! expire; `vsj/@service/status` tells; its publications start with the first step after a
//! subscriber's declaration and then come every step, even when the machine is loaded; a cheap
//! run's steps are served on Zenoh's receive thread, in order. Every process started here is
//! stopped by its PID.

use controller::service::Status;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, PlantState, StepReply, StepRequest, StiffnessSample, VERSION};
use zenoh::Wait;

struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// controller-svc on a free loopback port with `args`, and a client session connected to it.
fn start(args: &[&str]) -> (Proc, zenoh::Session) {
    let (proc, session, _) = start_at(args);
    (proc, session)
}

/// [`start`], and the endpoint the service listens on.
fn start_at(args: &[&str]) -> (Proc, zenoh::Session, String) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let proc = Proc(
        Command::new(env!("CARGO_BIN_EXE_controller-svc"))
            .args(["--listen", &endpoint])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "controller-svc did not listen");
        std::thread::sleep(Duration::from_millis(5));
    }
    let session = connect(&endpoint);
    (proc, session, endpoint)
}

/// A client session connected to `endpoint`, once the service's liveliness token is there.
fn connect(endpoint: &str) -> zenoh::Session {
    let config = vsj_zenoh::config(&[], &[endpoint.to_string()], None).unwrap();
    let session = zenoh::open(config).wait().unwrap();
    // Listening comes before the queryables: wait for the liveliness token, which the service
    // declares after them (and Zenoh delivers one link's declarations in order).
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let tokens = session
            .liveliness()
            .get(keys::alive("*"))
            .timeout(Duration::from_secs(1))
            .wait()
            .unwrap();
        if tokens.recv().is_ok() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "controller-svc declared no token"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    session
}

/// The status, once the queryable is up (bounded wait).
fn status(session: &zenoh::Session) -> Status {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let replies = session
            .get(keys::SERVICE_STATUS)
            .timeout(Duration::from_secs(1))
            .wait()
            .unwrap();
        if let Ok(reply) = replies.recv() {
            let sample = reply.result().expect("status refused");
            assert_eq!(sample.encoding().to_string(), "application/json");
            return serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
        }
        assert!(Instant::now() < deadline, "no status reply");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Polls the status until `done` holds; panics with the last status after `limit`.
fn wait_for(session: &zenoh::Session, limit: Duration, done: impl Fn(&Status) -> bool) -> Status {
    let deadline = Instant::now() + limit;
    loop {
        let now = status(session);
        if done(&now) {
            return now;
        }
        assert!(Instant::now() < deadline, "still {now:?} after {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sends one step of `run`, without waiting for its reply.
fn send_step(
    session: &zenoh::Session,
    run: &str,
    seq: u64,
) -> zenoh::handlers::FifoChannelHandler<zenoh::query::Reply> {
    let request = StepRequest {
        version: VERSION,
        run: run.into(),
        seq,
        t: seq as f64 * 0.01,
        dt: 0.01,
        contact: false,
        state: PlantState::zeros(2),
    };
    session
        .get(keys::step(run))
        .payload(codec::encode(&request, Encoding::Bincode).unwrap())
        .encoding(Encoding::Bincode.mime())
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap()
}

/// The reply to a step sent by [`send_step`].
fn reply_of(replies: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>) -> StepReply {
    let reply = replies.recv().expect("no reply");
    let sample = match reply.result() {
        Ok(sample) => sample,
        Err(e) => panic!(
            "refused: {}",
            String::from_utf8_lossy(&e.payload().to_bytes())
        ),
    };
    codec::decode(&sample.payload().to_bytes(), Encoding::Bincode).unwrap()
}

/// Sends one step of `run` and returns its reply.
fn step(session: &zenoh::Session, run: &str, seq: u64) -> StepReply {
    reply_of(send_step(session, run, seq))
}

fn configure(session: &zenoh::Session, run: &str, text: &str) -> Result<(), String> {
    let replies = session
        .get(format!("vsj/{run}/controller/settings"))
        .payload(text.to_string())
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    let reply = replies.recv().expect("no reply to the settings");
    reply
        .result()
        .map(|_| ())
        .map_err(|e| String::from_utf8_lossy(&e.payload().to_bytes()).into_owned())
}

#[test]
fn a_run_is_freed_when_its_orchestrator_token_goes_away() {
    // The idle timeout is far away: only the token can free the run within the test's wait.
    let (_svc, session) = start(&["--policy", "fixed", "--workers", "3"]);
    let initial = status(&session);
    assert_eq!(initial.workers, 3);
    assert_eq!((initial.active_runs, initial.served), (0, 0));

    let token = session
        .liveliness()
        .declare_token(keys::orchestrator_alive("tok"))
        .wait()
        .unwrap();
    for seq in 0..3 {
        assert_eq!(step(&session, "tok", seq).seq, seq);
    }
    // Another run, without a token, stays.
    step(&session, "untokened", 0);
    let running = status(&session);
    assert_eq!((running.active_runs, running.served), (2, 4));
    token.undeclare().wait().unwrap();
    let after = wait_for(&session, Duration::from_secs(5), |s| s.active_runs == 1);
    assert_eq!((after.runs_ended, after.runs_expired), (1, 0));
    // The freed run starts again from seq 0, and the service goes on.
    assert_eq!(step(&session, "tok", 0).seq, 0);
    assert_eq!(status(&session).active_runs, 2);
}

#[test]
fn without_a_token_runs_and_unused_settings_expire_after_the_idle_timeout() {
    let (_svc, session) = start(&["--policy", "fixed", "--idle-timeout-s", "0.5"]);
    step(&session, "quiet", 0);
    let fixed = "policy = \"fixed\"\n[fixed]\nmode = \"direct\"\nstiffness = 1234.0\n";
    configure(&session, "never", fixed).unwrap();
    let held = status(&session);
    assert_eq!((held.active_runs, held.pending_settings), (1, 1));
    let after = wait_for(&session, Duration::from_secs(5), |s| {
        s.active_runs == 0 && s.pending_settings == 0
    });
    assert_eq!((after.runs_expired, after.settings_expired), (1, 1));
    assert_eq!(after.runs_ended, 0);
    // Settings used in time still apply.
    configure(&session, "used", fixed).unwrap();
    assert_eq!(step(&session, "used", 0).k_cmd, vec![1234.0; 2]);
}

#[test]
fn the_run_namespace_does_not_reach_the_status_key() {
    let (_svc, session) = start(&["--policy", "fixed"]);
    status(&session);
    // `@service` is a verbatim chunk: the service's `vsj/*/...` queryables do not match it (and
    // keys::validate_run refuses it as a run id), nor does a `vsj/*/status` query reach the status.
    for key in [
        "vsj/@service/controller/settings",
        "vsj/@service/controller/step",
        "vsj/*/status",
    ] {
        let replies = session
            .get(key)
            .timeout(Duration::from_millis(500))
            .wait()
            .unwrap();
        assert!(replies.recv().is_err(), "{key} was answered");
    }
    assert_eq!(status(&session).served, 0);
}

/// The `seq` of the stiffness samples `samples` gets within `limit` each, up to `n` of them.
fn stiffness_seqs(
    samples: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    n: usize,
    limit: Duration,
) -> Vec<u64> {
    let mut seqs = vec![];
    while seqs.len() < n {
        let Ok(Some(sample)) = samples.recv_timeout(limit) else {
            break;
        };
        let s: StiffnessSample =
            codec::decode(&sample.payload().to_bytes(), Encoding::Bincode).unwrap();
        seqs.push(s.seq);
    }
    seqs
}

#[test]
fn publications_start_with_the_first_step_after_a_subscriber_and_then_come_every_step_in_order() {
    // Without a subscriber the service publishes nothing (nobody would get it); from the first
    // step after a subscriber's declaration, every step publishes, in order. Steps served up to
    // 5 ms before the declaration may come first (service/publish.rs); wait that out.
    let (_svc, session) = start(&["--policy", "fixed"]);
    for seq in 0..5 {
        assert_eq!(step(&session, "pub", seq).seq, seq);
    }
    std::thread::sleep(Duration::from_millis(50));
    for seq in 5..10 {
        assert_eq!(step(&session, "pub", seq).seq, seq);
    }
    let samples = session
        .declare_subscriber(keys::stiffness("pub"))
        .wait()
        .unwrap();
    for seq in 10..30 {
        step(&session, "pub", seq);
    }
    let seqs = stiffness_seqs(&samples, 30, Duration::from_secs(1));
    let first = *seqs.first().expect("no sample");
    assert!(
        (5..=10).contains(&first),
        "{seqs:?}: none of the steps before the pause"
    );
    assert_eq!(
        seqs,
        (first..30).collect::<Vec<_>>(),
        "every step's sample once, in order"
    );
}

#[test]
fn a_cheap_runs_steps_are_served_where_they_arrive_and_in_order_when_sent_without_waiting() {
    // A limit far above any step's cost: whether a step is served on the receive thread depends
    // only on the queue, which is what keeps the order.
    let (_svc, session) = start(&["--policy", "fixed", "--inline-below-us", "10000000"]);
    // Steps sent ahead of their replies, up to 16 in flight: the first one (which builds the policy)
    // goes to the worker, the ones behind it queue there, and new ones keep coming while it
    // drains; none may overtake another (a refusal would say "expected seq").
    let mut in_flight = std::collections::VecDeque::new();
    for seq in 0..400u64 {
        in_flight.push_back((seq, send_step(&session, "burst", seq)));
        if in_flight.len() == 16 {
            let (sent, replies) = in_flight.pop_front().unwrap();
            assert_eq!(reply_of(replies).seq, sent);
        }
    }
    for (sent, replies) in in_flight {
        assert_eq!(reply_of(replies).seq, sent);
    }
    let after_burst = status(&session);
    assert_eq!(
        (after_burst.served, after_burst.refusals),
        (400, 0),
        "{after_burst:?}"
    );
    // One at a time, as the orchestrator steps: nothing is queued, so every one is served inline.
    for seq in 400..450 {
        assert_eq!(step(&session, "burst", seq).seq, seq);
    }
    let after = status(&session);
    assert_eq!((after.served, after.refusals), (450, 0), "{after:?}");
    assert!(
        after.served_inline >= after_burst.served_inline + 50,
        "{after_burst:?} then {after:?}"
    );
}

#[test]
fn with_the_inline_limit_at_zero_every_step_goes_to_a_worker() {
    let (_svc, session) = start(&["--policy", "fixed", "--inline-below-us", "0"]);
    for seq in 0..30 {
        assert_eq!(step(&session, "queued", seq).seq, seq);
    }
    let after = status(&session);
    assert_eq!((after.served, after.served_inline), (30, 0), "{after:?}");
}

#[test]
fn a_subscriber_declared_before_step_0_gets_every_sample_from_it_200_times_under_cpu_load() {
    // The race of a new client: it subscribes, waits for the service's token, then sends step 0.
    // The service must publish step 0's sample, although Zenoh calls its matching listener from a
    // task of its own, which a loaded machine delays (service/publish.rs). 200 clients, 10 at a
    // time, each on its own session, while three threads spin.
    let (_svc, _session, endpoint) = start_at(&["--policy", "fixed"]);
    let stop = std::sync::atomic::AtomicBool::new(false);
    // the spinners also stop by themselves, so that a failing client cannot leave them running
    let spin_until = Instant::now() + Duration::from_secs(240);
    let (clients, at_once, steps) = (200, 10, 3u64);
    let lost: Vec<(String, Vec<u64>)> = std::thread::scope(|s| {
        for _ in 0..3 {
            s.spawn(|| {
                let mut x = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed)
                    && Instant::now() < spin_until
                {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            });
        }
        let mut lost = vec![];
        for round in 0..clients / at_once {
            let handles: Vec<_> = (0..at_once)
                .map(|i| {
                    let endpoint = endpoint.clone();
                    s.spawn(move || {
                        let run = format!("race-{round}-{i}");
                        let client = connect(&endpoint);
                        let samples = client
                            .declare_subscriber(keys::stiffness(&run))
                            .wait()
                            .unwrap();
                        for seq in 0..steps {
                            assert_eq!(step(&client, &run, seq).seq, seq);
                        }
                        let got = stiffness_seqs(&samples, steps as usize, Duration::from_secs(2));
                        drop(samples);
                        client.close().wait().unwrap();
                        (run, got)
                    })
                })
                .collect();
            for h in handles {
                let (run, got) = h.join().unwrap();
                if got != (0..steps).collect::<Vec<_>>() {
                    lost.push((run, got));
                }
            }
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        lost
    });
    assert!(
        lost.is_empty(),
        "{} of {clients} clients did not get steps 0..{steps} in order: {lost:?}",
        lost.len()
    );
}
