//! Load (issue 6, item 3): 100 concurrent runs, with distinct run ids, against one controller-svc
//! process over loopback Zenoh.
//! - No cross-talk: each run's trajectory equals, bit for bit, the same run done alone against a
//!   controller of the same kind. The runs differ from the first step (initial joint angle, hence the
//!   policy's hold position), at the impact (its force) and in the optimiser (its seed, or the fixed
//!   stiffness), and the test first checks that every pair of solo trajectories differs.
//! - No memory growth: the controller's active runs return to 0 once the runs end, well inside its
//!   60 s idle timeout (so through the orchestrator tokens), and its RSS after a second wave of 100
//!   new run ids stays within a bound of its RSS after the first.
//! - Throughput: steps/s of the concurrent wave, against the same runs one after the other, printed
//!   (`--nocapture`) and, with `VSJ_LOAD_REPORT=FILE`, written as markdown (docs/load.md).
//!
//! The scenario is the paper's, shortened to 1.5 s with the impact at 0.5 s, so that 100 runs fit
//! into CI: 150 steps each, 85 of them with the optimiser running.

mod common;

use common::{controller_binary, free_port, root, Proc};
use orchestrator::load::{self, LoadRun, Wave};
use orchestrator::scenario::Scenario;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

const RUNS: usize = 100;

/// The RSS a second wave of 100 new run ids may add to the first's, KiB: 40 KiB a run. A run's whole
/// state is 5.7 KiB (controller-svc's `state_memory` test, which also shows that freeing returns all of
/// it), so this catches a leak of 7 times that per run, such as per-run Zenoh or queue state kept
/// after the run; a leak of the run state itself is caught exactly by the active-run count. The growth
/// measured between two identical waves on this host was 70 KiB to 1 MiB, but 2840 KiB once in CI,
/// where the RSS after wave 1 itself was 2.7 MiB below its usual value (20356 KiB against 23100-23160
/// KiB in the runs around it): the first wave's reading, not a leak, so the bound is 4 MiB.
const RSS_GROWTH_BOUND_KIB: u64 = 4096;

/// The heading from which VSJ_LOAD_REPORT's file is written by hand and kept when regenerated.
const BY_HAND: &str = "## Measured by hand";

fn scenario_text(i: usize) -> String {
    let fmu = root().join("target/fmu/vsj_space_manipulator.fmu");
    assert!(fmu.exists(), "run cargo xtask fmu first");
    let text = std::fs::read_to_string(root().join("scenarios/paper.toml"))
        .unwrap()
        .replace("stop = 5.0", "stop = 1.5")
        .replace(
            "\"../target/fmu/vsj_space_manipulator.fmu\"",
            &format!("{:?}", fmu.display().to_string()),
        )
        .replace("\"impact.t0\" = 2.0", "\"impact.t0\" = 0.5")
        .replace(
            "\"impact.Fx\" = 30.0",
            &format!("\"impact.Fx\" = {:?}", 20.0 + 0.25 * i as f64),
        );
    // Distinct from the first step: the soft-grasp hold keeps the joint angles of the first request.
    text.replace(
        "[parameters]\n",
        &format!("[parameters]\n\"init.q[1]\" = {:?}\n", 0.002 * i as f64),
    )
}

/// Run i: every tenth one fixed stiffness (each its own stiffness), the others soft-grasp with seed i
/// and 3 generations per control step (the default; `VSJ_LOAD_GENERATIONS` sets more, to load the
/// controller more than the orchestrator side).
fn settings(i: usize) -> String {
    let generations = std::env::var("VSJ_LOAD_GENERATIONS").unwrap_or_else(|_| "3".into());
    if i % 10 == 9 {
        format!(
            "policy = \"fixed\"\n[fixed]\nmode = \"direct\"\nstiffness = {:?}\n",
            3000.0 - 10.0 * i as f64
        )
    } else {
        format!(
            "policy = \"soft-grasp\"\n[soft_grasp]\nmode = \"direct\"\n[soft_grasp.optimizer]\ngenerations = {generations}\nseed = {i}\n"
        )
    }
}

fn runs(prefix: &str) -> Vec<LoadRun> {
    (0..RUNS)
        .map(|i| LoadRun {
            run_id: format!("{prefix}-{i}"),
            scenario: Scenario::parse(&scenario_text(i), Path::new("load.toml")).unwrap(),
            settings: Some(settings(i)),
        })
        .collect()
}

