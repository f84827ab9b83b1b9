//! Writes the seed corpora under `fuzz/corpus/`: real messages in both encodings, real
//! serialized FMU states, and the scenario files. Run from the repository root:
//! `cargo run --manifest-path fuzz/seeds/Cargo.toml`.

use fmi_sys::fmi2::*;
use std::ffi::CString;
use std::path::Path;
use std::ptr::{null, null_mut};
use vsj_protocol::*;
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::variables::{GUID, VARIABLES};

fn write(target: &str, name: &str, bytes: &[u8]) {
    let dir = Path::new("fuzz/corpus").join(target);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(name), bytes).unwrap();
}

fn state(n: usize) -> PlantState {
    let mut s = PlantState::zeros(n);
    s.base_omega = -0.125;
    s.k = vec![3000.0; n];
    s.theta_r = vec![27.625; n];
    s.q[0] = 0.25;
    s.energy = 1.5e-3;
    s
}

fn reply(n: usize, stats: bool) -> StepReply {
    StepReply {
        version: VERSION,
        seq: 7,
        tau_d: vec![0.5; n],
        brake: vec![true; n],
        tau_r: vec![-1.5; n],
        k_cmd: vec![1250.0; n],
        k_desired: vec![1250.0; n],
        theta_r_desired: vec![10.0; n],
        stats: stats.then_some(OptimizerStats {
            fitness: 0.125,
            generations: 5,
            evaluations: 80,
            solve_us: 950,
        }),
    }
}

fn wire() {
    let request = StepRequest {
        version: VERSION,
        run: "default".into(),
        seq: 0,
        t: 0.0,
        dt: 0.01,
        contact: false,
        state: state(2),
    };
    let in_contact = StepRequest {
        seq: 201,
        t: 2.01,
        contact: true,
        ..request.clone()
    };
    let sample = StiffnessSample {
        version: VERSION,
        run: "default".into(),
        seq: 300,
        t: 3.0,
        k_actual: vec![2900.5, 3000.0],
        k_desired: vec![500.0, 3000.0],
    };
    let telemetry = Telemetry {
        version: VERSION,
        run: "run-7".into(),
        seq: 3,
        t: 0.03,
        state: state(2),
        command: reply(2, true),
        refusals: 2,
    };
    let optimizer = OptimizerSample {
        t: 2.1,
        best_fitness: 0.03125,
        generations: 3,
        evaluations: 48,
        solve_us: 700,
    };
    let error = WireError::new(ErrorCode::Length, "tau_d has 3 entries, expected 2").reply(9);
    for (encoding, target) in [
        (Encoding::Bincode, "wire_bincode"),
        (Encoding::Json, "wire_json"),
    ] {
        let e = |name: &str, bytes: Vec<u8>| write(target, name, &bytes);
        e("request-seq0", encode(&request, encoding).unwrap());
        e("request-contact", encode(&in_contact, encoding).unwrap());
        e(
            "request-1-joint",
            encode(
                &StepRequest {
                    state: state(1),
                    ..request.clone()
                },
                encoding,
            )
            .unwrap(),
        );
        e("reply-stats", encode(&reply(2, true), encoding).unwrap());
        e(
            "reply-no-stats",
            encode(&reply(2, false), encoding).unwrap(),
        );
        e("stiffness", encode(&sample, encoding).unwrap());
        e("telemetry", encode(&telemetry, encoding).unwrap());
        e("optimizer", encode(&optimizer, encoding).unwrap());
        e("error-reply", encode(&error, encoding).unwrap());
    }
    // JSON that a hand-written controller sends: the optional fields omitted, an unknown field.
    write(
        "wire_json",
        "reply-minimal",
        br#"{"version":1,"seq":7,"tau_d":[0.5,-0.25],"brake":[true,false],"tau_r":[0,1.5],"k_cmd":[3000,1250],"note":"hand-written"}"#,
    );
    write(
        "wire_json",
        "reply-null-number",
        br#"{"version":1,"seq":7,"tau_d":[null,-0.25],"brake":[true,false],"tau_r":[0,1.5],"k_cmd":[3000,1250]}"#,
    );
    // The worked example of docs/wire-format.md.
    let doc = std::fs::read_to_string("docs/wire-format.md").unwrap();
    let start = doc.find("```hex\n").unwrap() + 7;
    let end = start + doc[start..].find("```").unwrap();
    let golden: Vec<u8> = doc[start..end]
        .split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).unwrap())
        .collect();
    write("wire_bincode", "reply-golden-doc", &golden);
}

