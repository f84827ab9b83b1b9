//! `orchestrator results` as a user runs it: the built binaries, spawned controllers on free
//! loopback ports (stopped by the orchestrator by PID), a small spec in a temporary directory. The
//! page's numbers are checked against metrics computed here from the trajectories on disk.

mod common;

use common::{root, wait_exit, Proc};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-results-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `orchestrator results spec --workers 2 extra...`; (success, stderr).
fn results(spec: &Path, extra: &[&str], limit: Duration) -> (bool, String) {
    let mut child = Proc(
        Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .arg("results")
            .arg(spec)
            .args(["--workers", "2"])
            .args(extra)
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
    let status = wait_exit(&mut child, limit, "orchestrator results did not finish");
    (status.success(), reader.join().unwrap())
}

/// A short copy of the paper's scenario (3 s) and a 3-scenario copy of the held-out suite, with
/// absolute FMU paths.
fn inputs(dir: &Path) {
    let fmu = root().join("target/fmu/vsj_space_manipulator.fmu");
    assert!(fmu.exists(), "run cargo xtask fmu first");
    let paper = common::shipped_scenario("paper").replace("stop = 5.0", "stop = 3.0");
    std::fs::write(dir.join("paper.toml"), paper).unwrap();
    let base = std::fs::read_to_string(root().join("scenarios/benchmark-base.toml"))
        .unwrap()
        .replace(
            "\"../target/fmu/vsj_space_manipulator.fmu\"",
            &format!("{:?}", fmu.display().to_string()),
        );
    std::fs::write(dir.join("base.toml"), base).unwrap();
    let suite = std::fs::read_to_string(root().join("benchmarks/held-out.toml"))
        .unwrap()
        .replace("scenarios = 200", "scenarios = 3")
        .replace("\"../scenarios/benchmark-base.toml\"", "\"base.toml\"");
    std::fs::write(dir.join("suite.toml"), suite).unwrap();
}

const SPEC: &str = r#"
template = "page.md.in"
output = "page.md"
images = "img"
runs = "runs"

[[block]]
name = "head"
file = "README.md"
template = "head.md.in"

[[experiment]]
name = "e"
scenario = "paper.toml"
policies = ["fixed", "switching"]
plots = true

[[experiment]]
name = "noisy"
scenario = "paper.toml"
policies = ["switching"]
baseline = "e"
set.sensing = { noise = { qd = 0.05 } }

[[benchmark]]
name = "b"
suite = "suite.toml"
policies = ["fixed", "switching"]
out = "bench"

[[table]]
kind = "policies"
name = "t1"
experiment = "e"
metrics = ["base_rate_p2p", "joint_rate_rms"]

[[table]]
kind = "ratios"
name = "t2"
policy = "switching"
metrics = ["base_rate_p2p"]
rows = [{ label = "nominal", experiment = "e" }, { label = "noisy", experiment = "noisy" }]

[[table]]
kind = "benchmark"
name = "t3"
benchmark = "b"
metrics = ["base_rate_p2p"]

[[table]]
kind = "wins"
name = "t4"
benchmark = "b"
metric = "joint_rate_rms"

[[table]]
kind = "ratios"
name = "t5"
policy = "fixed"
against = "switching"
metrics = ["base_rate_p2p"]
rows = [{ label = "fixed over switching", experiment = "e" }]
"#;

const PAGE: &str = "# page\n\nby {{command}}\n\
FIXED={{value e fixed base_rate_p2p}}\n\
RATIO={{ratio e switching base_rate_p2p}}\n\
NOISY={{ratio noisy switching base_rate_p2p}}\n\
BENCH={{bench b switching base_rate_p2p}}\n\
{{table t1}}\n{{table t2}}\n{{table t3}}\n{{table t4}}\n{{table t5}}\n\
{{figure e base.png the base rate}}\n";

/// The base-rate peak-to-peak of a trajectory CSV after the contact, computed here.
fn p2p_after_contact(csv: &Path) -> f64 {
    let mut reader = csv::Reader::from_path(csv).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (t, omega, contact) = (col("time"), col("base.omega"), col("contact"));
    // [time, base.omega, contact] of each row (other columns may be empty).
    let rows: Vec<[f64; 3]> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            [t, omega, contact].map(|c| r[c].parse().unwrap())
        })
        .collect();
    let last = rows.iter().rposition(|r| r[2] != 0.0).unwrap();
    let end = rows[last + 1][0];
    let after: Vec<f64> = rows
        .iter()
        .filter(|r| r[0] >= end - 1e-12)
        .map(|r| r[1])
        .collect();
    let max = after.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = after.iter().cloned().fold(f64::INFINITY, f64::min);
    max - min
}

