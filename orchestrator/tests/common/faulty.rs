//! A faulty controller for fault-injection tests: a Zenoh queryable in the test process that
//! forwards every request to a real controller-svc process (soft-grasp, default settings) on a
//! session of its own, and relays its answers as they come, except where its [`Fault`] says
//! otherwise. The orchestrator reaches only this queryable: the two sessions are not connected.
#![allow(dead_code)]

use super::common::{controller_binary, free_port, wait_served, Proc};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, StepRequest};
use zenoh::Wait;

/// What goes wrong, and when.
#[derive(Clone, Copy, Debug)]
pub enum Fault {
    /// The reply to `seq` comes after `delay` (past the orchestrator's timeout), the first time only.
    Slow { seq: u64, delay: Duration },
    /// The reply to `seq` carries `seq + 1`, the first `times` times `seq` is asked.
    WrongSeq { seq: u64, times: u32 },
    /// At `seq`, the controller withdraws its queryable and liveliness token without replying, and
    /// never comes back.
    Vanish { seq: u64 },
    /// The reply to `seq` carries `seq + 1` once; after that, every reply of a restarted run has its
    /// `k_cmd[1]` nudged by one ulp: a controller that is not deterministic across a reset.
    Drift { seq: u64 },
    /// The request `seq` is refused with `code` (an ErrorReply), the first `times` times it is asked.
    Refuse {
        seq: u64,
        code: &'static str,
        times: u32,
    },
}

/// The controller's thread; stopped and joined on drop, with the controller-svc behind it.
pub struct FaultyController {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// how many times the fault was injected
    pub injected: Arc<AtomicU32>,
    _real: Proc,
}

impl FaultyController {
    /// Serves every run on `tcp/127.0.0.1:{port}` (soft-grasp, default settings, like
    /// `controller-svc --policy soft-grasp`). Returns once it listens.
    pub fn start(port: u16, fault: Fault) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let injected = Arc::new(AtomicU32::new(0));
        let real_port = free_port();
        let real = Proc(
            Command::new(controller_binary())
                .args(["--listen", &format!("tcp/127.0.0.1:{real_port}")])
                .args(["--policy", "soft-grasp"])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
        let upstream = zenoh::open(
            vsj_zenoh::config(&[], &[format!("tcp/127.0.0.1:{real_port}")], None).unwrap(),
        )
        .wait()
        .unwrap();
        let forward = upstream
            .declare_querier(keys::STEP_ALL_RUNS)
            .timeout(Duration::from_secs(10))
            .wait()
            .unwrap();
        wait_served(&forward);
        drop(forward);
        let config = vsj_zenoh::config(&[format!("tcp/127.0.0.1:{port}")], &[], None).unwrap();
        let session = zenoh::open(config).wait().unwrap();
        let queryable = session
            .declare_queryable(keys::STEP_ALL_RUNS)
            .wait()
            .unwrap();
        let token = session
            .liveliness()
            .declare_token(keys::alive("*"))
            .wait()
            .unwrap();
        let thread = {
            let (stop, injected) = (stop.clone(), injected.clone());
            std::thread::spawn(move || {
                serve(session, upstream, queryable, token, fault, &stop, &injected);
            })
        };
        Self {
            stop,
            thread: Some(thread),
            injected,
            _real: real,
        }
    }

    pub fn injected(&self) -> u32 {
        self.injected.load(Ordering::SeqCst)
    }
}

