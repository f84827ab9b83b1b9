//! `orchestrator sweep`: a robustness study over plant parameters and controller-model mismatch, run
//! concurrently against a pool of controller-svc processes.
//!
//! - **Axes.** `--param NAME=LO:HI:STEP` or `NAME=v1,v2,...` sweeps an FMU start value; `--mismatch
//!   NAME=...` scales the controller's model relative to the plant (names in [`MISMATCH_NAMES`]). Without
//!   `--samples` the runs are the Cartesian product of the axes; with `--samples N` they are N draws,
//!   uniform within each range (or among each list), from ChaCha8 seeded with `--seed`.
//! - **The pool.** Each pool member is a controller-svc started with `--run-prefix P`, serving only the
//!   runs whose id starts with P, so every run has exactly one controller. Worker thread k runs its
//!   cases with run ids `P_k sweep-<index>` on pool member k. Without `--connect` the pool is spawned here
//!   on loopback; with `--connect` (a Zenoh router) the pool is whatever members are reachable there,
//!   found by their liveliness tokens `vsj/{P}$*/controller/alive`. The orchestrator is then a Zenoh
//!   client of the router (a router does not relay between two peers); the members may be peers or
//!   clients of it.
//! - **Per-run settings.** Before a run's first step, its policy and settings (the scenario's
//!   `[controller.settings]`, with `soft_grasp.model` scaled by the mismatch) go to the controller as a
//!   query on `vsj/{run}/controller/settings` (`controller::service::RunSettings`). The step wire format
//!   (SPEC §3) is unchanged.
//!
//! It writes `sweep.csv` (one row per run), `sweep.json` (the settings and per-policy aggregates) and
//! `sweep.png`. It does not write trajectories.

use crate::app::Network;
use crate::fmu::{self, Slave};
use crate::link::{self, Controller};
use crate::lockstep::{self, Wiring};
use crate::metrics::{self, Metric, Metrics};
use crate::process::{spawn_controller_with, ChildGuard};
use crate::record::Trajectory;
use crate::scenario::{OnFailure, ParameterValue, Scenario};
use anyhow::{anyhow, bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use thiserror::Error;
use vsj_dynamics::params::Params;
use vsj_protocol::codec::Encoding;
use zenoh::{Session, Wait};

/// The controller-model mismatch names: scale factors on the plant's base mass, base inertia, and
/// every link's mass and inertia.
pub const MISMATCH_NAMES: [&str; 4] = ["base.m", "base.J", "link.m", "link.J"];

/// The values one axis takes.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// `LO:HI:STEP`, both ends included
    Range { lo: f64, hi: f64, step: f64 },
    /// `v1,v2,...`
    List(Vec<f64>),
}

/// What an axis varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisKind {
    /// an FMU start value, by variable name
    Plant,
    /// a scale factor on the controller's model (one of [`MISMATCH_NAMES`])
    Mismatch,
}

/// One swept quantity.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub kind: AxisKind,
    pub values: Values,
}

#[derive(Debug, Error, PartialEq)]
pub enum SweepError {
    #[error("{spec:?}: expected NAME=LO:HI:STEP or NAME=v1,v2,...")]
    Syntax { spec: String },
    #[error("{spec:?}: {value:?} is not a finite number")]
    Number { spec: String, value: String },
    #[error("{spec:?}: a range needs LO <= HI and STEP > 0")]
    Range { spec: String },
    #[error("{spec:?}: the range has more than 10000 points")]
    TooMany { spec: String },
    #[error("unknown mismatch {name:?}: use one of base.m, base.J, link.m, link.J")]
    Mismatch { name: String },
    #[error("{name} is swept twice")]
    Duplicate { name: String },
    #[error("nothing to sweep: give at least one --param or --mismatch")]
    Empty,
    #[error("--policy must be soft-grasp, fixed or both, got {0:?}")]
    Policy(String),
}

fn number(spec: &str, text: &str) -> Result<f64, SweepError> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| SweepError::Number {
            spec: spec.into(),
            value: text.into(),
        })
}

