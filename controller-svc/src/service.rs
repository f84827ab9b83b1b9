//! The controller as a Zenoh service (SPEC.md §3): a queryable on `vsj/*/controller/step` (or one
//! run's key), per-run policy state (`seq == 0` starts or resets a run), the `stiffness`,
//! `telemetry` and `optimizer` publications, and the liveliness token.
//!
//! A bad request gets an `ErrorReply` through `reply_err` naming the problem; the service goes on
//! serving every run. Replies and publications use the encoding the run's requests came in.
//!
//! Lifetime of a run's state (additive to SPEC §3):
//! - an orchestrator may hold the liveliness token `vsj/{run}/orchestrator/alive` while its run goes on;
//!   when the token goes away, the run's state is freed once the run has been quiet for
//!   [`Limits::end_grace`] and the token has not come back (so that a late withdrawal cannot free a
//!   run restarted under the same id, nor a short link drop a run that goes on);
//! - a run without that token (a Python orchestrator, say) is freed after [`Limits::idle_timeout`] without
//!   requests, and so are per-run settings that no `seq == 0` ever used.
//!
//! Workers: [`serve_scope`] spreads the runs over `workers` threads by a hash of the run id. Each run
//! lives on one worker, which handles its requests in arrival order, one at a time; a run's replies
//! depend on its own requests only. `vsj/@service/status` answers with [`Status`] as JSON.

use crate::policy::{
    Command, FixedStiffness, FixedStiffnessConfig, Policy, PolicyError, SoftGrasp, SoftGraspConfig,
};
use anyhow::{anyhow, Context, Result};
use serde::Deserialize;
use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vsj_dynamics::plant::Outputs;
use vsj_protocol::codec::{self, Encoding, Finite, WireError};
use vsj_protocol::{
    keys, ErrorCode, OptimizerSample, PlantState, StepReply, StepRequest, StiffnessSample,
    Telemetry, VERSION,
};
use zenoh::query::Query;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// A loopback-friendly Zenoh configuration shared by the service and the orchestrator: peer mode,
/// multicast scouting off, the given endpoints. A config file, when given, replaces all of it.
pub fn zenoh_config(
    listen: &[String],
    connect: &[String],
    file: Option<&Path>,
) -> Result<zenoh::Config> {
    if let Some(file) = file {
        let config = zenoh::Config::from_file(file)
            .map_err(|e| anyhow!("reading Zenoh config {}: {e}", file.display()))?;
        crate::zenoh_files::check_files(&config, file)?;
        return Ok(config);
    }
    let mut config = zenoh::Config::default();
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow!("Zenoh config {key} = {value}: {e}"))
    };
    set("mode", "\"peer\"".into())?;
    set("scouting/multicast/enabled", "false".into())?;
    set("listen/endpoints", serde_json::to_string(listen)?)?;
    set("connect/endpoints", serde_json::to_string(connect)?)?;
    // Retry a refused connection soon rather than after Zenoh's default second.
    set(
        "connect/retry",
        "{period_init_ms: 50, period_max_ms: 1000, period_increase_factor: 2}".into(),
    )?;
    Ok(config)
}

/// Which policy the service runs for every run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyKind {
    /// the paper's self-learning soft grasp
    SoftGrasp,
    /// the fixed-stiffness baseline
    Fixed,
}

impl std::str::FromStr for PolicyKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "soft-grasp" => Ok(Self::SoftGrasp),
            "fixed" => Ok(Self::Fixed),
            other => Err(format!("unknown policy {other:?}: use soft-grasp or fixed")),
        }
    }
}

/// The service's configuration file (TOML): one table per policy.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// `[soft_grasp]`
    pub soft_grasp: SoftGraspConfig,
    /// `[fixed]`
    pub fixed: FixedStiffnessConfig,
}

impl Settings {
    /// Reads and validates a settings file; errors name the line.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let settings: Settings = toml::from_str(&text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            anyhow!(
                "{}{}: {}",
                path.display(),
                line.map(|l| format!(", line {l}")).unwrap_or_default(),
                e.message()
            )
        })?;
        // Build both policies once, so that bad settings fail at start-up, not mid-run.
        settings.policy(PolicyKind::SoftGrasp)?;
        settings.policy(PolicyKind::Fixed)?;
        Ok(settings)
    }

    /// A fresh policy of `kind`.
    pub fn policy(&self, kind: PolicyKind) -> Result<Box<dyn Policy + Send>> {
        Ok(match kind {
            PolicyKind::SoftGrasp => Box::new(
                SoftGrasp::new(self.soft_grasp.clone())
                    .map_err(|e| anyhow!("soft-grasp settings: {e}"))?,
            ),
            PolicyKind::Fixed => Box::new(
                FixedStiffness::new(self.fixed.clone())
                    .map_err(|e| anyhow!("fixed settings: {e}"))?,
            ),
        })
    }
}

