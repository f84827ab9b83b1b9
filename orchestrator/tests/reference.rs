//! `orchestrator compare` of the shipped scenarios against the trajectories of
//! `tests/reference/` (made by the code before the issue-10 refactor; see its README): every value
//! bit for bit, or within 1e-12 of its column's range, and every metric within 1e-9 (relative).

mod common;

use common::root;
use std::path::Path;
use std::process::Command;

/// The CSV's header and its cells as numbers (empty cells as NaN), row by row.
fn read(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| {
                    if c.is_empty() {
                        f64::NAN
                    } else {
                        c.parse().unwrap()
                    }
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// Compares two trajectories; returns how many values differ in their bits.
fn compare_trajectory(reference: &Path, actual: &Path) -> usize {
    let (header, ref_rows) = read(reference);
    let (actual_header, actual_rows) = read(actual);
    // SPEC §2's variable list may grow (ee.Fx, ee.Fy): every reference column must be there, in
    // the reference's order, and the new ones are left out of the comparison.
    let at: Vec<usize> = header
        .iter()
        .map(|name| {
            actual_header
                .iter()
                .position(|h| h == name)
                .unwrap_or_else(|| panic!("{}: column {name} missing", actual.display()))
        })
        .collect();
    assert!(
        at.windows(2).all(|w| w[0] < w[1]),
        "{}: the reference's columns are out of order",
        actual.display()
    );
    let rows: Vec<Vec<f64>> = actual_rows
        .iter()
        .map(|r| at.iter().map(|&c| r[c]).collect())
        .collect();
    assert_eq!(
        rows.len(),
        ref_rows.len(),
        "{}: row count",
        actual.display()
    );
    let mut differing = 0;
    for (c, name) in header.iter().enumerate() {
        let column: Vec<f64> = ref_rows
            .iter()
            .map(|r| r[c])
            .filter(|v| v.is_finite())
            .collect();
        let (lo, hi) = column
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        let range = if column.is_empty() { 0.0 } else { hi - lo };
        for (r, (want, got)) in ref_rows.iter().zip(&rows).enumerate() {
            let (want, got) = (want[c], got[c]);
            if want.to_bits() == got.to_bits() || (want.is_nan() && got.is_nan()) {
                continue;
            }
            differing += 1;
            assert!(
                (want - got).abs() <= 1e-12 * range,
                "{}: {name} at row {r} is {got}, the reference {want} (column range {range})",
                actual.display()
            );
        }
    }
    differing
}

fn metrics(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn check_scenario(name: &str) {
    let root = root();
    assert!(
        root.join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
    let out = std::env::temp_dir().join(format!("vsj-reference-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(&root)
        .args([
            "compare",
            &format!("scenarios/{name}.toml"),
            "--no-plots",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(
        status.success(),
        "orchestrator compare scenarios/{name}.toml failed"
    );
    let reference = root.join("tests/reference").join(name);
    for case in ["fixed", "soft-grasp"] {
        let differing = compare_trajectory(
            &reference.join(case).join("trajectory.csv"),
            &out.join(case).join("trajectory.csv"),
        );
        eprintln!("{name}/{case}: {differing} values differ in their bits from the reference");
    }
    let (want, got) = (
        metrics(&reference.join("summary.json")),
        metrics(&out.join("summary.json")),
    );
    for (case, entries) in want["cases"].as_object().unwrap() {
        for (metric, value) in entries.as_object().unwrap() {
            let Some(want) = value.as_f64() else { continue };
            let got = got["cases"][case][metric]
                .as_f64()
                .unwrap_or_else(|| panic!("{case}.{metric} missing from summary.json"));
            assert!(
                (want - got).abs() <= 1e-9 * want.abs(),
                "{name}: {case}.{metric} = {got}, the reference {want}"
            );
        }
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn the_paper_scenario_gives_the_reference_trajectories() {
    check_scenario("paper");
}

#[test]
fn the_motor_scenario_gives_the_reference_trajectories() {
    check_scenario("paper-motor");
}
