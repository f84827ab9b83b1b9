//! What the dashboard knows: the runs seen on Zenoh, each split into cases, each case's samples
//! kept by `seq`, the bad samples counted by reason, and the SPEC §5 metrics of finished cases.
//!
//! A case starts with the orchestrator's [`CaseAnnouncement`] (phase `start`), or, from a publisher
//! that announces nothing, with a sample of `seq == 0` after samples of a higher `seq`. Under one
//! run id a `compare` runs its cases one after another, `seq` restarting at 0 each time, so this is
//! what keeps them apart. Inside an announced case that has not ended, `seq` going back to 0 is a
//! resume's replay (docs: README, "Failure behaviour"): the replayed samples replace the recorded ones
//! of the same `seq`, which they equal.
//!
//! Nothing here does I/O or knows about HTTP: [`Store::apply`] takes one received payload and
//! returns the JSON text of what changed, for the clients watching that run.

use serde::Serialize;
use serde_json::json;
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use vsj_protocol::codec::{self, Encoding, WireError};
use vsj_protocol::{
    keys, CaseAnnouncement, CasePhase, ErrorCode, OptimizerSample, PlantState, StepReply,
    StiffnessSample, Telemetry,
};

/// How much the dashboard holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// runs held at once; a new run past it evicts the least recently active run that is not live,
    /// or is refused when all are live
    pub max_runs: usize,
    /// samples of each kind kept per case; past it the oldest are dropped (and counted)
    pub max_samples: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_runs: 64,
            max_samples: 30_000,
        }
    }
}

/// A run with no sample for this long is no longer live, µs.
pub const LIVE_US: u64 = 2_000_000;
/// An announcement this soon after an unannounced case opened is that case's (its first sample
/// overtook it), µs.
const ATTACH_US: u64 = 2_000_000;

/// The publication a payload came on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    /// `vsj/{run}/telemetry`
    Telemetry,
    /// `vsj/{run}/stiffness`
    Stiffness,
    /// `vsj/{run}/optimizer`
    Optimizer,
    /// `vsj/{run}/orchestrator/case`
    Case,
}

impl Topic {
    /// The topic of a `vsj/{run}/...` key, and its run.
    pub fn of_key(key: &str) -> Option<(Topic, &str)> {
        let run = keys::run_of(key)?;
        let topic = match &key[4 + run.len()..] {
            "/telemetry" => Topic::Telemetry,
            "/stiffness" => Topic::Stiffness,
            "/optimizer" => Topic::Optimizer,
            "/orchestrator/case" => Topic::Case,
            _ => return None,
        };
        Some((topic, run))
    }
}

/// One payload as it arrived.
#[derive(Clone, Debug)]
pub struct Incoming {
    /// the Zenoh key it came on
    pub key: String,
    /// its bytes, as published
    pub payload: Vec<u8>,
    /// the encoding it is decoded with
    pub encoding: Encoding,
    /// the publisher's Zenoh timestamp, if it set one, µs since the Unix epoch
    pub published_us: Option<u64>,
    /// when the dashboard received it, µs since the Unix epoch
    pub received_us: u64,
}

/// A telemetry sample as the page gets it.
#[derive(Clone, Debug, Serialize)]
pub struct TelemetryRow {
    /// the step's sequence number
    pub seq: u64,
    /// the step's time, s
    pub t: f64,
    /// the plant state the controller received
    pub state: PlantState,
    /// the controller's reply
    pub command: StepReply,
    /// refused requests of the run so far
    pub refusals: u64,
    /// when the dashboard received it, µs since the Unix epoch
    pub received_us: u64,
    /// the publisher's Zenoh timestamp, if it set one, µs since the Unix epoch
    #[serde(skip_serializing_if = "Option::is_none")]
    pub published_us: Option<u64>,
}

/// A stiffness sample as the page gets it.
#[derive(Clone, Debug, Serialize)]
pub struct StiffnessRow {
    /// the step's sequence number
    pub seq: u64,
    /// the step's time, s
    pub t: f64,
    /// the stiffness the plant has, N m/rad per joint
    pub k_actual: Vec<f64>,
    /// the stiffness the controller wants, N m/rad per joint
    pub k_desired: Vec<f64>,
    /// when the dashboard received it, µs since the Unix epoch
    pub received_us: u64,
}

/// An optimiser sample as the page gets it.
#[derive(Clone, Debug, Serialize)]
pub struct OptimizerRow {
    /// the sample as published
    #[serde(flatten)]
    pub sample: OptimizerSample,
    /// when the dashboard received it, µs since the Unix epoch
    pub received_us: u64,
}

/// Samples kept by a key (`seq`, or arrival order), the oldest dropped past the limit.
#[derive(Debug)]
struct Series<T> {
    rows: VecDeque<(u64, Arc<T>)>,
    dropped: u64,
}

impl<T> Default for Series<T> {
    fn default() -> Self {
        Self {
            rows: VecDeque::new(),
            dropped: 0,
        }
    }
}

