//! The orchestrator's commands, as library functions (the binary only parses arguments).

use crate::case::{open_case, ControllerAt};
use crate::link::LinkError;
use crate::lockstep::{Resume, Supervisor};
use crate::metrics::{self, CaseMetrics};
use crate::process::ChildGuard;
use crate::record::Trajectory;
use crate::scenario::{OnFailure, PolicyKind, Scenario};
use anyhow::{anyhow, bail, Context, Result};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;
use vsj_zenoh::ZenohArgs;

/// The master's side of a resume: it reports on stderr, and restarts a controller it spawned
/// itself when that controller exited or stopped answering.
struct Master<'a> {
    policy: &'a str,
    bar: &'a indicatif::ProgressBar,
    child: Option<&'a mut ChildGuard>,
}

impl Supervisor for Master<'_> {
    fn notify(&mut self, message: &str) {
        self.bar.suspend(|| eprintln!("{}: {message}", self.policy));
    }

    fn revive(&mut self, failure: &LinkError) -> Result<Option<String>> {
        let Some(child) = self.child.as_deref_mut() else {
            return Ok(None);
        };
        // A killed process withdraws its token as its sockets close, a moment before it can be reaped.
        let deadline = std::time::Instant::now() + Duration::from_millis(500);
        while matches!(failure, LinkError::Lost { .. })
            && !child.exited()
            && std::time::Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        let why = if child.exited() {
            "it exited"
        } else if matches!(failure, LinkError::Timeout { .. }) {
            "it stopped answering"
        } else {
            return Ok(None);
        };
        child.restart()?;
        Ok(Some(format!(
            "restarted the controller it had spawned ({why}) on {}",
            child.endpoint
        )))
    }
}

/// How the controller is provided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerMode {
    /// spawn controller-svc on a free loopback port (the default)
    Spawn,
    /// use whatever answers on the key
    External,
    /// step the FMU alone
    None,
}

/// Network options shared by the commands.
#[derive(Clone, Debug, Default)]
pub struct Network {
    /// the `{run}` of the keys
    pub run: String,
    /// the endpoints, or a Zenoh config file
    pub zenoh: ZenohArgs,
    /// the Zenoh endpoint of a live dashboard to feed (`--dashboard`; see [`crate::dashboard`])
    pub dashboard: Option<String>,
}

/// The result of one case.
pub struct Case {
    /// the case's name: the policy it ran
    pub name: String,
    /// every communication point of the run
    pub trajectory: Trajectory,
    /// the SPEC §5 metrics of the trajectory
    pub metrics: CaseMetrics,
    /// the controller failures the run resumed from
    pub resumes: Vec<Resume>,
    /// when the FMU ended the simulation itself
    pub ended_by_fmu: Option<FmuEnd>,
}

/// An FMU's request to end the simulation (FMI 2.0's Discard with `fmi2Terminated`, FMI 3.0's
/// `terminateSimulation`): a normal end of the run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FmuEnd {
    /// s: the time the FMU reached, which is the last row's
    pub t: f64,
    /// s: the scenario's stop time
    pub stop: f64,
}

impl Case {
    /// The note on an FMU that ended the run itself, for stderr and summary.json.
    pub fn end_note(&self) -> Option<String> {
        self.ended_by_fmu.map(|end| {
            format!(
                "the FMU asked to end the simulation at t = {} (the stop time is {}): the run \
                 ends there as a success, with {} rows, and its metrics are computed on them",
                end.t,
                end.stop,
                self.trajectory.rows.len()
            )
        })
    }
}

/// The spawned controller's `--config` file: [`crate::controller_settings::for_run`].
fn write_settings(dir: &Path, scenario: &Scenario) -> Result<Option<PathBuf>> {
    let table = crate::controller_settings::for_run(scenario, &BTreeMap::new())?;
    if table.is_empty() {
        return Ok(None);
    }
    std::fs::create_dir_all(dir)?;
    let path = dir.join("controller.toml");
    std::fs::write(&path, toml::to_string(&table)?)?;
    Ok(Some(path))
}

