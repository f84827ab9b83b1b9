//! `orchestrator sweep`: a robustness study over plant parameters and controller-model mismatch, run
//! concurrently against a pool of controller-svc processes.
//!
//! - [`axes`]: `--param NAME=LO:HI:STEP` or `NAME=v1,v2,...` sweeps an FMU start value; `--mismatch
//!   NAME=...` scales the controller's model relative to the plant. Without `--samples` the runs are
//!   the Cartesian product of the axes; with `--samples N` they are N seeded draws.
//! - [`pool`]: the controllers, spawned on loopback or found through a router; worker thread k runs
//!   its cases with run ids `P_k sweep-<index>` on pool member k.
//! - Per-run settings: before a run's first step, its policy and settings (the scenario's
//!   `[controller.settings]`, with `soft_grasp.model` scaled by the mismatch) go to the controller on
//!   `vsj/{run}/controller/settings` (docs/wire-format.md). The step wire format (SPEC §3) is unchanged.
//! - [`report`]: `sweep.csv` (one row per run) and the aggregates of `sweep.json`; the chart is
//!   `plots::sweep_chart` (`sweep.png`). A sweep writes no trajectories.

pub mod axes;
pub mod pool;
pub mod report;

pub use axes::{plan, policies, Axis, AxisKind, SweepError, Values, MISMATCH_NAMES};

use crate::app::Network;
use crate::case::{open_case, ControllerAt};
use crate::fmu::{self, VarType};
use crate::metrics::{self, Metrics};
use crate::plots::{sweep_chart, SweepSeries};
use crate::record::Trajectory;
use crate::scenario::{OnFailure, ParameterValue, PolicyKind, Scenario};
use anyhow::{anyhow, bail, Context, Result};
use pool::Pool;
use serde_json::json;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use vsj_dynamics::params::Params;
use zenoh::Session;

/// `orchestrator sweep` options.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// `--param` and `--mismatch` axes, in command-line order (params first)
    pub axes: Vec<Axis>,
    /// Monte Carlo draws instead of the grid
    pub samples: Option<usize>,
    /// default: the scenario's experiment.seed
    pub seed: Option<u64>,
    /// the policies of every point
    pub policies: Vec<PolicyKind>,
    /// concurrent runs and spawned pool size (default: the number of cores; with a router: the
    /// pool members found there)
    pub workers: Option<usize>,
    /// `connect` non-empty (or a config file): use the pool reachable there, spawn nothing
    pub net: Network,
    /// the output directory
    pub out: PathBuf,
    /// a progress bar on stderr
    pub show_progress: bool,
}

/// One run of the study.
#[derive(Clone, Debug)]
struct Job {
    index: usize,
    values: Vec<f64>,
    policy: PolicyKind,
}

/// One run's outcome.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// the run's index in the plan
    pub index: usize,
    /// its run id
    pub run_id: String,
    /// its value on each axis
    pub values: Vec<f64>,
    /// its policy
    pub policy: PolicyKind,
    /// its metrics, or why it failed
    pub metrics: Result<Metrics, String>,
    /// s, FMU load to the last step
    pub wall_s: f64,
}