impl<T> Series<T> {
    /// Inserts in key order; a row of a key already held replaces it.
    fn put(&mut self, key: u64, row: Arc<T>, limit: usize) {
        match self.rows.back() {
            Some((last, _)) if *last < key => self.rows.push_back((key, row)),
            None => self.rows.push_back((key, row)),
            _ => match self.rows.binary_search_by_key(&key, |(k, _)| *k) {
                Ok(i) => self.rows[i].1 = row,
                Err(i) => self.rows.insert(i, (key, row)),
            },
        }
        while self.rows.len() > limit.max(1) {
            self.rows.pop_front();
            self.dropped += 1;
        }
    }

    fn len(&self) -> usize {
        self.rows.len()
    }

    fn last_key(&self) -> Option<u64> {
        self.rows.back().map(|(k, _)| *k)
    }

    fn first_key(&self) -> Option<u64> {
        self.rows.front().map(|(k, _)| *k)
    }

    fn values(&self) -> impl Iterator<Item = &T> {
        self.rows.iter().map(|(_, r)| r.as_ref())
    }
}

/// The metrics of a finished case, or why there are none.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum CaseMetrics {
    /// the SPEC §5 metrics by name
    Computed(BTreeMap<&'static str, f64>),
    /// why they cannot be computed
    Missing {
        /// the reason
        missing: String,
    },
}

/// One case of a run.
#[derive(Debug)]
pub struct Case {
    start: Option<CaseAnnouncement>,
    end: Option<CaseAnnouncement>,
    opened_us: u64,
    /// when the end announcement arrived, µs
    ended_us: u64,
    telemetry: Series<TelemetryRow>,
    stiffness: Series<StiffnessRow>,
    optimizer: Series<OptimizerRow>,
    optimizer_count: u64,
    /// the highest `seq` seen of telemetry or stiffness
    seq_high: Option<u64>,
    /// times `seq` went back to 0 inside the announced case (resume replays)
    restarts: u64,
    metrics: Option<CaseMetrics>,
}

impl Case {
    fn new(now_us: u64) -> Self {
        Self {
            start: None,
            end: None,
            opened_us: now_us,
            ended_us: 0,
            telemetry: Series::default(),
            stiffness: Series::default(),
            optimizer: Series::default(),
            optimizer_count: 0,
            seq_high: None,
            restarts: 0,
            metrics: None,
        }
    }

    fn announced(&self) -> bool {
        self.start.is_some()
    }

    fn ended(&self) -> bool {
        self.end.is_some()
    }

    /// The announcement that describes the case (its start, or its end when the start was missed).
    fn description(&self) -> Option<&CaseAnnouncement> {
        self.start.as_ref().or(self.end.as_ref())
    }

    /// The case's name, once an announcement of it arrived.
    pub fn name(&self) -> Option<&str> {
        self.description().map(|a| a.case.as_str())
    }

    /// Joints, from the announcement, else from the first sample.
    fn joints(&self) -> Option<usize> {
        self.description().map(|a| a.joints as usize).or_else(|| {
            self.telemetry
                .values()
                .next()
                .map(|r| r.state.q.len())
                .or_else(|| self.stiffness.values().next().map(|r| r.k_actual.len()))
        })
    }

    /// start, finished, failed, or none (unannounced)
    fn phase(&self) -> &'static str {
        match (&self.end, &self.start) {
            (Some(e), _) if e.phase == CasePhase::Failed => "failed",
            (Some(_), _) => "finished",
            (None, Some(_)) => "running",
            (None, None) => "unannounced",
        }
    }

    /// The case as the page lists it (no samples).
    fn summary(&self, index: usize, label: &str) -> serde_json::Value {
        let d = self.description();
        json!({
            "index": index,
            "label": label,
            "name": self.name(),
            "phase": self.phase(),
            "joints": self.joints(),
            "steps": d.map(|a| a.steps),
            "start": d.map(|a| a.start),
            "stop": d.map(|a| a.stop),
            "step": d.map(|a| a.step),
            "geometry": d.and_then(|a| a.geometry.clone()),
            "impact": d.and_then(|a| a.impact),
            "final_t": self.end.as_ref().and_then(|e| e.final_t),
            "final_state": self.end.as_ref().and_then(|e| e.final_state.clone()),
            "error": self.end.as_ref().and_then(|e| e.error.clone()),
            "samples": self.telemetry.len(),
            "stiffness_samples": self.stiffness.len(),
            "optimizer_samples": self.optimizer_count,
            "first_seq": self.telemetry.first_key(),
            "last_seq": self.telemetry.last_key(),
            "dropped": self.telemetry.dropped + self.stiffness.dropped + self.optimizer.dropped,
            "restarts": self.restarts,
            "metrics": self.metrics,
        })
    }

    /// SPEC §5 metrics over the telemetry and the final state, through vsj-metrics, when the case
    /// finished with every sample `0 .. steps` received.
    fn compute_metrics(&mut self) {
        let Some(end) = &self.end else { return };
        if end.phase != CasePhase::Finished {
            self.metrics = Some(CaseMetrics::Missing {
                missing: "the case failed".into(),
            });
            return;
        }
        let steps = end.steps;
        let have = self.telemetry.len() as u64;
        let contiguous = self.telemetry.first_key() == Some(0)
            && self.telemetry.last_key() == steps.checked_sub(1)
            && have == steps;
        let (Some(final_state), Some(final_t)) = (&end.final_state, end.final_t) else {
            self.metrics = Some(CaseMetrics::Missing {
                missing: "the announcement carries no final state".into(),
            });
            return;
        };
        if !contiguous {
            self.metrics = Some(CaseMetrics::Missing {
                missing: format!("{have} of {steps} samples received"),
            });
            return;
        }
        let n = end.joints as usize;
        let mut series = vsj_metrics::Trajectory::new(n);
        for row in self.telemetry.values() {
            series.push(row.t, row.state.base_omega, &row.state.qd, &row.state.k);
        }
        series.push(
            final_t,
            final_state.base_omega,
            &final_state.qd,
            &final_state.k,
        );
        let (t0, duration) = self
            .description()
            .and_then(|a| a.impact)
            .map(|i| (i.t0, i.duration))
            .unwrap_or((end.start, 0.0));
        let metrics = vsj_metrics::Metrics::compute(&series, t0, duration);
        self.metrics = Some(CaseMetrics::Computed(
            metrics.iter().map(|(m, v)| (m.name(), v)).collect(),
        ));
    }
}

