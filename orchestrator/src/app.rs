//! The orchestrator's commands, as library functions (the binary only parses arguments).

use crate::fmu::Slave;
use crate::link::{self, Controller, LinkError};
use crate::lockstep::{self, Recovery, Resume, Supervisor, Wiring};
use crate::metrics::{self, Metrics};
use crate::process::ChildGuard;
use crate::record::Trajectory;
use crate::scenario::{OnFailure, Scenario};
use anyhow::{anyhow, bail, Context, Result};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;
use vsj_protocol::codec::Encoding;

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
    pub run: String,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub zenoh_config: Option<PathBuf>,
    /// the Zenoh endpoint of a live dashboard to feed (`--dashboard`; see [`crate::dashboard`])
    pub dashboard: Option<String>,
}

/// The result of one case.
pub struct Case {
    pub name: String,
    pub trajectory: Trajectory,
    pub metrics: Metrics,
    /// the controller failures the run resumed from
    pub resumes: Vec<Resume>,
}

fn write_settings(dir: &Path, scenario: &Scenario) -> Result<Option<PathBuf>> {
    if scenario.controller.settings.is_empty() {
        return Ok(None);
    }
    std::fs::create_dir_all(dir)?;
    let path = dir.join("controller.toml");
    std::fs::write(&path, toml::to_string(&scenario.controller.settings)?)?;
    Ok(Some(path))
}

