//! `orchestrator sweep` as a user runs it: the built binaries over real Zenoh on loopback, free
//! ports, every process started here stopped here by its PID, every wait bounded.

mod common;

use common::{controller_binary, free_port, root, wait_exit, Proc};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

struct Finished {
    ok: bool,
    stderr: String,
}

/// Runs the orchestrator with `args`; kills it if it is not done within `limit`.
fn orchestrator(args: &[&str], limit: Duration) -> Finished {
    let mut child = Proc(
        Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .args(args)
            .current_dir(root())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut stderr = child.0.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = stderr.read_to_string(&mut text);
        text
    });
    let status = wait_exit(
        &mut child,
        limit,
        &format!("orchestrator {args:?} did not finish"),
    );
    Finished {
        ok: status.success(),
        stderr: reader.join().unwrap(),
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The paper's scenario, shortened to 3.5 s (the impact at 2 s, then 1.4 s), with `extra` appended.
fn scenario(dir: &Path, name: &str, fx: f64, extra: &str) -> PathBuf {
    let fmu = root().join("target/fmu/vsj_space_manipulator.fmu");
    assert!(fmu.exists(), "run cargo xtask fmu first");
    let text = std::fs::read_to_string(root().join("scenarios/paper.toml"))
        .unwrap()
        .replace("stop = 5.0", "stop = 3.5")
        .replace(
            "\"../target/fmu/vsj_space_manipulator.fmu\"",
            &format!("{:?}", fmu.display().to_string()),
        )
        .replace("\"impact.Fx\" = 30.0", &format!("\"impact.Fx\" = {fx:?}"));
    let path = dir.join(name);
    std::fs::write(&path, text + extra).unwrap();
    path
}

/// sweep.csv as a list of column -> cell maps.
fn read_csv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    reader
        .records()
        .map(|r| {
            header
                .iter()
                .cloned()
                .zip(r.unwrap().iter().map(String::from))
                .collect()
        })
        .collect()
}

const METRICS: [&str; 5] = [
    "peak_base_rate",
    "base_rate_p2p",
    "residual_base_osc",
    "joint_rate_rms",
    "max_stiffness_rate",
];

/// The metrics of `orchestrator run` of `scenario` with `policy`, from its summary.json.
fn single_run(scenario: &Path, policy: &str, out: &Path) -> BTreeMap<String, f64> {
    let done = orchestrator(
        &[
            "run",
            scenario.to_str().unwrap(),
            "--policy",
            policy,
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
        ],
        Duration::from_secs(30),
    );
    assert!(done.ok, "{}", done.stderr);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    METRICS
        .iter()
        .map(|m| (m.to_string(), summary["cases"][policy][m].as_f64().unwrap()))
        .collect()
}

fn assert_same_metrics(row: &BTreeMap<String, String>, alone: &BTreeMap<String, f64>) {
    for m in METRICS {
        let swept: f64 = row[m].parse().unwrap();
        assert_eq!(
            swept.to_bits(),
            alone[m].to_bits(),
            "{m}: sweep {swept} vs run {} in {row:?}",
            alone[m]
        );
    }
}

fn is_png(path: &Path) -> bool {
    std::fs::read(path)
        .map(|b| b.len() > 1000 && b.starts_with(b"\x89PNG"))
        .unwrap_or(false)
}