/// Settings for one run, sent by the orchestrator on `vsj/{run}/controller/settings` before the run's
/// `seq == 0` request. This is how one shared controller pool runs every case of a sweep, each with
/// its own policy and controller-model mismatch; the step wire format is untouched.
///
/// The payload is TOML text: an optional `policy = "soft-grasp" | "fixed"` (default: the service's
/// `--policy`) and the `[soft_grasp]` / `[fixed]` tables of [`Settings`].
#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    /// the policy the run gets
    pub kind: PolicyKind,
    /// its settings
    pub settings: Settings,
}

impl RunSettings {
    /// Parses and validates (both policies are built once, so that bad settings are refused here).
    pub fn parse(text: &str, default_kind: PolicyKind) -> Result<Self> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| anyhow!("per-run settings: {}", e.message()))?;
        let kind = match table.remove("policy") {
            None => default_kind,
            Some(toml::Value::String(s)) => s.parse().map_err(|e: String| anyhow!(e))?,
            Some(other) => {
                return Err(anyhow!(
                    "per-run settings: policy must be a string, got {other}"
                ))
            }
        };
        let settings: Settings = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| anyhow!("per-run settings: {}", e.message()))?;
        settings.policy(PolicyKind::SoftGrasp)?;
        settings.policy(PolicyKind::Fixed)?;
        Ok(Self { kind, settings })
    }
}

/// How many status queries are answered at once; more get `reply_err` "busy".
const STATUS_IN_FLIGHT: usize = 4;

/// The largest per-run settings text accepted (the same as the default step payload limit).
pub const MAX_SETTINGS_BYTES: usize = 64 * 1024;
/// How many runs may have settings waiting at once; entries expire with the idle timeout.
pub const MAX_PENDING_SETTINGS: usize = 4096;

/// Per-run settings received and not yet used, by run id, with when they arrived. Shared between the
/// settings queryable's callback and the workers; the next `seq == 0` of a run takes (consumes) its
/// entry, and entries nobody takes expire with the idle timeout.
#[derive(Clone, Debug, Default)]
pub struct PendingSettings(Arc<Mutex<HashMap<String, (RunSettings, Instant)>>>);

impl PendingSettings {
    /// Stores `text` for the next start of `run`, or says why it is refused.
    pub fn configure(&self, run: &str, text: &str, default_kind: PolicyKind) -> Result<()> {
        self.configure_at(run, text, default_kind, Instant::now())
    }

    /// [`PendingSettings::configure`] with the arrival time given.
    pub fn configure_at(
        &self,
        run: &str,
        text: &str,
        default_kind: PolicyKind,
        now: Instant,
    ) -> Result<()> {
        keys::validate_run(run).map_err(|e| anyhow!(e))?;
        if text.len() > MAX_SETTINGS_BYTES {
            return Err(anyhow!(
                "per-run settings of {} bytes exceed the limit of {MAX_SETTINGS_BYTES} bytes",
                text.len()
            ));
        }
        let settings = RunSettings::parse(text, default_kind)?;
        let mut pending = self.lock();
        if pending.len() >= MAX_PENDING_SETTINGS && !pending.contains_key(run) {
            return Err(anyhow!(
                "{MAX_PENDING_SETTINGS} runs already have settings waiting: start them, or wait \
                 until unused ones expire"
            ));
        }
        pending.insert(run.to_string(), (settings, now));
        Ok(())
    }

