//! Serving over Zenoh: the step queryable, the per-run settings queryable, the status queryable
//! (`vsj/@service/status`), the liveliness token, and the watch on the orchestrators' tokens. Runs
//! are spread over worker threads by a hash of the run id; each worker owns a shard of the
//! [`Service`] registry and handles its runs' requests and end notices in arrival order.
//!
//! A step of a cheap run is served where it arrives, on Zenoh's receive thread, when nothing is
//! queued for its worker and the shard is free: a hand-off to another thread costs 13-27 us of a
//! 230-350 us loopback round trip on 2 cores (`orchestrator bench`: raw Zenoh answered from the
//! FIFO channel less raw answered in the callback, same run). "Cheap" is the run's last step: handled in under [`Limits::inline_below`] (100 us
//! by default, a third of a loopback round trip; `controller-svc --inline-below-us`); a run's first
//! step (which builds its policy) and the soft-grasp solves after contact (about 0.5 ms) go to the
//! worker, so that a slow policy never holds the receive thread of a link shared by several runs.
//! Order is kept: a request goes to the queue whenever anything of its worker is queued or in
//! progress, and the events of one link reach the callbacks one at a time.

use super::publish::Publisher;
#[cfg(doc)]
use super::registry::Limits;
use super::registry::{Answer, Freed, Refusal, Service, Status};
use super::settings::PendingSettings;
use super::shard::Shard;
use anyhow::{anyhow, Result};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use vsj_protocol::codec::{self, Encoding, WireError};
use vsj_protocol::keys::{self, Scope};
use vsj_protocol::ErrorCode;
use zenoh::query::Query;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// How many status queries are answered at once; more get `reply_err` "busy".
const STATUS_IN_FLIGHT: usize = 4;

/// Sends the reply (and hands its publications to `publisher`), or the refusal.
fn answer(publisher: Option<&Publisher>, query: &Query, answer: Answer) -> Result<()> {
    match answer {
        Answer::Reply(served) => {
            let bytes =
                codec::encode(&served.reply, served.encoding).map_err(|e| anyhow!("{e}"))?;
            query
                .reply(query.key_expr().clone(), bytes)
                .encoding(served.encoding.mime())
                .wait()
                .map_err(|e| anyhow!("reply: {e}"))?;
            if let Some(publisher) = publisher {
                publisher.send(served);
            }
        }
        Answer::Refuse(refusal) => {
            let bytes = codec::encode(&refusal.error.reply(refusal.seq), refusal.encoding)
                .map_err(|e| anyhow!("{e}"))?;
            query
                .reply_err(bytes)
                .encoding(refusal.encoding.mime())
                .wait()
                .map_err(|e| anyhow!("reply_err: {e}"))?;
        }
    }
    Ok(())
}

/// How often a worker wakes to check `stop` and free runs.
const SWEEP_PERIOD: Duration = Duration::from_millis(100);

/// Requests queued per worker beyond which new ones are refused at once. A lockstep run has one
/// request outstanding, so only a flood reaches it; the bound keeps the flood from growing memory.
const QUEUE_DEPTH: usize = 4096;

/// What a worker is handed, in the order in which the session received it.
enum Event {
    /// a step request
    Request(Query),
    /// the orchestrator token of this run went away
    Ended(String),
    /// the orchestrator token of this run is (again) declared, e.g. after a link came back
    Returned(String),
}