fn vr(name: &str) -> u32 {
    VARIABLES.iter().find(|v| v.name == name).unwrap().vr
}

/// Real serialized states of this FMU, in several machine states.
fn fmu_states() {
    let functions = fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    };
    let name = CString::new("seeds").unwrap();
    let guid = CString::new(GUID).unwrap();
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            &functions,
            0,
            0,
        );
        assert!(!c.is_null());
        let save = |c: fmi2Component, label: &str, mode: u8| {
            let mut s: fmi2FMUstate = null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2Status_fmi2OK);
            let mut size = 0;
            assert_eq!(
                fmi2SerializedFMUstateSize(c, s, &mut size),
                fmi2Status_fmi2OK
            );
            let mut bytes = vec![0u8; size];
            assert_eq!(
                fmi2SerializeFMUstate(c, s, bytes.as_mut_ptr().cast(), size),
                fmi2Status_fmi2OK
            );
            assert_eq!(fmi2FreeFMUstate(c, &mut s), fmi2Status_fmi2OK);
            // raw: mode byte even; payload only: odd (the harness re-wraps it)
            let payload_at = 8 + 4 + 4 + GUID.len() + 8;
            let payload = &bytes[payload_at..bytes.len() - 4];
            write(
                "fmu_state",
                &format!("raw-{label}"),
                &[&[mode << 1][..], &bytes].concat(),
            );
            write(
                "fmu_state",
                &format!("payload-{label}"),
                &[&[(mode << 1) | 1][..], payload].concat(),
            );
        };
        save(c, "instantiated", 0);
        assert_eq!(
            fmi2SetInteger(c, [vr("stiffness_mode")].as_ptr(), 1, [1].as_ptr()),
            fmi2Status_fmi2OK
        );
        assert_eq!(
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 5.0),
            fmi2Status_fmi2OK
        );
        assert_eq!(fmi2EnterInitializationMode(c), fmi2Status_fmi2OK);
        save(c, "initialization-mode", 1);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2Status_fmi2OK);
        save(c, "t0", 2);
        let mut t = 0.0;
        for _ in 0..205 {
            assert_eq!(fmi2DoStep(c, t, 0.01, 0), fmi2Status_fmi2OK);
            t += 0.01;
        }
        let inputs = [vr("k_cmd[1]"), vr("tau_r[2]"), vr("tau_d[1]")];
        assert_eq!(
            fmi2SetReal(c, inputs.as_ptr(), 3, [800.0, 2.0, -0.5].as_ptr()),
            fmi2Status_fmi2OK
        );
        assert_eq!(
            fmi2SetBoolean(c, [vr("brake[1]")].as_ptr(), 1, [1].as_ptr()),
            fmi2Status_fmi2OK
        );
        assert_eq!(fmi2DoStep(c, t, 0.01, 0), fmi2Status_fmi2OK);
        save(c, "in-contact", 2);
        assert_eq!(fmi2Terminate(c), fmi2Status_fmi2OK);
        save(c, "terminated", 3);
        fmi2FreeInstance(c);
    }
}

fn scenarios() {
    for name in ["paper.toml", "paper-motor.toml"] {
        let text = std::fs::read(Path::new("scenarios").join(name)).unwrap();
        write("scenario", name, &text);
    }
    let custom = r#"[experiment]
stop = 1.0
step = 0.001

[fmu]
path = "other.fmu"

[parameters]
"brake_all" = true
"stiffness_mode" = 0
"vsj.k_max" = 2.5e3

[controller]
policy = "fixed"
encoding = "json"

[connections]
joints = 1
contact = ""
state = { q = "joint{i}.angle", energy = "" }
command = { k_cmd = "stiffness{i}" }
"#;
    write("scenario", "connections.toml", custom.as_bytes());
    write(
        "scenario",
        "unknown-key.toml",
        b"[experiment]\nstop = 5.0\nstep = 0.01\nsede = 2\n[fmu]\npath = \"x.fmu\"\n",
    );
}

fn main() {
    wire();
    fmu_states();
    scenarios();
}