    /// How many runs have settings waiting.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether no settings are waiting.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn take(&self, run: &str) -> Option<RunSettings> {
        self.lock().remove(run).map(|(settings, _)| settings)
    }

    /// Drops the settings older than `timeout` at `now`; returns how many.
    fn expire(&self, now: Instant, timeout: Duration) -> usize {
        let mut pending = self.lock();
        let before = pending.len();
        pending.retain(|_, (_, at)| now.saturating_duration_since(*at) <= timeout);
        before - pending.len()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, (RunSettings, Instant)>> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The runs a service answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope<'a> {
    /// every run: `vsj/*/...`
    All,
    /// one run id
    Run(&'a str),
    /// every run whose id starts with the prefix: `vsj/{prefix}$*/...`. A sweep's controller pool
    /// uses one prefix per member, so that each run is served by exactly one member.
    Prefix(&'a str),
}

impl Scope<'_> {
    /// The `{run}` chunk of the key expressions served.
    pub fn chunk(&self) -> String {
        match self {
            Scope::All => "*".into(),
            Scope::Run(run) => run.to_string(),
            Scope::Prefix(prefix) => format!("{prefix}$*"),
        }
    }
}

/// The plant outputs of a wire state.
pub fn outputs_of(state: &PlantState, contact: bool) -> Outputs {
    Outputs {
        base_x: state.base_x,
        base_y: state.base_y,
        base_theta: state.base_theta,
        base_vx: state.base_vx,
        base_vy: state.base_vy,
        base_omega: state.base_omega,
        q: state.q.clone(),
        qd: state.qd.clone(),
        theta_d: state.theta_d.clone(),
        theta_d_dot: state.theta_d_dot.clone(),
        theta_r: state.theta_r.clone(),
        theta_r_dot: state.theta_r_dot.clone(),
        k: state.k.clone(),
        deflection: state.deflection.clone(),
        tau_spring: state.tau_spring.clone(),
        tau_resist: state.tau_R.clone(),
        ee_x: state.ee_x,
        ee_y: state.ee_y,
        ee_vx: state.ee_vx,
        ee_vy: state.ee_vy,
        momentum_px: state.momentum_px,
        momentum_py: state.momentum_py,
        momentum_l: state.momentum_l,
        energy: state.energy,
        contact,
    }
}

fn reply_of(seq: u64, c: Command) -> StepReply {
    StepReply {
        version: VERSION,
        seq,
        tau_d: c.tau_d,
        brake: c.brake,
        tau_r: c.tau_r,
        k_cmd: c.k_cmd,
        k_desired: c.k_desired,
        theta_r_desired: c.theta_r_desired,
        stats: c.stats.map(|s| vsj_protocol::OptimizerStats {
            fitness: s.fitness,
            generations: s.generations,
            evaluations: s.evaluations,
            solve_us: s.solve_us,
        }),
    }
}

/// One run's controller state.
struct Run {
    policy: Box<dyn Policy + Send>,
    next_seq: u64,
    encoding: Encoding,
    /// joint count fixed by the run's `seq == 0` request
    joints: usize,
    /// `t` of the last accepted request, s (finite: the codec refuses non-finite numbers)
    last_t: f64,
    /// requests of this run refused, kept across `seq == 0` resets
    refusals: u64,
    /// when the run's last request arrived, for [`Service::expire`]
    last_request: Instant,
    /// when its orchestrator's liveliness token went away, if it did and no request came since
    ended_at: Option<Instant>,
}

/// Limits on what the service accepts and keeps (issue 6, input limits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// largest request payload accepted, bytes; larger ones are refused (`length`) undecoded
    pub max_payload: usize,
    /// a run with no request for this long is freed, and so are per-run settings unused for this long
    pub idle_timeout: Duration,
    /// a run whose orchestrator token went away is freed after this long without requests, unless
    /// the token comes back first. It guards against a withdrawal that arrives after the same run id
    /// was started again by another session (that run's next request keeps it), and lets a run
    /// survive a link that drops and comes back within it.
    pub end_grace: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_payload: 64 * 1024,
            idle_timeout: Duration::from_secs(60),
            end_grace: Duration::from_secs(2),
        }
    }
}

/// What [`Service::expire`] freed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Freed {
    /// runs whose orchestrator token went away
    pub ended: usize,
    /// runs idle past the timeout
    pub idle: usize,
    /// per-run settings unused past the timeout
    pub settings: usize,
}

/// The service's live state, the JSON answer on `vsj/@service/status`. Counts are since start-up.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, Deserialize)]
pub struct Status {
    /// runs holding state
    pub active_runs: usize,
    /// per-run settings received and not yet used
    pub pending_settings: usize,
    /// requests answered with a command
    pub served: u64,
    /// requests refused
    pub refusals: u64,
    /// runs freed because their orchestrator's token went away
    pub runs_ended: u64,
    /// runs freed after the idle timeout
    pub runs_expired: u64,
    /// per-run settings dropped unused after the idle timeout
    pub settings_expired: u64,
    /// worker threads
    pub workers: usize,
}