/// Runs one case (`policy`) and writes `dir/trajectory.csv`; the partial trajectory is kept on failure.
pub fn run_case(
    scenario: &Scenario,
    policy: &str,
    mode: ControllerMode,
    net: &Network,
    dir: &Path,
    show_progress: bool,
) -> Result<Case> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let e = &scenario.experiment;
    let mut slave = Slave::open(
        &scenario.fmu.path,
        policy,
        &scenario.parameters,
        e.start,
        e.stop,
    )?;
    let wiring = Wiring::resolve(&slave, &scenario.connections)?;
    let recovery = Recovery::of(&scenario.controller);
    if recovery.on_failure == OnFailure::Resume
        && mode != ControllerMode::None
        && !slave.can_get_and_set_state()
    {
        bail!(
            "on_failure = \"resume\" needs an FMU that can save and restore its state, and the \
             modelDescription.xml of {} does not declare canGetAndSetFMUstate=\"true\": use \
             on_failure = \"abort\"",
            scenario.fmu.path.display()
        );
    }
    let encoding = if scenario.controller.encoding == "json" {
        Encoding::Json
    } else {
        Encoding::Bincode
    };
    let timeout = Duration::from_millis(scenario.controller.timeout_ms);
    let wait = Duration::from_millis(scenario.controller.wait_ms);
    let mut _child: Option<ChildGuard> = None;
    let mut _session = None;
    let controller = match mode {
        ControllerMode::None => None,
        ControllerMode::Spawn => {
            let settings = write_settings(dir, scenario)?;
            let child = crate::process::spawn_controller_with(
                policy,
                settings.as_deref(),
                Some(&dir.join("controller.log")),
                &crate::dashboard::controller_args(net),
            )?;
            let mut connect = vec![child.endpoint.clone()];
            connect.extend(net.connect.iter().cloned());
            connect.extend(crate::dashboard::endpoints(net));
            let session = link::open(link::zenoh_config(
                &net.listen,
                &connect,
                net.zenoh_config.as_deref(),
            )?)?;
            let controller = Controller::connect(
                &session,
                &net.run,
                encoding,
                timeout,
                wait.max(Duration::from_secs(10)),
            );
            _child = Some(child);
            let controller = controller.with_context(|| {
                format!(
                    "the spawned controller did not come up (see {})",
                    dir.join("controller.log").display()
                )
            })?;
            _session = Some(session);
            Some(controller)
        }
        ControllerMode::External => {
            let listen = if net.listen.is_empty() && net.connect.is_empty() {
                vec!["tcp/127.0.0.1:7447".to_string()]
            } else {
                net.listen.clone()
            };
            let connect = [net.connect.clone(), crate::dashboard::endpoints(net)].concat();
            let session = link::open(link::zenoh_config(
                &listen,
                &connect,
                net.zenoh_config.as_deref(),
            )?)?;
            let controller = Controller::connect(&session, &net.run, encoding, timeout, wait)?;
            _session = Some(session);
            Some(controller)
        }
    };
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
    let announcer = crate::dashboard::Announcer::start(
        _session.as_ref(),
        &net.run,
        policy,
        &mut slave,
        &wiring,
        scenario,
        net.dashboard.is_some(),
    );
    let result = lockstep::run_with(
        scenario,
        &net.run,
        &mut slave,
        &wiring,
        controller.as_ref(),
        &recovery,
        |k| bar.set_position(k as u64),
        &mut Master {
            policy,
            bar: &bar,
            child: _child.as_mut(),
        },
    );
    bar.finish_and_clear();
    let csv = dir.join("trajectory.csv");
    match result {
        Ok(finished) => {
            if let Some(a) = &announcer {
                a.end(&wiring, &finished.trajectory, None);
            }
            finished.trajectory.write_csv(&csv)?;
            let metrics = metrics::of_trajectory(&finished.trajectory, wiring.joints());
            if !finished.resumes.is_empty() {
                eprintln!(
                    "{policy}: completed after {} resume(s)",
                    finished.resumes.len()
                );
            }
            Ok(Case {
                name: policy.to_string(),
                trajectory: finished.trajectory,
                metrics,
                resumes: finished.resumes,
            })
        }
        Err(aborted) => {
            if let Some(a) = &announcer {
                a.end(&wiring, &aborted.trajectory, Some(&aborted.error));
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
/// "resumes": total}`; each case's `resumes` counts the controller failures it resumed from, and
/// `resume_log` lists them.
pub fn write_summary(path: &Path, cases: &[&Case]) -> Result<serde_json::Value> {
    let mut by_name = BTreeMap::new();
    for c in cases {
        let mut entry = serde_json::to_value(&c.metrics)?;
        entry["resumes"] = json!(c.resumes.len());
        entry["resume_log"] = serde_json::to_value(&c.resumes)?;
        by_name.insert(c.name.clone(), entry);
    }
    let total: usize = cases.iter().map(|c| c.resumes.len()).sum();
    let mut summary = json!({ "cases": by_name, "resumes": total });
    let fixed = cases.iter().find(|c| c.name == "fixed");
    let soft = cases.iter().find(|c| c.name == "soft-grasp");
    if let (Some(f), Some(s)) = (fixed, soft) {
        let relative: BTreeMap<&str, f64> = s
            .metrics
            .iter()
            .map(|(metric, soft)| (metric.name(), soft / f.metrics.get(metric)))
            .collect();
        summary["relative"] = json!(relative);
    }
    std::fs::write(path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(summary)
}

/// `orchestrator run`: one case into `out`.
pub fn run(
    scenario_path: &Path,
    mode: ControllerMode,
    policy: Option<&str>,
    on_failure: Option<OnFailure>,
    net: &Network,
    out: Option<&Path>,
    plots: bool,
) -> Result<PathBuf> {
    let mut scenario = Scenario::load(scenario_path)?;
    if let Some(on_failure) = on_failure {
        scenario.controller.on_failure = on_failure;
    }
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("results").join(Scenario::name(scenario_path)));
    let name = match mode {
        ControllerMode::None => "none".to_string(),
        _ => policy.unwrap_or(&scenario.controller.policy).to_string(),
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
    if plots {
        crate::plots::write_all(
            &out,
            &[(case.name.as_str(), &case.trajectory)],
            scenario.connections.joints,
        )?;
    }
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(out)
}

/// `orchestrator compare`: fixed against soft-grasp, side by side.
pub fn compare(
    scenario_path: &Path,
    mode: ControllerMode,
    on_failure: Option<OnFailure>,
    net: &Network,
    out: Option<&Path>,
    plots: bool,
) -> Result<PathBuf> {
    if mode == ControllerMode::None {
        bail!("compare needs a controller: use --controller spawn or external");
    }
    let mut scenario = Scenario::load(scenario_path)?;
    if let Some(on_failure) = on_failure {
        scenario.controller.on_failure = on_failure;
    }
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("results").join(Scenario::name(scenario_path)));
    let mut cases = vec![];
    for policy in ["fixed", "soft-grasp"] {
        let case = run_case(
            &scenario,
            policy,
            mode,
            net,
            &out.join(policy),
            std::io::IsTerminal::is_terminal(&std::io::stderr()),
        )
        .map_err(|e| anyhow!("case {policy}: {e:#}"))?;
        cases.push(case);
    }
    let refs: Vec<&Case> = cases.iter().collect();
    let summary = write_summary(&out.join("summary.json"), &refs)?;
    if plots {
        let pairs: Vec<(&str, &Trajectory)> = cases
            .iter()
            .map(|c| (c.name.as_str(), &c.trajectory))
            .collect();
        crate::plots::write_all(&out, &pairs, scenario.connections.joints)?;
    }
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(out)
}