impl Axis {
    /// Parses `NAME=LO:HI:STEP` or `NAME=v1,v2,...`.
    pub fn parse(spec: &str, kind: AxisKind) -> Result<Self, SweepError> {
        let syntax = || SweepError::Syntax { spec: spec.into() };
        let (name, rest) = spec.split_once('=').ok_or_else(syntax)?;
        let name = name.trim();
        if name.is_empty() || rest.trim().is_empty() {
            return Err(syntax());
        }
        if kind == AxisKind::Mismatch && !MISMATCH_NAMES.contains(&name) {
            return Err(SweepError::Mismatch { name: name.into() });
        }
        let values = if rest.contains(':') {
            let parts: Vec<&str> = rest.split(':').collect();
            let [lo, hi, step] = parts[..] else {
                return Err(syntax());
            };
            let (lo, hi, step) = (number(spec, lo)?, number(spec, hi)?, number(spec, step)?);
            if !(lo <= hi && step > 0.0) {
                return Err(SweepError::Range { spec: spec.into() });
            }
            if (hi - lo) / step > 10_000.0 {
                return Err(SweepError::TooMany { spec: spec.into() });
            }
            Values::Range { lo, hi, step }
        } else {
            Values::List(
                rest.split(',')
                    .map(|v| number(spec, v))
                    .collect::<Result<_, _>>()?,
            )
        };
        Ok(Self {
            name: name.into(),
            kind,
            values,
        })
    }

    /// The grid points: `lo + i step` up to `hi` (within a 1e-9 step tolerance), or the list.
    pub fn grid(&self) -> Vec<f64> {
        match &self.values {
            Values::List(v) => v.clone(),
            Values::Range { lo, hi, step } => {
                let n = ((hi - lo) / step + 1e-9).floor() as usize;
                (0..=n).map(|i| lo + i as f64 * step).collect()
            }
        }
    }

    /// One Monte Carlo draw: uniform on [lo, hi], or uniform among the list.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        match &self.values {
            Values::List(v) => v[rng.random_range(0..v.len())],
            Values::Range { lo, hi, .. } => {
                if lo == hi {
                    *lo
                } else {
                    rng.random_range(*lo..=*hi)
                }
            }
        }
    }

    /// The CSV column: the FMU name, or `mismatch.<name>`.
    pub fn column(&self) -> String {
        match self.kind {
            AxisKind::Plant => self.name.clone(),
            AxisKind::Mismatch => format!("mismatch.{}", self.name),
        }
    }

    fn describe(&self) -> serde_json::Value {
        let values = match &self.values {
            Values::Range { lo, hi, step } => json!({"lo": lo, "hi": hi, "step": step}),
            Values::List(v) => json!({ "values": v }),
        };
        json!({"name": self.name, "kind": match self.kind { AxisKind::Plant => "parameter", AxisKind::Mismatch => "mismatch" }, "range": values})
    }
}

/// The points of the study, one value per axis each: the Cartesian product of the grids (first axis
/// slowest), or `samples` seeded draws.
pub fn plan(axes: &[Axis], samples: Option<usize>, seed: u64) -> Vec<Vec<f64>> {
    match samples {
        Some(n) => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..n)
                .map(|_| axes.iter().map(|a| a.sample(&mut rng)).collect())
                .collect()
        }
        None => axes.iter().fold(vec![vec![]], |points, axis| {
            let grid = axis.grid();
            points
                .iter()
                .flat_map(|p| {
                    grid.iter().map(move |v| {
                        let mut q = p.clone();
                        q.push(*v);
                        q
                    })
                })
                .collect()
        }),
    }
}

/// The policies of `--policy`.
pub fn policies(arg: &str) -> Result<Vec<String>, SweepError> {
    match arg {
        "both" => Ok(vec!["fixed".into(), "soft-grasp".into()]),
        "fixed" | "soft-grasp" => Ok(vec![arg.into()]),
        other => Err(SweepError::Policy(other.into())),
    }
}

/// `orchestrator sweep` options.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// `--param` and `--mismatch` axes, in command-line order (params first)
    pub axes: Vec<Axis>,
    pub samples: Option<usize>,
    /// default: the scenario's experiment.seed
    pub seed: Option<u64>,
    pub policies: Vec<String>,
    /// concurrent runs and spawned pool size (default: the number of cores; with a router: the
    /// pool members found there)
    pub workers: Option<usize>,
    /// `connect` non-empty (or a config file): use the pool reachable there, spawn nothing
    pub net: Network,
    pub out: PathBuf,
    pub show_progress: bool,
}

/// One run of the study.
#[derive(Clone, Debug)]
struct Job {
    index: usize,
    values: Vec<f64>,
    policy: String,
}