impl Status {
    fn add(&mut self, other: &Status) {
        self.active_runs += other.active_runs;
        self.served += other.served;
        self.refusals += other.refusals;
        self.runs_ended += other.runs_ended;
        self.runs_expired += other.runs_expired;
        self.settings_expired += other.settings_expired;
    }
}

/// The service: policy factory, per-run state, and counters.
pub struct Service {
    settings: Settings,
    kind: PolicyKind,
    runs: HashMap<String, Run>,
    pending: PendingSettings,
    limits: Limits,
    /// requests refused so far, in every run and in none (undecodable or oversized requests)
    pub refusals: u64,
    /// requests answered so far
    pub served: u64,
    /// runs freed because their orchestrator went away
    runs_ended: u64,
    /// runs freed after the idle timeout
    runs_expired: u64,
    /// per-run settings dropped unused by this service's [`Service::expire`]
    settings_expired: u64,
}

/// What to send back for one request.
pub enum Answer {
    /// a command for `run`, in the request's encoding
    #[allow(missing_docs)]
    Reply {
        run: String,
        reply: StepReply,
        request: StepRequest,
        encoding: Encoding,
        /// the run's refusal count, for telemetry
        refusals: u64,
    },
    /// an error reply, in the request's encoding
    #[allow(missing_docs)]
    Refuse {
        error: ErrorReplyOut,
        encoding: Encoding,
    },
}

/// An error reply, encoded and ready.
pub struct ErrorReplyOut {
    /// the request's seq, or 0 when it could not be decoded
    pub seq: u64,
    /// code and message
    pub error: WireError,
}

fn policy_code(e: &PolicyError) -> ErrorCode {
    match e {
        PolicyError::Measurement(m) => {
            let text = m.to_string();
            if text.contains("finite") {
                ErrorCode::NonFinite
            } else {
                ErrorCode::Length
            }
        }
        PolicyError::Time { .. } => ErrorCode::NonFinite,
        _ => ErrorCode::Internal,
    }
}

impl Service {
    /// A service running `kind` for every run.
    pub fn new(settings: Settings, kind: PolicyKind) -> Result<Self> {
        settings.policy(kind)?;
        Ok(Self {
            settings,
            kind,
            runs: HashMap::new(),
            pending: PendingSettings::default(),
            limits: Limits::default(),
            refusals: 0,
            served: 0,
            runs_ended: 0,
            runs_expired: 0,
            settings_expired: 0,
        })
    }

    /// Another service with the same settings, policy and limits, sharing this one's per-run
    /// settings store and none of its runs: one more worker's shard.
    pub fn shard(&self) -> Self {
        Self {
            settings: self.settings.clone(),
            kind: self.kind,
            runs: HashMap::new(),
            pending: self.pending.clone(),
            limits: self.limits,
            refusals: 0,
            served: 0,
            runs_ended: 0,
            runs_expired: 0,
            settings_expired: 0,
        }
    }