/// Bad samples of a run, by reason.
#[derive(Clone, Debug, Default, Serialize)]
pub struct BadSamples {
    /// bad samples of the run
    pub total: u64,
    /// the count per reason (the wire error code)
    pub by_reason: BTreeMap<&'static str, u64>,
    /// the last one's message
    pub last: Option<String>,
}

impl BadSamples {
    fn count(&mut self, reason: &'static str, message: String) {
        self.total += 1;
        *self.by_reason.entry(reason).or_default() += 1;
        self.last = Some(message);
    }
}

/// One run id.
#[derive(Debug)]
pub struct Run {
    /// the run id ({run} of vsj/{run}/...)
    pub id: String,
    cases: Vec<Case>,
    first_us: u64,
    last_us: u64,
    bad: BadSamples,
}

impl Run {
    fn new(id: &str, now_us: u64) -> Self {
        Self {
            id: id.to_string(),
            cases: vec![],
            first_us: now_us,
            last_us: now_us,
            bad: BadSamples::default(),
        }
    }

    /// live, finished, failed or idle
    pub fn state(&self, now_us: u64) -> &'static str {
        match self.cases.last() {
            Some(c) if c.ended() => c.phase(),
            _ if now_us.saturating_sub(self.last_us) < LIVE_US => "live",
            _ => "idle",
        }
    }

    fn is_live(&self, now_us: u64) -> bool {
        self.state(now_us) == "live"
    }

    /// Display labels: the case's name, numbered when a name repeats ("fixed", "fixed (2)");
    /// "case N" for unannounced cases.
    fn labels(&self) -> Vec<String> {
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        self.cases
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let base = c
                    .name()
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("case {}", i + 1));
                let n = seen.entry(base.clone()).or_default();
                *n += 1;
                if *n == 1 {
                    base
                } else {
                    format!("{base} ({n})")
                }
            })
            .collect()
    }

    fn summary(&self, now_us: u64) -> serde_json::Value {
        let labels = self.labels();
        json!({
            "id": self.id,
            "state": self.state(now_us),
            "first_us": self.first_us,
            "last_us": self.last_us,
            "bad": self.bad,
            "cases": self.cases.iter().enumerate().map(|(i, c)| c.summary(i, &labels[i])).collect::<Vec<_>>(),
        })
    }

    /// The run as the status lists it: no geometry, states or samples.
    fn brief(&self, now_us: u64) -> serde_json::Value {
        let labels = self.labels();
        json!({
            "id": self.id,
            "state": self.state(now_us),
            "last_us": self.last_us,
            "bad": self.bad.total,
            "cases": self.cases.iter().zip(&labels).map(|(c, label)| json!({
                "label": label,
                "name": c.name(),
                "phase": c.phase(),
                "samples": c.telemetry.len(),
                "last_seq": c.telemetry.last_key(),
            })).collect::<Vec<_>>(),
        })
    }

    /// The case a sample of `seq` belongs to, opening one if the sample starts a case.
    ///
    /// The end announcement comes from the orchestrator and the samples from the controller, by
    /// other links: the case's last samples may arrive after its end. A sample that is not a
    /// case's first (`seq > 0`, within the case's steps), or an optimiser sample, that arrives
    /// within 2 s of the end belongs to the ended case.
    fn case_for(&mut self, seq: Option<u64>, now_us: u64) -> usize {
        let opens = match (self.cases.last_mut(), seq) {
            (None, _) => true,
            (Some(c), _) if c.ended() => {
                let steps = c.description().map_or(0, |a| a.steps);
                let late = now_us.saturating_sub(c.ended_us) < ATTACH_US
                    && seq.is_none_or(|s| s > 0 && s < steps);
                !late
            }
            (Some(c), Some(0)) if c.seq_high.is_some_and(|h| h > 0) => {
                if c.announced() {
                    c.restarts += 1;
                    false
                } else {
                    true
                }
            }
            _ => false,
        };
        if opens {
            self.cases.push(Case::new(now_us));
        }
        self.cases.len() - 1
    }

    /// The case an announcement belongs to, opening one if needed.
    fn case_for_announcement(&mut self, a: &CaseAnnouncement, now_us: u64) -> usize {
        match a.phase {
            CasePhase::Start => {
                let attach = self.cases.last().is_some_and(|c| {
                    !c.announced() && !c.ended() && now_us.saturating_sub(c.opened_us) < ATTACH_US
                });
                if !attach {
                    self.cases.push(Case::new(now_us));
                }
            }
            CasePhase::Finished | CasePhase::Failed => {
                let open = self
                    .cases
                    .iter()
                    .rposition(|c| !c.ended() && c.name().is_none_or(|name| name == a.case));
                match open {
                    Some(i) => return i,
                    None => self.cases.push(Case::new(now_us)),
                }
            }
        }
        self.cases.len() - 1
    }
}