#[test]
fn a_grid_sweep_on_two_workers_equals_the_runs_done_alone() {
    let dir = temp_dir("grid");
    let base = scenario(&dir, "base.toml", 30.0, "");
    let out = dir.join("out");
    let done = orchestrator(
        &[
            "sweep",
            base.to_str().unwrap(),
            "--param",
            "impact.Fx=20:40:20",
            "--workers",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert!(done.ok, "{}", done.stderr);
    let rows = read_csv(&out.join("sweep.csv"));
    let expected = [
        ("20", "fixed"),
        ("20", "soft-grasp"),
        ("40", "fixed"),
        ("40", "soft-grasp"),
    ];
    assert_eq!(rows.len(), expected.len(), "{rows:?}");
    for (i, (row, (fx, policy))) in rows.iter().zip(expected).enumerate() {
        assert_eq!(row["run"], i.to_string());
        assert_eq!(
            (row["impact.Fx"].as_str(), row["policy"].as_str()),
            (fx, policy)
        );
        assert_eq!(row["error"], "");
        assert!(row["wall_s"].parse::<f64>().unwrap() > 0.0);
    }
    // Both pool members served runs.
    assert!(
        rows.iter().any(|r| r["run_id"].starts_with("w0-"))
            && rows.iter().any(|r| r["run_id"].starts_with("w1-")),
        "{rows:?}"
    );
    for row in &rows {
        let fx: f64 = row["impact.Fx"].parse().unwrap();
        let alone_scenario = scenario(&dir, &format!("fx{fx}.toml"), fx, "");
        let alone = single_run(
            &alone_scenario,
            &row["policy"],
            &dir.join(format!("alone-{}", row["run"])),
        );
        assert_same_metrics(row, &alone);
    }
    assert!(is_png(&out.join("sweep.png")));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 4);
    assert_eq!(summary["failed"], 0);
    assert_eq!(summary["workers"], 2);
    let p2p = &summary["aggregate"]["soft-grasp"]["base_rate_p2p"];
    assert!(p2p["min"].as_f64().unwrap() <= p2p["median"].as_f64().unwrap());
    assert!(p2p["median"].as_f64().unwrap() <= p2p["max"].as_f64().unwrap());
}

/// A router-mode Zenoh session in this process stands in for zenohd.
fn router(port: u16) -> zenoh::Session {
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"router\"").unwrap();
    config
        .insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zenoh::open(config).wait().unwrap()
}