fn field(page: &str, key: &str) -> f64 {
    let line = page
        .lines()
        .find(|l| l.starts_with(&format!("{key}=")))
        .unwrap_or_else(|| panic!("no {key}= in the page:\n{page}"));
    line[key.len() + 1..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 0.006 * b.abs()
}

#[test]
fn results_writes_the_page_the_block_and_the_figures_from_what_it_ran() {
    let dir = temp_dir("page");
    inputs(&dir);
    std::fs::write(dir.join("spec.toml"), SPEC).unwrap();
    std::fs::write(dir.join("page.md.in"), PAGE).unwrap();
    std::fs::write(
        dir.join("head.md.in"),
        "R {{ratio e switching joint_rate_rms}}\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("README.md"),
        "top\n<!-- begin results:head -->\nold\n<!-- end results:head -->\nbottom\n",
    )
    .unwrap();
    let (ok, stderr) = results(&dir.join("spec.toml"), &[], Duration::from_secs(300));
    assert!(ok, "{stderr}");
    let page = std::fs::read_to_string(dir.join("page.md")).unwrap();
    assert!(!page.contains("{{"), "{page}");
    assert!(page.contains("orchestrator results"), "{page}");

    // The page's numbers against the trajectories, computed here.
    let fixed = p2p_after_contact(&dir.join("runs/e/fixed/trajectory.csv"));
    let switching = p2p_after_contact(&dir.join("runs/e/switching/trajectory.csv"));
    let noisy = p2p_after_contact(&dir.join("runs/noisy/switching/trajectory.csv"));
    assert!(close(field(&page, "FIXED"), fixed), "{page}\nfixed {fixed}");
    assert!(
        close(field(&page, "RATIO"), switching / fixed),
        "{page}\n{}",
        switching / fixed
    );
    // The noisy variant is divided by its baseline's fixed case, and the noise changed it.
    assert!(close(field(&page, "NOISY"), noisy / fixed), "{page}");
    assert_ne!(noisy, switching);

    // The benchmark's median ratio, from its CSV, computed here.
    let mut reader = csv::Reader::from_path(dir.join("bench/benchmark.csv")).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let (p, r) = (
        header.iter().position(|h| h == "policy").unwrap(),
        header
            .iter()
            .position(|h| h == "ratio.base_rate_p2p")
            .unwrap(),
    );
    let mut ratios: Vec<f64> = reader
        .records()
        .map(|rec| rec.unwrap())
        .filter(|rec| &rec[p] == "switching")
        .map(|rec| rec[r].parse().unwrap())
        .collect();
    ratios.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(ratios.len(), 3);
    assert!(
        close(field(&page, "BENCH"), ratios[1]),
        "{page}\n{ratios:?}"
    );

    // Tables: a row per policy / experiment, and the figure copied beside the page.
    assert!(page.contains("| `switching` |"), "{page}");
    assert!(page.contains("| noisy |"), "{page}");
    // A ratio to another policy than fixed, named in the header.
    assert!(page.contains("`base_rate_p2p` / switching"), "{page}");
    let inverse: f64 = page
        .lines()
        .find_map(|l| l.strip_prefix("| fixed over switching | "))
        .and_then(|rest| rest.split(" |").next())
        .unwrap_or_else(|| panic!("{page}"))
        .parse()
        .unwrap();
    assert!(close(inverse, fixed / switching), "{page}");
    assert!(page.contains("![the base rate](img/e-base.png)"), "{page}");
    assert!(std::fs::read(dir.join("img/e-base.png"))
        .unwrap()
        .starts_with(b"\x89PNG"));

    // The block between its markers, the rest of the file kept.
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let rms = |name: &str| -> f64 {
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("runs/e/summary.json")).unwrap(),
        )
        .unwrap();
        summary["cases"][name]["joint_rate_rms"].as_f64().unwrap()
    };
    let want = rms("switching") / rms("fixed");
    let got: f64 = readme
        .lines()
        .find_map(|l| l.strip_prefix("R "))
        .unwrap()
        .parse()
        .unwrap();
    assert!(close(got, want), "{readme}");
    assert!(
        readme.starts_with("top\n<!-- begin results:head -->\nR "),
        "{readme}"
    );
    assert!(
        readme.ends_with("<!-- end results:head -->\nbottom\n"),
        "{readme}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_specs_and_templates_are_refused_and_the_old_page_is_kept() {
    let dir = temp_dir("bad");
    inputs(&dir);
    std::fs::write(dir.join("page.md"), "the old page\n").unwrap();
    std::fs::write(dir.join("README.md"), "no markers\n").unwrap();
    std::fs::write(dir.join("head.md.in"), "x\n").unwrap();
    let spec = dir.join("spec.toml");
    let run = |spec_text: &str, page: &str| {
        std::fs::write(&spec, spec_text).unwrap();
        std::fs::write(dir.join("page.md.in"), page).unwrap();
        let (ok, stderr) = results(&spec, &["--benchmark-limit", "1"], Duration::from_secs(120));
        assert!(!ok, "accepted:\n{spec_text}\n{page}");
        assert_eq!(
            std::fs::read_to_string(dir.join("page.md")).unwrap(),
            "the old page\n"
        );
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(!dir.join("runs").exists(), "ran before refusing: {stderr}");
        stderr
    };
    // A table that names no experiment: refused before any run.
    let bad_table = SPEC.replace(
        "experiment = \"e\"\nmetrics",
        "experiment = \"nope\"\nmetrics",
    );
    let e = run(&bad_table, PAGE);
    assert!(e.contains("no experiment \"nope\""), "{e}");
    // A ratio to a policy the experiment does not run.
    let e = run(
        &SPEC.replace("against = \"switching\"", "against = \"soft-grasp\""),
        PAGE,
    );
    assert!(e.contains("does not run soft-grasp"), "{e}");
    // A TOML error names the line.
    let e = run(&SPEC.replace("plots = true", "plots = yes"), PAGE);
    assert!(e.contains("spec.toml, line 16"), "{e}");
    // An experiment without fixed nor a baseline.
    let e = run(&SPEC.replace("baseline = \"e\"\n", ""), PAGE);
    assert!(e.contains("must include fixed"), "{e}");
    // A `set` the scenario format refuses names the experiment.
    let e = run(&SPEC.replace("noise = { qd = 0.05 }", "nois = 1"), PAGE);
    assert!(e.contains("experiment \"noisy\""), "{e}");
    // An unknown placeholder names the template's line (checked before any run); the README without
    // its markers is an error too, but the placeholder comes first.
    let e = run(SPEC, "line 1\n{{ratio e switching no_such_metric}}\n");
    assert!(e.contains("page.md.in, line 2"), "{e}");
    assert!(e.contains("unknown metric"), "{e}");
    // A placeholder naming a policy the experiment does not run.
    let e = run(SPEC, "{{value e soft-grasp base_rate_p2p}}\n");
    assert!(e.contains("does not run soft-grasp"), "{e}");
    // A README without the block's markers: nothing is written.
    let e = run(SPEC, "fine\n");
    assert!(e.contains("no <!-- begin results:head --> marker"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