/// Counters of the whole dashboard.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Counters {
    /// samples accepted
    pub accepted: u64,
    /// samples refused, over all runs (each also counted in its run, when the run is known)
    pub bad: u64,
    /// payloads on keys that name no valid run or no known topic
    pub bad_keys: u64,
    /// samples of a new run refused because `max_runs` live runs were held
    pub runs_refused: u64,
    /// runs dropped to make room for new ones
    pub runs_evicted: u64,
}

/// Every run the dashboard holds.
#[derive(Debug, Default)]
pub struct Store {
    limits: Limits,
    runs: BTreeMap<String, Run>,
    /// what was received, dropped and refused
    pub counters: Counters,
}

/// A change to send to the clients watching `run`: the JSON text of one message.
#[derive(Clone, Debug)]
pub struct Update {
    /// the run id
    pub run: String,
    /// the JSON text of the message
    pub message: Arc<str>,
}

fn reason(e: &WireError) -> &'static str {
    match e.code {
        ErrorCode::Decode => "decode",
        ErrorCode::Version => "version",
        ErrorCode::Run => "run",
        ErrorCode::Length => "length",
        ErrorCode::NonFinite => "non_finite",
        ErrorCode::Sequence => "sequence",
        ErrorCode::Internal => "internal",
    }
}

enum Parsed {
    Telemetry(Box<Telemetry>),
    Stiffness(StiffnessSample),
    Optimizer(OptimizerSample),
    Case(Box<CaseAnnouncement>),
}

