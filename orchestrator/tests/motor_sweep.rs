//! The motor study's features through the real artefacts: a tied axis reaches the FMU and the
//! controller (the commanded torque saturates at the swept controller limit, the torque the FMU
//! applies at the swept plant limit), a settings axis is checked before any run, a two-axis grid
//! writes the ratios and heatmap.png. That fig. 9's rebuilt reference is ABSMC's own is
//! checked by controller-svc/tests/fig9_replay.rs (the orchestrator does not depend on the controller).

mod common;

use common::{root, shipped_scenario};
use orchestrator::scenario::{PolicyKind, Scenario};
use orchestrator::sweep::{self, pool::Pool, targets, Axis, AxisKind};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-msweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A shipped motor-mode scenario, shortened to `stop` s, written into `dir`.
fn short(dir: &Path, name: &str, stop: f64) -> PathBuf {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
    let text = shipped_scenario(name).replace("stop = 5.0", &format!("stop = {stop:?}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn column(t: &orchestrator::record::Trajectory, name: &str) -> Vec<f64> {
    t.column(name).unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn a_tied_peak_torque_reaches_the_fmu_and_the_controller() {
    let dir = temp_dir("tie");
    let path = short(&dir, "paper-motor", 2.6);
    let scenario = Scenario::load(&path).unwrap();
    // The plant's limit 6 N m, the controller's ABSMC limit twice that: the command saturates at
    // 12 N m, and the FMU applies at most 6.
    let axis = Axis::parse(
        "T@joint[1].tau_r_max+joint[2].tau_r_max+setting:soft_grasp.absmc.tau_max*2+setting:soft_grasp.motor_limits.tau_max=6",
        AxisKind::Plant,
    )
    .unwrap();
    let described = orchestrator::fmu::describe(&scenario.fmu.path).unwrap();
    let kinds =
        targets::check(std::slice::from_ref(&axis), &scenario, &described.variables).unwrap();
    let mut case = scenario.clone();
    let factors = targets::apply(&mut case, &[axis], &[6.0], &kinds).unwrap();
    let settings = sweep::run_settings(&case, PolicyKind::SoftGrasp, &Default::default()).unwrap();
    assert!(factors.is_empty());
    let table: toml::Table = toml::from_str(&settings).unwrap();
    assert_eq!(
        table["soft_grasp"]["absmc"]["tau_max"].as_float(),
        Some(12.0)
    );
    assert_eq!(
        table["soft_grasp"]["motor_limits"]["tau_max"].as_float(),
        Some(6.0)
    );

    let pool = Pool::start(
        &Default::default(),
        1,
        PolicyKind::SoftGrasp,
        &dir.join("controllers"),
        Duration::from_secs(10),
        None,
    )
    .unwrap();
    let run_id = format!("{}sweep-0", pool.prefixes[0]);
    let t = sweep::run_trajectory(&case, &pool.session, &run_id, Some(&settings)).unwrap();
    let (time, theta, rate, resist) = (
        column(&t, "time"),
        column(&t, "theta_r[1]"),
        column(&t, "theta_r_dot[1]"),
        column(&t, "tau_R[1]"),
    );
    let commanded = column(&t, "cmd.tau_r[1]");
    let peak = commanded
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert_eq!(peak, 12.0, "the controller's swept limit");
    // The torque the FMU applied over each free step, from the motor's equation
    // J_r thdd + phi_r thd = tau - tau_R (SPEC §1) by the trapezoid rule.
    let (jr, phir, top) = (0.106, 0.5, theta.iter().fold(0.0f64, |m, v| m.max(*v)));
    let mut saturated = 0;
    for k in 0..time.len() - 1 {
        let free = [theta[k], theta[k + 1]]
            .iter()
            .all(|th| *th > 1e-6 && *th < top - 1e-6);
        if !free || commanded[k].abs() < 11.9 {
            continue;
        }
        let h = time[k + 1] - time[k];
        let applied = jr * (rate[k + 1] - rate[k]) / h
            + phir * 0.5 * (rate[k] + rate[k + 1])
            + 0.5 * (resist[k] + resist[k + 1]);
        assert!(
            (applied.abs() - 6.0).abs() < 0.5 && applied.signum() == commanded[k].signum(),
            "t = {}: commanded {} N m, applied {applied} N m",
            time[k],
            commanded[k]
        );
        saturated += 1;
    }
    assert!(saturated >= 5, "only {saturated} free saturated steps");
    drop(pool);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_jr_tie_sets_the_plant_the_model_and_the_estimate() {
    let dir = temp_dir("jr");
    let path = short(&dir, "fig9", 2.6);
    let scenario = Scenario::load(&path).unwrap();
    let axis = Axis::parse(
        "J_r@joint[1].Jr+joint[2].Jr+setting:soft_grasp.absmc.j_hat*0.8+setting:fixed.absmc.j_hat*0.8=0.05",
        AxisKind::Plant,
    )
    .unwrap();
    let described = orchestrator::fmu::describe(&scenario.fmu.path).unwrap();
    let kinds =
        targets::check(std::slice::from_ref(&axis), &scenario, &described.variables).unwrap();
    let mut case = scenario.clone();
    targets::apply(&mut case, &[axis], &[0.05], &kinds).unwrap();
    for policy in [PolicyKind::SoftGrasp, PolicyKind::Fixed] {
        let text = sweep::run_settings(&case, policy, &Default::default()).unwrap();
        let table: toml::Table = toml::from_str(&text).unwrap();
        let name = if policy == PolicyKind::Fixed {
            "fixed"
        } else {
            "soft_grasp"
        };
        let j_hat = table[name]["absmc"]["j_hat"].as_float().unwrap();
        assert!((j_hat - 0.04).abs() < 1e-15, "{j_hat}");
        let model: vsj_dynamics::Params = table[name]["model"].clone().try_into().unwrap();
        assert!(
            model.joints.iter().all(|j| j.jr == 0.05),
            "the model follows the plant"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn orchestrator(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_torque_by_speed_grid_writes_ratios_and_a_heatmap_and_bad_settings_run_nothing() {
    let dir = temp_dir("grid");
    let path = short(&dir, "paper-motor", 2.6);
    let path = path.to_str().unwrap();
    for (setting, needle) in [
        (
            "soft_grasp.motor_limits.v_mx=20,40",
            "no number at soft_grasp.motor_limits.v_mx",
        ),
        (
            "soft_grasp.absmc.j_hat=0.1",
            "must be written in the scenario",
        ),
        ("soft_grasp..v_max=1", "none empty"),
    ] {
        let out = dir.join("bad");
        let (ok, stderr) = orchestrator(&[
            "sweep",
            path,
            "--setting",
            setting,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!ok && stderr.contains(needle), "{setting}: {stderr}");
        assert!(!out.join("sweep.csv").exists(), "nothing ran");
    }
    let out = dir.join("grid");
    let (ok, stderr) = orchestrator(&[
        "sweep",
        path,
        "--param",
        "peak_torque@joint[1].tau_r_max+joint[2].tau_r_max+setting:soft_grasp.motor_limits.tau_max+setting:soft_grasp.absmc.tau_max=10,40",
        "--setting",
        "top_speed@soft_grasp.motor_limits.v_max=20:80:*4",
        "--workers",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let points = summary["points"].as_array().unwrap();
    assert_eq!(points.len(), 4);
    assert_eq!(points[1]["values"], serde_json::json!([10.0, 80.0]));
    for p in points {
        let soft = &p["metrics"]["soft-grasp"]["base_rate_p2p"];
        let fixed = &p["metrics"]["fixed"]["base_rate_p2p"];
        let ratio = p["ratio"]["soft-grasp"]["base_rate_p2p"].as_f64().unwrap();
        assert_eq!(ratio, soft.as_f64().unwrap() / fixed.as_f64().unwrap());
        assert_eq!(p["ratio"]["fixed"]["base_rate_p2p"], 1.0);
    }
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.contains("peak_torque,top_speed,policy"), "{header}");
    assert!(header.contains("ratio.base_rate_p2p"), "{header}");
    let png = std::fs::read(out.join("heatmap.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let table = sweep::frontier_table(&summary, "base_rate_p2p", 2.0).unwrap();
    assert!(
        table.contains("| 10 | 20 |"),
        "every ratio is below 2: {table}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
