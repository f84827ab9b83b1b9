//! The orchestrator's `vsj/{run}/truth` publication, through the built binaries: with `[sensing]`
//! on, a subscriber hears one sample per step, each the FMU's true outputs as trajectory.csv
//! records them; with ideal sensing nothing is published on the key. The subscriber is this
//! test's own Zenoh session, listening on a free loopback port (multicast scouting off) that the
//! orchestrator is told to connect to; every process started here is stopped here by its PID.

mod common;

use common::{root, wait_exit, Proc};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::schema::Access;
use vsj_protocol::{keys, CaseAnnouncement, TruthSample, STATE_FIELDS};
use zenoh::Wait;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-truth-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// What this test's session heard of one run.
#[derive(Default)]
struct Heard {
    truths: Vec<TruthSample>,
    /// truth payloads that did not decode or validate
    bad: Vec<String>,
    cases: Vec<CaseAnnouncement>,
}

/// The paper's scenario cut to 1 s (100 steps), with `extra` appended, run with the fixed policy as
/// run `run` into `dir/out`, the orchestrator connecting to a session of this test that
/// subscribes to the run's truth and case announcements from before the orchestrator starts.
fn run_and_listen(dir: &Path, run: &str, extra: &str) -> (Heard, PathBuf) {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
    let text = common::shipped_scenario("paper").replace("stop = 5.0", "stop = 1.0") + extra;
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, text).unwrap();
    let listen = format!("tcp/127.0.0.1:{}", common::free_port());
    let session = zenoh::open(vsj_zenoh::config(std::slice::from_ref(&listen), &[], None).unwrap())
        .wait()
        .unwrap();
    let heard = Arc::new(Mutex::new(Heard::default()));
    let sink = heard.clone();
    let _truth = session
        .declare_subscriber(keys::truth(run))
        .callback(move |sample| {
            let encoding = Encoding::from_mime(&sample.encoding().to_string());
            let decoded = codec::decode::<TruthSample>(&sample.payload().to_bytes(), encoding)
                .and_then(|t| codec::validate_truth(&t, Some(2)).map(|_| t));
            let mut heard = sink.lock().unwrap();
            match decoded {
                Ok(t) => heard.truths.push(t),
                Err(e) => heard.bad.push(e.to_string()),
            }
        })
        .wait()
        .unwrap();
    let sink = heard.clone();
    let _cases = session
        .declare_subscriber(keys::case(run))
        .callback(move |sample| {
            let encoding = Encoding::from_mime(&sample.encoding().to_string());
            if let Ok(a) = codec::decode(&sample.payload().to_bytes(), encoding) {
                sink.lock().unwrap().cases.push(a);
            }
        })
        .wait()
        .unwrap();
    let out = dir.join("out");
    let child = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .arg("run")
        .arg(&scenario)
        .args(["--policy", "fixed", "--no-plots", "--run", run])
        .args(["--connect", &listen, "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut orchestrator = Proc(child);
    let status = wait_exit(
        &mut orchestrator,
        Duration::from_secs(120),
        "the run did not end",
    );
    let mut stderr = String::new();
    if let Some(mut e) = orchestrator.0.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut stderr);
    }
    assert!(status.success(), "{stderr}");
    // the end announcement is published after the last step's truth: wait for it, and a little
    let deadline = Instant::now() + Duration::from_secs(5);
    while heard.lock().unwrap().cases.len() < 2 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(200));
    let heard = std::mem::take(&mut *heard.lock().unwrap());
    let _ = session.close().wait();
    (heard, out.join("trajectory.csv"))
}

/// trajectory.csv: its header and its rows of numbers (an empty cell, a command after the last
/// step, is NaN).
fn trajectory(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    orchestrator::record::Trajectory::read_csv_columns(path).unwrap()
}

#[test]
fn with_sensing_on_every_step_publishes_the_fmus_true_state() {
    let dir = temp_dir("on");
    let run = format!("truth-on-{}", std::process::id());
    // noise, a calibration offset and quantisation on the encoders: the controller's state differs
    let sensing = "\n[sensing]\nnoise = { q = 1e-4, qd = 5e-3 }\noffset = { q = [2e-3, -1e-3] }\n\
                   quantum = { q = 4.8e-5 }\n";
    let (heard, csv) = run_and_listen(&dir, &run, sensing);
    assert!(heard.bad.is_empty(), "{:?}", heard.bad);
    assert_eq!(heard.cases.len(), 2, "the start and the end were heard");
    let (header, rows) = trajectory(&csv);
    assert_eq!(rows.len(), 101, "100 steps and the stop");
    let mut truths = heard.truths;
    truths.sort_by_key(|t| t.seq);
    let seqs: Vec<u64> = truths.iter().map(|t| t.seq).collect();
    assert_eq!(
        seqs,
        (0..100).collect::<Vec<u64>>(),
        "one sample per step, none twice"
    );
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("{name} is not a trajectory.csv column"))
    };
    let mut compared = 0;
    for truth in &truths {
        assert_eq!(truth.run, run);
        let row = &rows[truth.seq as usize];
        assert_eq!(truth.t, row[column("time")], "seq {}", truth.seq);
        // every state field against the FMU output that fills it, bit for bit (the CSV writes
        // the shortest representation that reads back the same f64)
        for field in &STATE_FIELDS {
            let values: Vec<f64> = match field.access {
                Access::Scalar { get, .. } => vec![get(&truth.state)],
                Access::PerJoint { get, .. } => get(&truth.state).to_vec(),
            };
            for (i, v) in values.iter().enumerate() {
                let name = field.fmu_name(i);
                assert_eq!(
                    *v,
                    row[column(&name)],
                    "seq {} {name}: truth {v}, trajectory.csv {}",
                    truth.seq,
                    row[column(&name)]
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 100 * 30, "{compared}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn with_ideal_sensing_nothing_is_published_on_the_truth_key() {
    let dir = temp_dir("ideal");
    let run = format!("truth-ideal-{}", std::process::id());
    let (heard, csv) = run_and_listen(&dir, &run, "");
    // the session was linked to the orchestrator for the whole run: it heard both announcements
    assert_eq!(heard.cases.len(), 2, "the start and the end were heard");
    assert_eq!(trajectory(&csv).1.len(), 101);
    assert!(
        heard.truths.is_empty() && heard.bad.is_empty(),
        "{} truth samples with ideal sensing",
        heard.truths.len() + heard.bad.len()
    );
    std::fs::remove_dir_all(dir).unwrap();
}
