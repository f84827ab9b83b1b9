//! The step's publications (SPEC.md §3): `stiffness`, `telemetry` and `estimate` (additive) every
//! step, `optimizer` every solve, on a thread of their own, in order, so that the reply loop goes
//! back to the next request at once. They use the encoding of the request they belong to.
//!
//! While no subscriber anywhere matches any of the keys of the served scope, nothing is published:
//! Zenoh would route it nowhere, and waking the publishing thread every step slowed every lockstep
//! round trip on 2 cores (`orchestrator bench`, p50 against raw Zenoh: 1.16-1.23x with the wake-ups,
//! 1.11-1.16x without, over ten runs each).
//!
//! A matching listener per key keeps a flag; while one is up, each step wakes the thread, which
//! publishes at once. The flags alone would lose samples: Zenoh 1.10 puts a remote subscriber into
//! its routing tables on the receive thread, in the order of the link's messages, but calls the
//! matching listener from a task it spawns (`Session::update_matching_status`), so a step request
//! that follows the subscriber's declaration on the same link can be served before the flag is up.
//! On a loaded machine that happened to 26 of 200 clients that subscribed, then sent step 0
//! (tests/lifecycle.rs). Asking the routing tables themselves (`Publisher::matching_status`) at
//! every step, once per key, cost more than the wake-ups it would save (0.17x of raw Zenoh's
//! round trip in `orchestrator bench` at commit 6d9de85).
//!
//! So while the flags are down, the steps' publications queue without waking the thread. The
//! thread takes the queue every [`DEFER_PERIOD`], or once [`DEFER_STEPS`] have queued, and asks the
//! routing tables once for the whole batch, through a probe publisher on `vsj/{run}/*` (whose only
//! other matches are subscribers of the orchestrator's `truth`, for whom a batch is then published
//! in vain). The tables hold every declaration that arrived before a queued step's request, so a
//! subscriber declared before a step gets that step's sample, at most [`DEFER_PERIOD`] late, and
//! every later one, in order; with nobody listening the batch is dropped. A new subscriber may
//! also get the samples of the steps of its first batch that came before its declaration (at
//! most [`DEFER_PERIOD`] of them); they come first, in order, with their `seq`. The thread wakes
//! about twice per batch, not every step.

use super::registry::Served;
use anyhow::{anyhow, Result};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;
use vsj_protocol::codec;
use vsj_protocol::{keys, OptimizerSample, StiffnessSample, Telemetry, VERSION};
use zenoh::{Session, Wait};

/// Steps queued beyond which the service waits for the publishing thread (as a bounded channel
/// would), so that a slow link cannot grow memory without bound.
const DEPTH: usize = 1024;
/// While no flag is up, the queue is taken after this many steps...
const DEFER_STEPS: usize = 256;
/// ...or this long after the thread last looked.
const DEFER_PERIOD: Duration = Duration::from_millis(5);