/// The worker of `run` among `workers`: FNV-1a of the id, so that a run always lands on the same
/// worker, in every process.
fn worker_of(run: &str, workers: usize) -> usize {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in run.bytes() {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    (hash % workers.max(1) as u64) as usize
}

/// Serves on one worker until `stop` is set. `run` limits the service to one run id; None serves them all.
pub fn serve(
    session: &Session,
    service: Service,
    run: Option<&str>,
    stop: Arc<AtomicBool>,
) -> Result<Status> {
    serve_scope(
        session,
        service,
        1,
        run.map_or(Scope::All, Scope::Run),
        stop,
    )
}

/// Serves the runs of `scope` on `workers` threads until `stop` is set, and returns the final
/// counts. It declares:
/// - the step queryable, and the liveliness token `vsj/{scope}/controller/alive`;
/// - the per-run settings queryable `vsj/{run}/controller/settings` (replies `ok`, or `reply_err`
///   with the reason);
/// - a liveliness subscriber on `vsj/{scope}/orchestrator/alive`: a withdrawn token ends its run;
/// - the status queryable [`keys::SERVICE_STATUS`], answering [`Status`] as JSON.
///
/// `service` is the first worker's shard; the others are [`Service::shard`]s of it.
pub fn serve_scope(
    session: &Session,
    service: Service,
    workers: usize,
    scope: Scope,
    stop: Arc<AtomicBool>,
) -> Result<Status> {
    let workers = workers.max(1);
    let chunk = scope.chunk();
    let step_key = keys::step(&chunk);
    let alive_key = keys::alive(&chunk);
    let settings_key = keys::settings(&chunk);
    let orchestrators_key = keys::orchestrator_alive(&chunk);
    let pending = service.pending();
    let default_kind = service.kind();
    let others: Vec<Service> = (1..workers).map(|_| service.shard()).collect();
    let shards: Arc<Vec<Shard<Service>>> = Arc::new(
        std::iter::once(service)
            .chain(others)
            .map(Shard::new)
            .collect(),
    );
    let publishers: Arc<Vec<Publisher>> = Arc::new(
        (0..workers)
            .map(|_| Publisher::start(session, &chunk))
            .collect(),
    );
    // refused because a worker's queue was full: no shard saw them
    let overloaded = Arc::new(AtomicU64::new(0));
    let inline = Arc::new(AtomicU64::new(0));
    let (queues, inboxes): (Vec<_>, Vec<_>) = (0..workers)
        .map(|_| std::sync::mpsc::sync_channel::<Event>(QUEUE_DEPTH))
        .unzip();
    let queues = Arc::new(queues);

    // Callbacks: settings arrive while the workers may be busy.
    let settings_pending = pending.clone();
    let _settings = session
        .declare_queryable(&settings_key)
        .callback(move |query| {
            let key = query.key_expr().as_str().to_string();
            let text = query
                .payload()
                .map(|p| String::from_utf8_lossy(&p.to_bytes()).into_owned())
                .unwrap_or_default();
            let outcome = match keys::run_of(&key) {
                Some(run) => settings_pending.configure(run, &text, default_kind),
                None => Err(anyhow!("key {key} names no run")),
            };
            let sent = match outcome {
                Ok(()) => query.reply(query.key_expr().clone(), "ok").wait(),
                Err(e) => query.reply_err(format!("{e:#}")).wait(),
            };
            if let Err(e) = sent {
                eprintln!("controller-svc: could not answer on {key}: {e}");
            }
        })
        .wait()
        .map_err(|e| anyhow!("declaring {settings_key}: {e}"))?;
    let (status_shards, status_pending, status_overloaded, status_inline) = (
        shards.clone(),
        pending.clone(),
        overloaded.clone(),
        inline.clone(),
    );
    let status_scope = chunk.clone();
    // The status locks every shard, which waits for a step in progress: it is built on a thread of
    // its own, never on Zenoh's receive thread (which would stall every run's requests), and at
    // most STATUS_IN_FLIGHT at a time.
    let status_in_flight = Arc::new(AtomicUsize::new(0));
    let _status = session
        .declare_queryable(keys::SERVICE_STATUS)
        .callback(move |query| {
            if status_in_flight.fetch_add(1, Ordering::SeqCst) >= STATUS_IN_FLIGHT {
                status_in_flight.fetch_sub(1, Ordering::SeqCst);
                let _ = query
                    .reply_err("busy: too many status queries at once")
                    .wait();
                return;
            }
            let (shards, pending, overloaded, inline, scope, in_flight) = (
                status_shards.clone(),
                status_pending.clone(),
                status_overloaded.clone(),
                status_inline.clone(),
                status_scope.clone(),
                status_in_flight.clone(),
            );
            let counter = in_flight.clone();
            let spawned = std::thread::Builder::new()
                .name("status".into())
                .spawn(move || {
                    let status = total_status(&shards, &pending, &overloaded, &inline);
                    let mut json = serde_json::to_value(&status).unwrap_or_default();
                    json["scope"] = serde_json::Value::String(scope);
                    let sent = query
                        .reply(keys::SERVICE_STATUS, json.to_string())
                        .encoding(Encoding::Json.mime())
                        .wait();
                    if let Err(e) = sent {
                        eprintln!(
                            "controller-svc: could not answer on {}: {e}",
                            keys::SERVICE_STATUS
                        );
                    }
                    in_flight.fetch_sub(1, Ordering::SeqCst);
                });
            if spawned.is_err() {
                // no thread to build it on: the query goes unanswered (finalised with no reply)
                counter.fetch_sub(1, Ordering::SeqCst);
            }
        })
        .wait()
        .map_err(|e| anyhow!("declaring {}: {e}", keys::SERVICE_STATUS))?;
    // One ordered stream per worker: the step queries and the token withdrawals of its runs, as the
    // session received them.
    let step_queues = queues.clone();
    let step_overloaded = overloaded.clone();
    let (step_shards, step_publishers, step_inline, step_stop) = (
        shards.clone(),
        publishers.clone(),
        inline.clone(),
        stop.clone(),
    );
    let _queryable = session
        .declare_queryable(&step_key)
        .callback(move |query| {
            if step_stop.load(Ordering::Relaxed) {
                // Stopping: dropping the query finalises it without a reply.
                return;
            }
            let run = keys::run_of(query.key_expr().as_str()).unwrap_or_default();
            let worker = worker_of(run, step_queues.len());
            let shard = &step_shards[worker];
            if let Some(mut service) = shard.inline() {
                if service.is_cheap(run) {
                    // The policy's panics are caught by the registry; this guards Zenoh's receive
                    // thread against any other (the query is then finalised without a reply).
                    let served = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        serve_query(&mut service, &step_publishers[worker], &query)
                    }));
                    match served {
                        Ok(true) => {
                            step_inline.fetch_add(1, Ordering::Relaxed);
                        }
                        Ok(false) => {}
                        Err(_) => eprintln!(
                            "controller-svc: serving a step on {} panicked",
                            query.key_expr()
                        ),
                    }
                    return;
                }
            }
            match shard.queue(&step_queues[worker], Event::Request(query)) {
                Ok(()) => {}
                Err(std::sync::mpsc::TrySendError::Full(Event::Request(query))) => {
                    step_overloaded.fetch_add(1, Ordering::Relaxed);
                    let encoding = encoding_of(&query);
                    let refusal = Answer::Refuse(Refusal {
                        seq: 0,
                        error: WireError::new(
                            ErrorCode::Internal,
                            format!("the service is overloaded: {QUEUE_DEPTH} requests wait on this run's worker"),
                        ),
                        encoding,
                    });
                    if let Err(e) = answer(None, &query, refusal) {
                        eprintln!("controller-svc: could not refuse: {e:#}");
                    }
                }
                // Stopping: dropping the query finalises it without a reply.
                Err(_) => {}
            }
        })
        .wait()
        .map_err(|e| anyhow!("declaring {step_key}: {e}"))?;
    let (ended_queues, ended_shards) = (queues.clone(), shards.clone());
    let _orchestrators = session
        .liveliness()
        .declare_subscriber(&orchestrators_key)
        // History: the tokens declared before this service came up are known, so their withdrawal is too.
        .history(true)
        .callback(move |sample| {
            if let Some(run) = keys::run_of(sample.key_expr().as_str()) {
                let event = match sample.kind() {
                    SampleKind::Delete => Event::Ended(run.to_string()),
                    SampleKind::Put => Event::Returned(run.to_string()),
                };
                // A full queue loses the notice; the idle timeout still frees the run.
                let worker = worker_of(run, ended_queues.len());
                let _ = ended_shards[worker].queue(&ended_queues[worker], event);
            }
        })
        .wait()
        .map_err(|e| anyhow!("watching {orchestrators_key}: {e}"))?;
    let _token = session
        .liveliness()
        .declare_token(&alive_key)
        .wait()
        .map_err(|e| anyhow!("declaring {alive_key}: {e}"))?;
    eprintln!("controller-svc: serving {step_key} on {workers} worker(s)");
    std::thread::scope(|scope| {
        for ((shard, publisher), inbox) in shards.iter().zip(publishers.iter()).zip(inboxes) {
            let stop = &stop;
            scope.spawn(move || work(shard, publisher, inbox, stop));
        }
    });
    Ok(total_status(&shards, &pending, &overloaded, &inline))
}