    /// The same service with other limits.
    pub fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }

    /// The limits in force.
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// How many runs hold state.
    pub fn active_runs(&self) -> usize {
        self.runs.len()
    }

    /// The refusal count of `run`, if it holds state.
    pub fn run_refusals(&self, run: &str) -> Option<u64> {
        self.runs.get(run).map(|r| r.refusals)
    }

    /// Notes that the orchestrator of `run` went away (its liveliness token was withdrawn) at `now`:
    /// [`Service::expire`] frees the run once it has been quiet for the end grace.
    pub fn run_ended(&mut self, run: &str, now: Instant) {
        if let Some(run) = self.runs.get_mut(run) {
            run.ended_at = Some(now);
        }
    }

    /// Notes that the orchestrator token of `run` is declared again (its link came back within the
    /// end grace): the run goes on.
    pub fn run_returned(&mut self, run: &str) {
        if let Some(run) = self.runs.get_mut(run) {
            run.ended_at = None;
        }
    }

    /// Frees, at `now`, every run whose orchestrator went away at least the end grace ago and that
    /// has been quiet for the end grace, every run whose last request is older than the idle timeout, and the per-run
    /// settings unused for longer than the idle timeout. A later request of a freed run with
    /// `seq > 0` is refused as not started.
    pub fn expire(&mut self, now: Instant) -> Freed {
        let Limits {
            idle_timeout,
            end_grace,
            ..
        } = self.limits;
        let mut freed = Freed::default();
        self.runs.retain(|_, run| {
            let quiet = now.saturating_duration_since(run.last_request);
            // The grace counts from the withdrawal too: one that comes from a lease expiry (a
            // link that went silent) arrives long after the last request.
            let ended_for = run
                .ended_at
                .map(|ended| now.saturating_duration_since(ended));
            if ended_for.is_some_and(|e| e >= end_grace) && quiet >= end_grace {
                freed.ended += 1;
                false
            } else if quiet > idle_timeout {
                freed.idle += 1;
                false
            } else {
                true
            }
        });
        freed.settings = self.pending.expire(now, idle_timeout);
        self.runs_ended += freed.ended as u64;
        self.runs_expired += freed.idle as u64;
        self.settings_expired += freed.settings as u64;
        freed
    }

    /// This service's counts (pending settings: the shared store's size).
    pub fn status(&self) -> Status {
        Status {
            active_runs: self.runs.len(),
            pending_settings: self.pending.len(),
            served: self.served,
            refusals: self.refusals,
            runs_ended: self.runs_ended,
            runs_expired: self.runs_expired,
            settings_expired: self.settings_expired,
            workers: 1,
        }
    }

    /// The per-run settings store, for the settings queryable.
    pub fn pending(&self) -> PendingSettings {
        self.pending.clone()
    }

    /// The policy a run gets when no per-run settings came for it.
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }

    /// Handles one request addressed to the key of `key_run`. Never panics.
    pub fn handle(&mut self, key_run: &str, payload: &[u8], encoding: Encoding) -> Answer {
        self.handle_at(key_run, payload, encoding, Instant::now())
    }

    /// [`Service::handle`] with the arrival time given. Every refusal is counted in the total, and
    /// in the count of the key's run when the request could be decoded and the run holds state.
    pub fn handle_at(
        &mut self,
        key_run: &str,
        payload: &[u8],
        encoding: Encoding,
        now: Instant,
    ) -> Answer {
        let refuse = |seq: u64, error: WireError| Answer::Refuse {
            error: ErrorReplyOut { seq, error },
            encoding,
        };
        // Before any decoding work: an oversized payload cannot be attributed to a run.
        if payload.len() > self.limits.max_payload {
            self.refusals += 1;
            return refuse(
                0,
                WireError::new(
                    ErrorCode::Length,
                    format!(
                        "payload of {} bytes exceeds the limit of {} bytes",
                        payload.len(),
                        self.limits.max_payload
                    ),
                ),
            );
        }
        let request = match codec::decode::<StepRequest>(payload, encoding) {
            Ok(r) => r,
            Err(error) => {
                self.refusals += 1;
                return refuse(0, error);
            }
        };
        let answer = match codec::validate_request(&request, None) {
            Ok(()) => self.serve_request(key_run, request, encoding, now),
            Err(error) => refuse(request.seq, error),
        };
        let run = self.runs.get_mut(key_run);
        match answer {
            Answer::Refuse { .. } => {
                self.refusals += 1;
                if let Some(run) = run {
                    run.refusals += 1;
                    run.last_request = now;
                    run.ended_at = None;
                }
                answer
            }
            Answer::Reply {
                run: name,
                reply,
                request,
                encoding,
                ..
            } => {
                self.served += 1;
                let refusals = run.map_or(0, |r| {
                    r.last_request = now;
                    r.ended_at = None;
                    r.refusals
                });
                Answer::Reply {
                    run: name,
                    reply,
                    request,
                    encoding,
                    refusals,
                }
            }
        }
    }

    /// Serves a decoded, validated request; the caller counts the outcome.
    fn serve_request(
        &mut self,
        key_run: &str,
        request: StepRequest,
        encoding: Encoding,
        now: Instant,
    ) -> Answer {
        let refuse = |seq: u64, error: WireError| Answer::Refuse {
            error: ErrorReplyOut { seq, error },
            encoding,
        };
        let seq = request.seq;
        let joints = request.state.q.len();
        if request.run != key_run {
            return refuse(
                seq,
                WireError::new(
                    ErrorCode::Run,
                    format!(
                        "request run {:?} differs from the key's run {key_run:?}",
                        request.run
                    ),
                ),
            );
        }
        if seq == 0 {
            let built = match self.pending.take(key_run) {
                Some(custom) => custom.settings.policy(custom.kind),
                None => self.settings.policy(self.kind),
            };
            match built {
                Ok(policy) => {
                    let refusals = self.runs.get(key_run).map_or(0, |r| r.refusals);
                    self.runs.insert(
                        key_run.to_string(),
                        Run {
                            policy,
                            next_seq: 0,
                            encoding,
                            joints,
                            last_t: request.t,
                            refusals,
                            last_request: now,
                            ended_at: None,
                        },
                    );
                }
                Err(e) => {
                    return refuse(seq, WireError::new(ErrorCode::Internal, e.to_string()));
                }
            }
        }
        let Some(run) = self.runs.get_mut(key_run) else {
            return refuse(seq, WireError::new(ErrorCode::Sequence, format!("run {key_run:?} has not started: its first request must have seq 0, got {seq}")));
        };
        if seq != run.next_seq {
            return refuse(
                seq,
                WireError::new(
                    ErrorCode::Sequence,
                    format!(
                        "expected seq {} in run {key_run:?}, got {seq}",
                        run.next_seq
                    ),
                ),
            );
        }
        if joints != run.joints {
            return refuse(
                seq,
                WireError::new(
                    ErrorCode::Length,
                    format!(
                        "run {key_run:?} started with {} joints, this request has {joints}",
                        run.joints
                    ),
                ),
            );
        }
        if seq > 0 && request.t <= run.last_t {
            return refuse(
                seq,
                WireError::new(
                    ErrorCode::Sequence,
                    format!(
                        "time must move forward in run {key_run:?}: t = {} after t = {}",
                        request.t, run.last_t
                    ),
                ),
            );
        }
        let measured = outputs_of(&request.state, request.contact);
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            run.policy
                .step(request.t, request.dt, request.contact, &measured)
        }));
        let command = match outcome {
            Ok(Ok(c)) => c,
            Ok(Err(e)) => {
                return refuse(seq, WireError::new(policy_code(&e), e.to_string()));
            }
            Err(_) => {
                self.runs.remove(key_run);
                return refuse(
                    seq,
                    WireError::new(
                        ErrorCode::Internal,
                        "the policy failed internally; the run was reset (start again with seq 0)",
                    ),
                );
            }
        };
        let reply = reply_of(seq, command);
        if let Some(field) = reply.first_non_finite() {
            return refuse(
                seq,
                WireError::new(
                    ErrorCode::Internal,
                    format!("the policy produced a non-finite {field}"),
                ),
            );
        }
        run.next_seq = seq + 1;
        run.last_t = request.t;
        run.encoding = encoding;
        Answer::Reply {
            run: key_run.to_string(),
            reply,
            request,
            encoding,
            refusals: run.refusals,
        }
    }
}

