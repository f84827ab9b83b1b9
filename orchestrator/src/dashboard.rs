//! The orchestrator's side of the live dashboard (the `vsj-dashboard` crate):
//! - [`Announcer`]: each case's start and end on `vsj/{run}/orchestrator/case` (an additive key,
//!   docs/wire-format.md), with the geometry and impact from the FMU's parameters and, at the end,
//!   the final state that no step request carries. Under one run id a `compare` runs its cases one
//!   after another with `seq` restarting at 0: these announcements are what tell them apart.
//! - [`Beside`]: `run|compare --dashboard` starts the dashboard next to the run, prints its URL,
//!   has the orchestrator and the spawned controller connect to it, and keeps it up after the run
//!   until Ctrl-C.
//! - [`exec`]: `orchestrator dashboard ARGS` runs the `vsj-dashboard` binary with ARGS.
//!
//! The web stack stays in its own crate and binary: nothing here serves HTTP.

use crate::app::Network;
use crate::fmu::Slave;
use crate::lockstep::Wiring;
use crate::process::free_port;
use crate::record::Trajectory;
use crate::scenario::Scenario;
use anyhow::{anyhow, bail, Context, Result};
use std::io::BufRead;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, CaseAnnouncement, CasePhase, Geometry, Impact, VERSION};
use zenoh::{Session, Wait};

/// The line `vsj-dashboard` prints on stdout when it serves (the URL follows): its
/// `dashboard::READY` (tests/dashboard.rs fails if they differ).
pub const READY: &str = "vsj-dashboard: serving ";

/// How long a case waits for an expected dashboard's subscription before announcing it anyway.
const VIEWER_WAIT: Duration = Duration::from_secs(3);

/// `run` and `compare` flags of the dashboard.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Flags {
    /// start the live dashboard beside the run and print its URL; it stays up after the run until
    /// Ctrl-C
    #[arg(long)]
    pub dashboard: bool,
    /// the started dashboard's HTTP address (loopback; port 0 picks a free one)
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8080")]
    pub dashboard_http: String,
    /// feed a dashboard that is already running and listens on this Zenoh endpoint (instead of
    /// starting one): the orchestrator and the spawned controller connect to it
    #[arg(long, value_name = "ENDPOINT", conflicts_with = "dashboard")]
    pub dashboard_endpoint: Option<String>,
}

/// The vsj-dashboard binary: $VSJ_DASHBOARD, else next to this executable, else on PATH.
pub fn binary() -> PathBuf {
    if let Some(p) = std::env::var_os("VSJ_DASHBOARD") {
        return PathBuf::from(p);
    }
    let sibling = std::env::current_exe().ok().and_then(|e| {
        let dir = e.parent()?;
        [
            dir.join("vsj-dashboard"),
            dir.parent()?.join("vsj-dashboard"),
        ]
        .into_iter()
        .find(|p| p.exists())
    });
    sibling.unwrap_or_else(|| PathBuf::from("vsj-dashboard"))
}

/// `orchestrator dashboard ARGS`: replaces this process with `vsj-dashboard ARGS`.
pub fn exec(args: &[std::ffi::OsString]) -> Result<()> {
    use std::os::unix::process::CommandExt;
    let binary = binary();
    let error = Command::new(&binary).args(args).exec();
    Err(anyhow!(
        "running {}: {error} (build it with cargo build --release -p vsj-dashboard, or set VSJ_DASHBOARD)",
        binary.display()
    ))
}

/// The Zenoh endpoints the orchestrator adds for a dashboard: connect to it.
pub fn endpoints(net: &Network) -> Vec<String> {
    net.dashboard.iter().cloned().collect()
}

/// The extra controller-svc arguments for a dashboard: the spawned controller connects to it
/// directly, so that its samples reach the dashboard from its first step.
pub fn controller_args(net: &Network) -> Vec<String> {
    net.dashboard
        .iter()
        .flat_map(|ep| ["--connect".to_string(), ep.clone()])
        .collect()
}

/// A dashboard started beside a run (`--dashboard`), or the endpoint of one already running.
pub struct Beside {
    /// the started dashboard; shared with the signal handler, which stops it
    child: Arc<Mutex<Option<Child>>>,
    /// set once the run is over: a signal then ends the hold instead of the process
    holding: Arc<AtomicBool>,
    /// the write end of the dashboard's stdin: when this process dies, however, it closes, and the
    /// dashboard (started with --stop-with-stdin) stops
    _lifeline: Option<std::process::ChildStdin>,
    signals: Option<mpsc::Receiver<()>>,
    endpoint: Option<String>,
    /// the page's address, as the started dashboard printed it; None when none was started
    pub url: Option<String>,
}

