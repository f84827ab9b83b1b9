//! Fault injection (issue 6, item 2): each controller fault under both failure policies, with the
//! built binaries over Zenoh on loopback. `abort` must give a clear error naming the fault, keep the
//! trajectory so far and exit non-zero; `resume` must finish with a trajectory.csv byte-identical to
//! an uninterrupted run's, and report its resumes. Every process started here is stopped by its PID.
//!
//! The faults: controller-svc killed mid-run (and restarted on the same port for `resume`); a reply
//! past the timeout; a reply with the wrong seq; the TCP link cut and restored by a proxy. Slow and
//! wrong-seq replies come from a controller in this process that relays a real controller-svc's
//! answers (tests/common/faulty.rs).

mod common;
#[path = "common/faulty.rs"]
mod faulty;
#[path = "common/proxy.rs"]
mod proxy;

use common::{controller_binary, free_port, root, Proc};
use faulty::{Fault, FaultyController};
use proxy::Proxy;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::{mpsc, Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// 300 steps; the impact at 0.3 s, so that the soft-grasp optimiser (stateful: population, RNG)
/// runs for most of them.
const SCENARIO: &str = r#"
[experiment]
start = 0.0
stop = 3.0
step = 0.01
seed = 1

[fmu]
path = "target/fmu/vsj_space_manipulator.fmu"

[parameters]
"stiffness_mode" = 1
"impact.t0" = 0.3
"impact.duration" = 0.1

[controller]
policy = "soft-grasp"
timeout_ms = 1000
wait_ms = 10000
checkpoint_every = 25
resume_wait_ms = 10000
max_resumes = 3
"#;

const ROWS: usize = 301;

/// The step at which the in-process faulty controller misbehaves (between checkpoints 25 and 50).
const FAULT_SEQ: u64 = 37;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-faults-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The test scenario, with `changes` (lines `key = value`) replacing or adding [controller] keys.
fn scenario(dir: &Path, changes: &[&str]) -> PathBuf {
    let mut text = SCENARIO.to_string();
    for change in changes {
        let key = change.split('=').next().unwrap().trim();
        match text.lines().find(|l| l.starts_with(&format!("{key} ="))) {
            Some(line) => text = text.replace(line, change),
            None => text.push_str(&format!("{change}\n")),
        }
    }
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn fmu_exists() {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
}

/// The trajectory of the uninterrupted run (spawned controller-svc), computed once.
fn baseline() -> &'static [u8] {
    static BASELINE: OnceLock<Vec<u8>> = OnceLock::new();
    BASELINE.get_or_init(|| {
        fmu_exists();
        let dir = temp_dir("baseline");
        let out = dir.join("out");
        let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .current_dir(root())
            .args(["run", "--no-plots", "--run", "baseline"])
            .arg(scenario(&dir, &[]))
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let csv = std::fs::read(out.join("trajectory.csv")).unwrap();
        assert_eq!(lines(&csv), ROWS + 1);
        std::fs::remove_dir_all(dir).unwrap();
        csv
    })
}

fn lines(csv: &[u8]) -> usize {
    csv.split(|&b| b == b'\n').filter(|l| !l.is_empty()).count()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `orchestrator run` against whatever controller answers through `port`.
fn external(scenario: &Path, run: &str, port: u16, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root())
        .args([
            "run",
            "--controller",
            "external",
            "--no-plots",
            "--run",
            run,
        ])
        .args(["--connect", &format!("tcp/127.0.0.1:{port}")])
        .args(extra)
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null());
    c
}

fn controller_svc(port: u16) -> Proc {
    let child = Command::new(controller_binary())
        .args([
            "--listen",
            &format!("tcp/127.0.0.1:{port}"),
            "--policy",
            "soft-grasp",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut proc = Proc(child);
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            proc.0.try_wait().unwrap().is_none(),
            "controller-svc exited"
        );
        assert!(Instant::now() < deadline, "controller-svc never listened");
        std::thread::sleep(Duration::from_millis(5));
    }
    proc
}

fn summary_resumes(out: &Path) -> u64 {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["cases"]["soft-grasp"]["resumes"], summary["resumes"],
        "{summary}"
    );
    let log = summary["cases"]["soft-grasp"]["resume_log"]
        .as_array()
        .unwrap();
    assert_eq!(log.len() as u64, summary["resumes"].as_u64().unwrap());
    for entry in log {
        assert!(
            entry["checkpoint_seq"].as_u64().unwrap() <= entry["failed_seq"].as_u64().unwrap(),
            "{entry}"
        );
    }
    summary["resumes"].as_u64().unwrap()
}

