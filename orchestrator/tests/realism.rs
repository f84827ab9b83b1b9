//! `[sensing]`, `[actuation]` and `[controller.settings.mismatch]` (issue 11, item 2) through the
//! built binaries: what the controller receives changes, what the FMU outputs does not.

mod common;

use common::root;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vsj-realism-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The paper's scenario cut to 3 s, with `extra` appended, run with `policy` into `dir/name`.
fn run(dir: &Path, name: &str, policy: &str, extra: &str) -> Output {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
    let text = common::shipped_scenario("paper");
    let scenario = dir.join(format!("{name}.toml"));
    std::fs::write(&scenario, text.replace("stop = 5.0", "stop = 3.0") + extra).unwrap();
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .arg("run")
        .arg(&scenario)
        .args(["--policy", policy, "--no-plots", "--out"])
        .arg(dir.join(name))
        .output()
        .unwrap()
}

/// trajectory.csv as (header, rows of cells).
fn csv(dir: &Path, name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(dir.join(name).join("trajectory.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn column(dir: &Path, name: &str, col: &str) -> Vec<f64> {
    let (header, rows) = csv(dir, name);
    let c = header.iter().position(|h| h == col).unwrap();
    rows.iter()
        .filter(|r| !r[c].is_empty())
        .map(|r| r[c].parse().unwrap())
        .collect()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", stderr(o));
}

#[test]
fn noise_changes_what_the_controller_sees_and_not_the_fmus_outputs() {
    let dir = temp_dir("noise");
    ok(&run(&dir, "ideal", "fixed", ""));
    ok(&run(
        &dir,
        "noisy",
        "fixed",
        "\n[sensing]\nnoise = { q = 1e-3, qd = 1e-2, theta_d = 1e-3 }\n",
    ));
    let (header, ideal) = csv(&dir, "ideal");
    let (_, noisy) = csv(&dir, "noisy");
    let first_cmd = header.iter().position(|h| h.starts_with("cmd.")).unwrap();
    assert_eq!(
        ideal[0][..first_cmd],
        noisy[0][..first_cmd],
        "the FMU's outputs at step 0 are the true ones"
    );
    let tau = header.iter().position(|h| h == "cmd.tau_d[1]").unwrap();
    assert_ne!(
        ideal[0][tau], noisy[0][tau],
        "the PD hold acted on the noisy angles"
    );
    assert_ne!(ideal[100], noisy[100], "and the run differs from then on");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_contact_flag_comes_from_the_force_sensor_and_a_delay_shifts_it() {
    let dir = temp_dir("contact");
    let first_brake = |name: &str| {
        column(&dir, name, "cmd.brake[1]")
            .iter()
            .position(|b| *b == 1.0)
            .unwrap()
    };
    ok(&run(&dir, "schedule", "fixed", ""));
    ok(&run(
        &dir,
        "force",
        "fixed",
        "\n[sensing]\ncontact = \"force\"\nforce_threshold = 1.0\n",
    ));
    ok(&run(
        &dir,
        "late",
        "fixed",
        "\n[sensing]\ncontact = \"force\"\ncontact_delay_steps = 1\n",
    ));
    ok(&run(
        &dir,
        "blind",
        "fixed",
        "\n[sensing]\ncontact = \"force\"\nforce_threshold = 60.0\n",
    ));
    let on_schedule = first_brake("schedule");
    assert_eq!(on_schedule, 200, "the impact starts at t = 2 s");
    assert_eq!(first_brake("force"), on_schedule, "|F| = 50 N > 1 N");
    assert_eq!(first_brake("late"), on_schedule + 1, "one step late");
    assert!(
        column(&dir, "blind", "cmd.brake[1]")
            .iter()
            .all(|b| *b == 0.0),
        "|F| = 50 N never exceeds 60 N"
    );
    let force = column(&dir, "schedule", "ee.Fx");
    assert_eq!(
        force[199..202],
        [0.0, 30.0, 30.0],
        "the sensor reads the impact"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_rate_limit_bounds_the_stiffness_rate_and_a_command_delay_is_applied() {
    let dir = temp_dir("actuation");
    ok(&run(&dir, "free", "switching", ""));
    ok(&run(
        &dir,
        "limited",
        "switching",
        "\n[actuation]\nk_rate_limit = 20000.0\n",
    ));
    let rate = |name: &str| {
        let k = column(&dir, name, "k[1]");
        k.windows(2)
            .map(|w| (w[1] - w[0]).abs() / 0.01)
            .fold(0.0f64, f64::max)
    };
    assert!(rate("free") > 100_000.0, "the law switches in one step");
    let limited = rate("limited");
    assert!(limited <= 20000.0 * (1.0 + 1e-9), "{limited}");
    assert!(limited > 19_000.0, "the limit binds: {limited}");
    // A command delay of 2 steps: the FMU's stiffness follows the controller's k_cmd 2 steps late.
    ok(&run(
        &dir,
        "delayed",
        "switching",
        "\n[actuation]\ncommand_delay_steps = 2\n",
    ));
    let k = column(&dir, "delayed", "k[1]");
    let sent = column(&dir, "delayed", "cmd.k_cmd[1]");
    for j in 0..sent.len() - 2 {
        assert_eq!(k[j + 3], sent[j], "row {j}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_realism_settings_are_refused_before_the_run_starts() {
    let dir = temp_dir("bad");
    for (name, extra, needle) in [
        (
            "name",
            "\n[controller.settings.mismatch]\n\"link[7].m\" = 1.1\n",
            "link[7].m",
        ),
        (
            "factor",
            "\n[controller.settings.mismatch]\n\"vsj.ks\" = 0.0\n",
            "finite and > 0",
        ),
        (
            "noise",
            "\n[sensing]\nnoise = { w = 1.0 }\n",
            "no state field \"w\"",
        ),
        (
            "resume",
            "\n[actuation]\ncommand_delay_steps = 1\n",
            "on_failure = \"resume\"",
        ),
    ] {
        let o = if name == "resume" {
            Command::new(env!("CARGO_BIN_EXE_orchestrator"))
                .current_dir(root())
                .arg("run")
                .arg({
                    let text = common::shipped_scenario("paper");
                    let path = dir.join("resume.toml");
                    std::fs::write(&path, text + extra).unwrap();
                    path
                })
                .args(["--on-failure", "resume", "--no-plots", "--out"])
                .arg(dir.join(name))
                .output()
                .unwrap()
        } else {
            run(&dir, name, "soft-grasp", extra)
        };
        assert!(!o.status.success(), "{name}");
        assert!(stderr(&o).contains(needle), "{name}: {}", stderr(&o));
        assert!(
            !dir.join(name).join("trajectory.csv").exists(),
            "{name}: nothing ran"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}
