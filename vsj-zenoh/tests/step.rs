//! The step client against a scripted controller on loopback (a second session in this process):
//! a reply, a refusal, a reply to another seq, a malformed reply, silence (a timeout that does not
//! wait past its bound), a controller whose liveliness token goes away mid-request, and none at
//! all. After each fault but the last the same client still steps.

use std::sync::mpsc;
use std::time::{Duration, Instant};
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, ErrorReply, PlantState, StepReply, StepRequest, VERSION};
use vsj_zenoh::step::{Controller, LinkError, RefusalCode};
use zenoh::Wait;

const RUN: &str = "step-client";
const JOINTS: usize = 2;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn request(seq: u64) -> StepRequest {
    StepRequest {
        version: VERSION,
        run: RUN.into(),
        seq,
        t: seq as f64 * 0.01,
        dt: 0.01,
        contact: false,
        state: PlantState::zeros(JOINTS),
    }
}

fn reply(seq: u64) -> StepReply {
    StepReply {
        version: VERSION,
        seq,
        tau_d: vec![0.5; JOINTS],
        brake: vec![false; JOINTS],
        tau_r: vec![0.0; JOINTS],
        k_cmd: vec![3000.0; JOINTS],
        k_desired: vec![3000.0; JOINTS],
        theta_r_desired: vec![0.0; JOINTS],
        stats: None,
    }
}

/// What the scripted controller does with a request, by its seq.
fn script(seq: u64) -> Option<Result<Vec<u8>, Vec<u8>>> {
    match seq {
        // refused
        2 => Some(Err(codec::encode(
            &ErrorReply {
                version: VERSION,
                seq,
                code: "sequence".into(),
                message: "out of order".into(),
            },
            Encoding::Bincode,
        )
        .unwrap())),
        // the reply of another request
        3 => Some(Ok(codec::encode(&reply(99), Encoding::Bincode).unwrap())),
        // too short to decode
        4 => Some(Ok(vec![1, 2, 3])),
        // silence
        5 | 6 => None,
        _ => Some(Ok(codec::encode(&reply(seq), Encoding::Bincode).unwrap())),
    }
}

/// A controller on `port` that follows [`script`]; seq 6 also withdraws its liveliness token.
/// It serves until `stop` is dropped.
fn scripted_controller(port: u16, stop: mpsc::Receiver<()>) -> std::thread::JoinHandle<()> {
    let (ready_tx, ready_rx) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let config = vsj_zenoh::config(&[format!("tcp/127.0.0.1:{port}")], &[], None).unwrap();
        let session = vsj_zenoh::open(config).unwrap();
        let mut token = Some(
            session
                .liveliness()
                .declare_token(keys::alive(RUN))
                .wait()
                .unwrap(),
        );
        let queryable = session.declare_queryable(keys::step(RUN)).wait().unwrap();
        ready_tx.send(()).unwrap();
        loop {
            if let Err(mpsc::TryRecvError::Disconnected) = stop.try_recv() {
                break;
            }
            let Ok(Some(query)) = queryable.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            let bytes = query.payload().map(|p| p.to_bytes().to_vec()).unwrap();
            let seq = codec::decode::<StepRequest>(&bytes, Encoding::Bincode)
                .unwrap()
                .seq;
            if seq == 6 {
                token.take();
            }
            match script(seq) {
                Some(Ok(payload)) => query
                    .reply(query.key_expr().clone(), payload)
                    .encoding(Encoding::Bincode.mime())
                    .wait()
                    .unwrap(),
                Some(Err(payload)) => query
                    .reply_err(payload)
                    .encoding(Encoding::Bincode.mime())
                    .wait()
                    .unwrap(),
                None => {}
            }
        }
        session.close().wait().unwrap();
    });
    ready_rx.recv().unwrap();
    handle
}

fn client_session(port: u16) -> zenoh::Session {
    let config = vsj_zenoh::config(&[], &[format!("tcp/127.0.0.1:{port}")], None).unwrap();
    vsj_zenoh::open(config).unwrap()
}

#[test]
fn each_fault_is_named_and_bounded_and_the_client_steps_on() {
    let port = free_port();
    let (stop_tx, stop_rx) = mpsc::channel();
    let controller_thread = scripted_controller(port, stop_rx);
    let session = client_session(port);
    let timeout = Duration::from_millis(300);
    let controller = Controller::connect(
        &session,
        RUN,
        Encoding::Bincode,
        timeout,
        Duration::from_secs(10),
    )
    .unwrap();

    assert_eq!(controller.step(&request(1), JOINTS).unwrap(), reply(1));
    match controller.step(&request(2), JOINTS) {
        Err(LinkError::Refused { code, message, .. }) => {
            assert_eq!(code, RefusalCode::of("sequence"));
            assert_eq!(message, "out of order");
            assert!(
                !code.caused_by_request(),
                "a sequence refusal depends on the controller"
            );
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    match controller.step(&request(3), JOINTS) {
        Err(LinkError::BadReply(why, _)) => assert!(why.contains("seq 99"), "{why}"),
        other => panic!("expected a bad reply, got {other:?}"),
    }
    assert!(matches!(
        controller.step(&request(4), JOINTS),
        Err(LinkError::BadReply(..))
    ));
    let asked = Instant::now();
    match controller.step(&request(5), JOINTS) {
        Err(err @ LinkError::Timeout { .. }) => {
            assert!(err.to_string().contains("300 ms"), "{err}");
        }
        other => panic!("expected a timeout, got {other:?}"),
    }
    // bounded: the timeout plus the client's short polling slices, not Zenoh's default 10 s
    assert!(
        asked.elapsed() < Duration::from_secs(3),
        "{:?}",
        asked.elapsed()
    );
    assert_eq!(controller.step(&request(7), JOINTS).unwrap(), reply(7));

    // the token goes away while the request waits: Lost, before the timeout passes
    let slow = Controller::connect(
        &session,
        RUN,
        Encoding::Bincode,
        Duration::from_secs(5),
        Duration::from_secs(10),
    )
    .unwrap();
    let asked = Instant::now();
    match slow.step(&request(6), JOINTS) {
        Err(err @ LinkError::Lost { .. }) => assert_eq!(err.kind(), "lost"),
        other => panic!("expected a lost controller, got {other:?}"),
    }
    assert!(
        asked.elapsed() < Duration::from_secs(5),
        "{:?}",
        asked.elapsed()
    );
    drop(stop_tx);
    controller_thread.join().unwrap();
}

#[test]
fn without_a_controller_connect_fails_after_the_wait() {
    let session = client_session(free_port());
    let asked = Instant::now();
    let err = Controller::connect(
        &session,
        RUN,
        Encoding::Json,
        Duration::from_millis(100),
        Duration::from_millis(300),
    )
    .err()
    .expect("no controller is there")
    .to_string();
    assert!(err.contains("no controller answered"), "{err}");
    assert!(err.contains(&keys::alive(RUN)), "{err}");
    assert!(asked.elapsed() < Duration::from_secs(3));
}
