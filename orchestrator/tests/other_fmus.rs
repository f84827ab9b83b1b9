//! The orchestrator with FMUs that are not our plant: the test FMUs of `tests/fmus` (build them with
//! `cargo xtask test-fmus`): other variable names, Integer and Boolean outputs (UInt64 and Int32 in
//! FMI 3.0), an FMU without FMU state, and an FMI 3.0 one. Through the binary (`info`, `run
//! --controller none`) and through the library's `fmu::Slave`. Their expected values come from the
//! models' closed forms, and their names and tokens from the models' tables.

mod common;

use common::root;
use orchestrator::fmu::{Checkpoint, Slave, VarType};
use orchestrator::scenario::{ParameterValue, Scenario};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use test_fmu_models::{
    dahlquist, oscillator, BouncingBall, Causality, Dahlquist, Model, Oscillator, Stair2, Stair3,
    Type, Variable,
};

fn test_fmu(identifier: &str) -> PathBuf {
    let path = root()
        .join("target/fmu/tests")
        .join(format!("{identifier}.fmu"));
    assert!(
        path.exists(),
        "{} is missing: run cargo xtask test-fmus",
        path.display()
    );
    path
}

fn scenario(identifier: &str) -> PathBuf {
    test_fmu(identifier);
    root()
        .join("tests/fmus/scenarios")
        .join(format!("{identifier}.toml"))
}

fn orchestrator() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root());
    c
}

fn info(path: &Path) -> String {
    let o = orchestrator().arg("info").arg(path).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The value a header line (`label   value`) gives.
fn header<'a>(text: &'a str, label: &str) -> &'a str {
    text.lines()
        .find_map(|l| {
            l.trim_start()
                .strip_prefix(label)
                .filter(|rest| rest.starts_with(' '))
        })
        .unwrap_or_else(|| panic!("no {label:?} line in\n{text}"))
        .trim()
}

/// The variable table of `info`: (vr, causality, type, name) of each line.
fn table(text: &str) -> Vec<(u32, String, String, String)> {
    text.lines()
        .skip_while(|l| !l.trim_start().starts_with("vr "))
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f[0].parse().unwrap(), f[1].into(), f[3].into(), f[4].into())
        })
        .collect()
}

fn check_table<M: Model>(text: &str, type_of: impl Fn(&Variable) -> &'static str) {
    let rows = table(text);
    assert_eq!(rows.len(), M::variables().len(), "{text}");
    for (row, v) in rows.iter().zip(M::variables()) {
        let causality = match v.causality {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Independent => "independent",
        };
        assert_eq!(
            row,
            &(v.vr, causality.into(), type_of(v).into(), v.name.into()),
            "in model order"
        );
    }
}

fn fmi2_type(v: &Variable) -> &'static str {
    match v.ty {
        Type::Float64 => "Real",
        Type::Int32 => "Integer",
        Type::Boolean => "Boolean",
        Type::String => "String",
        Type::UInt64 | Type::Enumeration => unreachable!("not in the FMI 2.0 models"),
    }
}

fn fmi3_type(v: &Variable) -> &'static str {
    match v.ty {
        Type::Float64 => "Float64",
        Type::Int32 => "Int32",
        Type::Boolean => "Boolean",
        Type::UInt64 => "UInt64",
        Type::Enumeration => "Enumeration",
        Type::String => unreachable!("not in the FMI 3.0 layer"),
    }
}