/// An aborted run: non-zero exit, the fault named in the error, and a partial trajectory whose
/// rows are the uninterrupted run's (the last row, where the command failed, has no command).
fn assert_aborted(o: &Output, out: &Path, needles: &[&str]) -> usize {
    let err = stderr(o);
    eprintln!("--- {}:\n{err}", out.display());
    assert!(!o.status.success(), "{err}");
    assert!(
        needles.iter().any(|n| err.contains(n)),
        "expected one of {needles:?} in: {err}"
    );
    let csv = std::fs::read(out.join("trajectory.csv")).expect("the partial trajectory is kept");
    let rows = lines(&csv) - 1;
    assert!(
        (2..ROWS).contains(&rows),
        "partial trajectory of {rows} rows: {err}"
    );
    assert!(
        err.contains(&format!("the trajectory so far ({rows} rows)")),
        "{err}"
    );
    let kept: Vec<&[u8]> = csv.split(|&b| b == b'\n').collect();
    let full: Vec<&[u8]> = baseline().split(|&b| b == b'\n').collect();
    // header and every complete row
    assert!(
        kept[..rows] == full[..rows],
        "the kept rows differ from the uninterrupted run"
    );
    rows
}

/// A resumed run: success, the uninterrupted trajectory byte for byte, `resumes` resumes reported.
fn assert_resumed(o: &Output, out: &Path, resumes: u64) {
    let err = stderr(o);
    eprintln!("--- {}:\n{err}", out.display());
    assert!(o.status.success(), "{err}");
    assert!(err.contains("resumed from the checkpoint"), "{err}");
    let csv = std::fs::read(out.join("trajectory.csv")).unwrap();
    assert!(
        csv == baseline(),
        "the resumed trajectory differs from the uninterrupted one ({} vs {} lines): {err}",
        lines(&csv),
        lines(baseline())
    );
    assert_eq!(summary_resumes(out), resumes, "{err}");
}

/// Bytes the orchestrator sends through the proxy before a fault: well into the run (a step's
/// request is about 500 bytes), well before its end.
const FAULT_AFTER_BYTES: usize = 40_000;