/// One worker: its runs' requests and end notices, in order, and the periodic freeing of its runs.
fn work(
    shard: &Shard<Service>,
    publisher: &Publisher,
    inbox: std::sync::mpsc::Receiver<Event>,
    stop: &AtomicBool,
) {
    let mut last_sweep = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let event = match inbox.recv_timeout(SWEEP_PERIOD) {
            Ok(event) => Some(event),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => None,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        };
        // Freeing on every tick, not only when requests come, bounds memory on a quiet bus.
        if last_sweep.elapsed() >= SWEEP_PERIOD {
            last_sweep = Instant::now();
            let freed = shard.lock().expire(last_sweep);
            if freed != Freed::default() {
                eprintln!(
                    "controller-svc: freed {} run(s) whose orchestrator left, {} idle run(s), {} unused per-run settings",
                    freed.ended, freed.idle, freed.settings
                );
            }
        }
        let Some(event) = event else { continue };
        match event {
            Event::Request(query) => {
                serve_query(&mut shard.lock(), publisher, &query);
                // the query is finalised (dropped) after the shard is free again
            }
            Event::Ended(run) => shard.lock().run_ended(&run, Instant::now()),
            Event::Returned(run) => shard.lock().run_returned(&run),
        }
        shard.done();
    }
}