#[test]
fn info_shows_the_header_and_the_variables_of_fmi2_and_fmi3_fmus() {
    let text = info(&test_fmu("damped_oscillator"));
    assert_eq!(header(&text, "fmiVersion"), "2.0");
    assert_eq!(header(&text, "GUID"), Oscillator::INFO.token);
    assert_eq!(header(&text, "interfaces"), "Co-Simulation");
    assert_eq!(
        header(&text, "Co-Simulation"),
        "modelIdentifier damped_oscillator"
    );
    // no attribute at all, and what that means
    assert_eq!(
        header(&text, "canGetAndSetFMUstate"),
        "false (not declared)"
    );
    assert_eq!(
        header(&text, "canHandleVariableCommunicationStepSize"),
        "true"
    );
    assert_eq!(
        header(&text, "variables"),
        "11 (4 outputs, 1 input, 6 parameters)"
    );
    check_table::<Oscillator>(&text, fmi2_type);

    let text = info(&test_fmu("bouncing_ball"));
    assert_eq!(header(&text, "canGetAndSetFMUstate"), "false");
    assert_eq!(header(&text, "GUID"), BouncingBall::INFO.token);
    check_table::<BouncingBall>(&text, fmi2_type);

    let text = info(&test_fmu("dahlquist"));
    assert_eq!(header(&text, "fmiVersion"), "3.0");
    assert_eq!(header(&text, "instantiationToken"), Dahlquist::INFO.token);
    assert_eq!(header(&text, "Co-Simulation"), "modelIdentifier dahlquist");
    assert_eq!(header(&text, "canGetAndSetFMUState"), "true");
    assert_eq!(header(&text, "fixedInternalStepSize"), "0.001");
    assert_eq!(header(&text, "hasEventMode"), "false");
    assert_eq!(
        header(&text, "defaultExperiment"),
        "startTime 0, stopTime 10, stepSize 0.1, tolerance -"
    );
    check_table::<Dahlquist>(&text, fmi3_type);
}

#[test]
fn info_ends_quietly_when_its_reader_goes_away() {
    fmu_exists_or_build_note();
    for fmu in [
        root().join("target/fmu/vsj_space_manipulator.fmu"),
        test_fmu("dahlquist"),
    ] {
        let mut child = orchestrator()
            .arg("info")
            .arg(&fmu)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // close the reading end before the FMU is even unpacked: every write gets EPIPE
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{}: {stderr}", fmu.display());
        assert!(
            !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
            "{stderr}"
        );
    }
}

fn fmu_exists_or_build_note() {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
}