/// One run's outcome.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub index: usize,
    pub run_id: String,
    pub values: Vec<f64>,
    pub policy: String,
    pub metrics: Result<Metrics, String>,
    /// s, FMU load to the last step
    pub wall_s: f64,
}

/// What a sweep did.
pub struct SweepOutcome {
    pub runs: Vec<RunResult>,
    pub workers: usize,
    pub wall_s: f64,
    pub summary: serde_json::Value,
}

/// The controller's model for one run: the plant's values (the run's FMU overrides, else the
/// controller's configured model) times the mismatch factors.
fn controller_model(
    configured: &Params,
    overrides: &BTreeMap<String, ParameterValue>,
    factors: &BTreeMap<&str, f64>,
) -> Params {
    let plant = |name: &str, fallback: f64| match overrides.get(name) {
        Some(ParameterValue::Real(x)) => *x,
        Some(ParameterValue::Integer(x)) => *x as f64,
        _ => fallback,
    };
    let factor = |name: &str| factors.get(name).copied().unwrap_or(1.0);
    let mut model = configured.clone();
    model.base.m = plant("base.m", configured.base.m) * factor("base.m");
    model.base.j = plant("base.J", configured.base.j) * factor("base.J");
    for (i, link) in model.links.iter_mut().enumerate() {
        link.m = plant(&format!("link[{}].m", i + 1), link.m) * factor("link.m");
        link.j = plant(&format!("link[{}].J", i + 1), link.j) * factor("link.J");
    }
    model
}

/// The per-run settings text (controller::service::RunSettings) of one run.
fn run_settings(scenario: &Scenario, policy: &str, model: Option<&Params>) -> Result<String> {
    let mut table = scenario.controller.settings.clone();
    table.insert("policy".into(), toml::Value::String(policy.into()));
    if let Some(model) = model {
        let soft = table
            .entry("soft_grasp")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| anyhow!("controller.settings.soft_grasp is not a table"))?;
        soft.insert("model".into(), toml::Value::try_from(model)?);
    }
    Ok(toml::to_string(&table)?)
}

/// The controller's configured model: the scenario's `soft_grasp.model`, else the controller's default.
fn configured_model(scenario: &Scenario) -> Result<Params> {
    match scenario
        .controller
        .settings
        .get("soft_grasp")
        .and_then(|s| s.get("model"))
    {
        Some(model) => model
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| anyhow!("controller.settings.soft_grasp.model: {e}")),
        None => Ok(controller::policy::SoftGraspConfig::default().model),
    }
}

/// Sends a run's settings (controller::service::RunSettings) on `vsj/{run}/controller/settings` and
/// waits for the controller's `ok`.
pub fn configure(session: &Session, run_id: &str, text: &str, timeout: Duration) -> Result<()> {
    let key = format!("vsj/{run_id}/controller/settings");
    let replies = session
        .get(&key)
        .payload(text.to_string())
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow!("sending the run settings on {key}: {e}"))?;
    match replies.recv_timeout(timeout + Duration::from_millis(100)) {
        Ok(Some(reply)) => match reply.result() {
            Ok(_) => Ok(()),
            Err(err) => Err(anyhow!(
                "the controller refused the run settings: {}",
                String::from_utf8_lossy(&err.payload().to_bytes())
            )),
        },
        _ => Err(anyhow!(
            "no controller answered on {key} (a controller-svc without per-run settings?)"
        )),
    }
}

/// One case, start to end, on a shared session, with its per-run settings if given. The FMU is
/// created here, in the calling thread (an `fmi` instance is not `Send`).
pub fn run_trajectory(
    scenario: &Scenario,
    session: &Session,
    run_id: &str,
    settings: Option<&str>,
) -> Result<Trajectory> {
    let e = &scenario.experiment;
    let mut slave = Slave::open(
        &scenario.fmu.path,
        run_id,
        &scenario.parameters,
        e.start,
        e.stop,
    )?;
    let wiring = Wiring::resolve(&slave, &scenario.connections)?;
    let encoding = if scenario.controller.encoding == "json" {
        Encoding::Json
    } else {
        Encoding::Bincode
    };
    let timeout = Duration::from_millis(scenario.controller.timeout_ms);
    let wait = Duration::from_millis(scenario.controller.wait_ms);
    // Held until the run ends: its orchestrator token tells the controller when to free the run.
    let controller = Controller::connect(session, run_id, encoding, timeout, wait)?;
    if let Some(text) = settings {
        configure(session, run_id, text, timeout)?;
    }
    lockstep::run(
        scenario,
        run_id,
        &mut slave,
        &wiring,
        Some(&controller),
        |_| {},
    )
    .map_err(|aborted| aborted.error)
}

