//! Tests of `lib.rs`.

use super::*;

const GOOD: &str = r#"
[experiment]
start = 0.0
stop = 5.0
step = 0.01
seed = 1

[fmu]
path = "target/fmu/vsj_space_manipulator.fmu"

[parameters]
"impact.Fx" = 30.0
"stiffness_mode" = 1

[controller]
policy = "soft-grasp"
"#;

#[test]
fn parses_the_spec_example() {
    let s = Scenario::parse(GOOD, Path::new("paper.toml")).unwrap();
    assert_eq!(s.steps(), 500);
    assert_eq!(s.parameters["impact.Fx"], ParameterValue::Real(30.0));
    assert_eq!(s.parameters["stiffness_mode"], ParameterValue::Integer(1));
    assert_eq!(s.connections, Connections::default());
}

#[test]
fn a_relative_fmu_path_is_relative_to_the_scenario_file() {
    let s = Scenario::parse(GOOD, Path::new("scenarios/paper.toml")).unwrap();
    assert_eq!(
        s.fmu.path,
        Path::new("scenarios").join(&s.fmu.declared),
        "{s:?}"
    );
    assert!(s.fmu.declared.is_relative());
    let absolute = GOOD.replace(
        &format!("path = {:?}", s.fmu.declared.display().to_string()),
        "path = \"/opt/x.fmu\"",
    );
    let s = Scenario::parse(&absolute, Path::new("scenarios/paper.toml")).unwrap();
    assert_eq!(s.fmu.path, Path::new("/opt/x.fmu"));
}