/// Runs one case (`policy`, or the FMU alone when `mode` is None) and writes
/// `dir/trajectory.csv`; the partial trajectory is kept on failure.
pub fn run_case(
    scenario: &Scenario,
    policy: &str,
    mode: ControllerMode,
    net: &Network,
    dir: &Path,
    show_progress: bool,
) -> Result<Case> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut child: Option<ChildGuard> = None;
    let session = match mode {
        ControllerMode::None => None,
        ControllerMode::Spawn => {
            let settings = write_settings(dir, scenario)?;
            let log = dir.join("controller.log");
            let spawned = crate::process::spawn_controller_with(
                policy,
                settings.as_deref(),
                Some(&log),
                &crate::dashboard::controller_args(net),
            )?;
            let mut zenoh = net.zenoh.clone();
            zenoh.connect.insert(0, spawned.endpoint.clone());
            zenoh.connect.extend(crate::dashboard::endpoints(net));
            child = Some(spawned);
            Some(vsj_zenoh::open(zenoh.config()?)?)
        }
        ControllerMode::External => {
            let mut zenoh = net.zenoh.clone();
            if zenoh.listen.is_empty() && zenoh.connect.is_empty() {
                zenoh.listen = vec!["tcp/127.0.0.1:7447".to_string()];
            }
            zenoh.connect.extend(crate::dashboard::endpoints(net));
            Some(vsj_zenoh::open(zenoh.config()?)?)
        }
    };
    // A spawned controller got the run's settings as its --config file; an external one is offered
    // them on the settings key (SPEC §3), and one that does not take them is said so in one line.
    let offered = match mode {
        ControllerMode::External => Some(match policy.parse::<PolicyKind>() {
            Ok(kind) => crate::sweep::run_settings(scenario, kind, &BTreeMap::new())?,
            // a case label that names no policy of ours: the settings without one
            Err(_) => toml::to_string(&crate::controller_settings::for_run(
                scenario,
                &BTreeMap::new(),
            )?)?,
        }),
        _ => None,
    };
    let at = session.as_ref().map(|session| ControllerAt {
        session,
        run_id: &net.run,
        settings: offered.as_deref(),
        settings_required: false,
        hear_estimates: false,
        wait_at_least: if mode == ControllerMode::Spawn {
            Duration::from_secs(10)
        } else {
            Duration::ZERO
        },
    });
    let mut case = open_case(scenario, policy, at).map_err(|e| match &child {
        Some(_) => e.context(format!(
            "opening the case (the spawned controller's log is {})",
            dir.join("controller.log").display()
        )),
        None => e,
    })?;
    let bar = if show_progress {
        indicatif::ProgressBar::new(scenario.steps() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix:>10} [{bar:40}] {pos}/{len} steps {elapsed}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(policy.to_string());
    let announcer = match &case.controller {
        Some((wiring, _)) => crate::dashboard::Announcer::start(
            session.as_ref(),
            &net.run,
            policy,
            &mut case.slave,
            wiring,
            scenario,
            net.dashboard.is_some(),
        ),
        None => None,
    };
    let result = case.lockstep(scenario).run(
        |k| bar.set_position(k as u64),
        &mut Master {
            policy,
            bar: &bar,
            child: child.as_mut(),
        },
    );
    bar.finish_and_clear();
    let csv = dir.join("trajectory.csv");
    match result {
        Ok(finished) => {
            if let (Some(a), Some((wiring, _))) = (&announcer, &case.controller) {
                a.end(wiring, &finished.trajectory, None);
            }
            finished.trajectory.write_csv(&csv)?;
            let metrics = metrics::of_trajectory(&finished.trajectory, &scenario.connections);
            if !finished.resumes.is_empty() {
                eprintln!(
                    "{policy}: completed after {} resume(s)",
                    finished.resumes.len()
                );
            }
            let case = Case {
                name: policy.to_string(),
                trajectory: finished.trajectory,
                metrics,
                resumes: finished.resumes,
                ended_by_fmu: finished.ended_by_fmu.map(|t| FmuEnd {
                    t,
                    stop: scenario.experiment.stop,
                }),
            };
            if let Some(note) = case.end_note() {
                eprintln!("{policy}: {note}");
            }
            Ok(case)
        }
        Err(aborted) => {
            if let (Some(a), Some((wiring, _))) = (&announcer, &case.controller) {
                a.end(wiring, &aborted.trajectory, Some(&aborted.error));
            }
            aborted.trajectory.write_csv(&csv)?;
            let rows = aborted.trajectory.rows.len();
            let resumed = match aborted.resumes.len() {
                0 => String::new(),
                n => format!(" after {n} resume(s)"),
            };
            Err(aborted.error.context(format!(
                "run stopped{resumed}; the trajectory so far ({rows} rows) is in {}",
                csv.display()
            )))
        }
    }
}