/// controller-svc on a free loopback port, with its default 60 s idle timeout and 2 workers, so that
/// runs are served on two threads at once; `VSJ_LOAD_WORKERS` sets another count (to measure one
/// worker against several).
fn controller(log: &Path) -> (Proc, String) {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let workers = std::env::var("VSJ_LOAD_WORKERS").unwrap_or_else(|_| "2".into());
    let mut command = Command::new(controller_binary());
    command.args([
        "--listen",
        &endpoint,
        "--policy",
        "soft-grasp",
        "--workers",
        &workers,
    ]);
    let proc = Proc(
        command
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(log).unwrap())
            .spawn()
            .unwrap(),
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "controller-svc did not listen");
        std::thread::sleep(Duration::from_millis(5));
    }
    (proc, endpoint)
}

fn session(endpoint: &str) -> zenoh::Session {
    let config = vsj_zenoh::config(&[], &[endpoint.to_string()], None).unwrap();
    zenoh::open(config).wait().unwrap()
}

/// The fields of the controller's `vsj/@service/status` JSON (docs/wire-format.md) this test reads.
#[derive(Debug, serde::Deserialize)]
struct Status {
    active_runs: usize,
    pending_settings: usize,
    served: u64,
    refusals: u64,
    runs_ended: u64,
    runs_expired: u64,
    workers: usize,
}

/// The controller's `vsj/@service/status`.
fn status(session: &zenoh::Session) -> Status {
    let replies = session
        .get(vsj_protocol::keys::SERVICE_STATUS)
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    let reply = replies.recv().expect("no status reply");
    let sample = reply.result().expect("status refused");
    serde_json::from_slice(&sample.payload().to_bytes()).unwrap()
}

/// Waits until the controller holds no run and no pending settings; panics after `limit`.
fn wait_drained(session: &zenoh::Session, limit: Duration) -> Status {
    let deadline = Instant::now() + limit;
    loop {
        let now = status(session);
        if now.active_runs == 0 && now.pending_settings == 0 {
            return now;
        }
        assert!(
            Instant::now() < deadline,
            "the controller still holds state {limit:?} after the runs ended: {now:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS in /proc/PID/status")
}

/// CPU time used so far by process `pid` (user + system), s.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // The fields after the command name, which is in parentheses and may hold spaces.
    let fields: Vec<&str> = stat[stat.rfind(')').unwrap() + 2..].split(' ').collect();
    let ticks: f64 = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    // USER_HZ is 100 on Linux.
    ticks / 100.0
}

fn trajectories(wave: &Wave, what: &str) -> Vec<orchestrator::record::Trajectory> {
    let failed: Vec<&String> = wave
        .trajectories
        .iter()
        .filter_map(|t| t.as_ref().err())
        .collect();
    assert!(
        failed.is_empty(),
        "{what}: {} runs failed: {failed:?}",
        failed.len()
    );
    wave.trajectories
        .iter()
        .map(|t| t.as_ref().unwrap().clone())
        .collect()
}

fn assert_same_as_solo(wave: &Wave, solo: &[orchestrator::record::Trajectory], what: &str) {
    for (i, (got, alone)) in trajectories(wave, what).iter().zip(solo).enumerate() {
        if let Some(diff) = load::first_difference(got, alone) {
            panic!("{what}, run {i}: the concurrent trajectory differs from the solo one: {diff}");
        }
    }
}

