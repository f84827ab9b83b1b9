//! The four policies and the seeds of issue 11, through the built binaries as a user runs them:
//! `compare --policies` over every policy on the paper's scenario, and `experiment.seed` reaching the
//! controller's optimiser.

mod common;

use common::root;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn orchestrator() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root());
    c
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-policies-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fmu_exists() {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The values of column `name` of a trajectory.csv, empty cells left out.
fn column(csv: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let c = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("{}: no column {name}", csv.display()));
    lines
        .filter_map(|l| l.split(',').nth(c).filter(|v| !v.is_empty()))
        .map(|v| v.parse().unwrap())
        .collect()
}

#[test]
fn compare_runs_every_policy_and_writes_a_sane_summary_for_each() {
    fmu_exists();
    let dir = temp_dir("compare");
    let o = orchestrator()
        .args([
            "compare",
            "scenarios/paper.toml",
            "--policies",
            "fixed,switching,cdeoloc-held,soft-grasp",
            "--no-plots",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let cases = summary["cases"].as_object().unwrap();
    let names: Vec<&str> = cases.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        ["cdeoloc-held", "fixed", "soft-grasp", "switching"],
        "one case per policy"
    );
    for (case, metrics) in cases {
        for metric in vsj_metrics::Metric::ALL {
            let value = metrics[metric.name()].as_f64();
            assert!(
                value.is_some_and(|v| v.is_finite() && v >= 0.0),
                "{case}.{}: {value:?}",
                metric.name()
            );
        }
        assert!(metrics["base_rate_p2p"].as_f64().unwrap() > 0.0, "{case}");
        let csv = dir.join(case).join("trajectory.csv");
        assert_eq!(column(&csv, "time").len(), 501, "{case}");
    }
    let relative = summary["relative_to_fixed"].as_object().unwrap();
    assert_eq!(relative.len(), 3, "every other case against fixed");
    // Each policy does what it says: fixed holds 3000; the law only ever picks a stop of the range;
    // the optimisers pick values inside it, not only the stops.
    let k = |case: &str| column(&dir.join(case).join("trajectory.csv"), "cmd.k_cmd[1]");
    assert!(k("fixed").iter().all(|&v| v == 3000.0));
    let law = k("switching");
    assert!(law.iter().all(|&v| v == 500.0 || v == 3000.0));
    assert!(
        law.iter().filter(|&&v| v == 500.0).count() > 10,
        "the law softens"
    );
    for case in ["cdeoloc-held", "soft-grasp"] {
        let inside = k(case).iter().filter(|&&v| v > 500.0 && v < 3000.0).count();
        assert!(inside > 10, "{case}: {inside} commands inside the range");
    }
    assert_ne!(
        k("cdeoloc-held"),
        k("soft-grasp"),
        "the rollout tail matters"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// The paper's scenario cut to 3 s (the impact at 2 s), with `seed`, written into `dir`.
fn seeded_scenario(dir: &Path, seed: u64) -> PathBuf {
    let text = common::shipped_scenario("paper");
    let text = text
        .replace("stop = 5.0", "stop = 3.0")
        .replace("seed = 0 ", &format!("seed = {seed} "));
    assert!(
        text.contains(&format!("seed = {seed} ")),
        "the seed line moved"
    );
    let path = dir.join(format!("seed{seed}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn experiment_seed_seeds_the_controller_same_seed_same_bytes_other_seed_other_bytes() {
    fmu_exists();
    let dir = temp_dir("seeds");
    let run = |seed: u64, name: &str| -> Vec<u8> {
        let out = dir.join(name);
        let o = orchestrator()
            .args(["run"])
            .arg(seeded_scenario(&dir, seed))
            .args(["--policy", "soft-grasp", "--no-plots", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let config = std::fs::read_to_string(out.join("controller.toml")).unwrap();
        assert!(config.starts_with(&format!("seed = {seed}\n")), "{config}");
        std::fs::read(out.join("trajectory.csv")).unwrap()
    };
    let first = run(5, "a");
    let again = run(5, "b");
    let other = run(6, "c");
    assert!(first == again, "the same seed gives the same bytes");
    assert!(first != other, "another seed gives another trajectory");
    std::fs::remove_dir_all(dir).unwrap();
}