/// `orchestrator run SCENARIO --controller none --no-plots --out OUT`, finished.
fn run_none(scenario: &Path, out: &Path) -> std::process::Output {
    orchestrator()
        .arg("run")
        .arg(scenario)
        .args(["--controller", "none", "--no-plots", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

/// Runs `identifier`'s scenario with `--controller none`; returns its header and rows.
fn run_alone(identifier: &str) -> (Scenario, Vec<String>, Vec<Vec<f64>>) {
    let path = scenario(identifier);
    let out = std::env::temp_dir().join(format!(
        "vsj-other-fmus-{identifier}-{}",
        std::process::id()
    ));
    let o = run_none(&path, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) =
        orchestrator::record::Trajectory::read_csv_columns(&out.join("trajectory.csv")).unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    (Scenario::load(&path).unwrap(), header, rows)
}

fn outputs<M: Model>() -> Vec<String> {
    let mut names = vec!["time".to_string()];
    names.extend(
        M::variables()
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| v.name.to_string()),
    );
    names
}

fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let i = header.iter().position(|h| h == name).unwrap();
    rows.iter().map(|r| r[i]).collect()
}

fn real(scenario: &Scenario, name: &str) -> f64 {
    match scenario.parameters[name] {
        ParameterValue::Real(x) => x,
        ref other => panic!("{name} = {other:?}"),
    }
}

#[test]
fn the_fmi3_fmu_runs_alone_and_follows_its_closed_form() {
    let (s, header, rows) = run_alone("dahlquist");
    assert_eq!(
        header,
        outputs::<Dahlquist>(),
        "every output, in model order"
    );
    assert_eq!(rows.len(), s.steps() + 1);
    let lambda = real(&s, "lambda");
    assert_eq!(lambda, -0.5, "the scenario's override");
    let steps_per_row = (s.experiment.step / Dahlquist::INFO.internal_step).round();
    let (t, x) = (column(&header, &rows, "time"), column(&header, &rows, "x"));
    let (steps, halvings) = (
        column(&header, &rows, "steps"),
        column(&header, &rows, "halvings"),
    );
    let settled = column(&header, &rows, "settled");
    // an Enumeration, which fmi 0.8's FMI 3.0 parser skips: read from the XML, as Int64
    let regime = column(&header, &rows, "regime");
    assert!(regime.iter().all(|r| *r == dahlquist::DECAYING as f64));
    for k in 0..rows.len() {
        assert!(
            (x[k] / (lambda * t[k]).exp() - 1.0).abs() < 2e-12,
            "t = {}",
            t[k]
        );
        assert_eq!(steps[k], k as f64 * steps_per_row, "a UInt64 column");
        let n = -lambda * t[k] / std::f64::consts::LN_2;
        if (n - n.round()).abs() > 1e-9 {
            assert_eq!(halvings[k], n.floor(), "an Int32 column, t = {}", t[k]);
        }
        assert_eq!(settled[k], 0.0, "exp(-5) > 1e-3: never settled");
    }
}

#[test]
fn the_fmi2_fmus_run_alone_with_their_overrides_applied() {
    let (s, header, rows) = run_alone("damped_oscillator");
    assert_eq!(header, outputs::<Oscillator>());
    assert_eq!(rows.len(), s.steps() + 1);
    assert_eq!(column(&header, &rows, "velocity")[0], real(&s, "v0"));
    let crossings = column(&header, &rows, "crossings");
    assert!(crossings
        .windows(2)
        .all(|w| w[1] == w[0] || w[1] == w[0] + 1.0));
    assert!(
        *crossings.last().unwrap() >= 5.0,
        "about 2 per period of 3.16 s"
    );
    let (x, above) = (
        column(&header, &rows, "position"),
        column(&header, &rows, "above"),
    );
    let threshold = real(&s, "threshold");
    for (x, above) in x.iter().zip(&above) {
        assert_eq!(*above, f64::from(u8::from(*x > threshold)));
    }

    let (s, header, rows) = run_alone("bouncing_ball");
    assert_eq!(header, outputs::<BouncingBall>());
    let (h0, e, g) = (real(&s, "h0"), real(&s, "restitution"), 9.81);
    let heights = column(&header, &rows, "height");
    assert_eq!(heights[0], h0);
    // bounce n at t1 + sum_{k<n} 2 e^k v1 / g, t1 = sqrt(2 h0 / g)
    let v1 = (2.0 * g * h0).sqrt();
    let mut bounce_times = vec![(2.0 * h0 / g).sqrt()];
    for k in 1..50 {
        bounce_times.push(bounce_times[k - 1] + 2.0 * e.powi(k as i32) * v1 / g);
    }
    let (t, bounces) = (
        column(&header, &rows, "time"),
        column(&header, &rows, "bounces"),
    );
    for (t, n) in t.iter().zip(&bounces) {
        let expected = bounce_times.iter().filter(|b| **b <= *t).count();
        assert_eq!(*n, expected as f64, "t = {t}");
    }
    assert!(heights.iter().all(|h| *h >= 0.0));
}

fn open<M: Model>(overrides: &[(&str, ParameterValue)]) -> anyhow::Result<Slave> {
    let overrides: BTreeMap<String, ParameterValue> = overrides
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    let (start, stop, _) = M::INFO.default_experiment;
    Slave::open(
        &test_fmu(M::INFO.identifier),
        "test",
        &overrides,
        start,
        stop,
    )
}

fn read(slave: &mut Slave) -> Vec<f64> {
    let mut values = vec![0.0; slave.outputs().len()];
    slave.read_outputs(&mut values).unwrap();
    values
}

#[test]
fn an_fmi3_fmu_saves_and_restores_its_state_exactly() {
    let mut slave = open::<Dahlquist>(&[]).unwrap();
    assert!(slave.can_get_and_set_state());
    let h = 0.1;
    slave.do_step(0.0, h).unwrap();
    let mut checkpoint = Checkpoint::default();
    slave.save_state(&mut checkpoint).unwrap();
    let saved = read(&mut slave);
    slave.do_step(h, h).unwrap();
    slave.do_step(2.0 * h, h).unwrap();
    let first = read(&mut slave);
    slave.restore_state(&checkpoint).unwrap();
    assert_eq!(read(&mut slave), saved, "the outputs at the checkpoint");
    slave.do_step(h, h).unwrap();
    slave.do_step(2.0 * h, h).unwrap();
    assert_eq!(read(&mut slave), first, "the same steps again, bit for bit");
    // the handle is reused: a later save overwrites it
    slave.save_state(&mut checkpoint).unwrap();
    slave.do_step(3.0 * h, h).unwrap();
    slave.restore_state(&checkpoint).unwrap();
    assert_eq!(read(&mut slave), first);

    let mut other = open::<Dahlquist>(&[]).unwrap();
    let e = other.restore_state(&checkpoint).unwrap_err().to_string();
    assert!(e.contains("another FMU instance"), "{e}");
    slave.terminate();
}

#[test]
fn fmus_without_state_support_refuse_checkpoints_by_name() {
    for slave in [open::<Oscillator>(&[]), open::<BouncingBall>(&[])] {
        let mut slave = slave.unwrap();
        assert!(!slave.can_get_and_set_state());
        let e = slave
            .save_state(&mut Checkpoint::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("canGetAndSetFMUstate"), "{e}");
        slave.do_step(0.0, 0.01).unwrap();
    }
}

#[test]
fn a_real_input_set_every_step_moves_the_oscillator_to_its_new_equilibrium() {
    let mut slave = open::<Oscillator>(&[]).unwrap();
    let force = slave.variable("force").unwrap().clone();
    assert_eq!((force.vr, force.kind), (oscillator::FORCE, VarType::Real));
    let kinds: Vec<VarType> = slave.outputs().iter().map(|v| v.kind).collect();
    assert_eq!(
        kinds,
        [
            VarType::Real,
            VarType::Real,
            VarType::Integer,
            VarType::Boolean
        ]
    );
    let h = 0.01;
    for k in 0..5000 {
        slave.set_reals(&[force.vr], &[2.0]).unwrap();
        slave.do_step(k as f64 * h, h).unwrap();
    }
    // F / k = 0.5; the transient decays as exp(-c t / 2m) = exp(-10)
    let position = read(&mut slave)[0];
    assert!((position - 0.5).abs() < 1e-4, "{position}");
}

#[test]
fn bad_overrides_are_refused_with_the_variable_named() {
    let error = |r: anyhow::Result<Slave>| format!("{:#}", r.err().expect("refused"));
    let e = error(open::<Oscillator>(&[(
        "mass",
        ParameterValue::Boolean(true),
    )]));
    assert!(
        e.contains("mass is Real, but the scenario gives Boolean(true)"),
        "{e}"
    );
    let e = error(open::<Oscillator>(&[("masse", ParameterValue::Real(1.0))]));
    assert!(e.contains("the FMU has no variable \"masse\""), "{e}");
    // the FMU refuses it when initialization ends (and says why in its log)
    let e = error(open::<Oscillator>(&[("mass", ParameterValue::Real(0.0))]));
    assert!(e.contains("exiting initialization mode"), "{e}");
    let e = error(open::<Oscillator>(&[(
        "position",
        ParameterValue::Real(1.0),
    )]));
    assert!(
        e.contains("setting position = Real(1.0) was refused by the FMU"),
        "{e}"
    );
    // FMI 3.0: an Int32 variable takes only what fits
    let e = error(open::<Dahlquist>(&[(
        "halvings",
        ParameterValue::Integer(1 << 40),
    )]));
    assert!(e.contains("does not fit Int32"), "{e}");
    let e = error(open::<Dahlquist>(&[("steps", ParameterValue::Integer(5))]));
    assert!(
        e.contains("setting steps = Integer(5) was refused by the FMU"),
        "{e}"
    );
    // and a valid one takes effect
    let mut slave = open::<Dahlquist>(&[("x0", ParameterValue::Integer(2))]).unwrap();
    assert_eq!(read(&mut slave)[0], 2.0);
}

/// `orchestrator run --controller none` on `scenario` with `end_time` set: its exit status, its
/// stderr, summary.json and the trajectory's header and rows.
fn run_until_the_fmu_ends(
    identifier: &str,
    end_time: f64,
) -> (String, serde_json::Value, Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(scenario(identifier))
        .unwrap()
        .replace(
            "\"end_time\" = 9.0",
            &format!("\"end_time\" = {end_time:?}"),
        );
    let dir = std::env::temp_dir().join(format!(
        "vsj-fmu-ends-{identifier}-{end_time}-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    // the scenario's FMU path is relative to tests/fmus/scenarios
    let path = root().join("tests/fmus/scenarios").join(format!(
        "ends-{identifier}-{end_time}-{}.toml",
        std::process::id()
    ));
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out");
    let o = run_none(&path, &out);
    std::fs::remove_file(&path).unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "an FMU's end is a success: {stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let (header, rows) =
        orchestrator::record::Trajectory::read_csv_columns(&out.join("trajectory.csv")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    (stderr, summary, header, rows)
}

#[test]
fn an_fmu_that_ends_its_simulation_ends_the_run_as_a_success_in_fmi2_and_fmi3() {
    for identifier in [Stair2::INFO.identifier, Stair3::INFO.identifier] {
        // at a communication point, as the Reference FMU Stair does: rows 0, 0.2, ..., 9.0
        let (stderr, summary, header, rows) = run_until_the_fmu_ends(identifier, 9.0);
        assert_eq!(
            rows.len(),
            46,
            "{identifier}: the rows up to t = 9, as fmpy gives"
        );
        let t = column(&header, &rows, "time");
        assert_eq!(t.last(), Some(&9.0), "{identifier}");
        let counter = column(&header, &rows, "counter");
        for (t, n) in t.iter().zip(&counter) {
            assert_eq!(*n, 1.0 + (t + 1e-9).floor(), "{identifier} at t = {t}");
        }
        assert!(
            stderr.contains("the FMU asked to end the simulation at t = 9 (the stop time is 10)"),
            "{identifier}: {stderr}"
        );
        let end = &summary["cases"]["none"]["ended_by_fmu"];
        assert_eq!(end["t"], 9.0, "{identifier}: {summary}");
        assert_eq!(end["stop"], 10.0);
        assert_eq!(end["rows"], 46);
        assert!(end["note"].as_str().unwrap().contains("success"));

        // inside a communication step: the last row is at the FMU's own end, 9.1
        let (_, summary, header, rows) = run_until_the_fmu_ends(identifier, 9.1);
        assert_eq!(rows.len(), 47, "{identifier}");
        let t = column(&header, &rows, "time");
        assert_eq!(&t[45..], &[9.0, 9.1], "{identifier}");
        let elapsed = column(&header, &rows, "elapsed");
        assert!(
            (elapsed[46] - 9.1).abs() < 1e-12,
            "{identifier}: {elapsed:?}"
        );
        assert_eq!(summary["cases"]["none"]["ended_by_fmu"]["t"], 9.1);
    }
}

#[test]
fn a_run_that_reaches_its_stop_time_has_no_end_note() {
    let (stderr, summary, _, rows) = run_until_the_fmu_ends(Stair3::INFO.identifier, 20.0);
    assert_eq!(rows.len(), 51);
    assert!(!stderr.contains("asked to end"), "{stderr}");
    assert!(
        summary["cases"]["none"].get("ended_by_fmu").is_none(),
        "{summary}"
    );
}

#[test]
fn the_slave_reports_the_fmus_end_and_the_fmu_refuses_a_step_after_it() {
    for open_stair in [open::<Stair2>, open::<Stair3>] {
        let mut slave = open_stair(&[("end_time", ParameterValue::Real(0.3))]).unwrap();
        assert_eq!(slave.do_step(0.0, 0.2).unwrap(), None);
        assert_eq!(slave.do_step(0.2, 0.2).unwrap(), Some(0.3));
        let e = slave.do_step(0.3, 0.2).unwrap_err().to_string();
        assert!(e.contains("failed"), "{e}");
        slave.terminate();
    }
}