/// What a sweep did.
pub struct SweepOutcome {
    /// every run, in plan order
    pub runs: Vec<RunResult>,
    /// concurrent runs
    pub workers: usize,
    /// s
    pub wall_s: f64,
    /// sweep.json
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
fn run_settings(scenario: &Scenario, policy: PolicyKind, model: Option<&Params>) -> Result<String> {
    let mut table = scenario.controller.settings.clone();
    table.insert("policy".into(), toml::Value::String(policy.name().into()));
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
        None => Ok(Params::default()),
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
    let at = ControllerAt {
        session,
        run_id,
        settings,
        wait_at_least: Duration::ZERO,
    };
    let mut case = open_case(scenario, run_id, Some(at))?;
    case.lockstep(scenario)
        .run(|_| {}, &mut |_: &str| {})
        .map(|finished| finished.trajectory)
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
    Ok(metrics::of_trajectory(&trajectory, &scenario.connections).metrics)
}

/// The FMU start value of a swept number, typed like the FMU variable.
fn typed(kind: VarType, name: &str, value: f64) -> Result<ParameterValue> {
    Ok(match kind {
        VarType::Real => ParameterValue::Real(value),
        VarType::Integer if value.fract() == 0.0 => ParameterValue::Integer(value as i64),
        VarType::Boolean if value == 0.0 || value == 1.0 => ParameterValue::Boolean(value == 1.0),
        _ => bail!("{name} is an FMU {kind:?}: {value} does not fit it"),
    })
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
    let described = fmu::describe(&scenario.fmu.path)?;
    let variables: BTreeMap<&str, &fmu::VariableInfo> = described
        .variables
        .iter()
        .map(|v| (v.name.as_str(), v))
        .collect();
    let mut kinds: BTreeMap<String, VarType> = BTreeMap::new();
    for a in axes.iter().filter(|a| a.kind == AxisKind::Plant) {
        let var = variables
            .get(a.name.as_str())
            .ok_or_else(|| anyhow!("--param {}: the FMU has no variable of that name", a.name))?;
        let kind = var.kind.ok_or_else(|| {
            anyhow!(
                "--param {}: the FMU's {} cannot be set from a number",
                a.name,
                var.fmi_type
            )
        })?;
        for v in a.grid() {
            typed(kind, &a.name, v)?;
        }
        kinds.insert(a.name.clone(), kind);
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
            policy: *policy,
        })
        .collect();
    let configured = configured_model(&scenario)?;
    let has_mismatch = axes.iter().any(|a| a.kind == AxisKind::Mismatch);
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("creating {}", options.out.display()))?;

    // The pool.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool = Pool::start(
        &options.net,
        options.workers.unwrap_or(cores).clamp(1, jobs.len().max(1)),
        scenario.controller.policy,
        &options.out.join("controllers"),
        Duration::from_millis(scenario.controller.wait_ms),
        options.workers,
    )?;
    let (session, prefixes, remote) = (&pool.session, &pool.prefixes, pool.remote);
    let workers = options
        .workers
        .unwrap_or(if pool.serves_all() {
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
            let (configured, kinds) = (&configured, &kinds);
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
                                let value = typed(kinds[&axis.name], &axis.name, *value)?;
                                case.parameters.insert(axis.name.clone(), value);
                            }
                            AxisKind::Mismatch => {
                                factors.insert(axis.name.as_str(), *value);
                            }
                        }
                    }
                    let model = has_mismatch
                        .then(|| controller_model(configured, &case.parameters, &factors));
                    let settings = run_settings(&case, job.policy, model.as_ref())?;
                    run_one(&case, session, &run_id, &settings)
                })();
                let result = RunResult {
                    index: job.index,
                    run_id,
                    values: job.values.clone(),
                    policy: job.policy,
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

    report::write_csv(&options.out.join("sweep.csv"), axes, &runs)?;
    let summary = json!({
        "scenario": scenario_path.display().to_string(),
        "axes": axes.iter().map(Axis::describe).collect::<Vec<_>>(),
        "samples": options.samples,
        "seed": seed,
        "policies": options.policies,
        "workers": workers,
        "pool": if remote { json!({"router": options.net.zenoh.connect, "members": prefixes}) } else { json!({"spawned": prefixes}) },
        "runs": runs.len(),
        "failed": runs.iter().filter(|r| r.metrics.is_err()).count(),
        "wall_s": wall_s,
        "aggregate": report::aggregate(&runs, &options.policies),
    });
    std::fs::write(
        options.out.join("sweep.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    let series: Vec<SweepSeries> = options
        .policies
        .iter()
        .map(|policy| SweepSeries {
            label: policy.to_string(),
            points: runs
                .iter()
                .filter(|r| r.policy == *policy)
                .filter_map(|r| Some((r.values[0], *r.metrics.as_ref().ok()?)))
                .collect(),
        })
        .collect();
    sweep_chart(&options.out.join("sweep.png"), &axes[0].column(), &series)?;
    drop(pool);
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

#[cfg(test)]
mod tests {
    use super::*;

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