/// A step query's encoding (bincode when it names none).
fn encoding_of(query: &Query) -> Encoding {
    query
        .encoding()
        .map_or(Encoding::Bincode, |e| Encoding::from_mime(&e.to_string()))
}

/// A step query's encoding and payload (empty when it has none).
fn request_of(query: &Query) -> (Encoding, Vec<u8>) {
    let encoding = encoding_of(query);
    let payload = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    (encoding, payload)
}

/// Handles `query` on `service`, notes its cost, and answers it (the reply, and the publications
/// handed to `publisher`, while `service` is still held: a run's publications stay in the order
/// of its steps, whichever thread serves them). Whether it was answered with a command.
fn serve_query(service: &mut Service, publisher: &Publisher, query: &Query) -> bool {
    let started = Instant::now();
    let key = query.key_expr().as_str();
    let (encoding, payload) = request_of(query);
    let result = match keys::run_of(key) {
        Some(key_run) => {
            let answer = service.handle_at(key_run, &payload, encoding, started);
            service.note_cost(key_run, started.elapsed());
            answer
        }
        None => {
            service.refusals += 1;
            Answer::Refuse(Refusal {
                seq: 0,
                error: WireError::new(ErrorCode::Run, format!("key {key} names no run")),
                encoding,
            })
        }
    };
    let command = matches!(result, Answer::Reply(_));
    if let Err(e) = answer(Some(publisher), query, result) {
        eprintln!("controller-svc: could not answer on {key}: {e:#}");
    }
    command
}

/// The counts of every shard, the shared settings store, and the overload refusals.
fn total_status(
    shards: &[Shard<Service>],
    pending: &PendingSettings,
    overloaded: &AtomicU64,
    inline: &AtomicU64,
) -> Status {
    let mut total = Status::default();
    for shard in shards {
        total.add(&shard.lock().status());
    }
    total.pending_settings = pending.len();
    total.served_inline = inline.load(Ordering::Relaxed);
    total.refusals += overloaded.load(Ordering::Relaxed);
    total.workers = shards.len();
    total
}