/// One step's publications, handed to the publishing thread.
struct Publication {
    run: String,
    reply: StepReply,
    request: StepRequest,
    encoding: Encoding,
    refusals: u64,
}

/// Publishes `stiffness`, `optimizer` and `telemetry` on its own thread, in order, so that the
/// reply loop goes back to the next request at once.
struct Publisher {
    queue: Option<std::sync::mpsc::SyncSender<Publication>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Publisher {
    fn start(session: &Session) -> Self {
        let (queue, work) = std::sync::mpsc::sync_channel::<Publication>(1024);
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
        }
    }

    fn send(&self, p: Publication) {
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

fn publish(session: &Session, p: Publication) -> Result<()> {
    let Publication {
        run,
        reply,
        request,
        encoding,
        refusals,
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
    Ok(())
}

/// Sends the reply (and hands its publications to `publisher`), or the refusal.
fn answer(publisher: Option<&Publisher>, query: &Query, answer: Answer) -> Result<()> {
    match answer {
        Answer::Reply {
            run,
            reply,
            request,
            encoding,
            refusals,
        } => {
            let bytes = codec::encode(&reply, encoding).map_err(|e| anyhow!("{e}"))?;
            query
                .reply(query.key_expr().clone(), bytes)
                .encoding(encoding.mime())
                .wait()
                .map_err(|e| anyhow!("reply: {e}"))?;
            if let Some(publisher) = publisher {
                publisher.send(Publication {
                    run,
                    reply,
                    request,
                    encoding,
                    refusals,
                });
            }
        }
        Answer::Refuse { error, encoding } => {
            let bytes = codec::encode(&error.error.reply(error.seq), encoding)
                .map_err(|e| anyhow!("{e}"))?;
            query
                .reply_err(bytes)
                .encoding(encoding.mime())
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

fn lock(shard: &Mutex<Service>) -> std::sync::MutexGuard<'_, Service> {
    shard.lock().unwrap_or_else(|p| p.into_inner())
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
    let step_key = format!("vsj/{chunk}/controller/step");
    let alive_key = keys::alive(&chunk);
    let settings_key = format!("vsj/{chunk}/controller/settings");
    let orchestrators_key = keys::orchestrator_alive(&chunk);
    let pending = service.pending();
    let default_kind = service.kind();
    let others: Vec<Service> = (1..workers).map(|_| service.shard()).collect();
    let shards: Arc<Vec<Mutex<Service>>> = Arc::new(
        std::iter::once(service)
            .chain(others)
            .map(Mutex::new)
            .collect(),
    );
    // refused because a worker's queue was full: no shard saw them
    let overloaded = Arc::new(AtomicU64::new(0));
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
    let (status_shards, status_pending, status_overloaded) =
        (shards.clone(), pending.clone(), overloaded.clone());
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
            let (shards, pending, overloaded, scope, in_flight) = (
                status_shards.clone(),
                status_pending.clone(),
                status_overloaded.clone(),
                status_scope.clone(),
                status_in_flight.clone(),
            );
            let counter = in_flight.clone();
            let spawned = std::thread::Builder::new()
                .name("status".into())
                .spawn(move || {
                    let status = total_status(&shards, &pending, &overloaded);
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
    let _queryable = session
        .declare_queryable(&step_key)
        .callback(move |query| {
            let run = keys::run_of(query.key_expr().as_str()).unwrap_or_default();
            let queue = &step_queues[worker_of(run, step_queues.len())];
            match queue.try_send(Event::Request(query)) {
                Ok(()) => {}
                Err(std::sync::mpsc::TrySendError::Full(Event::Request(query))) => {
                    step_overloaded.fetch_add(1, Ordering::Relaxed);
                    let encoding = query
                        .encoding()
                        .map_or(Encoding::Bincode, |e| Encoding::from_mime(&e.to_string()));
                    let refusal = Answer::Refuse {
                        error: ErrorReplyOut {
                            seq: 0,
                            error: WireError::new(
                                ErrorCode::Internal,
                                format!("the service is overloaded: {QUEUE_DEPTH} requests wait on this run's worker"),
                            ),
                        },
                        encoding,
                    };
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
    let ended_queues = queues.clone();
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
                let _ = ended_queues[worker_of(run, ended_queues.len())].try_send(event);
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
        for (shard, inbox) in shards.iter().zip(inboxes) {
            let stop = &stop;
            scope.spawn(move || work(session, shard, inbox, stop));
        }
    });
    Ok(total_status(&shards, &pending, &overloaded))
}

/// One worker: its runs' requests and end notices, in order, and the periodic freeing of its runs.
fn work(
    session: &Session,
    shard: &Mutex<Service>,
    inbox: std::sync::mpsc::Receiver<Event>,
    stop: &AtomicBool,
) {
    let publisher = Publisher::start(session);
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
            let freed = lock(shard).expire(last_sweep);
            if freed != Freed::default() {
                eprintln!(
                    "controller-svc: freed {} run(s) whose orchestrator left, {} idle run(s), {} unused per-run settings",
                    freed.ended, freed.idle, freed.settings
                );
            }
        }
        match event {
            Some(Event::Request(query)) => serve_query(shard, &publisher, &query),
            Some(Event::Ended(run)) => lock(shard).run_ended(&run, Instant::now()),
            Some(Event::Returned(run)) => lock(shard).run_returned(&run),
            None => {}
        }
    }
}

fn serve_query(shard: &Mutex<Service>, publisher: &Publisher, query: &Query) {
    let key = query.key_expr().as_str().to_string();
    let encoding = query
        .encoding()
        .map_or(Encoding::Bincode, |e| Encoding::from_mime(&e.to_string()));
    let payload = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let result = {
        let mut service = lock(shard);
        match keys::run_of(&key) {
            Some(key_run) => service.handle(key_run, &payload, encoding),
            None => {
                service.refusals += 1;
                Answer::Refuse {
                    error: ErrorReplyOut {
                        seq: 0,
                        error: WireError::new(ErrorCode::Run, format!("key {key} names no run")),
                    },
                    encoding,
                }
            }
        }
    };
    if let Err(e) = answer(Some(publisher), query, result) {
        eprintln!("controller-svc: could not answer on {key}: {e:#}");
    }
}

/// The counts of every shard, the shared settings store, and the overload refusals.
fn total_status(
    shards: &[Mutex<Service>],
    pending: &PendingSettings,
    overloaded: &AtomicU64,
) -> Status {
    let mut total = Status::default();
    for shard in shards {
        total.add(&lock(shard).status());
    }
    total.pending_settings = pending.len();
    total.refusals += overloaded.load(Ordering::Relaxed);
    total.workers = shards.len();
    total
}

/// A raw responder for benchmarks: answers every query on `vsj/*/controller/step` with
/// `reply_bytes` fixed bytes, decoding nothing. It is the baseline that the lockstep overhead is measured against.
pub fn echo(session: &Session, reply_bytes: usize, stop: Arc<AtomicBool>) -> Result<()> {
    let queryable = session
        .declare_queryable(keys::STEP_ALL_RUNS)
        .wait()
        .map_err(|e| anyhow!("declaring the echo queryable: {e}"))?;
    let _token = session
        .liveliness()
        .declare_token(keys::alive("*"))
        .wait()
        .map_err(|e| anyhow!("declaring the token: {e}"))?;
    let reply = vec![0u8; reply_bytes];
    while !stop.load(Ordering::Relaxed) {
        if let Ok(Some(query)) = queryable.recv_timeout(Duration::from_millis(100)) {
            let _ = query
                .reply(query.key_expr().clone(), reply.clone())
                .encoding(Encoding::Bincode.mime())
                .wait();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
            Answer::Reply { reply, .. } => reply,
            Answer::Refuse { error, .. } => panic!("refused: {}", error.error),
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
            Answer::Reply {
                reply, refusals, ..
            } => Ok((reply.seq, refusals)),
            Answer::Refuse { error, .. } => Err((error.error.code, error.error.message)),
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
                Answer::Refuse { error, .. } => {
                    assert_eq!(error.seq, 0);
                    assert_eq!(error.error.code, ErrorCode::Length, "{}", error.error);
                    assert!(
                        error.error.message.contains("65537 bytes"),
                        "{}",
                        error.error
                    );
                }
                Answer::Reply { .. } => panic!("an oversized payload was accepted"),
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

    #[test]
    fn bad_per_run_settings_are_refused_with_the_reason_and_change_nothing() {
        let mut service = Service::new(Settings::default(), PolicyKind::SoftGrasp).unwrap();
        let pending = service.pending();
        for (text, needle) in [
            ("[soft_grasp]\nbogus = 1\n", "bogus"),
            ("policy = \"magic\"\n", "magic"),
            ("policy = 3\n", "policy"),
            ("[fixed]\nstiffness = -1.0\n", "stiffness"),
            ("not toml", "per-run settings"),
        ] {
            let err = pending
                .configure("a", text, service.kind())
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "{text:?}: {err}");
        }
        assert!(pending.configure("a/b", "", service.kind()).is_err());
        assert_eq!(start(&mut service, "a").k_cmd, vec![3000.0; 2]);
    }

    #[test]
    fn per_run_settings_are_bounded_in_size_and_in_number() {
        let service = Service::new(Settings::default(), PolicyKind::SoftGrasp).unwrap();
        let pending = service.pending();
        let fixed = "policy = \"fixed\"\n";
        let padded = format!("{fixed}#{}\n", "x".repeat(MAX_SETTINGS_BYTES));
        let err = pending
            .configure("big", &padded, service.kind())
            .unwrap_err();
        assert!(err.to_string().contains("exceed the limit"), "{err}");
        assert_eq!(pending.len(), 0);
        for i in 0..MAX_PENDING_SETTINGS {
            pending
                .configure(&format!("r{i}"), fixed, service.kind())
                .unwrap();
        }
        let err = pending
            .configure("one-more", fixed, service.kind())
            .unwrap_err();
        assert!(
            err.to_string().contains("already have settings waiting"),
            "{err}"
        );
        // a run that has settings waiting may replace them
        pending.configure("r0", fixed, service.kind()).unwrap();
        assert_eq!(pending.len(), MAX_PENDING_SETTINGS);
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
            Answer::Reply { reply, .. } => reply.tau_d,
            Answer::Refuse { error, .. } => panic!("refused: {}", error.error),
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