impl Store {
    /// An empty store that keeps what `limits` allows.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            ..Self::default()
        }
    }

    /// What the store keeps.
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// The run `id`, if a sample of it arrived.
    pub fn run(&self, id: &str) -> Option<&Run> {
        self.runs.get(id)
    }

    /// How many runs the store holds.
    pub fn run_count(&self) -> usize {
        self.runs.len()
    }

    /// The runs, most recently active first, as the page lists them.
    pub fn summaries(&self, now_us: u64) -> Vec<serde_json::Value> {
        let mut runs: Vec<&Run> = self.runs.values().collect();
        runs.sort_by(|a, b| b.last_us.cmp(&a.last_us).then(a.id.cmp(&b.id)));
        runs.iter().map(|r| r.summary(now_us)).collect()
    }

    /// The runs, most recently active first, briefly (for the status).
    pub fn briefs(&self, now_us: u64) -> Vec<serde_json::Value> {
        let mut runs: Vec<&Run> = self.runs.values().collect();
        runs.sort_by(|a, b| b.last_us.cmp(&a.last_us).then(a.id.cmp(&b.id)));
        runs.iter().map(|r| r.brief(now_us)).collect()
    }

    /// Everything held about one run, samples included; None for an unknown run.
    pub fn snapshot(&self, id: &str, now_us: u64) -> Option<serde_json::Value> {
        let run = self.runs.get(id)?;
        let labels = run.labels();
        let cases: Vec<_> = run
            .cases
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let mut v = c.summary(i, &labels[i]);
                v["telemetry"] = json!(c.telemetry.values().collect::<Vec<_>>());
                v["stiffness"] = json!(c.stiffness.values().collect::<Vec<_>>());
                v["optimizer"] = json!(c.optimizer.values().collect::<Vec<_>>());
                v
            })
            .collect();
        Some(json!({
            "type": "snapshot",
            "run": run.summary(now_us),
            "cases": cases,
        }))
    }

    /// Makes room for a new run; false when every held run is live.
    fn admit(&mut self, now_us: u64) -> bool {
        if self.runs.len() < self.limits.max_runs.max(1) {
            return true;
        }
        let oldest = self
            .runs
            .values()
            .filter(|r| !r.is_live(now_us))
            .min_by_key(|r| r.last_us)
            .map(|r| r.id.clone());
        match oldest {
            Some(id) => {
                self.runs.remove(&id);
                self.counters.runs_evicted += 1;
                true
            }
            None => false,
        }
    }

    fn parse(topic: Topic, m: &Incoming) -> Result<Parsed, WireError> {
        Ok(match topic {
            Topic::Telemetry => {
                let t: Telemetry = codec::decode(&m.payload, m.encoding)?;
                codec::validate_telemetry(&t, None)?;
                Parsed::Telemetry(Box::new(t))
            }
            Topic::Stiffness => {
                let s: StiffnessSample = codec::decode(&m.payload, m.encoding)?;
                codec::validate_stiffness(&s, None)?;
                Parsed::Stiffness(s)
            }
            Topic::Optimizer => Parsed::Optimizer(codec::decode(&m.payload, m.encoding)?),
            Topic::Case => {
                let a: CaseAnnouncement = codec::decode(&m.payload, m.encoding)?;
                codec::validate_case(&a)?;
                Parsed::Case(Box::new(a))
            }
        })
    }

    /// Takes one payload: decodes and checks it, files it under its run and case, and returns the
    /// messages for the run's watchers. A bad payload is counted (in its run, when the run id in
    /// the key is valid) and changes nothing else.
    pub fn apply(&mut self, m: &Incoming) -> Vec<Update> {
        let now_us = m.received_us;
        let Some((topic, run_id)) = Topic::of_key(&m.key) else {
            self.counters.bad_keys += 1;
            return vec![];
        };
        if keys::validate_run(run_id).is_err() {
            self.counters.bad_keys += 1;
            return vec![];
        }
        if !self.runs.contains_key(run_id) {
            if !self.admit(now_us) {
                self.counters.runs_refused += 1;
                return vec![];
            }
            self.runs
                .insert(run_id.to_string(), Run::new(run_id, now_us));
        }
        let limit = self.limits.max_samples;
        let run = self.runs.get_mut(run_id).expect("inserted above");
        run.last_us = now_us;
        let parsed = Self::parse(topic, m).and_then(|p| {
            let field_run = match &p {
                Parsed::Telemetry(t) => Some(&t.run),
                Parsed::Stiffness(s) => Some(&s.run),
                Parsed::Case(a) => Some(&a.run),
                Parsed::Optimizer(_) => None,
            };
            match field_run {
                Some(r) if r != run_id => Err(WireError::new(
                    ErrorCode::Run,
                    format!("the message's run {r:?} is not the key's {run_id:?}"),
                )),
                _ => Ok(p),
            }
        });
        let parsed = parsed.and_then(|p| {
            // a sample must match its case's joint count
            let (seq, joints) = match &p {
                Parsed::Telemetry(t) => (Some(t.seq), t.state.q.len()),
                Parsed::Stiffness(s) => (Some(s.seq), s.k_actual.len()),
                _ => return Ok(p),
            };
            let expected = run
                .cases
                .last()
                // an unannounced case's seq 0 opens a new case, of any joint count
                .filter(|c| !c.ended() && (seq != Some(0) || c.announced()))
                .and_then(Case::joints);
            match expected {
                Some(n) if n != joints => Err(WireError::new(
                    ErrorCode::Length,
                    format!("{joints} joints where the case has {n}"),
                )),
                _ => Ok(p),
            }
        });
        let parsed = match parsed {
            Ok(p) => p,
            Err(e) => {
                self.counters.bad += 1;
                let topic_name = match topic {
                    Topic::Telemetry => "telemetry",
                    Topic::Stiffness => "stiffness",
                    Topic::Optimizer => "optimizer",
                    Topic::Case => "case",
                };
                run.bad.count(reason(&e), format!("{topic_name}: {e}"));
                return vec![Update {
                    run: run_id.to_string(),
                    message: json!({"type": "bad", "run": run_id, "bad": run.bad})
                        .to_string()
                        .into(),
                }];
            }
        };
        self.counters.accepted += 1;
        let message = match parsed {
            Parsed::Telemetry(t) => {
                let index = run.case_for(Some(t.seq), now_us);
                let case = &mut run.cases[index];
                case.seq_high = Some(case.seq_high.map_or(t.seq, |h| h.max(t.seq)));
                let row = Arc::new(TelemetryRow {
                    seq: t.seq,
                    t: t.t,
                    state: t.state,
                    command: t.command,
                    refusals: t.refusals,
                    received_us: m.received_us,
                    published_us: m.published_us,
                });
                let message =
                    json!({"type": "telemetry", "run": run_id, "case": index, "row": &*row});
                case.telemetry.put(row.seq, row, limit);
                if case.ended() {
                    // a late sample: the case may be complete now
                    case.compute_metrics();
                    let labels = run.labels();
                    let summary = json!({
                        "type": "case",
                        "run": run_id,
                        "case": index,
                        "summary": run.cases[index].summary(index, &labels[index]),
                    });
                    return [message, summary]
                        .into_iter()
                        .map(|m| Update {
                            run: run_id.to_string(),
                            message: m.to_string().into(),
                        })
                        .collect();
                }
                message
            }
            Parsed::Stiffness(s) => {
                let index = run.case_for(Some(s.seq), now_us);
                let case = &mut run.cases[index];
                case.seq_high = Some(case.seq_high.map_or(s.seq, |h| h.max(s.seq)));
                let row = Arc::new(StiffnessRow {
                    seq: s.seq,
                    t: s.t,
                    k_actual: s.k_actual,
                    k_desired: s.k_desired,
                    received_us: m.received_us,
                });
                let message =
                    json!({"type": "stiffness", "run": run_id, "case": index, "row": &*row});
                case.stiffness.put(row.seq, row, limit);
                message
            }
            Parsed::Optimizer(o) => {
                let index = run.case_for(None, now_us);
                let case = &mut run.cases[index];
                let row = Arc::new(OptimizerRow {
                    sample: o,
                    received_us: m.received_us,
                });
                let message =
                    json!({"type": "optimizer", "run": run_id, "case": index, "row": &*row});
                let key = case.optimizer_count;
                case.optimizer_count += 1;
                case.optimizer.put(key, row, limit);
                message
            }
            Parsed::Case(a) => {
                let index = run.case_for_announcement(&a, now_us);
                let case = &mut run.cases[index];
                match a.phase {
                    CasePhase::Start => case.start = Some(*a),
                    CasePhase::Finished | CasePhase::Failed => {
                        case.end = Some(*a);
                        case.ended_us = now_us;
                        case.compute_metrics();
                    }
                }
                let labels = run.labels();
                json!({
                    "type": "case",
                    "run": run_id,
                    "case": index,
                    "summary": run.cases[index].summary(index, &labels[index]),
                })
            }
        };
        vec![Update {
            run: run_id.to_string(),
            message: message.to_string().into(),
        }]
    }

    /// Whether some case, not ended, had a sample within [`LIVE_US`]: a lost link then interrupts it.
    pub fn any_case_in_progress(&self, now_us: u64) -> bool {
        self.runs.values().any(|r| {
            r.cases.last().is_some_and(|c| !c.ended()) && now_us.saturating_sub(r.last_us) < LIVE_US
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsj_protocol::{Geometry, Impact, VERSION};

    fn telemetry(run: &str, seq: u64, n: usize) -> Telemetry {
        let mut state = PlantState::zeros(n);
        state.k = vec![3000.0; n];
        state.base_omega = 0.001 * seq as f64;
        state.qd = vec![0.01 * seq as f64; n];
        Telemetry {
            version: VERSION,
            run: run.into(),
            seq,
            t: seq as f64 * 0.01,
            state,
            command: StepReply {
                version: VERSION,
                seq,
                tau_d: vec![0.0; n],
                brake: vec![false; n],
                tau_r: vec![0.0; n],
                k_cmd: vec![3000.0; n],
                k_desired: vec![3000.0; n],
                theta_r_desired: vec![0.0; n],
                stats: None,
            },
            refusals: 0,
        }
    }

    fn announcement(run: &str, case: &str, phase: CasePhase, steps: u64) -> CaseAnnouncement {
        let mut final_state = PlantState::zeros(2);
        final_state.k = vec![3000.0; 2];
        CaseAnnouncement {
            version: VERSION,
            run: run.into(),
            case: case.into(),
            phase,
            joints: 2,
            start: 0.0,
            stop: steps as f64 * 0.01,
            step: 0.01,
            steps,
            geometry: Some(Geometry {
                base_l0: 0.5,
                link_a: vec![0.5; 2],
                link_b: vec![0.5; 2],
                k_min: Some(500.0),
                k_max: Some(3000.0),
            }),
            impact: Some(Impact {
                t0: 0.02,
                duration: 0.01,
                fx: 30.0,
                fy: 40.0,
            }),
            final_state: (phase == CasePhase::Finished).then_some(final_state),
            final_t: (phase == CasePhase::Finished).then_some(steps as f64 * 0.01),
            error: None,
        }
    }

    fn incoming(key: String, payload: Vec<u8>, encoding: Encoding, at: u64) -> Incoming {
        Incoming {
            key,
            payload,
            encoding,
            published_us: None,
            received_us: at,
        }
    }

    fn put_telemetry(store: &mut Store, run: &str, seq: u64, at: u64) -> Vec<Update> {
        let t = telemetry(run, seq, 2);
        store.apply(&incoming(
            keys::telemetry(run),
            codec::encode(&t, Encoding::Bincode).unwrap(),
            Encoding::Bincode,
            at,
        ))
    }

    fn put_case(store: &mut Store, a: &CaseAnnouncement, at: u64) {
        store.apply(&incoming(
            keys::case(&a.run),
            codec::encode(a, Encoding::Json).unwrap(),
            Encoding::Json,
            at,
        ));
    }

    fn cases(store: &Store, run: &str) -> Vec<serde_json::Value> {
        store.snapshot(run, 0).unwrap()["cases"]
            .as_array()
            .unwrap()
            .clone()
    }

    #[test]
    fn announced_cases_of_one_run_are_kept_apart() {
        let mut store = Store::new(Limits::default());
        let mut at = 1;
        for case in ["fixed", "soft-grasp"] {
            put_case(
                &mut store,
                &announcement("r", case, CasePhase::Start, 5),
                at,
            );
            for seq in 0..5 {
                at += 10;
                assert_eq!(put_telemetry(&mut store, "r", seq, at).len(), 1);
            }
            put_case(
                &mut store,
                &announcement("r", case, CasePhase::Finished, 5),
                at,
            );
        }
        let c = cases(&store, "r");
        assert_eq!(c.len(), 2);
        assert_eq!(c[0]["label"], "fixed");
        assert_eq!(c[1]["label"], "soft-grasp");
        for case in &c {
            assert_eq!(case["last_seq"], 4);
            assert_eq!(case["samples"], 5);
            assert_eq!(case["phase"], "finished");
            // six points (five samples and the final state) through vsj-metrics
            assert!(case["metrics"]["peak_base_rate"].is_number(), "{case}");
        }
        assert_eq!(
            store.run("r").unwrap().state(at),
            "finished",
            "the last case finished"
        );
    }

    #[test]
    fn metrics_equal_vsj_metrics_on_the_same_points() {
        let mut store = Store::new(Limits::default());
        put_case(
            &mut store,
            &announcement("m", "fixed", CasePhase::Start, 5),
            1,
        );
        for seq in 0..5 {
            put_telemetry(&mut store, "m", seq, 2 + seq);
        }
        put_case(
            &mut store,
            &announcement("m", "fixed", CasePhase::Finished, 5),
            9,
        );
        let mut series = vsj_metrics::Trajectory::new(2);
        for seq in 0..5u64 {
            let t = telemetry("m", seq, 2);
            series.push(t.t, t.state.base_omega, &t.state.qd, &t.state.k);
        }
        series.push(0.05, 0.0, &[0.0, 0.0], &[3000.0, 3000.0]);
        let expected = vsj_metrics::Metrics::compute(&series, 0.02, 0.01);
        let shown = &cases(&store, "m")[0]["metrics"];
        for (metric, value) in expected.iter() {
            assert_eq!(shown[metric.name()].as_f64(), Some(value), "{metric}");
        }
    }

    #[test]
    fn a_missing_sample_means_no_metrics() {
        let mut store = Store::new(Limits::default());
        put_case(
            &mut store,
            &announcement("g", "fixed", CasePhase::Start, 5),
            1,
        );
        for seq in [0, 1, 3, 4] {
            put_telemetry(&mut store, "g", seq, 2 + seq);
        }
        put_case(
            &mut store,
            &announcement("g", "fixed", CasePhase::Finished, 5),
            9,
        );
        assert_eq!(
            cases(&store, "g")[0]["metrics"]["missing"],
            "4 of 5 samples received"
        );
    }

    #[test]
    fn unannounced_cases_split_where_seq_restarts() {
        let mut store = Store::new(Limits::default());
        for (i, seq) in [0, 1, 2, 0, 1].into_iter().enumerate() {
            put_telemetry(&mut store, "u", seq, 1 + i as u64);
        }
        let c = cases(&store, "u");
        assert_eq!(c.len(), 2);
        assert_eq!(
            (c[0]["label"].as_str(), c[0]["last_seq"].as_u64()),
            (Some("case 1"), Some(2))
        );
        assert_eq!(
            (c[1]["label"].as_str(), c[1]["last_seq"].as_u64()),
            (Some("case 2"), Some(1))
        );
        assert_eq!(c[1]["phase"], "unannounced");
    }

    #[test]
    fn a_replay_inside_an_announced_case_stays_in_it() {
        let mut store = Store::new(Limits::default());
        put_case(
            &mut store,
            &announcement("p", "soft-grasp", CasePhase::Start, 5),
            1,
        );
        for (i, seq) in [0, 1, 2, 3, 0, 1, 2, 3, 4].into_iter().enumerate() {
            put_telemetry(&mut store, "p", seq, 2 + i as u64);
        }
        let c = cases(&store, "p");
        assert_eq!(c.len(), 1);
        assert_eq!(c[0]["samples"], 5);
        assert_eq!(c[0]["restarts"], 1);
    }

    #[test]
    fn a_start_that_arrives_after_its_first_sample_names_that_case() {
        let mut store = Store::new(Limits::default());
        put_case(
            &mut store,
            &announcement("o", "fixed", CasePhase::Start, 3),
            1,
        );
        for seq in 0..3 {
            put_telemetry(&mut store, "o", seq, 2 + seq);
        }
        put_case(
            &mut store,
            &announcement("o", "fixed", CasePhase::Finished, 3),
            10,
        );
        // the second case's first sample overtakes its announcement
        put_telemetry(&mut store, "o", 0, 20);
        put_case(
            &mut store,
            &announcement("o", "soft-grasp", CasePhase::Start, 3),
            21,
        );
        put_telemetry(&mut store, "o", 1, 22);
        let c = cases(&store, "o");
        assert_eq!(c.len(), 2, "{c:?}");
        assert_eq!(c[1]["label"], "soft-grasp");
        assert_eq!(c[1]["samples"], 2);
    }

    #[test]
    fn samples_that_arrive_after_their_end_join_their_case() {
        let mut store = Store::new(Limits::default());
        put_case(
            &mut store,
            &announcement("e", "fixed", CasePhase::Start, 5),
            1,
        );
        for seq in 0..3 {
            put_telemetry(&mut store, "e", seq, 2 + seq);
        }
        // the end overtakes the last two samples
        put_case(
            &mut store,
            &announcement("e", "fixed", CasePhase::Finished, 5),
            10,
        );
        assert!(cases(&store, "e")[0]["metrics"]["missing"].is_string());
        put_telemetry(&mut store, "e", 3, 11);
        let updates = put_telemetry(&mut store, "e", 4, 12);
        assert_eq!(updates.len(), 2, "the sample and the case's new summary");
        let c = cases(&store, "e");
        assert_eq!(c.len(), 1, "{c:?}");
        assert_eq!(c[0]["samples"], 5);
        assert!(
            c[0]["metrics"]["peak_base_rate"].is_number(),
            "{}",
            c[0]["metrics"]
        );
        // the next case's first sample opens a case, late or not
        put_telemetry(&mut store, "e", 0, 13);
        assert_eq!(cases(&store, "e").len(), 2);
        // and a sample long after an end opens one too
        let mut store = Store::new(Limits::default());
        put_case(
            &mut store,
            &announcement("f", "fixed", CasePhase::Start, 5),
            1,
        );
        put_telemetry(&mut store, "f", 0, 2);
        put_case(
            &mut store,
            &announcement("f", "fixed", CasePhase::Finished, 5),
            3,
        );
        put_telemetry(&mut store, "f", 1, 3 + ATTACH_US);
        assert_eq!(cases(&store, "f").len(), 2);
    }

    #[test]
    fn bad_samples_are_counted_and_filed_nowhere() {
        let mut store = Store::new(Limits::default());
        put_telemetry(&mut store, "b", 0, 1);
        let bad = |store: &mut Store, payload: Vec<u8>, encoding| {
            store.apply(&incoming(keys::telemetry("b"), payload, encoding, 2))
        };
        // wrong lengths
        let mut t = telemetry("b", 1, 2);
        t.state.qd.pop();
        bad(
            &mut store,
            codec::encode(&t, Encoding::Json).unwrap(),
            Encoding::Json,
        );
        // NaN, in JSON (which encode refuses, so by hand) and in bincode
        let json = String::from_utf8(codec::encode(&telemetry("b", 1, 2), Encoding::Json).unwrap())
            .unwrap()
            .replacen("\"base_x\":0.0", "\"base_x\":null", 1);
        assert!(json.contains("null"));
        bad(&mut store, json.into_bytes(), Encoding::Json);
        let mut bytes = codec::encode(&telemetry("b", 1, 2), Encoding::Bincode).unwrap();
        // base_x is the first f64 after version (4), run (8 + 1) and seq and t (8 + 8)
        bytes[29..37].copy_from_slice(&f64::NAN.to_le_bytes());
        bad(&mut store, bytes, Encoding::Bincode);
        // another version
        let mut t = telemetry("b", 1, 2);
        t.version = 2;
        bad(
            &mut store,
            codec::encode(&t, Encoding::Bincode).unwrap(),
            Encoding::Bincode,
        );
        // garbage, another run in the message, another joint count than the case's
        bad(&mut store, b"\x00garbage".to_vec(), Encoding::Bincode);
        bad(
            &mut store,
            codec::encode(&telemetry("other", 1, 2), Encoding::Bincode).unwrap(),
            Encoding::Bincode,
        );
        bad(
            &mut store,
            codec::encode(&telemetry("b", 1, 3), Encoding::Bincode).unwrap(),
            Encoding::Bincode,
        );
        let run = store.run("b").unwrap();
        assert_eq!(run.bad.total, 7, "{:?}", run.bad);
        assert_eq!(run.bad.by_reason["length"], 2);
        assert_eq!(run.bad.by_reason["non_finite"], 1);
        assert_eq!(run.bad.by_reason["decode"], 2, "null and garbage");
        assert_eq!(run.bad.by_reason["version"], 1);
        assert_eq!(run.bad.by_reason["run"], 1);
        assert_eq!(store.counters.bad, 7);
        // nothing was filed: the one good sample is all there is, and the next good one is taken
        assert_eq!(cases(&store, "b")[0]["samples"], 1);
        put_telemetry(&mut store, "b", 1, 3);
        assert_eq!(cases(&store, "b")[0]["samples"], 2);
        // keys that name no run or topic
        store.apply(&incoming(
            "vsj/@x/telemetry".into(),
            vec![],
            Encoding::Json,
            4,
        ));
        store.apply(&incoming("vsj/r/other".into(), vec![], Encoding::Json, 4));
        assert_eq!(store.counters.bad_keys, 2);
    }

    #[test]
    fn runs_past_the_limit_evict_idle_ones_or_are_refused() {
        let mut store = Store::new(Limits {
            max_runs: 2,
            max_samples: 10,
        });
        put_telemetry(&mut store, "a", 0, 1);
        put_telemetry(&mut store, "b", 0, 2);
        // both live: a third is refused
        assert!(put_telemetry(&mut store, "c", 0, 3).is_empty());
        assert_eq!(store.counters.runs_refused, 1);
        assert!(store.snapshot("c", 3).is_none(), "unknown run");
        // once they are idle, the least recently active one makes room
        let later = 3 + LIVE_US;
        assert_eq!(put_telemetry(&mut store, "c", 0, later).len(), 1);
        assert_eq!(store.counters.runs_evicted, 1);
        assert!(store.run("a").is_none() && store.run("b").is_some() && store.run("c").is_some());
    }

    #[test]
    fn samples_past_the_limit_drop_the_oldest() {
        let mut store = Store::new(Limits {
            max_runs: 2,
            max_samples: 3,
        });
        for seq in 0..5 {
            put_telemetry(&mut store, "l", seq, 1 + seq);
        }
        let c = &cases(&store, "l")[0];
        assert_eq!(
            (c["samples"].as_u64(), c["first_seq"].as_u64()),
            (Some(3), Some(2))
        );
        assert_eq!(c["dropped"], 2);
    }
}
