//! The controller as a Zenoh service (SPEC.md §3): a queryable on `vsj/*/controller/step` (or one
//! run's key), per-run policy state (`seq == 0` starts or resets a run), the `stiffness`,
//! `telemetry` and `optimizer` publications, and the liveliness token.
//!
//! A bad request gets an `ErrorReply` through `reply_err` naming the problem; the service goes on
//! serving every run. Replies and publications use the encoding the run's requests came in.

use crate::policy::{
    Command, FixedStiffness, FixedStiffnessConfig, Policy, PolicyError, SoftGrasp, SoftGraspConfig,
};
use anyhow::{anyhow, Context, Result};
use serde::Deserialize;
use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vsj_dynamics::plant::Outputs;
use vsj_protocol::codec::{self, Encoding, Finite, WireError};
use vsj_protocol::{
    keys, ErrorCode, OptimizerSample, PlantState, StepReply, StepRequest, StiffnessSample,
    Telemetry, VERSION,
};
use zenoh::query::Query;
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

/// Per-run settings received and not yet used, by run id. Shared between the settings queryable's
/// callback and the step loop; the next `seq == 0` of a run takes (consumes) its entry.
#[derive(Clone, Debug, Default)]
pub struct PendingSettings(Arc<Mutex<HashMap<String, RunSettings>>>);

impl PendingSettings {
    /// Stores `text` for the next start of `run`, or says why it is refused.
    pub fn configure(&self, run: &str, text: &str, default_kind: PolicyKind) -> Result<()> {
        keys::validate_run(run).map_err(|e| anyhow!(e))?;
        let settings = RunSettings::parse(text, default_kind)?;
        self.0
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(run.to_string(), settings);
        Ok(())
    }

    fn take(&self, run: &str) -> Option<RunSettings> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).remove(run)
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
    /// when the run's last request arrived, for [`Service::expire_idle`]
    last_request: Instant,
}

/// Limits on what the service accepts and keeps (issue 6, input limits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// largest request payload accepted, bytes; larger ones are refused (`length`) undecoded
    pub max_payload: usize,
    /// a run with no request for this long is freed
    pub idle_timeout: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_payload: 64 * 1024,
            idle_timeout: Duration::from_secs(60),
        }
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
        })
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

    /// Frees every run whose last request is older than the idle timeout at `now`; returns how many.
    /// A later request of a freed run with `seq > 0` is refused as not started.
    pub fn expire_idle(&mut self, now: Instant) -> usize {
        let timeout = self.limits.idle_timeout;
        let before = self.runs.len();
        self.runs
            .retain(|_, run| now.saturating_duration_since(run.last_request) <= timeout);
        before - self.runs.len()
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

fn answer(publisher: &Publisher, query: &Query, answer: Answer) -> Result<()> {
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
            publisher.send(Publication {
                run,
                reply,
                request,
                encoding,
                refusals,
            });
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

/// How often the serve loop wakes to check `stop` and free idle runs.
const SWEEP_PERIOD: Duration = Duration::from_millis(100);

/// Serves until `stop` is set. `run` limits the service to one run id; None serves them all.
pub fn serve(
    session: &Session,
    service: &mut Service,
    run: Option<&str>,
    stop: Arc<AtomicBool>,
) -> Result<()> {
    serve_scope(session, service, run.map_or(Scope::All, Scope::Run), stop)
}

/// Serves the runs of `scope` until `stop` is set: the step queryable, the liveliness token, and the
/// per-run settings queryable `vsj/{run}/controller/settings` (replies `ok`, or `reply_err` with the reason).
pub fn serve_scope(
    session: &Session,
    service: &mut Service,
    scope: Scope,
    stop: Arc<AtomicBool>,
) -> Result<()> {
    let chunk = scope.chunk();
    let step_key = format!("vsj/{chunk}/controller/step");
    let alive_key = keys::alive(&chunk);
    let settings_key = format!("vsj/{chunk}/controller/settings");
    let pending = service.pending();
    let default_kind = service.kind();
    // A callback: settings arrive while the step loop may be busy with another run.
    let _settings = session
        .declare_queryable(&settings_key)
        .callback(move |query| {
            let key = query.key_expr().as_str().to_string();
            let text = query
                .payload()
                .map(|p| String::from_utf8_lossy(&p.to_bytes()).into_owned())
                .unwrap_or_default();
            let outcome = match keys::run_of(&key) {
                Some(run) => pending.configure(run, &text, default_kind),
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
    let queryable = session
        .declare_queryable(&step_key)
        .wait()
        .map_err(|e| anyhow!("declaring {step_key}: {e}"))?;
    let _token = session
        .liveliness()
        .declare_token(&alive_key)
        .wait()
        .map_err(|e| anyhow!("declaring {alive_key}: {e}"))?;
    eprintln!("controller-svc: serving {step_key}");
    let publisher = Publisher::start(session);
    let mut last_sweep = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        // Freeing idle runs on every tick, not only when requests come, bounds memory on a quiet bus.
        if last_sweep.elapsed() >= SWEEP_PERIOD {
            last_sweep = Instant::now();
            let freed = service.expire_idle(last_sweep);
            if freed > 0 {
                eprintln!("controller-svc: freed {freed} idle run(s)");
            }
        }
        let query = match queryable.recv_timeout(SWEEP_PERIOD) {
            Ok(Some(q)) => q,
            Ok(None) => continue,
            Err(e) => return Err(anyhow!("queryable closed: {e}")),
        };
        let key = query.key_expr().as_str().to_string();
        let encoding = query
            .encoding()
            .map_or(Encoding::Bincode, |e| Encoding::from_mime(&e.to_string()));
        let payload = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let result = match keys::run_of(&key) {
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
        };
        if let Err(e) = answer(&publisher, &query, result) {
            eprintln!("controller-svc: could not answer on {key}: {e:#}");
        }
    }
    eprintln!(
        "controller-svc: stopping ({} requests served, {} refused)",
        service.served, service.refusals
    );
    Ok(())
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
            service.expire_idle(t0 + Duration::from_secs(60)),
            0,
            "not past the timeout"
        );
        assert_eq!(service.expire_idle(t0 + Duration::from_secs(61)), 1);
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
        assert_eq!(service.expire_idle(t0 + Duration::from_secs(200)), 2);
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
}