/// Publishes `stiffness`, `optimizer`, `telemetry` and `estimate` on its own thread, in order, so
/// that the reply loop goes back to the next request at once.
pub(crate) struct Publisher {
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// What the service and the publishing thread share.
struct Shared {
    queue: Mutex<Queue>,
    /// the thread has work: a step while a flag is up, a full batch, or the end
    work: Condvar,
    /// the queue has room again
    room: Condvar,
    /// Per key of the scope (`stiffness`, `telemetry`, `optimizer`, `estimate`): whether a
    /// subscriber matches it, kept by a matching listener on a publisher of that key; empty if
    /// they could not be declared (then every step publishes).
    watches: Vec<Watch>,
}

struct Queue {
    steps: VecDeque<Served>,
    closed: bool,
}

/// A publisher declared only for its matching status, and the flag its matching listener keeps.
struct Watch {
    matching: Arc<AtomicBool>,
    _publisher: zenoh::pubsub::Publisher<'static>,
}

impl Watch {
    fn declare(session: &Session, key: String) -> zenoh::Result<Self> {
        let publisher = session.declare_publisher(key).wait()?;
        let matching = Arc::new(AtomicBool::new(false));
        let flag = matching.clone();
        // The listener is called at once if a subscriber matches already, then at each change,
        // from a task of Zenoh's (so later than Zenoh routes the change).
        publisher
            .matching_listener()
            .callback(move |status| flag.store(status.matching(), Ordering::Relaxed))
            .background()
            .wait()?;
        Ok(Self {
            matching,
            _publisher: publisher,
        })
    }
}

impl Shared {
    /// Whether a listener's flag is up (true when there are no listeners: then every step
    /// publishes).
    fn flagged(&self) -> bool {
        self.watches.is_empty()
            || self
                .watches
                .iter()
                .any(|w| w.matching.load(Ordering::Relaxed))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Queue> {
        // a panic while holding the lock leaves a queue that is still well formed
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Whether a subscriber matches `probe`'s key, from the routing tables as they are now (true if
/// there is no probe or Zenoh cannot tell).
fn matching_now(probe: Option<&zenoh::pubsub::Publisher<'static>>) -> bool {
    probe.is_none_or(|p| p.matching_status().wait().map_or(true, |s| s.matching()))
}

impl Publisher {
    /// The publishing thread for the runs of the `{run}` chunk `chunk` (`*` for every run).
    pub(crate) fn start(session: &Session, chunk: &str) -> Self {
        let watches: zenoh::Result<Vec<Watch>> = [
            keys::stiffness(chunk),
            keys::telemetry(chunk),
            keys::optimizer(chunk),
            keys::estimate(chunk),
        ]
        .into_iter()
        .map(|key| Watch::declare(session, key))
        .collect();
        let probe = session.declare_publisher(format!("vsj/{chunk}/*")).wait();
        let (watches, probe) = match (watches, probe) {
            (Ok(watches), Ok(probe)) => (watches, Some(probe)),
            (Err(e), _) | (_, Err(e)) => {
                eprintln!(
                    "controller-svc: cannot watch for subscribers ({e}): publishing every step"
                );
                (vec![], None)
            }
        };
        let shared = Arc::new(Shared {
            queue: Mutex::new(Queue {
                steps: VecDeque::new(),
                closed: false,
            }),
            work: Condvar::new(),
            room: Condvar::new(),
            watches,
        });
        let session = session.clone();
        let thread = {
            let shared = shared.clone();
            std::thread::spawn(move || {
                while let Some(batch) = next_batch(&shared) {
                    // one question for the batch: every step in it was served after the
                    // declarations the tables hold now
                    if shared.flagged() || matching_now(probe.as_ref()) {
                        for p in batch {
                            if let Err(e) = publish(&session, p) {
                                eprintln!("controller-svc: {e:#}");
                            }
                        }
                    }
                }
            })
        };
        Self {
            shared,
            thread: Some(thread),
        }
    }

    /// Queues the step's publications; wakes the thread if someone is known to listen, or the
    /// step begins or fills a batch.
    pub(crate) fn send(&self, p: Served) {
        let flagged = self.shared.flagged();
        let mut queue = self.shared.lock();
        while queue.steps.len() >= DEPTH && !queue.closed {
            queue = self
                .shared
                .room
                .wait(queue)
                .unwrap_or_else(|e| e.into_inner());
        }
        let first = queue.steps.is_empty();
        queue.steps.push_back(p);
        // the first step of a batch starts the thread's clock
        let wake = flagged || first || queue.steps.len() >= DEFER_STEPS;
        drop(queue);
        if wake {
            self.shared.work.notify_one();
        }
    }
}

/// The publishing thread's next batch, in order: at once while a flag is up, else after
/// [`DEFER_PERIOD`] or [`DEFER_STEPS`]; None once the publisher is dropped and the queue is empty.
fn next_batch(shared: &Shared) -> Option<Vec<Served>> {
    let mut queue = shared.lock();
    loop {
        if queue.steps.is_empty() {
            if queue.closed {
                return None;
            }
            queue = shared.work.wait(queue).unwrap_or_else(|e| e.into_inner());
            continue;
        }
        if queue.closed || queue.steps.len() >= DEFER_STEPS || shared.flagged() {
            break;
        }
        let (q, timeout) = shared
            .work
            .wait_timeout(queue, DEFER_PERIOD)
            .unwrap_or_else(|e| e.into_inner());
        queue = q;
        if timeout.timed_out() {
            break;
        }
    }
    let batch: Vec<Served> = queue.steps.drain(..).collect();
    drop(queue);
    shared.room.notify_all();
    Some(batch)
}

impl Drop for Publisher {
    fn drop(&mut self) {
        self.shared.lock().closed = true;
        self.shared.work.notify_all();
        self.shared.room.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn publish(session: &Session, p: Served) -> Result<()> {
    let Served {
        run,
        reply,
        request,
        encoding,
        refusals,
        estimate,
    } = p;
    let put = |key: String, bytes: Vec<u8>| {
        session
            .put(key, bytes)
            .encoding(encoding.mime())
            .wait()
            .map_err(|e| anyhow!("publish: {e}"))
    };
    let sample = StiffnessSample {
        version: VERSION,
        run: run.clone(),
        seq: reply.seq,
        t: request.t,
        k_actual: request.state.k.clone(),
        k_desired: reply.k_desired.clone(),
    };
    put(
        keys::stiffness(&run),
        codec::encode(&sample, encoding).map_err(|e| anyhow!("{e}"))?,
    )?;
    if let Some(stats) = reply.stats {
        let o = OptimizerSample {
            t: request.t,
            best_fitness: stats.fitness,
            generations: stats.generations,
            evaluations: stats.evaluations,
            solve_us: stats.solve_us,
        };
        put(
            keys::optimizer(&run),
            codec::encode(&o, encoding).map_err(|e| anyhow!("{e}"))?,
        )?;
    }
    let telemetry = Telemetry {
        version: VERSION,
        run: run.clone(),
        seq: reply.seq,
        t: request.t,
        state: request.state,
        command: reply,
        refusals,
    };
    put(
        keys::telemetry(&run),
        codec::encode(&telemetry, encoding).map_err(|e| anyhow!("{e}"))?,
    )?;
    if let Some(estimate) = estimate {
        put(
            keys::estimate(&run),
            codec::encode(&estimate, encoding).map_err(|e| anyhow!("{e}"))?,
        )?;
    }
    Ok(())
}
