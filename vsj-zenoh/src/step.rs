//! The client of a controller's step key, as a master uses it (SPEC §3, §5): it holds the run's
//! `vsj/{run}/orchestrator/alive` token, waits for the controller's liveliness token and for its
//! queryable, then sends one query per step on a reused `Querier`, waits for the reply no longer
//! than the timeout (in short slices, so that a controller whose token is withdrawn mid-request is
//! noticed at once), and checks the reply: decodable, of the request's `seq`, one value per joint.
//!
//! The orchestrator's lockstep and the `vsj_controller` FMU's `zenoh` transport both step through
//! it. It knows nothing of FMUs or of control.

use anyhow::{anyhow, Context, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use thiserror::Error;
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, ErrorCode, ErrorReply, StepReply, StepRequest};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::query::Querier;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

/// The code of a refusal: one of SPEC §3's, or whatever another controller sent.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RefusalCode {
    /// a SPEC §3 code
    Spec(ErrorCode),
    /// a code outside the SPEC (or an error reply that could not be decoded: `unknown`)
    Other(String),
}

impl RefusalCode {
    /// The typed code of an `ErrorReply`'s `code` string.
    pub fn of(code: &str) -> Self {
        ErrorCode::parse(code).map_or_else(|| Self::Other(code.to_string()), Self::Spec)
    }

    /// Whether the same request would be refused again (see [`ErrorCode::caused_by_request`]).
    pub fn caused_by_request(&self) -> bool {
        matches!(self, Self::Spec(code) if code.caused_by_request())
    }
}

impl std::fmt::Display for RefusalCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Spec(code) => f.write_str(code.as_str()),
            Self::Other(code) => f.write_str(code),
        }
    }
}

/// Why a step got no command.
#[derive(Debug, Error)]
#[allow(missing_docs)] // the messages say what each variant and field is
pub enum LinkError {
    #[error(
        "the controller for run {run:?} went away (its liveliness token was withdrawn) at t = {t}"
    )]
    Lost { run: String, t: f64 },
    #[error("the controller did not answer the request at t = {t} within {timeout_ms} ms")]
    Timeout { t: f64, timeout_ms: u64 },
    #[error("the controller refused the request at t = {t}: {code}: {message}")]
    Refused {
        t: f64,
        code: RefusalCode,
        message: String,
    },
    #[error("the controller's reply at t = {t} is invalid: {0}", t = .1)]
    BadReply(String, f64),
    #[error("transport error: {0}")]
    Transport(String),
}

/// A controller reachable on `vsj/{run}/controller/step`.
pub struct Controller {
    run: String,
    querier: Querier<'static>,
    liveliness: Subscriber<FifoChannelHandler<Sample>>,
    encoding: Encoding,
    timeout: Duration,
    /// whether the last liveliness event seen was a Put (a controller holds the token)
    alive: AtomicBool,
    /// `vsj/{run}/orchestrator/alive` while this run goes on: the controller frees the run's state
    /// when it goes away (dropped with the Controller, or with the session)
    _presence: zenoh::liveliness::LivelinessToken,
}

impl LinkError {
    /// A short name of the fault, for reports.
    pub fn kind(&self) -> &'static str {
        match self {
            LinkError::Lost { .. } => "lost",
            LinkError::Timeout { .. } => "timeout",
            LinkError::Refused { .. } => "refused",
            LinkError::BadReply(..) => "bad reply",
            LinkError::Transport(_) => "transport",
        }
    }
}