/// One case of the study: its trajectory's metrics.
fn run_one(
    scenario: &Scenario,
    session: &Session,
    run_id: &str,
    settings: &str,
) -> Result<Metrics> {
    let trajectory = run_trajectory(scenario, session, run_id, Some(settings))?;
    Ok(metrics::of_trajectory(
        &trajectory,
        scenario.connections.joints,
    ))
}

/// The FMU start value of a swept number, typed like the FMU variable.
fn typed(kind: &str, name: &str, value: f64) -> Result<ParameterValue> {
    Ok(match kind {
        "Real" => ParameterValue::Real(value),
        "Integer" | "Enumeration" if value.fract() == 0.0 => ParameterValue::Integer(value as i64),
        "Boolean" if value == 0.0 || value == 1.0 => ParameterValue::Boolean(value == 1.0),
        _ => bail!("{name} is an FMU {kind}: {value} does not fit it"),
    })
}

/// The pool members reachable on `session`: the prefixes of their liveliness tokens. "" stands for
/// controllers that serve every run (no `--run-prefix`), used only when no prefixed member is found.
fn discover_pool(session: &Session, want: usize, wait: Duration) -> Result<Vec<String>> {
    let deadline = Instant::now() + wait;
    let mut found = BTreeSet::new();
    let mut serve_all = false;
    let mut settled = false;
    loop {
        let replies = session
            .liveliness()
            .get(vsj_protocol::keys::alive("*"))
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|e| anyhow!("querying the controllers' liveliness: {e}"))?;
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            let key = sample.key_expr().as_str();
            let Some(chunk) = key
                .strip_prefix("vsj/")
                .and_then(|k| k.strip_suffix("/controller/alive"))
            else {
                continue;
            };
            if chunk == "*" {
                serve_all = true;
            } else if let Some(prefix) = chunk.strip_suffix("$*") {
                found.insert(prefix.to_string());
            }
        }
        if found.len() >= want {
            // Tokens can still be arriving from the router: take one more look before settling.
            if settled {
                break;
            }
            settled = true;
            std::thread::sleep(Duration::from_millis(300));
            continue;
        }
        if Instant::now() >= deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    if !found.is_empty() {
        if found.len() < want {
            log::warn!(
                "found {} pool members, fewer than the {want} asked for",
                found.len()
            );
        }
        return Ok(found.into_iter().collect());
    }
    if serve_all {
        log::warn!("no controller-svc --run-prefix found: using the controllers that serve every run (each answers every run it hears)");
        return Ok(vec![String::new()]);
    }
    bail!(
        "no controller reachable within {} ms (no liveliness token on vsj/*/controller/alive); start the pool with controller-svc --connect <router> --run-prefix <P>",
        wait.as_millis()
    )
}