fn pool_member(router_port: u16, prefix: &str) -> Proc {
    Proc(
        Command::new(controller_binary())
            .args([
                "--connect",
                &format!("tcp/127.0.0.1:{router_port}"),
                "--run-prefix",
                prefix,
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    )
}

#[test]
fn a_sweep_through_a_router_uses_the_remote_pool_and_its_mismatch_reaches_the_controller() {
    let dir = temp_dir("router");
    let port = free_port();
    let router = router(port);
    let _pool = [pool_member(port, "pa-"), pool_member(port, "pb-")];
    let endpoint = format!("tcp/127.0.0.1:{port}");

    // Bad per-run settings are refused with the reason, through the router.
    let deadline = Instant::now() + Duration::from_secs(10);
    let refusal = loop {
        let replies = router
            .get("vsj/pa-probe/controller/settings")
            .payload("[soft_grasp]\nbogus = 1\n")
            .timeout(Duration::from_secs(2))
            .wait()
            .unwrap();
        if let Ok(reply) = replies.recv() {
            break reply
                .result()
                .map(|_| ())
                .map_err(|e| String::from_utf8_lossy(&e.payload().to_bytes()).into_owned());
        }
        assert!(
            Instant::now() < deadline,
            "the pool did not come up behind the router"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(
        refusal.as_ref().is_err_and(|e| e.contains("bogus")),
        "{refusal:?}"
    );

    let base = scenario(&dir, "base.toml", 30.0, "");
    let out = dir.join("out");
    let done = orchestrator(
        &[
            "sweep",
            base.to_str().unwrap(),
            "--mismatch",
            "link.m=0.8,1.2",
            "--param",
            "impact.Fy=40",
            "--policy",
            "soft-grasp",
            "--workers",
            "2",
            "--connect",
            &endpoint,
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert!(done.ok, "{}", done.stderr);
    let rows = read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 2, "{rows:?}");
    let prefixes: std::collections::BTreeSet<&str> =
        rows.iter().map(|r| &r["run_id"][..3]).collect();
    assert_eq!(
        prefixes,
        ["pa-", "pb-"].into(),
        "each pool member serves one worker"
    );
    assert_eq!(rows[0]["mismatch.link.m"], "0.8");
    assert_eq!(rows[1]["mismatch.link.m"], "1.2");
    assert_ne!(
        rows[0]["base_rate_p2p"], rows[1]["base_rate_p2p"],
        "the mismatch changed nothing"
    );

    // The same mismatch written into the scenario's controller model, run alone with a spawned controller.
    let mut model = vsj_dynamics::params::Params::default();
    for link in &mut model.links {
        link.m *= 0.8;
    }
    const AT: &str = "controller.settings.soft_grasp.model";
    let extra: String = format!("\n[{AT}]\n")
        + &toml::to_string(&model)
            .unwrap()
            .lines()
            .map(
                |line| match (line.strip_prefix("[["), line.strip_prefix('[')) {
                    (Some(rest), _) => format!("[[{AT}.{rest}\n"),
                    (None, Some(rest)) => format!("[{AT}.{rest}\n"),
                    _ => format!("{line}\n"),
                },
            )
            .collect::<String>();
    let lighter = scenario(&dir, "lighter.toml", 30.0, &extra);
    let alone = single_run(&lighter, "soft-grasp", &dir.join("alone"));
    assert_same_metrics(&rows[0], &alone);
}

#[test]
fn a_monte_carlo_sweep_is_reproducible_and_stays_in_its_ranges() {
    let dir = temp_dir("mc");
    let base = scenario(&dir, "base.toml", 30.0, "");
    let sweep = |name: &str, seed: &str| {
        let out = dir.join(name);
        let done = orchestrator(
            &[
                "sweep",
                base.to_str().unwrap(),
                "--param",
                "impact.Fx=20:40:5",
                "--param",
                "impact.Fy=35,45",
                "--mismatch",
                "base.m=0.8:1.2:0.1",
                "--samples",
                "3",
                "--seed",
                seed,
                "--policy",
                "fixed",
                "--workers",
                "2",
                "--out",
                out.to_str().unwrap(),
            ],
            Duration::from_secs(60),
        );
        assert!(done.ok, "{}", done.stderr);
        let mut rows = read_csv(&out.join("sweep.csv"));
        // The wall time, and which pool member ran which run, vary with the scheduling.
        for row in &mut rows {
            row.remove("wall_s");
            row.remove("run_id");
        }
        rows
    };
    let first = sweep("a", "5");
    assert_eq!(first, sweep("b", "5"));
    assert_eq!(first.len(), 3);
    for row in &first {
        let fx: f64 = row["impact.Fx"].parse().unwrap();
        let fy: f64 = row["impact.Fy"].parse().unwrap();
        let m: f64 = row["mismatch.base.m"].parse().unwrap();
        assert!(
            (20.0..=40.0).contains(&fx) && (fy == 35.0 || fy == 45.0) && (0.8..=1.2).contains(&m),
            "{row:?}"
        );
        assert_eq!(row["error"], "");
    }
    let other = sweep("c", "6");
    assert_ne!(
        first.iter().map(|r| &r["impact.Fx"]).collect::<Vec<_>>(),
        other.iter().map(|r| &r["impact.Fx"]).collect::<Vec<_>>()
    );
}

#[test]
fn bad_axes_are_refused_before_any_run() {
    let dir = temp_dir("bad");
    let base = scenario(&dir, "base.toml", 30.0, "");
    for (args, needle) in [
        (vec!["--mismatch", "link.a=0.9,1.1"], "unknown mismatch"),
        (vec!["--param", "impact.Fz=1,2"], "no variable"),
        (vec!["--param", "impact.Fx=40:20:5"], "LO <= HI"),
        (vec![], "nothing to sweep"),
    ] {
        let out = dir.join("out");
        let mut all = vec![
            "sweep",
            base.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        all.extend(args);
        let done = orchestrator(&all, Duration::from_secs(20));
        assert!(
            !done.ok && done.stderr.contains(needle),
            "{all:?}: {}",
            done.stderr
        );
        assert!(!out.join("sweep.csv").exists());
    }
    // resume is a single run's policy: a sweep refuses it rather than abort where the file says resume
    let resume = dir.join("resume.toml");
    std::fs::write(
        &resume,
        std::fs::read_to_string(&base).unwrap().replacen(
            "[controller]\n",
            "[controller]\non_failure = \"resume\"\n",
            1,
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let done = orchestrator(
        &[
            "sweep",
            resume.to_str().unwrap(),
            "--param",
            "impact.Fx=25",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(20),
    );
    assert!(
        !done.ok && done.stderr.contains("not supported by sweeps"),
        "{}",
        done.stderr
    );
    assert!(!out.join("sweep.csv").exists());
    // ...and a good sweep still runs.
    let out = dir.join("good");
    let done = orchestrator(
        &[
            "sweep",
            base.to_str().unwrap(),
            "--param",
            "impact.Fx=25",
            "--policy",
            "fixed",
            "--workers",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert!(done.ok, "{}", done.stderr);
    assert_eq!(read_csv(&out.join("sweep.csv")).len(), 1);
}

#[test]
fn merged_sweep_shards_equal_the_unsharded_sweep() {
    let dir = temp_dir("shards");
    let base = scenario(&dir, "base.toml", 30.0, "");
    let sweep = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            base.to_str().unwrap(),
            "--param",
            "impact.Fx=20:40:10",
            "--workers",
            "2",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        orchestrator(&args, Duration::from_secs(60))
    };
    let whole = dir.join("whole");
    let done = sweep(&whole, &[]);
    assert!(done.ok, "{}", done.stderr);
    let refused = sweep(&dir.join("bad"), &["--shard", "2/2"]);
    assert!(
        !refused.ok && refused.stderr.contains("--shard \"2/2\""),
        "{}",
        refused.stderr
    );
    assert!(!dir.join("bad").exists());
    let shards: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("shard{i}"))).collect();
    for (i, shard) in shards.iter().enumerate() {
        let done = sweep(shard, &["--shard", &format!("{i}/2")]);
        assert!(done.ok, "{}", done.stderr);
    }
    // Points 0 and 2 in shard 0, point 1 in shard 1, each with both policies.
    assert_eq!(read_csv(&shards[0].join("sweep.csv")).len(), 4);
    assert_eq!(read_csv(&shards[1].join("sweep.csv")).len(), 2);
    let merged = dir.join("merged");
    let missing = orchestrator(
        &[
            "merge",
            shards[0].to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert!(
        !missing.ok && missing.stderr.contains("shard 1/2 missing"),
        "{}",
        missing.stderr
    );
    let done = orchestrator(
        &[
            "merge",
            shards[1].to_str().unwrap(),
            shards[0].to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert!(done.ok, "{}", done.stderr);
    // Equal but for where each run ran (run_id names the pool member) and how long it took.
    let strip = |rows: Vec<BTreeMap<String, String>>| -> Vec<BTreeMap<String, String>> {
        rows.into_iter()
            .map(|mut r| {
                r.remove("run_id");
                r.remove("wall_s");
                r
            })
            .collect()
    };
    let (a, b) = (
        strip(read_csv(&whole.join("sweep.csv"))),
        strip(read_csv(&merged.join("sweep.csv"))),
    );
    assert_eq!(a.len(), 6);
    assert_eq!(a, b);
    let json = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("sweep.json")).unwrap()).unwrap()
    };
    let (a, b) = (json(&whole), json(&merged));
    for key in [
        "aggregate",
        "axes",
        "policies",
        "runs",
        "failed",
        "shard",
        "plan_runs",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert!(is_png(&merged.join("sweep.png")));
}