impl Controller {
    /// Waits up to `wait` for the controller's liveliness token, then prepares the querier.
    pub fn connect(
        session: &Session,
        run: &str,
        encoding: Encoding,
        timeout: Duration,
        wait: Duration,
    ) -> Result<Self> {
        keys::validate_run(run).map_err(|e| anyhow!(e))?;
        let presence = session
            .liveliness()
            .declare_token(keys::orchestrator_alive(run))
            .wait()
            .map_err(|e| anyhow!("declaring {}: {e}", keys::orchestrator_alive(run)))?;
        let liveliness = session
            .liveliness()
            .declare_subscriber(keys::alive(run))
            .history(true)
            .wait()
            .map_err(|e| anyhow!("watching the controller's liveliness: {e}"))?;
        let deadline = Instant::now() + wait;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match liveliness.recv_timeout(left.max(Duration::from_millis(1))) {
                Ok(Some(sample)) if sample.kind() == SampleKind::Put => break,
                Ok(Some(_)) => continue,
                Ok(None) | Err(_) if Instant::now() >= deadline => {
                    return Err(anyhow!(
                        "no controller answered on {} within {} ms (no liveliness token on {})",
                        keys::step(run),
                        wait.as_millis(),
                        keys::alive(run)
                    ))
                }
                _ => continue,
            }
        }
        let querier = session
            .declare_querier(keys::step(run))
            .timeout(timeout)
            .wait()
            .map_err(|e| anyhow!("declaring the querier: {e}"))
            .context("connecting to the controller")?;
        // The token may precede the queryable's declaration on the wire: wait until it matches.
        let deadline = Instant::now() + wait;
        while !querier
            .matching_status()
            .wait()
            .map(|s| s.matching())
            .unwrap_or(false)
        {
            if Instant::now() >= deadline {
                return Err(anyhow!(
                    "the controller's liveliness token is up, but no queryable serves {}",
                    keys::step(run)
                ));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(Self {
            run: run.to_string(),
            querier,
            liveliness,
            encoding,
            timeout,
            alive: AtomicBool::new(true),
            _presence: presence,
        })
    }

    /// Drains the liveliness events; true if the token was withdrawn among them.
    fn drain_liveliness(&self) -> bool {
        let mut withdrawn = false;
        while let Ok(Some(sample)) = self.liveliness.try_recv() {
            let put = sample.kind() == SampleKind::Put;
            withdrawn |= !put;
            self.alive.store(put, Ordering::Relaxed);
        }
        withdrawn
    }

    fn check_alive(&self, t: f64) -> Result<(), LinkError> {
        if self.drain_liveliness() {
            return Err(LinkError::Lost {
                run: self.run.clone(),
                t,
            });
        }
        Ok(())
    }

    /// Forgets the controller that was seen: the next [`Controller::wait_for_return`] waits for a
    /// token declared anew (after the master restarted the controller, whose old token may not
    /// have been withdrawn yet).
    pub fn expect_new_controller(&self) {
        self.drain_liveliness();
        self.alive.store(false, Ordering::Relaxed);
    }

    /// After a failure: waits up to `wait` until a controller holds the run's liveliness token
    /// (the same one, or a restarted process) and a queryable serves the step key again.
    pub fn wait_for_return(&self, wait: Duration) -> Result<()> {
        let deadline = Instant::now() + wait;
        loop {
            self.drain_liveliness();
            if self.alive.load(Ordering::Relaxed)
                && self
                    .querier
                    .matching_status()
                    .wait()
                    .map(|s| s.matching())
                    .unwrap_or(false)
            {
                return Ok(());
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(anyhow!(
                    "no controller returned on {} within resume_wait_ms = {} ms",
                    keys::alive(&self.run),
                    wait.as_millis()
                ));
            }
            if let Ok(Some(sample)) = self
                .liveliness
                .recv_timeout(left.min(Duration::from_millis(25)))
            {
                self.alive
                    .store(sample.kind() == SampleKind::Put, Ordering::Relaxed);
            }
        }
    }

    /// One request, one reply (or a clear error). Never waits past the timeout.
    pub fn step(&self, request: &StepRequest, joints: usize) -> Result<StepReply, LinkError> {
        let t = request.t;
        self.check_alive(t)?;
        let payload = codec::encode(request, self.encoding)
            .map_err(|e| LinkError::Transport(e.to_string()))?;
        let replies = self
            .querier
            .get()
            .payload(payload)
            .encoding(self.encoding.mime())
            .wait()
            .map_err(|e| LinkError::Transport(e.to_string()))?;
        let deadline = Instant::now() + self.timeout;
        loop {
            // Wait in short slices, so that a controller that dies mid-request is noticed by its
            // liveliness token at once instead of after the whole timeout.
            let left = deadline.saturating_duration_since(Instant::now());
            let reply = match replies.recv_timeout(left.min(Duration::from_millis(25))) {
                Ok(Some(reply)) => reply,
                Ok(None) if !left.is_zero() => {
                    self.check_alive(t)?;
                    continue;
                }
                // the channel closed: the query was finalised without (more) replies
                Err(_) if !left.is_zero() => {
                    self.check_alive(t)?;
                    // no queryable matched (e.g. the controller just died): give its token a moment to go
                    std::thread::sleep(Duration::from_millis(20));
                    self.check_alive(t)?;
                    return Err(LinkError::Timeout {
                        t,
                        timeout_ms: self.timeout.as_millis() as u64,
                    });
                }
                _ => {
                    self.check_alive(t)?;
                    return Err(LinkError::Timeout {
                        t,
                        timeout_ms: self.timeout.as_millis() as u64,
                    });
                }
            };
            match reply.result() {
                Ok(sample) => {
                    let encoding = Encoding::from_mime(&sample.encoding().to_string());
                    let bytes = sample.payload().to_bytes();
                    let reply =
                        codec::decode_reply(&bytes, encoding, joints, &request.state.theta_r)
                            .map_err(|e| LinkError::BadReply(e.to_string(), t))?;
                    if reply.seq != request.seq {
                        return Err(LinkError::BadReply(
                            format!(
                                "reply seq {} answers request seq {}",
                                reply.seq, request.seq
                            ),
                            t,
                        ));
                    }
                    return Ok(reply);
                }
                Err(err) => {
                    let encoding = Encoding::from_mime(&err.encoding().to_string());
                    let bytes = err.payload().to_bytes();
                    return Err(match codec::decode::<ErrorReply>(&bytes, encoding) {
                        Ok(e) => LinkError::Refused {
                            t,
                            code: RefusalCode::of(&e.code),
                            message: e.message,
                        },
                        Err(_) => LinkError::Refused {
                            t,
                            code: RefusalCode::Other("unknown".into()),
                            message: String::from_utf8_lossy(&bytes).into_owned(),
                        },
                    });
                }
            }
        }
    }
}