fn stop_child(child: &Mutex<Option<Child>>) {
    if let Some(mut c) = child.lock().unwrap_or_else(|p| p.into_inner()).take() {
        let _ = c.kill();
        let _ = c.wait();
    }
}

impl Beside {
    /// Starts `vsj-dashboard` if `flags.dashboard`, listening for Zenoh on a free loopback port,
    /// and waits until it serves. `has_controller` is false with `--controller none`, which
    /// publishes nothing to show. A SIGINT or SIGTERM during the run stops the dashboard with the
    /// process (exit status 130).
    pub fn start(flags: &Flags, has_controller: bool) -> Result<Self> {
        let wanted = flags.dashboard || flags.dashboard_endpoint.is_some();
        if wanted && !has_controller {
            bail!(
                "the dashboard shows what the controller publishes, and --controller none runs \
                 without one: drop --dashboard, or use --controller spawn or external"
            );
        }
        let mut beside = Self {
            child: Arc::new(Mutex::new(None)),
            holding: Arc::new(AtomicBool::new(false)),
            _lifeline: None,
            signals: None,
            endpoint: flags.dashboard_endpoint.clone(),
            url: None,
        };
        if !flags.dashboard {
            return Ok(beside);
        }
        let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
        let binary = binary();
        let mut child = Command::new(&binary)
            .args(["--http", &flags.dashboard_http, "--listen", &endpoint])
            .arg("--stop-with-stdin")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| {
                anyhow!(
                    "starting the dashboard {}: {e} (build it with cargo build --release -p \
                     vsj-dashboard, or set VSJ_DASHBOARD)",
                    binary.display()
                )
            })?;
        let url = match ready_url(&mut child, Duration::from_secs(10)) {
            Ok(url) => url,
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(e);
            }
        };
        beside._lifeline = child.stdin.take();
        *beside.child.lock().unwrap_or_else(|p| p.into_inner()) = Some(child);
        let (tx, rx) = mpsc::channel();
        let (child, holding) = (beside.child.clone(), beside.holding.clone());
        let handler = ctrlc::set_handler(move || {
            if holding.load(Ordering::SeqCst) {
                let _ = tx.send(());
            } else {
                stop_child(&child);
                std::process::exit(130);
            }
        });
        if let Err(e) = handler {
            say(&format!(
                "dashboard: cannot handle Ctrl-C ({e}); it stops when the run ends"
            ));
        } else {
            beside.signals = Some(rx);
        }
        say(&format!("dashboard: {url}"));
        beside.endpoint = Some(endpoint);
        beside.url = Some(url);
        Ok(beside)
    }

    /// `net` with the dashboard to feed, if any.
    pub fn feed(&self, mut net: Network) -> Network {
        net.dashboard = self.endpoint.clone();
        net
    }

    /// After the run: a started dashboard stays up until SIGINT or SIGTERM (or until it exits by
    /// itself), then stops. A run that failed says so first (its error is reported again when
    /// the command exits).
    pub fn hold(self, failure: Option<&anyhow::Error>) {
        self.holding.store(true, Ordering::SeqCst);
        if let (Some(e), Some(_)) = (failure, &self.signals) {
            say(&format!("the run failed: {e:#}"));
        }
        let exited = |child: &Mutex<Option<Child>>| {
            child
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .as_mut()
                .is_none_or(|c| c.try_wait().ok().flatten().is_some())
        };
        if let Some(signals) = &self.signals {
            if !exited(&self.child) {
                say(&format!(
                    "dashboard: still serving {}; Ctrl-C to stop it",
                    self.url.as_deref().unwrap_or("")
                ));
                while signals.recv_timeout(Duration::from_millis(200)).is_err() {
                    if exited(&self.child) {
                        break;
                    }
                }
            }
        }
        stop_child(&self.child);
    }
}

impl Drop for Beside {
    fn drop(&mut self) {
        stop_child(&self.child);
    }
}

/// Reads the child's stdout until the ready line; returns its URL.
/// Writes `line` and its newline to stderr in one `write`: the dashboard child writes to the
/// same stderr, and `eprintln!` (stderr is unbuffered) issues a write per piece, so another
/// process's line could land inside this one. A pipe keeps a write of up to 4096 bytes whole.
fn say(line: &str) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{line}\n").as_bytes());
}