#[test]
fn a_missing_fmu_is_named_with_its_line_and_the_rule() {
    let dir = std::env::temp_dir().join(format!("vsj-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("s.toml");
    std::fs::write(&file, GOOD).unwrap();
    let err = Scenario::load(&file).unwrap_err().to_string();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        err.contains("fmu.path: no FMU at")
            && err.contains(&dir.display().to_string())
            && err.contains("relative to the scenario file's directory")
            && err.contains("line 9 (`path = "),
        "{err}"
    );
}

#[test]
fn unknown_keys_are_reported_with_their_line() {
    let bad = GOOD.replace("seed = 1", "seed = 1\nsede = 2");
    let err = Scenario::parse(&bad, Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 7") && err.contains("sede"), "{err}");
    let bad = GOOD.replace(
        "policy = \"soft-grasp\"",
        "policy = \"soft-grasp\"\nturbo = true",
    );
    let err = Scenario::parse(&bad, Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 17") && err.contains("turbo"), "{err}");
}

#[test]
fn the_failure_policy_defaults_to_abort_and_parses() {
    let s = Scenario::parse(GOOD, Path::new("x.toml")).unwrap();
    assert_eq!(s.controller.on_failure, OnFailure::Abort);
    assert_eq!(s.controller.checkpoint_every.get(), 50);
    let text = GOOD.replace(
            "policy = \"soft-grasp\"",
            "policy = \"soft-grasp\"\non_failure = \"resume\"\ncheckpoint_every = 7\nresume_wait_ms = 1500\nmax_resumes = 0",
        );
    let c = Scenario::parse(&text, Path::new("x.toml"))
        .unwrap()
        .controller;
    assert_eq!(c.on_failure, OnFailure::Resume);
    assert_eq!(
        (c.checkpoint_every.get(), c.resume_wait_ms, c.max_resumes),
        (7, 1500, 0)
    );
    assert_eq!("resume".parse::<OnFailure>(), Ok(OnFailure::Resume));
    assert!("retry".parse::<OnFailure>().unwrap_err().contains("retry"));
}

#[test]
fn bad_failure_policy_values_are_reported_with_their_line() {
    for (line, needle) in [
        ("on_failure = \"retry\"", "retry"),
        ("on_failure = true", "on_failure"),
        (
            "checkpoint_every = 0",
            "`checkpoint_every = 0`): invalid value: integer `0`, expected a nonzero",
        ),
        ("checkpoint_every = -5", "checkpoint_every"),
        ("resume_wait_ms = 1.5", "resume_wait_ms"),
        ("max_resumes = -1", "max_resumes"),
        ("resumes = 3", "resumes"),
    ] {
        let bad = GOOD.replace(
            "policy = \"soft-grasp\"",
            &format!("policy = \"soft-grasp\"\n{line}"),
        );
        let err = Scenario::parse(&bad, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 17") && err.contains(needle),
            "{line}: {err}"
        );
    }
}

#[test]
fn bad_values_name_their_key_and_line() {
    for (from, to, needle) in [
            ("step = 0.01", "step = nan", "line 5 (`step = nan`): experiment.step = NaN is not finite"),
            ("stop = 5.0", "stop = -5.0", "line 4 (`stop = -5.0`): experiment.stop = -5 must be greater than experiment.start = 0"),
            ("step = 0.01", "step = -0.01", "line 5 (`step = -0.01`): experiment.step = -0.01 must be > 0"),
            ("step = 0.01", "step = 0.003", "line 5 (`step = 0.003`): (stop - start) / step"),
            ("\"impact.Fx\" = 30.0", "\"impact.Fx\" = inf", "line 12 (`\"impact.Fx\" = inf`): parameter \"impact.Fx\" = inf"),
        ] {
            let bad = GOOD.replace(from, to);
            let err = Scenario::parse(&bad, Path::new("x.toml")).unwrap_err().to_string();
            assert!(err.contains(needle), "{to}: {err}");
        }
    let bad = format!("{GOOD}\n[connections]\njoints = 0\n");
    let err = Scenario::parse(&bad, Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("(`joints = 0`): connections.joints must be >= 1"),
        "{err}"
    );
    let bad = format!("{GOOD}\n[connections.state]\nomega = \"w\"\n");
    let err = Scenario::parse(&bad, Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("(`omega = \"w\"`): connections.state has no field \"omega\""),
        "{err}"
    );
    let bad = GOOD.replace(
        "policy = \"soft-grasp\"",
        "policy = \"soft-grasp\"\ntimeout_ms = 0",
    );
    let err = Scenario::parse(&bad, Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 17 (`timeout_ms = 0`)"), "{err}");
}

#[test]
fn motor_limits_that_are_not_positive_and_finite_are_refused_with_their_line() {
    for (line, needle) in [
            (
                "\"joint[2].tau_r_max\" = 0.0",
                "line 14 (`\"joint[2].tau_r_max\" = 0.0`): parameter \"joint[2].tau_r_max\" = 0 must be > 0",
            ),
            (
                "\"joint[1].tau_r_max\" = -20",
                "line 14 (`\"joint[1].tau_r_max\" = -20`): parameter \"joint[1].tau_r_max\" = -20",
            ),
            (
                "\"joint[1].tau_r_max\" = nan",
                "line 14 (`\"joint[1].tau_r_max\" = nan`): parameter \"joint[1].tau_r_max\" = NaN",
            ),
        ] {
            let bad = GOOD.replace("\"stiffness_mode\" = 1", &format!("\"stiffness_mode\" = 1\n{line}"));
            let err = Scenario::parse(&bad, Path::new("x.toml"))
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "{line}: {err}");
        }
    let good = GOOD.replace(
        "\"stiffness_mode\" = 1",
        "\"stiffness_mode\" = 1\n\"joint[1].tau_r_max\" = 20.0\n\"joint[2].tau_r_max\" = 20",
    );
    Scenario::parse(&good, Path::new("x.toml")).unwrap();
    for (line, needle) in [
            ("tau_max = 0.0", "line 19 (`tau_max = 0.0`): controller.settings.soft_grasp.motor_limits.tau_max = 0.0 must be"),
            ("v_max = -40.0", "line 19 (`v_max = -40.0`): controller.settings.soft_grasp.motor_limits.v_max = -40.0"),
            ("v_max = inf", "line 19 (`v_max = inf`): controller.settings.soft_grasp.motor_limits.v_max = inf"),
            ("tau_max = \"big\"", "line 19 (`tau_max = \"big\"`)"),
        ] {
            let bad = format!("{GOOD}\n[controller.settings.soft_grasp.motor_limits]\n{line}\n");
            let err = Scenario::parse(&bad, Path::new("x.toml"))
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "{line}: {err}");
        }
    let good = format!(
        "{GOOD}\n[controller.settings.soft_grasp.motor_limits]\ntau_max = 20.0\nv_max = 40\n"
    );
    Scenario::parse(&good, Path::new("x.toml")).unwrap();
    assert!(!is_motor_limit_parameter("joint[].tau_r_max"));
    assert!(!is_motor_limit_parameter("joint[1].tau_r_max2"));
}

#[test]
fn the_default_connections_are_the_plants_schema() {
    let c = Connections::default();
    assert_eq!(c.state.len(), vsj_protocol::STATE_FIELDS.len());
    assert_eq!(c.state["base_omega"], "base.omega");
    assert_eq!(c.state["tau_R"], "tau_R[{i}]");
    assert_eq!(
        c.command.keys().collect::<Vec<_>>(),
        ["brake", "k_cmd", "tau_d", "tau_r"]
    );
    assert_eq!(c.contact, "contact");
}

#[test]
fn bad_values_are_refused() {
    for (from, to) in [
        ("step = 0.01", "step = -0.01"),
        ("stop = 5.0", "stop = 0.0"),
        ("step = 0.01", "step = 0.003"),
        ("policy = \"soft-grasp\"", "policy = \"magic\""),
        (
            "policy = \"soft-grasp\"",
            "policy = \"soft-grasp\"\nencoding = \"xml\"",
        ),
        ("\"impact.Fx\" = 30.0", "\"impact.Fx\" = nan"),
    ] {
        let bad = GOOD.replace(from, to);
        assert!(Scenario::parse(&bad, Path::new("x.toml")).is_err(), "{to}");
    }
}
