//! The FMU's true state on `vsj/{run}/truth` (an additive key, docs/wire-format.md), for viewers
//! such as the live dashboard: with `[sensing]` on, what the controller receives (and republishes
//! as telemetry) is measured, not true, and this is the only place the truth leaves the
//! orchestrator while the run goes on. With ideal sensing the telemetry is the truth, and nothing
//! is declared.
//!
//! As with the controller's publications, a step's sample is built only while a subscriber
//! matches the key: a matching listener keeps a flag, so the check is an atomic load per step.
//! The routing tables are not asked at each step, as the controller's batches do
//! (controller-svc's `service/publish.rs`): a question costs about 10 us, which every benchmark
//! run with sensing on would pay at each step. Zenoh calls the listener from a task of its own,
//! so a viewer that subscribes mid-run gets the truth from a few milliseconds after its
//! declaration; a viewer that subscribed before the case was declared gets every step.

use anyhow::{anyhow, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, StepRequest, TruthSample, VERSION};
use zenoh::{Session, Wait};

/// A case's publisher of the true state, one sample per step.
pub struct TruthPublisher {
    publisher: zenoh::pubsub::Publisher<'static>,
    /// whether a subscriber matches the key, kept by the publisher's matching listener
    matching: Arc<AtomicBool>,
    encoding: Encoding,
    /// set after the first failure, which alone is reported
    failed: AtomicBool,
}

impl TruthPublisher {
    /// Declares the publisher of `vsj/{run_id}/truth` on `session`, its samples in `encoding` (the
    /// requests').
    pub fn declare(session: &Session, run_id: &str, encoding: Encoding) -> Result<Self> {
        let key = keys::truth(run_id);
        let publisher = session
            .declare_publisher(key.clone())
            .encoding(encoding.mime())
            .wait()
            .map_err(|e| anyhow!("declaring the publisher of {key}: {e}"))?;
        let matching = Arc::new(AtomicBool::new(false));
        let flag = matching.clone();
        // Called at once if a subscriber matches already, then at each change.
        publisher
            .matching_listener()
            .callback(move |status| flag.store(status.matching(), Ordering::Relaxed))
            .background()
            .wait()
            .map_err(|e| anyhow!("watching the subscribers of {key}: {e}"))?;
        Ok(Self {
            publisher,
            matching,
            encoding,
            failed: AtomicBool::new(false),
        })
    }

    /// Publishes the state of `request`, filled from the FMU's outputs and not yet sensed, if a
    /// subscriber listens. A failure is logged once (a warning) and never stops the run.
    pub fn publish(&self, request: &StepRequest) {
        if !self.matching.load(Ordering::Relaxed) {
            return;
        }
        let sample = TruthSample {
            version: VERSION,
            run: request.run.clone(),
            seq: request.seq,
            t: request.t,
            state: request.state.clone(),
        };
        let sent = codec::encode(&sample, self.encoding)
            .map_err(|e| anyhow!("{e}"))
            .and_then(|bytes| self.publisher.put(bytes).wait().map_err(|e| anyhow!("{e}")));
        if let Err(e) = sent {
            if !self.failed.swap(true, Ordering::Relaxed) {
                log::warn!(
                    "cannot publish the true state on {}: {e} (reported once)",
                    self.publisher.key_expr()
                );
            }
        }
    }
}