/// summary.json: `{"cases": {case: metrics + resumes + resume_log}, "relative": {metric: soft/fixed},
/// "relative_to_fixed": {case: {metric: case/fixed}}, "resumes": total}`.
///
/// - An unavailable metric is `null`, and the case's `unavailable` says why (see
///   [`metrics::of_trajectory`]).
/// - Each case's `resumes` counts the controller failures it resumed from, and `resume_log` lists
///   them.
/// - A case whose FMU ended the simulation itself has `ended_by_fmu`: `{"t", "stop", "rows",
///   "note"}`, the time it ended, the scenario's stop time, the rows kept and a sentence.
/// - `relative` is SPEC §5's soft-grasp/fixed, present when both cases ran; `relative_to_fixed`
///   gives every other case against fixed. A ratio with a zero denominator is `null`.
pub fn write_summary(path: &Path, cases: &[&Case]) -> Result<serde_json::Value> {
    let mut by_name = BTreeMap::new();
    for c in cases {
        // An unavailable metric is NaN, which serde_json writes as null; its reason goes beside it.
        let mut entry = serde_json::to_value(c.metrics.metrics)?;
        if !c.metrics.unavailable.is_empty() {
            entry["unavailable"] = json!(c
                .metrics
                .unavailable
                .iter()
                .map(|(m, why)| (m.name(), why))
                .collect::<BTreeMap<_, _>>());
        }
        entry["resumes"] = json!(c.resumes.len());
        entry["resume_log"] = serde_json::to_value(&c.resumes)?;
        if let (Some(end), Some(note)) = (c.ended_by_fmu, c.end_note()) {
            entry["ended_by_fmu"] = json!({
                "t": end.t,
                "stop": end.stop,
                "rows": c.trajectory.rows.len(),
                "note": note,
            });
        }
        by_name.insert(c.name.clone(), entry);
    }
    let total: usize = cases.iter().map(|c| c.resumes.len()).sum();
    let mut summary = json!({ "cases": by_name, "resumes": total });
    let ratios = |case: &Case, base: &Case| -> BTreeMap<&'static str, f64> {
        case.metrics
            .metrics
            .iter()
            .map(|(metric, value)| (metric.name(), value / base.metrics.metrics.get(metric)))
            .collect()
    };
    if let Some(fixed) = cases.iter().find(|c| c.name == PolicyKind::Fixed.name()) {
        if let Some(soft) = cases
            .iter()
            .find(|c| c.name == PolicyKind::SoftGrasp.name())
        {
            summary["relative"] = json!(ratios(soft, fixed));
        }
        let others: BTreeMap<&str, BTreeMap<&str, f64>> = cases
            .iter()
            .filter(|c| c.name != fixed.name)
            .map(|c| (c.name.as_str(), ratios(c, fixed)))
            .collect();
        if !others.is_empty() {
            summary["relative_to_fixed"] = json!(others);
        }
    }
    std::fs::write(path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(summary)
}

/// The plots of `cases` into `out`, and a line on stderr for each figure left out.
fn plot(out: &Path, cases: &[Case], scenario: &Scenario) -> Result<()> {
    let pairs: Vec<(&str, &Trajectory)> = cases
        .iter()
        .map(|c| (c.name.as_str(), &c.trajectory))
        .collect();
    let figures = crate::plots::write_all(out, &pairs, &scenario.connections)?;
    for skipped in &figures.skipped {
        eprintln!("plots: {skipped}");
    }
    Ok(())
}

fn load(scenario_path: &Path, on_failure: Option<OnFailure>) -> Result<Scenario> {
    let mut scenario = Scenario::load(scenario_path)?;
    // Bad mismatch factors or a model the controller would refuse: say so before any run.
    crate::controller_settings::for_run(&scenario, &BTreeMap::new())
        .with_context(|| format!("{}", scenario_path.display()))?;
    if let Some(on_failure) = on_failure {
        scenario.controller.on_failure = on_failure;
    }
    Ok(scenario)
}

fn out_dir(out: Option<&Path>, scenario_path: &Path) -> PathBuf {
    out.map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("results").join(Scenario::name(scenario_path)))
}

/// `orchestrator run`: one case into `out`.
pub fn run(
    scenario_path: &Path,
    mode: ControllerMode,
    policy: Option<PolicyKind>,
    on_failure: Option<OnFailure>,
    net: &Network,
    out: Option<&Path>,
    plots: bool,
) -> Result<PathBuf> {
    let scenario = load(scenario_path, on_failure)?;
    let out = out_dir(out, scenario_path);
    let name = match mode {
        ControllerMode::None => "none".to_string(),
        _ => policy.unwrap_or(scenario.controller.policy).to_string(),
    };
    let case = run_case(
        &scenario,
        &name,
        mode,
        net,
        &out,
        std::io::IsTerminal::is_terminal(&std::io::stderr()),
    )?;
    let summary = write_summary(&out.join("summary.json"), &[&case])?;
    let cases = [case];
    if plots {
        plot(&out, &cases, &scenario)?;
    }
    crate::outln!("{}", serde_json::to_string_pretty(&summary)?)?;
    Ok(out)
}

/// `orchestrator compare`: every policy of `policies` (default: fixed and soft-grasp) on the same
/// scenario, each case in `out/<policy>/`, side by side in one summary and overlaid in the plots.
pub fn compare(
    scenario_path: &Path,
    policies: &[PolicyKind],
    mode: ControllerMode,
    on_failure: Option<OnFailure>,
    net: &Network,
    out: Option<&Path>,
    plots: bool,
) -> Result<PathBuf> {
    if mode == ControllerMode::None {
        bail!("compare needs a controller: use --controller spawn or external");
    }
    if policies.is_empty() {
        bail!("compare needs at least one policy");
    }
    let scenario = load(scenario_path, on_failure)?;
    let out = out_dir(out, scenario_path);
    let mut cases = vec![];
    for policy in policies {
        let case = run_case(
            &scenario,
            policy.name(),
            mode,
            net,
            &out.join(policy.name()),
            std::io::IsTerminal::is_terminal(&std::io::stderr()),
        )
        .map_err(|e| anyhow!("case {policy}: {e:#}"))?;
        cases.push(case);
    }
    let refs: Vec<&Case> = cases.iter().collect();
    let summary = write_summary(&out.join("summary.json"), &refs)?;
    if plots {
        plot(&out, &cases, &scenario)?;
    }
    crate::outln!("{}", serde_json::to_string_pretty(&summary)?)?;
    Ok(out)
}