fn ready_url(child: &mut Child, wait: Duration) -> Result<String> {
    let stdout = child.stdout.take().context("the dashboard's stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut lines = std::io::BufReader::new(stdout).lines();
        for line in lines.by_ref() {
            let Ok(line) = line else { break };
            if let Some(url) = line.strip_prefix(READY) {
                let _ = tx.send(url.trim().to_string());
                break;
            }
        }
        // keep draining, so that the dashboard never blocks on a full pipe
        for _ in lines {}
    });
    let deadline = Instant::now() + wait;
    loop {
        if let Ok(url) = rx.recv_timeout(Duration::from_millis(50)) {
            return Ok(url);
        }
        if let Some(status) = child.try_wait()? {
            bail!("the dashboard exited during start-up ({status})");
        }
        if Instant::now() > deadline {
            bail!("the dashboard did not serve within {} s", wait.as_secs());
        }
    }
}

/// A case's announcements on `vsj/{run}/orchestrator/case`.
pub struct Announcer {
    publisher: zenoh::pubsub::Publisher<'static>,
    start: CaseAnnouncement,
}

/// The FMU parameters a drawing needs, when the FMU has them all.
fn geometry(slave: &mut Slave, joints: usize) -> Option<Geometry> {
    let mut get = |name: &str| slave.real_value(name);
    let base_l0 = get("base.l0")?;
    let link_a = (1..=joints)
        .map(|i| get(&format!("link[{i}].a")))
        .collect::<Option<Vec<_>>>()?;
    let link_b = (1..=joints)
        .map(|i| get(&format!("link[{i}].b")))
        .collect::<Option<Vec<_>>>()?;
    Some(Geometry {
        base_l0,
        link_a,
        link_b,
        k_min: get("vsj.k_min"),
        k_max: get("vsj.k_max"),
    })
}

fn impact(slave: &mut Slave) -> Option<Impact> {
    Some(Impact {
        t0: slave.real_value("impact.t0")?,
        duration: slave.real_value("impact.duration")?,
        fx: slave.real_value("impact.Fx")?,
        fy: slave.real_value("impact.Fy")?,
    })
}

impl Announcer {
    /// Announces the start of case `case` of `run`. With `expect_viewer` (a dashboard is being
    /// fed), it first waits up to 3 s for the dashboard's subscription to be known, so that the
    /// announcement is not lost. None when there is no session; a failure to publish is reported
    /// on stderr and never stops the run.
    pub fn start(
        session: Option<&Session>,
        run: &str,
        case: &str,
        slave: &mut Slave,
        wiring: &Wiring,
        scenario: &Scenario,
        expect_viewer: bool,
    ) -> Option<Self> {
        let session = session?;
        let e = &scenario.experiment;
        let joints = wiring.joints();
        let start = CaseAnnouncement {
            version: VERSION,
            run: run.to_string(),
            case: case.to_string(),
            phase: CasePhase::Start,
            joints: joints as u32,
            start: e.start,
            stop: e.stop,
            step: e.step,
            steps: scenario.steps() as u64,
            geometry: geometry(slave, joints),
            impact: impact(slave),
            final_state: None,
            final_t: None,
            error: None,
        };
        // Express (not batched) and blocking rather than dropping: an announcement is rare, and
        // the end's must leave before the process does.
        let publisher = match session
            .declare_publisher(keys::case(run))
            .encoding(Encoding::Json.mime())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .express(true)
            .wait()
        {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{case}: cannot announce the case to dashboards: {e}");
                return None;
            }
        };
        if expect_viewer {
            let deadline = Instant::now() + VIEWER_WAIT;
            while !publisher
                .matching_status()
                .wait()
                .is_ok_and(|s| s.matching())
                && Instant::now() < deadline
            {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let announcer = Self { publisher, start };
        announcer.publish(&announcer.start);
        Some(announcer)
    }

    fn publish(&self, message: &CaseAnnouncement) {
        let sent = codec::encode(message, Encoding::Json)
            .map_err(|e| anyhow!("{e}"))
            .and_then(|bytes| self.publisher.put(bytes).wait().map_err(|e| anyhow!("{e}")));
        if let Err(e) = sent {
            eprintln!(
                "{}: cannot announce the case's {:?} to dashboards: {e}",
                message.case, message.phase
            );
        }
    }

    /// Announces the case's end: finished with the trajectory's last row as the final state, or
    /// failed with `error` (and the last state read, if any).
    pub fn end(&self, wiring: &Wiring, trajectory: &Trajectory, error: Option<&anyhow::Error>) {
        let last = trajectory.rows.last();
        let message = CaseAnnouncement {
            phase: if error.is_some() {
                CasePhase::Failed
            } else {
                CasePhase::Finished
            },
            final_state: last.map(|row| wiring.state(&row.outputs)),
            final_t: last.map(|row| row.time),
            error: error.map(|e| format!("{e:#}")),
            ..self.start.clone()
        };
        self.publish(&message);
    }
}