impl Drop for FaultyController {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The real controller's answer: Ok(reply bytes) or Err(error-reply bytes), with their encoding.
type Relayed = Result<(Vec<u8>, Encoding), (Vec<u8>, Encoding)>;

/// Asks the real controller behind `upstream`, as the orchestrator asked this one.
fn relay(upstream: &zenoh::Session, key: &str, payload: &[u8], encoding: Encoding) -> Relayed {
    let replies = upstream
        .get(key)
        .payload(payload.to_vec())
        .encoding(encoding.mime())
        .timeout(Duration::from_secs(10))
        .wait()
        .unwrap();
    let reply = replies.recv().expect("the real controller did not answer");
    match reply.result() {
        Ok(sample) => Ok((
            sample.payload().to_bytes().into_owned(),
            Encoding::from_mime(&sample.encoding().to_string()),
        )),
        Err(err) => Err((
            err.payload().to_bytes().into_owned(),
            Encoding::from_mime(&err.encoding().to_string()),
        )),
    }
}

fn serve(
    session: zenoh::Session,
    upstream: zenoh::Session,
    queryable: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    token: zenoh::liveliness::LivelinessToken,
    fault: Fault,
    stop: &AtomicBool,
    injected: &AtomicU32,
) {
    let mut queryable = Some(queryable);
    let mut token = Some(token);
    let mut asked = 0u32;
    let mut starts = 0u32;
    while !stop.load(Ordering::SeqCst) {
        let Some(q) = queryable.as_ref() else {
            std::thread::sleep(Duration::from_millis(20));
            continue;
        };
        let query = match q.recv_timeout(Duration::from_millis(20)) {
            Ok(Some(query)) => query,
            Ok(None) => continue,
            Err(_) => break,
        };
        let key = query.key_expr().as_str().to_string();
        let encoding = query
            .encoding()
            .map_or(Encoding::Bincode, |e| Encoding::from_mime(&e.to_string()));
        let payload = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let seq = codec::decode::<StepRequest>(&payload, encoding)
            .map(|r| r.seq)
            .ok();
        if seq == Some(0) {
            starts += 1;
        }
        match (fault, seq) {
            (Fault::Vanish { seq: at }, Some(s)) if s == at => {
                injected.fetch_add(1, Ordering::SeqCst);
                drop(query);
                token.take();
                if let Some(q) = queryable.take() {
                    let _ = q.undeclare().wait();
                }
                continue;
            }
            (
                Fault::Refuse {
                    seq: at,
                    code,
                    times,
                },
                Some(s),
            ) if s == at && asked < times => {
                asked += 1;
                injected.fetch_add(1, Ordering::SeqCst);
                let refusal = vsj_protocol::ErrorReply {
                    version: vsj_protocol::VERSION,
                    seq: s,
                    code: code.to_string(),
                    message: format!("injected {code} refusal"),
                };
                let bytes = codec::encode(&refusal, encoding).unwrap();
                let _ = query.reply_err(bytes).encoding(encoding.mime()).wait();
                continue;
            }
            _ => {}
        }
        let bytes = match relay(&upstream, &key, &payload, encoding) {
            Ok((bytes, encoding)) => {
                let mut reply: vsj_protocol::StepReply = codec::decode(&bytes, encoding).unwrap();
                match fault {
                    Fault::Slow { seq: at, delay } if reply.seq == at && asked == 0 => {
                        asked += 1;
                        injected.fetch_add(1, Ordering::SeqCst);
                        std::thread::sleep(delay);
                    }
                    Fault::WrongSeq { seq: at, times } if reply.seq == at && asked < times => {
                        asked += 1;
                        injected.fetch_add(1, Ordering::SeqCst);
                        reply.seq += 1;
                    }
                    Fault::Drift { seq: at } => {
                        if reply.seq == at && asked == 0 {
                            asked += 1;
                            injected.fetch_add(1, Ordering::SeqCst);
                            reply.seq += 1;
                        } else if starts >= 2 {
                            reply.k_cmd[1] = f64::from_bits(reply.k_cmd[1].to_bits() + 1);
                        }
                    }
                    _ => {}
                }
                Ok((codec::encode(&reply, encoding).unwrap(), encoding))
            }
            Err(refusal) => Err(refusal),
        };
        let sent = match bytes {
            Ok((bytes, encoding)) => query
                .reply(query.key_expr().clone(), bytes)
                .encoding(encoding.mime())
                .wait(),
            Err((bytes, encoding)) => query.reply_err(bytes).encoding(encoding.mime()).wait(),
        };
        if let Err(e) = sent {
            eprintln!("faulty controller: could not answer on {key}: {e}");
        }
    }
    drop(token);
    drop(queryable);
    drop(session);
    drop(upstream);
}