/// A raw responder for benchmarks: answers every query on `vsj/*/controller/step` with
/// `reply_bytes` fixed bytes, decoding nothing. It is the baseline that the lockstep overhead is
/// measured against. With `codec`, it decodes and validates each request as the service does and
/// answers a zero command of the request's seq and joint count, encoded in the request's encoding:
/// the wire codec on both sides without the service's registry, policy or publication, so that
/// the bench can split the overhead into those two parts. With `in_callback`, it answers on
/// Zenoh's receive thread, as the service serves a cheap run's steps; without, it takes each
/// query from Zenoh's default FIFO channel on its own thread (one hand-off per query).
pub fn echo(
    session: &Session,
    reply_bytes: usize,
    codec: bool,
    in_callback: bool,
    stop: Arc<AtomicBool>,
) -> Result<()> {
    let reply = vec![0u8; reply_bytes];
    let _token = session
        .liveliness()
        .declare_token(keys::alive("*"))
        .wait()
        .map_err(|e| anyhow!("declaring the token: {e}"))?;
    if in_callback {
        let _queryable = session
            .declare_queryable(keys::STEP_ALL_RUNS)
            .callback(move |query| echo_answer(&query, &reply, codec))
            .wait()
            .map_err(|e| anyhow!("declaring the echo queryable: {e}"))?;
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
        }
        return Ok(());
    }
    let queryable = session
        .declare_queryable(keys::STEP_ALL_RUNS)
        .wait()
        .map_err(|e| anyhow!("declaring the echo queryable: {e}"))?;
    while !stop.load(Ordering::Relaxed) {
        if let Ok(Some(query)) = queryable.recv_timeout(Duration::from_millis(100)) {
            echo_answer(&query, &reply, codec);
        }
    }
    Ok(())
}

/// The echo's answer to `query`: `reply`, or with `codec` the codec echo's command (or its
/// decoding error, as `reply_err`). A reply that cannot be sent is dropped: the bench's client
/// times out and says so.
fn echo_answer(query: &Query, reply: &[u8], codec: bool) {
    let _ = if codec {
        match codec_echo(query) {
            Ok((bytes, encoding)) => query
                .reply(query.key_expr().clone(), bytes)
                .encoding(encoding.mime())
                .wait(),
            Err(e) => query.reply_err(e).wait(),
        }
    } else {
        query
            .reply(query.key_expr().clone(), reply.to_vec())
            .encoding(Encoding::Bincode.mime())
            .wait()
    };
}

/// The codec echo's answer to `query`: its request decoded and validated, and a zero command of
/// its seq and joint count encoded in its encoding.
fn codec_echo(query: &Query) -> Result<(Vec<u8>, Encoding), String> {
    let (encoding, payload) = request_of(query);
    let request =
        codec::decode_request(&payload, encoding, None).map_err(|(_, e)| e.to_string())?;
    let n = request.state.q.len();
    let command = vsj_protocol::StepReply {
        version: vsj_protocol::VERSION,
        seq: request.seq,
        tau_d: vec![0.0; n],
        brake: vec![false; n],
        tau_r: vec![0.0; n],
        k_cmd: vec![0.0; n],
        k_desired: vec![0.0; n],
        theta_r_desired: vec![0.0; n],
        stats: None,
    };
    let bytes = codec::encode(&command, encoding).map_err(|e| e.to_string())?;
    Ok((bytes, encoding))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_always_lands_on_the_same_worker_and_runs_spread_over_them() {
        assert_eq!(worker_of("a-0", 1), 0);
        assert_eq!(worker_of("a-17", 4), worker_of("a-17", 4));
        let mut per_worker = [0usize; 2];
        for i in 0..100 {
            per_worker[worker_of(&format!("a-{i}"), 2)] += 1;
        }
        assert!(per_worker.iter().all(|&n| n >= 30), "{per_worker:?}");
    }
}