/// Kills controller-svc (by its PID) once the run is under way; with `restart`, starts a new one on
/// the same port and expects the run to resume.
fn killed_controller(resume: bool) {
    let _ = baseline();
    let dir = temp_dir(if resume {
        "killed-resume"
    } else {
        "killed-abort"
    });
    let port = free_port();
    let ctrl = Arc::new(Mutex::new(Some(controller_svc(port))));
    let proxy = Proxy::start(port);
    let (killed_tx, killed_rx) = mpsc::channel();
    {
        let ctrl = ctrl.clone();
        proxy.0.on_upstream_bytes(FAULT_AFTER_BYTES, move |_| {
            let mut proc = ctrl.lock().unwrap().take().unwrap();
            proc.0.kill().unwrap();
            proc.0.wait().unwrap();
            killed_tx.send(()).unwrap();
        });
    }
    let out = dir.join("out");
    let extra: &[&str] = if resume {
        &["--on-failure", "resume"]
    } else {
        &[]
    };
    let run = external(&scenario(&dir, &[]), "killed", proxy.0.port, &out, extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut run = Proc(run);
    killed_rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the run never reached the kill point");
    if resume {
        *ctrl.lock().unwrap() = Some(controller_svc(port));
    }
    let status = common::wait_exit(&mut run, Duration::from_secs(60), "the orchestrator hangs");
    let mut err = vec![];
    std::io::Read::read_to_end(run.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    let o = Output {
        status,
        stdout: vec![],
        stderr: err,
    };
    if resume {
        assert_resumed(&o, &out, 1);
    } else {
        assert_aborted(&o, &out, &["went away", "did not answer"]);
        assert!(
            stderr(&o).contains("on_failure = \"abort\""),
            "{}",
            stderr(&o)
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn killed_controller_aborts_with_the_partial_trajectory() {
    killed_controller(false);
}

#[test]
fn killed_controller_restarted_on_the_same_port_resumes_exactly() {
    killed_controller(true);
}

/// The link drops (every connection closed, new ones refused for 500 ms) and comes back.
fn dropped_link(resume: bool) {
    let _ = baseline();
    let dir = temp_dir(if resume { "link-resume" } else { "link-abort" });
    let port = free_port();
    let _ctrl = controller_svc(port);
    let proxy = Proxy::start(port);
    proxy.0.on_upstream_bytes(FAULT_AFTER_BYTES, |p| {
        p.cut();
        let p = p.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(500));
            p.restore();
        });
    });
    let out = dir.join("out");
    let extra: &[&str] = if resume {
        &["--on-failure", "resume"]
    } else {
        &[]
    };
    let o = external(&scenario(&dir, &[]), "link", proxy.0.port, &out, extra)
        .output()
        .unwrap();
    if resume {
        assert_resumed(&o, &out, 1);
        assert!(
            proxy.0.accepted() >= 2,
            "the link came back through the proxy"
        );
    } else {
        assert_aborted(&o, &out, &["went away", "did not answer"]);
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn dropped_link_aborts_with_the_partial_trajectory() {
    dropped_link(false);
}

#[test]
fn dropped_link_that_comes_back_resumes_exactly() {
    dropped_link(true);
}

/// Runs the scenario (with `changes`) against the in-process faulty controller.
fn against_faulty(
    name: &str,
    fault: Fault,
    changes: &[&str],
    extra: &[&str],
) -> (Output, PathBuf, u32) {
    let _ = baseline();
    let dir = temp_dir(name);
    let port = free_port();
    let faulty = FaultyController::start(port, fault);
    let out = dir.join("out");
    let o = external(&scenario(&dir, changes), name, port, &out, extra)
        .output()
        .unwrap();
    (o, dir, faulty.injected())
}

#[test]
fn slow_reply_aborts_with_a_timeout() {
    let slow = Fault::Slow {
        seq: FAULT_SEQ,
        delay: Duration::from_millis(1600),
    };
    let (o, dir, injected) = against_faulty("slow-abort", slow, &[], &[]);
    assert_eq!(injected, 1);
    let rows = assert_aborted(
        &o,
        &dir.join("out"),
        &["did not answer the request at t = 0.37 within 1000 ms"],
    );
    assert_eq!(rows, FAULT_SEQ as usize + 1);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn slow_reply_once_resumes_exactly() {
    let slow = Fault::Slow {
        seq: FAULT_SEQ,
        delay: Duration::from_millis(1600),
    };
    let (o, dir, injected) = against_faulty("slow-resume", slow, &[], &["--on-failure", "resume"]);
    assert_eq!(injected, 1);
    assert_resumed(&o, &dir.join("out"), 1);
    assert!(stderr(&o).contains("(timeout)"), "{}", stderr(&o));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn wrong_seq_aborts_with_a_bad_reply() {
    let wrong = Fault::WrongSeq {
        seq: FAULT_SEQ,
        times: 1,
    };
    let (o, dir, injected) = against_faulty("wrong-abort", wrong, &[], &[]);
    assert_eq!(injected, 1);
    let rows = assert_aborted(
        &o,
        &dir.join("out"),
        &["reply seq 38 answers request seq 37"],
    );
    assert_eq!(rows, FAULT_SEQ as usize + 1);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn wrong_seq_once_resumes_exactly() {
    let wrong = Fault::WrongSeq {
        seq: FAULT_SEQ,
        times: 1,
    };
    // from the scenario this time, not the command line
    let (o, dir, injected) =
        against_faulty("wrong-resume", wrong, &["on_failure = \"resume\""], &[]);
    assert_eq!(injected, 1);
    assert_resumed(&o, &dir.join("out"), 1);
    assert!(stderr(&o).contains("(bad reply)"), "{}", stderr(&o));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_fault_that_keeps_coming_back_exhausts_max_resumes_and_aborts() {
    let wrong = Fault::WrongSeq {
        seq: FAULT_SEQ,
        times: u32::MAX,
    };
    let (o, dir, injected) = against_faulty(
        "exhausted",
        wrong,
        &["max_resumes = 2"],
        &["--on-failure", "resume"],
    );
    assert_eq!(injected, 3, "one failure, then one per resume");
    assert_aborted(
        &o,
        &dir.join("out"),
        &["giving up after 2 resume(s) (max_resumes = 2)"],
    );
    assert!(
        stderr(&o).contains("run stopped after 2 resume(s)"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn no_controller_returning_within_resume_wait_aborts_with_the_partial_trajectory() {
    let vanish = Fault::Vanish { seq: FAULT_SEQ };
    let (o, dir, injected) = against_faulty(
        "no-return",
        vanish,
        &["resume_wait_ms = 500"],
        &["--on-failure", "resume"],
    );
    assert_eq!(injected, 1);
    let rows = assert_aborted(
        &o,
        &dir.join("out"),
        &["no controller returned on vsj/no-return/controller/alive within resume_wait_ms = 500 ms"],
    );
    assert_eq!(rows, FAULT_SEQ as usize + 1);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_controller_that_answers_differently_on_replay_cannot_resume() {
    let drift = Fault::Drift { seq: FAULT_SEQ };
    let (o, dir, injected) = against_faulty("drift", drift, &[], &["--on-failure", "resume"]);
    assert_eq!(injected, 1);
    assert_aborted(
        &o,
        &dir.join("out"),
        &["resuming cannot be exact: the controller is not deterministic"],
    );
    assert!(stderr(&o).contains("cmd.k_cmd[2]"), "{}", stderr(&o));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_refusal_that_a_replay_would_repeat_ends_the_run_without_resuming() {
    let refuse = Fault::Refuse {
        seq: FAULT_SEQ,
        code: "non_finite",
        times: u32::MAX,
    };
    let (o, dir, injected) = against_faulty("refused", refuse, &[], &["--on-failure", "resume"]);
    let rows = assert_aborted(&o, &dir.join("out"), &["which a replay would repeat"]);
    assert_eq!(rows, FAULT_SEQ as usize + 1);
    assert_eq!(injected, 1, "no replay was tried");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_out_of_sequence_refusal_once_resumes_exactly() {
    let refuse = Fault::Refuse {
        seq: FAULT_SEQ,
        code: "sequence",
        times: 1,
    };
    let (o, dir, injected) = against_faulty("sequence", refuse, &[], &["--on-failure", "resume"]);
    assert_resumed(&o, &dir.join("out"), 1);
    assert_eq!(injected, 1);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_failure_policy_values_are_refused_with_the_line() {
    let dir = temp_dir("bad-policy");
    for (change, needle) in [
        (
            "on_failure = \"sometimes\"",
            "unknown failure policy \"sometimes\"",
        ),
        ("checkpoint_every = 0", "nonzero"),
        ("max_resumes = -1", "max_resumes = -1"),
    ] {
        let path = scenario(&dir, &[change]);
        let line = std::fs::read_to_string(&path)
            .unwrap()
            .lines()
            .position(|l| l == change)
            .unwrap()
            + 1;
        let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .current_dir(root())
            .args(["run", "--controller", "none", "--no-plots"])
            .arg(&path)
            .arg("--out")
            .arg(dir.join("out"))
            .output()
            .unwrap();
        let err = stderr(&o);
        assert!(!o.status.success(), "{change}: {err}");
        assert!(
            err.contains(needle) && err.contains(&format!("line {line},")),
            "{change}: line {line}: {err}"
        );
        assert!(!dir.join("out").exists(), "{change}: nothing may run");
    }
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args(["run", "--controller", "none", "--on-failure", "later"])
        .arg(scenario(&dir, &[]))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown failure policy \"later\""),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// A copy of our FMU whose modelDescription.xml no longer declares canGetAndSetFMUstate.
fn fmu_without_state(dir: &Path) -> PathBuf {
    use std::io::{Read, Write};
    let source = root().join("target/fmu/vsj_space_manipulator.fmu");
    let mut archive = zip::ZipArchive::new(std::fs::File::open(source).unwrap()).unwrap();
    let path = dir.join("stateless.fmu");
    let mut writer = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).unwrap();
        let name = entry.name().to_string();
        let mut bytes = vec![];
        entry.read_to_end(&mut bytes).unwrap();
        if name == "modelDescription.xml" {
            let text = String::from_utf8(bytes).unwrap();
            let changed = text.replace(
                "canGetAndSetFMUstate=\"true\"",
                "canGetAndSetFMUstate=\"false\"",
            );
            assert_ne!(changed, text, "the FMU declares canGetAndSetFMUstate");
            bytes = changed.into_bytes();
        }
        writer
            .start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        writer.write_all(&bytes).unwrap();
    }
    writer.finish().unwrap();
    path
}

#[test]
fn resume_is_refused_at_start_for_an_fmu_that_cannot_get_and_set_its_state() {
    fmu_exists();
    let dir = temp_dir("stateless");
    let fmu = fmu_without_state(&dir);
    let path = scenario(&dir, &[]);
    let text = std::fs::read_to_string(&path).unwrap().replace(
        "target/fmu/vsj_space_manipulator.fmu",
        fmu.to_str().unwrap(),
    );
    std::fs::write(&path, text).unwrap();
    let port = free_port();
    let _ctrl = controller_svc(port);
    let out = dir.join("out");
    let o = external(&path, "stateless", port, &out, &["--on-failure", "resume"])
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("on_failure = \"resume\" needs an FMU that can save and restore its state")
            && err.contains("canGetAndSetFMUstate"),
        "{err}"
    );
    assert!(!out.join("trajectory.csv").exists(), "nothing ran");
    // The same FMU runs under the default policy.
    let o = external(&path, "stateless", port, &out, &[])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(out.join("trajectory.csv")).unwrap() == baseline());
    std::fs::remove_dir_all(dir).unwrap();
}

/// With `--controller spawn` (the default) nobody else can bring the controller back: under
/// `resume` the orchestrator restarts the controller it spawned, on the same port, and resumes.
/// The controller is started through a wrapper (`VSJ_CONTROLLER_SVC`) that records each PID and
/// endpoint, and makes it also connect to this test's session, which listens and has its
/// subscriber declared before the controller starts, so that it sees every sample. The test kills
/// the first controller by its PID once its stiffness samples show step 40.
#[test]
fn a_spawned_controller_that_dies_is_restarted_by_the_orchestrator_and_resumes_exactly() {
    use zenoh::Wait;
    let _ = baseline();
    let dir = temp_dir("spawned-restart");
    let started = dir.join("started");
    let watch = format!("tcp/127.0.0.1:{}", free_port());
    let session = zenoh::open(vsj_zenoh::config(std::slice::from_ref(&watch), &[], None).unwrap())
        .wait()
        .unwrap();
    let samples = session
        .declare_subscriber("vsj/spawned/stiffness")
        .wait()
        .unwrap();
    let wrapper = dir.join("controller-svc");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\necho \"$$ $2\" >> '{}'\nexec '{}' \"$@\" --connect {watch}\n",
            started.display(),
            controller_binary().display()
        ),
    )
    .unwrap();
    let mut perms = std::fs::metadata(&wrapper).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(&wrapper, perms).unwrap();
    // Whatever happens, every controller the wrapper started is stopped by its PID at the end.
    struct Spawned(PathBuf);
    impl Drop for Spawned {
        fn drop(&mut self) {
            for line in std::fs::read_to_string(&self.0).unwrap_or_default().lines() {
                if let Some((pid, _)) = line.split_once(' ') {
                    let _ = Command::new("kill")
                        .args(["-KILL", pid])
                        .stderr(Stdio::null())
                        .status();
                }
            }
        }
    }
    let _spawned = Spawned(started.clone());
    let out = dir.join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .env("VSJ_CONTROLLER_SVC", &wrapper)
        .args([
            "run",
            "--no-plots",
            "--run",
            "spawned",
            "--on-failure",
            "resume",
        ])
        .arg(scenario(&dir, &[]))
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut run = Proc(run);
    // the first controller: "PID ENDPOINT"
    let deadline = Instant::now() + Duration::from_secs(30);
    let first = loop {
        if let Some(line) = std::fs::read_to_string(&started)
            .ok()
            .and_then(|s| s.lines().next().map(str::to_string))
        {
            break line;
        }
        assert!(
            Instant::now() < deadline,
            "the controller was never spawned"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    let (pid, endpoint) = first.split_once(' ').unwrap();
    let pid: i32 = pid.parse().unwrap();
    loop {
        let sample = samples
            .recv_timeout(Duration::from_secs(30))
            .expect("the spawned controller's stiffness samples")
            .expect("a sample before the run's end");
        let s: vsj_protocol::StiffnessSample = vsj_protocol::codec::decode(
            &sample.payload().to_bytes(),
            vsj_protocol::codec::Encoding::Bincode,
        )
        .unwrap();
        if s.seq >= 40 {
            break;
        }
    }
    // SIGKILL, by the PID the wrapper recorded (it exec'd controller-svc)
    let killed = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = common::wait_exit(&mut run, Duration::from_secs(60), "the orchestrator hangs");
    let mut err = vec![];
    std::io::Read::read_to_end(run.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    let o = Output {
        status,
        stdout: vec![],
        stderr: err,
    };
    assert_resumed(&o, &out, 1);
    assert!(
        stderr(&o).contains("restarted the controller it had spawned (it exited)"),
        "{}",
        stderr(&o)
    );
    let spawned = std::fs::read_to_string(&started).unwrap();
    let endpoints: Vec<&str> = spawned
        .lines()
        .map(|l| l.split_once(' ').unwrap().1)
        .collect();
    assert_eq!(
        endpoints,
        [endpoint, endpoint],
        "restarted on the same port"
    );
    drop(samples);
    let _ = session.close().wait();
    drop(run);
    drop(_spawned);
    std::fs::remove_dir_all(dir).unwrap();
}
