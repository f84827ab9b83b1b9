//! The step's publications (SPEC.md §3): `stiffness`, `telemetry` and `estimate` (additive) every step, `optimizer`
//! every solve, on a thread of their own, in order, so that the reply loop goes back to the next
//! request at once. They use the encoding of the request they belong to.
//!
//! While no subscriber anywhere matches any of the keys of the served scope, a step's publications
//! are not built: Zenoh would route them nowhere, and waking the publishing thread for them slowed
//! every lockstep round trip on 2 cores (`orchestrator bench`, p50 against raw Zenoh: 1.16-1.23x
//! with them, 1.11-1.16x without, over ten runs each).
//!
//! A matching listener per key keeps a flag, so while someone listens the check is an atomic load
//! per step. The flag alone would lose samples: Zenoh 1.10 puts a remote subscriber into its
//! routing tables on the receive thread, in the order of the link's messages, but calls the
//! matching listener from a task it spawns (`Session::update_matching_status`), so a step request
//! that follows the subscriber's declaration on the same link can be served before the flag is
//! set. On a loaded machine that happened to 8 of 30 clients that subscribed, then sent step 0.
//! So while every flag is down the step asks the routing tables themselves
//! (`Publisher::matching_status`), which already hold every declaration that arrived before the
//! request: a subscriber declared before a step gets that step's sample, and every later one, in
//! order (tests/lifecycle.rs repeats the race 200 times under CPU load).

use super::registry::Served;
use anyhow::{anyhow, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use vsj_protocol::codec;
use vsj_protocol::{keys, OptimizerSample, StiffnessSample, Telemetry, VERSION};
use zenoh::{Session, Wait};

/// Publishes `stiffness`, `optimizer` and `telemetry` on its own thread, in order, so that the
/// reply loop goes back to the next request at once.
pub(crate) struct Publisher {
    queue: Option<std::sync::mpsc::SyncSender<Served>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// Per key of the scope (`stiffness`, `telemetry`, `optimizer`, `estimate`): whether a subscriber matches
    /// it, kept by a matching listener on a publisher of that key; empty if they could not be
    /// declared (then every step publishes).
    watches: Vec<Watch>,
}

/// A publisher declared only for its matching status, and the flag its matching listener keeps.
struct Watch {
    matching: Arc<AtomicBool>,
    publisher: zenoh::pubsub::Publisher<'static>,
}

impl Watch {
    fn declare(session: &Session, key: String) -> zenoh::Result<Self> {
        let publisher = session.declare_publisher(key).wait()?;
        let matching = Arc::new(AtomicBool::new(false));
        let flag = matching.clone();
        // The listener is called at once if a subscriber matches already, then at each change.
        publisher
            .matching_listener()
            .callback(move |status| flag.store(status.matching(), Ordering::Relaxed))
            .background()
            .wait()?;
        Ok(Self {
            matching,
            publisher,
        })
    }

    /// Whether a subscriber matches, from the routing tables as they are now (true if unknown).
    fn matching_now(&self) -> bool {
        self.publisher
            .matching_status()
            .wait()
            .map_or(true, |s| s.matching())
    }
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
        let watches = watches.unwrap_or_else(|e| {
            eprintln!("controller-svc: cannot watch for subscribers ({e}): publishing every step");
            vec![]
        });
        let (queue, work) = std::sync::mpsc::sync_channel::<Served>(1024);
        let session = session.clone();
        let thread = std::thread::spawn(move || {
            for p in work {
                if let Err(e) = publish(&session, p) {
                    eprintln!("controller-svc: {e:#}");
                }
            }
        });
        Self {
            queue: Some(queue),
            thread: Some(thread),
            watches,
        }
    }

    /// Whether a subscriber matches one of the publications' keys (true if unknown): the
    /// listeners' flags, and while they are all down, the routing tables, which may know of a
    /// subscriber the listeners have not been told of yet.
    fn watched(&self) -> bool {
        self.watches.is_empty()
            || self
                .watches
                .iter()
                .any(|w| w.matching.load(Ordering::Relaxed))
            || self.watches.iter().any(Watch::matching_now)
    }

    /// Hands the step's publications to the thread, if anyone listens.
    pub(crate) fn send(&self, p: Served) {
        if !self.watched() {
            return;
        }
        if let Some(q) = &self.queue {
            let _ = q.send(p);
        }
    }
}

impl Drop for Publisher {
    fn drop(&mut self) {
        self.queue.take();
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
