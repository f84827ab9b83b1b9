//! The built binary, black-box.

use std::process::Command;

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_controller-svc"))
}

#[test]
fn optimize_bench_prints_json_for_both_algorithms() {
    let out = binary()
        .args([
            "optimize-bench",
            "--function",
            "rastrigin",
            "--dim",
            "3",
            "--evals",
            "500",
            "--seeds",
            "3",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["function"], "rastrigin");
    assert_eq!(json["dim"], 3);
    let results = json["results"].as_array().unwrap();
    let names: Vec<&str> = results
        .iter()
        .map(|r| r["algorithm"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["CDEOLOC", "DE/rand/1/bin"]);
    for r in results {
        assert_eq!(r["best_per_seed"].as_array().unwrap().len(), 3);
        let (median, iqr) = (r["median"].as_f64().unwrap(), r["iqr"].as_f64().unwrap());
        assert!(median.is_finite() && median >= 0.0 && iqr >= 0.0);
        let evals = r["mean_evaluations"].as_f64().unwrap();
        assert!(evals > 0.0 && evals <= 500.0);
    }
}

#[test]
fn optimize_bench_single_algorithm_table_and_bad_input() {
    let out = binary()
        .args([
            "optimize-bench",
            "--function",
            "sphere",
            "--dim",
            "2",
            "--evals",
            "200",
            "--seeds",
            "2",
            "--algorithm",
            "de",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("DE/rand/1/bin") && !text.contains("CDEOLOC"),
        "{text}"
    );
    let bad = binary()
        .args([
            "optimize-bench",
            "--function",
            "sphere",
            "--dim",
            "2",
            "--evals",
            "200",
            "--seeds",
            "0",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("seed"));
}

#[test]
fn serving_refuses_bad_settings_and_run_ids_at_start_up() {
    let dir = std::env::temp_dir().join(format!("vsj-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[soft_grasp]\nmode = \"direct\"\nhorizon = 3\n").unwrap();
    let out = binary()
        .args(["--listen", "tcp/127.0.0.1:0", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 3") && err.contains("horizon"), "{err}");
    std::fs::write(&bad, "[soft_grasp.absmc]\nbeta = 0.01\n").unwrap();
    let out = binary()
        .args(["--listen", "tcp/127.0.0.1:0", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("beta"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = binary()
        .args(["--listen", "tcp/127.0.0.1:0", "--run", "a/b"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    std::fs::remove_dir_all(dir).unwrap();
}