#[test]
fn a_hundred_concurrent_runs_match_their_solo_runs_and_leave_nothing_behind() {
    let started = Instant::now();
    let dir = std::env::temp_dir().join(format!("vsj-load-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    // Solo: the same runs one after the other, against their own controller of the same kind.
    let solo_wave = {
        let (_solo_controller, endpoint) = controller(&dir.join("solo.log"));
        let session = session(&endpoint);
        let wave = load::wave(&session, &runs("solo"), 1);
        drop(session);
        wave
    };
    let solo = trajectories(&solo_wave, "solo");
    // The check below can only see cross-talk if the runs differ: every pair does, somewhere.
    for i in 0..RUNS {
        for j in i + 1..RUNS {
            assert!(
                load::first_difference(&solo[i], &solo[j]).is_some(),
                "solo runs {i} and {j} are identical: cross-talk between them would not show"
            );
        }
    }
    // ...and from the first request on (the initial joint angle): the soft-grasp hold keeps the
    // angles of a run's first request, so a run served with another run's state gets a non-zero hold
    // torque where its solo run has none (the service's unit test `a_run_served_with_another_runs_state_answers_otherwise`).
    for i in 1..RUNS {
        assert_ne!(
            solo[i].rows[0].outputs, solo[0].rows[0].outputs,
            "run {i} starts where run 0 does"
        );
    }

    let (load_controller, endpoint) = controller(&dir.join("load.log"));
    let pid = load_controller.0.id();
    let session = session(&endpoint);
    let before = status(&session);
    let rss_start = rss_kib(pid);

    let (service_cpu_start, own_cpu_start) = (cpu_s(pid), cpu_s(std::process::id()));
    let first = load::wave(&session, &runs("a"), RUNS);
    let drain_started = Instant::now();
    let service_cpu = cpu_s(pid) - service_cpu_start;
    let own_cpu = cpu_s(std::process::id()) - own_cpu_start;
    assert_same_as_solo(&first, &solo, "wave 1");
    let after_first = wait_drained(&session, Duration::from_secs(10));
    let drain_first_s = drain_started.elapsed().as_secs_f64();
    let rss_first = rss_kib(pid);

    let second = load::wave(&session, &runs("b"), RUNS);
    assert_same_as_solo(&second, &solo, "wave 2");
    let after_second = wait_drained(&session, Duration::from_secs(10));
    let rss_second = rss_kib(pid);

    // Every request was served, none refused, and every run was freed through its token.
    let steps_per_wave = solo_wave.steps as u64;
    assert_eq!(before.served, 0);
    assert_eq!(after_first.served, steps_per_wave, "{after_first:?}");
    assert_eq!(after_second.served, 2 * steps_per_wave, "{after_second:?}");
    assert_eq!(after_second.refusals, 0, "{after_second:?}");
    assert_eq!(after_second.runs_ended, 2 * RUNS as u64, "{after_second:?}");
    assert_eq!(after_second.runs_expired, 0, "{after_second:?}");

    let growth = rss_second.saturating_sub(rss_first);
    let ratio = first.steps_per_s() / solo_wave.steps_per_s();
    let report = format!(
        "# Load: {RUNS} concurrent runs against one controller-svc\n\n\
         Generated by `VSJ_LOAD_REPORT=docs/load.md cargo test --release -p orchestrator --test load -- --nocapture` \
         on this machine ({cores} cores). Each run has its own thread, FMU instance and run id, and all share one Zenoh \
         session over loopback TCP. Every concurrent trajectory equals its solo run bit for bit (checked). The scenario \
         is the paper's shortened to 1.5 s, with the impact at 0.5 s; runs differ in their initial joint angle, impact \
         force and optimiser seed (every tenth run: fixed stiffness). Steps/s counts lockstep steps (request and reply) \
         over the wave's wall time, FMU loading included. Timings vary with the host's other load.\n\n\
         | measurement | value |\n|---|---|\n\
         | runs per wave, concurrent | {RUNS} (distinct run ids, one controller-svc with {workers} worker(s)) |\n\
         | steps per run | {steps} (1.5 s at 0.01 s, impact at 0.5 s) |\n\
         | solo: the same {RUNS} runs one after the other | {solo_sps:.0} steps/s ({solo_s:.2} s) |\n\
         | concurrent, wave 1 | {w1_sps:.0} steps/s ({w1_s:.2} s) |\n\
         | concurrent, wave 2 | {w2_sps:.0} steps/s ({w2_s:.2} s) |\n\
         | concurrent / solo (wave 1) | {ratio:.2}x |\n\
         | CPU time in wave 1: controller-svc, orchestrator side (this test) | {service_cpu:.2} s, {own_cpu:.2} s |\n\
         | active runs after each wave (from 100) | 0, reached {drain_first_s:.2} s after wave 1 ended (end grace 2 s; idle timeout 60 s) |\n\
         | controller RSS: start, after wave 1, after wave 2 | {rss_start} KiB, {rss_first} KiB, {rss_second} KiB |\n\
         | RSS growth from wave 1 to wave 2 | {growth} KiB (bound {RSS_GROWTH_BOUND_KIB} KiB) |\n\
         | test duration | {total:.1} s |\n",
        workers = after_second.workers,
        cores = std::thread::available_parallelism().map_or(1, |n| n.get()),
        steps = solo_wave.steps / RUNS,
        solo_sps = solo_wave.steps_per_s(),
        solo_s = solo_wave.wall_s,
        w1_sps = first.steps_per_s(),
        w1_s = first.wall_s,
        w2_sps = second.steps_per_s(),
        w2_s = second.wall_s,
        total = started.elapsed().as_secs_f64(),
    );
    println!("{report}");
    if let Ok(path) = std::env::var("VSJ_LOAD_REPORT") {
        // relative to the workspace root, where the command is typed
        let path = root().join(path);
        // Keep the hand-written part of the report, from its heading on.
        let kept = std::fs::read_to_string(&path)
            .ok()
            .and_then(|old| old.find(BY_HAND).map(|at| old[at..].to_string()))
            .unwrap_or_default();
        std::fs::write(&path, format!("{report}\n{kept}")).unwrap();
    }
    assert!(
        growth <= RSS_GROWTH_BOUND_KIB,
        "the controller's RSS grew by {growth} KiB from wave 1 to wave 2 ({rss_first} -> {rss_second} KiB)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
