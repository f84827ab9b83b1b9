//! Fig. 9 (orchestrator/src/fig9.rs) rebuilds the reference that ABSMC tracked from a recorded run,
//! without the controller's code: the orchestrator does not depend on this crate. This test runs
//! `orchestrator::fig9::run` on a shortened paper-motor scenario (spawning this crate's
//! controller-svc binary), then replays this crate's ABSMC with the scenario's gains on the recorded
//! measurements and targets: its torques must be the recorded commands, bit for bit, and its
//! reference the rebuilt one within 1e-9 rad.

use orchestrator::scenario::Scenario;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-fig9-replay-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// scenarios/{name}.toml with its FMU path made absolute and its stop time `stop` s, in `dir`.
fn short(dir: &Path, name: &str, stop: f64) -> PathBuf {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
    let text = std::fs::read_to_string(root().join("scenarios").join(format!("{name}.toml")))
        .expect("a shipped scenario");
    let relative = "path = \"../target/fmu/";
    assert!(
        text.contains(relative),
        "scenarios/{name}.toml: the fmu path moved"
    );
    let text = text
        .replace(
            relative,
            &format!("path = \"{}/target/fmu/", root().display()),
        )
        .replace("stop = 5.0", &format!("stop = {stop:?}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_rebuilt_reference_is_the_one_absmc_tracked() {
    let dir = temp_dir("fig9");
    let path = short(&dir, "fig9", 2.5);
    let out = dir.join("out");
    let (fig, _) = orchestrator::fig9::run(
        &path,
        None,
        2.0,
        &orchestrator::app::Network {
            run: "fig9-test".into(),
            ..Default::default()
        },
        Some(&out),
    )
    .unwrap();
    assert!(out.join("fig9.png").exists() && out.join("fig9.md").exists());
    // Replay the controller's own ABSMC (the scenario's gains) on the recorded measurements and
    // targets: its torques are the recorded commands, and its reference is the rebuilt one.
    let (header, rows) =
        orchestrator::record::Trajectory::read_csv_columns(&out.join("trajectory.csv")).unwrap();
    let col = |name: &str| {
        let i = header.iter().position(|h| h == name).unwrap();
        rows.iter().map(|r| r[i]).collect::<Vec<f64>>()
    };
    let scenario = Scenario::load(&path).unwrap();
    let absmc: controller::absmc::AbsmcConfig = scenario.controller.settings["soft_grasp"]["absmc"]
        .clone()
        .try_into()
        .unwrap();
    let dt = scenario.experiment.step;
    for (m, motor) in fig.motors.iter().enumerate() {
        let i = m + 1;
        let (time, theta, rate) = (
            col("time"),
            col(&format!("theta_r[{i}]")),
            col(&format!("theta_r_dot[{i}]")),
        );
        let (target, torque) = (
            col(&format!("cmd.theta_r_desired[{i}]")),
            col(&format!("cmd.tau_r[{i}]")),
        );
        let mut replay = controller::absmc::Absmc::new(absmc.clone()).unwrap();
        let mut j = 0;
        for k in 0..time.len() - 1 {
            let tau = replay.update(dt, theta[k], rate[k], target[k]).unwrap();
            assert_eq!(tau, torque[k], "motor {i}, t = {}", time[k]);
            if time[k] >= 2.0 {
                let rebuilt = motor.reference[j];
                let own = replay.last_terms().reference.theta;
                assert!(
                    (rebuilt - own).abs() < 1e-9,
                    "t = {}: {rebuilt} vs {own}",
                    time[k]
                );
                j += 1;
            }
        }
        assert_eq!(j, motor.reference.len());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