/// Runs the study and writes `out/sweep.{csv,json,png}`. It fails, after writing them, if any run failed.
pub fn run(scenario_path: &Path, options: &SweepOptions) -> Result<SweepOutcome> {
    let started = Instant::now();
    let scenario = Scenario::load(scenario_path)?;
    if scenario.controller.on_failure == OnFailure::Resume {
        // A sweep's per-run settings are consumed by the run's first seq = 0, so a replay could
        // not rebuild the controller's run: say so rather than abort where the file says resume.
        bail!(
            "{}: on_failure = \"resume\" is not supported by sweeps (a failed run is reported \
             in sweep.csv and the others go on); use on_failure = \"abort\"",
            scenario_path.display()
        );
    }
    let axes = &options.axes;
    if axes.is_empty() {
        return Err(SweepError::Empty.into());
    }
    let mut names = BTreeSet::new();
    for a in axes {
        if !names.insert(a.column()) {
            return Err(SweepError::Duplicate { name: a.column() }.into());
        }
    }
    // Check the swept FMU names before any run, and learn their types.
    let variables: BTreeMap<String, String> = fmu::describe(&scenario.fmu.path)?
        .variables
        .into_iter()
        .map(|v| (v.name.clone(), v.kind_name()))
        .collect();
    for a in axes.iter().filter(|a| a.kind == AxisKind::Plant) {
        let kind = variables
            .get(&a.name)
            .ok_or_else(|| anyhow!("--param {}: the FMU has no variable of that name", a.name))?;
        for v in a.grid() {
            typed(kind, &a.name, v)?;
        }
    }
    let seed = options.seed.unwrap_or(scenario.experiment.seed);
    let points = plan(axes, options.samples, seed);
    let jobs: Vec<Job> = points
        .iter()
        .flat_map(|p| options.policies.iter().map(move |policy| (p, policy)))
        .enumerate()
        .map(|(index, (p, policy))| Job {
            index,
            values: p.clone(),
            policy: policy.clone(),
        })
        .collect();
    let configured = configured_model(&scenario)?;
    let has_mismatch = axes.iter().any(|a| a.kind == AxisKind::Mismatch);
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("creating {}", options.out.display()))?;

    // The pool.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let remote = !options.net.connect.is_empty() || options.net.zenoh_config.is_some();
    let mut _children: Vec<ChildGuard> = vec![];
    let (session, prefixes) = if remote {
        let mut config = link::zenoh_config(
            &options.net.listen,
            &options.net.connect,
            options.net.zenoh_config.as_deref(),
        )?;
        if options.net.zenoh_config.is_none() && options.net.listen.is_empty() {
            // A router does not relay between two peers (zenoh 1.10, peer_to_peer routing), and the
            // pool members, connected to it without listeners, cannot reach us directly: be its client.
            config
                .insert_json5("mode", "\"client\"")
                .map_err(|e| anyhow!("Zenoh config mode: {e}"))?;
        }
        let session = link::open(config)?;
        let wait = Duration::from_millis(scenario.controller.wait_ms);
        let prefixes = discover_pool(&session, options.workers.unwrap_or(1), wait)?;
        (session, prefixes)
    } else {
        let size = options.workers.unwrap_or(cores).clamp(1, jobs.len().max(1));
        let logs = options.out.join("controllers");
        std::fs::create_dir_all(&logs)?;
        let prefixes: Vec<String> = (0..size).map(|k| format!("w{k}-")).collect();
        for (k, prefix) in prefixes.iter().enumerate() {
            _children.push(spawn_controller_with(
                &scenario.controller.policy,
                None,
                Some(&logs.join(format!("w{k}.log"))),
                &["--run-prefix".to_string(), prefix.clone()],
            )?);
        }
        let connect: Vec<String> = _children.iter().map(|c| c.endpoint.clone()).collect();
        let session = link::open(link::zenoh_config(&options.net.listen, &connect, None)?)?;
        (session, prefixes)
    };
    let workers = options
        .workers
        .unwrap_or(if remote && prefixes[0].is_empty() {
            cores
        } else {
            prefixes.len()
        })
        .clamp(1, jobs.len().max(1));

    let bar = if options.show_progress {
        indicatif::ProgressBar::new(jobs.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<RunResult>>> = Mutex::new(vec![None; jobs.len()]);
    std::thread::scope(|scope| {
        for k in 0..workers {
            let (jobs, next, results, bar) = (&jobs, &next, &results, &bar);
            let (scenario, session, prefix) = (&scenario, &session, &prefixes[k % prefixes.len()]);
            let (configured, variables) = (&configured, &variables);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                let run_id = format!("{prefix}sweep-{}", job.index);
                let begun = Instant::now();
                let outcome = (|| -> Result<Metrics> {
                    let mut case = scenario.clone();
                    let mut factors = BTreeMap::new();
                    for (axis, value) in axes.iter().zip(&job.values) {
                        match axis.kind {
                            AxisKind::Plant => {
                                let value = typed(&variables[&axis.name], &axis.name, *value)?;
                                case.parameters.insert(axis.name.clone(), value);
                            }
                            AxisKind::Mismatch => {
                                factors.insert(axis.name.as_str(), *value);
                            }
                        }
                    }
                    let model = has_mismatch
                        .then(|| controller_model(configured, &case.parameters, &factors));
                    let settings = run_settings(&case, &job.policy, model.as_ref())?;
                    run_one(&case, session, &run_id, &settings)
                })();
                let result = RunResult {
                    index: job.index,
                    run_id,
                    values: job.values.clone(),
                    policy: job.policy.clone(),
                    metrics: outcome.map_err(|e| format!("{e:#}")),
                    wall_s: begun.elapsed().as_secs_f64(),
                };
                if let Err(e) = &result.metrics {
                    log::warn!("run {} ({}) failed: {e}", result.index, result.run_id);
                }
                results.lock().unwrap_or_else(|p| p.into_inner())[job.index] = Some(result);
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    let runs: Vec<RunResult> = results
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .flatten()
        .collect();
    let wall_s = started.elapsed().as_secs_f64();

    write_csv(&options.out.join("sweep.csv"), axes, &runs)?;
    let summary = json!({
        "scenario": scenario_path.display().to_string(),
        "axes": axes.iter().map(Axis::describe).collect::<Vec<_>>(),
        "samples": options.samples,
        "seed": seed,
        "policies": options.policies,
        "workers": workers,
        "pool": if remote { json!({"router": options.net.connect, "members": prefixes}) } else { json!({"spawned": prefixes}) },
        "runs": runs.len(),
        "failed": runs.iter().filter(|r| r.metrics.is_err()).count(),
        "wall_s": wall_s,
        "aggregate": aggregate(&runs, &options.policies),
    });
    std::fs::write(
        options.out.join("sweep.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    write_plot(
        &options.out.join("sweep.png"),
        &axes[0],
        &runs,
        &options.policies,
    )?;
    drop(session);
    let failed = runs.iter().filter(|r| r.metrics.is_err()).count();
    if failed > 0 {
        bail!(
            "{failed} of {} runs failed (see the error column of {})",
            runs.len(),
            options.out.join("sweep.csv").display()
        );
    }
    Ok(SweepOutcome {
        runs,
        workers,
        wall_s,
        summary,
    })
}

/// `sweep.csv`: index, run id, swept values, policy, the five metrics, wall time, error.
fn write_csv(path: &Path, axes: &[Axis], runs: &[RunResult]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut header: Vec<String> = vec!["run".into(), "run_id".into()];
    header.extend(axes.iter().map(Axis::column));
    header.push("policy".into());
    header.extend(Metric::ALL.iter().map(|m| m.name().to_string()));
    header.extend(["wall_s".to_string(), "error".to_string()]);
    w.write_record(&header)?;
    for r in runs {
        let mut row: Vec<String> = vec![r.index.to_string(), r.run_id.clone()];
        row.extend(r.values.iter().map(|v| v.to_string()));
        row.push(r.policy.clone());
        match &r.metrics {
            Ok(m) => row.extend(m.iter().map(|(_, v)| v.to_string())),
            Err(_) => row.extend(Metric::ALL.iter().map(|_| String::new())),
        }
        row.push(format!("{:.4}", r.wall_s));
        row.push(r.metrics.as_ref().err().cloned().unwrap_or_default());
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

/// `{policy: {metric: {median, min, max}}}` over the successful runs.
fn aggregate(runs: &[RunResult], policies: &[String]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for policy in policies {
        let ok: Vec<&Metrics> = runs
            .iter()
            .filter(|r| &r.policy == policy)
            .filter_map(|r| r.metrics.as_ref().ok())
            .collect();
        let mut by_metric = serde_json::Map::new();
        for metric in Metric::ALL {
            let mut v: Vec<f64> = ok.iter().map(|m| m.get(metric)).collect();
            v.sort_by(f64::total_cmp);
            by_metric.insert(
                metric.name().into(),
                if v.is_empty() {
                    serde_json::Value::Null
                } else {
                    json!({"median": median(&v), "min": v[0], "max": v[v.len() - 1]})
                },
            );
        }
        by_metric.insert("runs".into(), json!(ok.len()));
        out.insert(policy.clone(), serde_json::Value::Object(by_metric));
    }
    serde_json::Value::Object(out)
}

/// sweep.png: base_rate_p2p and joint_rate_rms against the first axis, a colour per policy; the
/// points of each run, and the median at each value of the axis joined by a line.
fn write_plot(path: &Path, axis: &Axis, runs: &[RunResult], policies: &[String]) -> Result<()> {
    use plotters::prelude::*;
    crate::plots::ensure_font()?;
    const COLORS: [RGBColor; 2] = [RGBColor(200, 40, 40), RGBColor(30, 90, 200)];
    let panels = [
        (
            Metric::BaseRateP2p,
            "base-rate peak-to-peak after the impact",
        ),
        (Metric::JointRateRms, "joint-rate RMS, last second"),
    ];
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (metric, title)) in areas.iter().zip(panels) {
        let series: Vec<(&String, Vec<(f64, f64)>)> = policies
            .iter()
            .map(|p| {
                let pts = runs
                    .iter()
                    .filter(|r| &r.policy == p)
                    .filter_map(|r| {
                        r.metrics
                            .as_ref()
                            .ok()
                            .map(|m| (r.values[0], m.get(metric)))
                    })
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
                (p, pts)
            })
            .collect();
        let all: Vec<&(f64, f64)> = series.iter().flat_map(|(_, pts)| pts).collect();
        if all.is_empty() {
            continue;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in &all {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
        let xpad = ((x1 - x0) * 0.05).max(1e-9 + x0.abs() * 0.01);
        let ypad = ((y1 - y0) * 0.1).max(1e-9 + y1.abs() * 0.05);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 - xpad)..(x1 + xpad), (y0 - ypad).min(0.0)..(y1 + ypad))
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(axis.column())
            .y_desc(format!("{metric} [{}]", metric.unit()))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (i, (policy, pts)) in series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let mut by_x: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
            for (x, y) in pts {
                by_x.entry(x.to_bits()).or_insert((*x, vec![])).1.push(*y);
            }
            let mut medians: Vec<(f64, f64)> = by_x
                .into_values()
                .map(|(x, mut ys)| {
                    ys.sort_by(f64::total_cmp);
                    (x, median(&ys))
                })
                .collect();
            medians.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(
                    pts.iter()
                        .map(|(x, y)| Circle::new((*x, *y), 3, color.filled())),
                )
                .map_err(|e| anyhow!("{e}"))?
                .label(policy.as_str())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
            if medians.len() > 1 && medians.len() < pts.len() + 1 {
                chart
                    .draw_series(LineSeries::new(medians, color.mix(0.6).stroke_width(1)))
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
    }
    root.present()
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_ranges_and_lists() {
        let a = Axis::parse("impact.Fx=20:40:5", AxisKind::Plant).unwrap();
        assert_eq!(a.grid(), vec![20.0, 25.0, 30.0, 35.0, 40.0]);
        let a = Axis::parse("link.m=0.8:1.2:0.1", AxisKind::Mismatch).unwrap();
        assert_eq!(a.grid().len(), 5);
        assert!((a.grid()[4] - 1.2).abs() < 1e-12);
        let a = Axis::parse("impact.Fy=1,2.5", AxisKind::Plant).unwrap();
        assert_eq!(a.grid(), vec![1.0, 2.5]);
        assert_eq!(a.column(), "impact.Fy");
        assert_eq!(
            Axis::parse("link.a=1:2:1", AxisKind::Mismatch),
            Err(SweepError::Mismatch {
                name: "link.a".into()
            })
        );
        for bad in [
            "x",
            "x=",
            "=1",
            "x=1:2",
            "x=2:1:1",
            "x=1:2:0",
            "x=a,b",
            "x=1:nan:1",
        ] {
            assert!(Axis::parse(bad, AxisKind::Plant).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_grid_is_the_cartesian_product_and_samples_are_seeded() {
        let axes = [
            Axis::parse("a=1,2", AxisKind::Plant).unwrap(),
            Axis::parse("b=10:30:10", AxisKind::Plant).unwrap(),
        ];
        let grid = plan(&axes, None, 0);
        assert_eq!(grid.len(), 6);
        assert_eq!(grid[0], vec![1.0, 10.0]);
        assert_eq!(grid[5], vec![2.0, 30.0]);
        let s1 = plan(&axes, Some(50), 7);
        assert_eq!(s1, plan(&axes, Some(50), 7));
        assert_ne!(s1, plan(&axes, Some(50), 8));
        assert!(s1
            .iter()
            .all(|p| (p[0] == 1.0 || p[0] == 2.0) && (10.0..=30.0).contains(&p[1])));
    }

    #[test]
    fn mismatch_scales_the_plants_values() {
        let configured = Params::default();
        let mut overrides = BTreeMap::new();
        overrides.insert("base.m".to_string(), ParameterValue::Real(120.0));
        let factors = BTreeMap::from([("base.m", 0.5), ("link.J", 1.2)]);
        let m = controller_model(&configured, &overrides, &factors);
        assert_eq!(m.base.m, 60.0);
        assert_eq!(m.base.j, configured.base.j);
        assert!(m
            .links
            .iter()
            .all(|l| l.j == configured.links[0].j * 1.2 && l.m == configured.links[0].m));
    }
}
