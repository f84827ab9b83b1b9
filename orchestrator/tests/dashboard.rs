//! `orchestrator run --dashboard` and `orchestrator dashboard`, through the real binaries (the
//! orchestrator, controller-svc and vsj-dashboard, built side by side). Every process started here is
//! stopped here by its PID.

mod common;

use common::{root, wait_exit, Proc};
use std::io::{BufRead, Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn orchestrator() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root());
    c
}

fn dashboard_binary_exists() {
    let path = std::path::PathBuf::from(env!("CARGO_BIN_EXE_orchestrator"))
        .with_file_name("vsj-dashboard");
    assert!(
        path.exists(),
        "{} missing: cargo build --release -p vsj-dashboard",
        path.display()
    );
}

/// GET `path` from `address` (host:port); the status code and the body.
fn get(address: &str, path: &str) -> std::io::Result<(u16, String)> {
    let mut stream = std::net::TcpStream::connect(address)?;
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: {address}\r\nConnection: close\r\n\r\n"
    )?;
    let mut response = String::new();
    stream.read_to_string(&mut response)?;
    let (head, body) = response.split_once("\r\n\r\n").unwrap_or((&response, ""));
    let code = head
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    Ok((code, body.to_string()))
}

#[test]
fn run_with_dashboard_prints_its_url_feeds_it_and_stops_it() {
    dashboard_binary_exists();
    let out = std::env::temp_dir().join(format!("vsj-dash-run-{}", std::process::id()));
    let child = orchestrator()
        .args([
            "run",
            "scenarios/paper.toml",
            "--policy",
            "fixed",
            "--no-plots",
        ])
        .args([
            "--run",
            "dash-test",
            "--dashboard",
            "--dashboard-http",
            "127.0.0.1:0",
            "--out",
        ])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut run = Proc(child);
    let (tx, rx) = std::sync::mpsc::channel();
    let stderr = run.0.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let deadline = Instant::now() + Duration::from_secs(60);
    let (mut url, mut held, mut seen) = (None, false, vec![]);
    while !held {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|_| panic!("no 'still serving' line: {seen:?}"));
        if let Some(u) = line.strip_prefix("dashboard: http://") {
            url = Some(u.trim_end_matches('/').to_string());
        }
        held = line.starts_with("dashboard: still serving");
        seen.push(line);
    }
    let address = url.unwrap_or_else(|| panic!("no URL printed: {seen:?}"));
    let (code, body) = get(&address, "/api/runs/dash-test").unwrap();
    assert_eq!(code, 200, "{body}");
    let run_json: serde_json::Value = serde_json::from_str(&body).unwrap();
    let cases = run_json["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 1, "{body}");
    let case = &cases[0];
    assert_eq!(case["label"], "fixed");
    assert_eq!(case["phase"], "finished");
    assert_eq!(case["samples"], 500, "every sample reached the dashboard");
    assert_eq!(case["last_seq"], 499);
    assert_eq!(case["geometry"]["base_l0"], 0.5);
    assert_eq!(case["final_t"], 5.0);
    // the dashboard's metrics (vsj-metrics over the samples and the final state) are summary.json's
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for metric in vsj_metrics::Metric::ALL {
        let shown = case["metrics"][metric.name()].as_f64().unwrap();
        let written = summary["cases"]["fixed"][metric.name()].as_f64().unwrap();
        assert!(
            (shown - written).abs() <= 1e-12 * written.abs().max(1e-300),
            "{metric}: dashboard {shown}, summary.json {written}"
        );
    }
    // SIGTERM: the orchestrator stops its dashboard and exits with the run's status
    let pid = run.0.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let status = wait_exit(
        &mut run,
        Duration::from_secs(10),
        "the orchestrator ignores SIGTERM",
    );
    assert!(status.success(), "{status:?}");
    let deadline = Instant::now() + Duration::from_secs(5);
    while get(&address, "/api/status").is_ok() {
        assert!(
            Instant::now() < deadline,
            "the dashboard outlived its orchestrator"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn a_dashboard_needs_a_controller() {
    let o = orchestrator()
        .args([
            "run",
            "scenarios/paper.toml",
            "--controller",
            "none",
            "--dashboard",
            "--no-plots",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--controller none runs without one"), "{err}");
}

#[test]
fn orchestrator_dashboard_runs_vsj_dashboard_with_its_arguments() {
    dashboard_binary_exists();
    // vsj-dashboard's own refusal, so the arguments went through
    let o = orchestrator()
        .args([
            "dashboard",
            "--http",
            "0.0.0.0:0",
            "--connect",
            "tcp/127.0.0.1:9",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a loopback address"), "{err}");
    let o = orchestrator()
        .args(["dashboard", "--help"])
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("--allow-remote"));
}

/// The PIDs of `parent`'s children named `name` (from /proc/*/stat).
fn children_named(parent: u32, name: &str) -> Vec<u32> {
    let mut found = vec![];
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let comm = &stat[open + 1..close];
        let ppid = stat[close + 1..].split_whitespace().nth(1);
        if comm == name && ppid == Some(&parent.to_string()) {
            found.extend(stat[..open].trim().parse::<u32>());
        }
    }
    found
}

/// Whether process `pid` has ended (gone, or a zombie waiting to be reaped).
fn ended(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).map_or(true, |stat| {
        stat.rfind(')')
            .and_then(|close| stat[close + 1..].split_whitespace().next())
            == Some("Z")
    })
}

#[test]
fn a_killed_orchestrator_takes_its_dashboard_and_its_controller_along() {
    dashboard_binary_exists();
    let out = std::env::temp_dir().join(format!("vsj-dash-kill-{}", std::process::id()));
    let child = orchestrator()
        .args([
            "run",
            "scenarios/paper.toml",
            "--policy",
            "fixed",
            "--no-plots",
        ])
        .args(["--dashboard", "--dashboard-http", "127.0.0.1:0", "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut run = Proc(child);
    let mut lines = std::io::BufReader::new(run.0.stderr.take().unwrap()).lines();
    let address = lines
        .by_ref()
        .map_while(Result::ok)
        .find_map(|l| {
            l.strip_prefix("dashboard: http://")
                .map(|u| u.trim_end_matches('/').to_string())
        })
        .expect("no URL printed");
    assert!(get(&address, "/api/status").is_ok());
    // The dashboard comes up first; the controller is spawned next.
    let deadline = Instant::now() + Duration::from_secs(10);
    let controllers = loop {
        let found = children_named(run.0.id(), "controller-svc");
        if !found.is_empty() || Instant::now() > deadline {
            break found;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(controllers.len(), 1, "the spawned controller");
    // If the controller outlives the orchestrator, this test still stops it, by its PID.
    struct KillAtEnd(u32);
    impl Drop for KillAtEnd {
        fn drop(&mut self) {
            if !ended(self.0) {
                let _ = Command::new("kill")
                    .args(["-KILL", &self.0.to_string()])
                    .status();
            }
        }
    }
    let _controller = KillAtEnd(controllers[0]);
    // SIGKILL: no handler runs; the dashboard and the controller see their stdin close
    run.0.kill().unwrap();
    run.0.wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while get(&address, "/api/status").is_ok() {
        assert!(
            Instant::now() < deadline,
            "the dashboard outlived a killed orchestrator"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    while !ended(controllers[0]) {
        assert!(
            Instant::now() < deadline,
            "the controller outlived a killed orchestrator"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = std::fs::remove_dir_all(out);
}
