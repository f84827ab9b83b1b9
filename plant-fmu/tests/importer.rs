//! The packaged .fmu, loaded by an independent importer (the `fmi` crate), black-box.

mod common;

use common::{capture_logs, fmu_path, messages};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::Fmi2Error;
use fmi::traits::{FmiInstance, FmiStatus};
use vsj_space_manipulator::variables::VARIABLES;

fn vr(name: &str) -> u32 {
    VARIABLES
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

fn import() -> Fmi2Import {
    capture_logs();
    fmi::import::from_path(fmu_path()).expect("import the FMU")
}

fn start(import: &Fmi2Import, name: &str) -> InstanceCS {
    let mut inst = import
        .instantiate_cs(name, false, true)
        .expect("instantiate");
    FmiInstance::enter_initialization_mode(&mut inst, None, 0.0, Some(5.0)).unwrap();
    FmiInstance::exit_initialization_mode(&mut inst).unwrap();
    inst
}

fn real(inst: &mut InstanceCS, name: &str) -> f64 {
    let mut v = [0.0];
    inst.get_real(&[vr(name)], &mut v).unwrap();
    v[0]
}

fn boolean(inst: &mut InstanceCS, name: &str) -> bool {
    let mut v = [0];
    inst.get_boolean(&[vr(name)], &mut v).unwrap();
    v[0] != 0
}

fn assert_error<T: std::fmt::Debug>(r: Result<T, Fmi2Error>) {
    assert!(
        matches!(r, Err(Fmi2Error::Error)),
        "expected fmi2Error, got {r:?}"
    );
}

/// Steps a fresh instance to make sure the import as a whole still works.
fn fresh_instance_works(import: &Fmi2Import, name: &str) {
    let mut inst = start(import, name);
    inst.do_step(0.0, 0.01, true).unwrap();
    assert!(real(&mut inst, "energy").abs() < 1e-12);
}

#[test]
fn paper_scenario_conserves_momentum_and_gets_the_impulse() {
    let import = import();
    let mut inst = start(&import, "scenario");
    let h = 0.01;
    let (mut contact_steps, mut px, mut py) = (0, 0.0, 0.0);
    let mut l_before_impact = None;
    for k in 0..500 {
        let t = k as f64 * h;
        if boolean(&mut inst, "contact") {
            contact_steps += 1;
            assert!((2.0..2.1 - 1e-9).contains(&t), "contact at t = {t}");
        }
        if (t - 1.99).abs() < 1e-9 {
            l_before_impact = Some(real(&mut inst, "momentum.L"));
        }
        inst.do_step(t, h, true).unwrap();
        px = real(&mut inst, "momentum.Px");
        py = real(&mut inst, "momentum.Py");
    }
    assert_eq!(
        contact_steps, 10,
        "contact holds for exactly 10 communication points"
    );
    assert_eq!(l_before_impact, Some(0.0), "no momentum before the impact");
    assert!(
        (px - 3.0).abs() < 1e-6 && (py - 4.0).abs() < 1e-6,
        "P = ({px}, {py}), expected (3, 4)"
    );
    let t: f64 = inst.last_successful_time().unwrap();
    assert!((t - 5.0).abs() < 1e-9);
    assert!(!inst.terminated().unwrap());
    Common::terminate(&mut inst).unwrap();
}

#[test]
fn no_direct_feedthrough_and_initial_outputs() {
    let import = import();
    let mut inst = start(&import, "feedthrough");
    let before = real(&mut inst, "base.omega");
    inst.set_real(&[vr("tau_base")], &[5.0]).unwrap();
    assert_eq!(
        real(&mut inst, "base.omega"),
        before,
        "a SetReal alone changes no output"
    );
    inst.do_step(0.0, 0.01, true).unwrap();
    let omega = real(&mut inst, "base.omega");
    assert!(
        omega > 0.0,
        "the torque acts during the step: omega = {omega}"
    );
    // Outputs at t0 are the initial state, including values set by parameters.
    let mut inst = import.instantiate_cs("initial", false, true).unwrap();
    inst.set_real(&[vr("init.q[1]"), vr("init.k[1]")], &[0.3, 1200.0])
        .unwrap();
    FmiInstance::enter_initialization_mode(&mut inst, None, 0.0, None).unwrap();
    assert!((real(&mut inst, "q[1]") - 0.3).abs() < 1e-15);
    assert!((real(&mut inst, "theta_d[1]") - 30.0).abs() < 1e-12);
    assert!((real(&mut inst, "k[1]") - 1200.0).abs() < 1e-9);
    FmiInstance::exit_initialization_mode(&mut inst).unwrap();
    assert!((real(&mut inst, "k[1]") - 1200.0).abs() < 1e-9);
}

#[test]
fn refuses_bad_input_and_the_import_keeps_working() {
    let import = import();

    let mut inst = start(&import, "nan");
    assert_error(inst.set_real(&[vr("tau_d[1]")], &[f64::NAN]));
    assert!(
        messages("nan")
            .iter()
            .any(|m| m.contains("tau_d[1]") && m.contains("non-finite")),
        "{:?}",
        messages("nan")
    );
    fresh_instance_works(&import, "after-nan");

    let mut inst = start(&import, "inf-param");
    assert_error(inst.set_real(&[vr("base.m")], &[f64::INFINITY]));
    let mut inst = import.instantiate_cs("inf-param-2", false, true).unwrap();
    assert_error(inst.set_real(&[vr("vsj.k_min")], &[f64::NEG_INFINITY]));
    assert!(messages("inf-param-2")
        .iter()
        .any(|m| m.contains("vsj.k_min")));

    let mut inst = start(&import, "unknown-vr");
    let mut v = [0.0];
    assert_error(inst.get_real(&[10_000], &mut v));
    assert!(messages("unknown-vr")
        .iter()
        .any(|m| m.contains("unknown value reference 10000")));
    let mut inst = start(&import, "unknown-vr-set");
    assert_error(inst.set_real(&[VARIABLES.last().unwrap().vr + 1], &[1.0]));
    let mut inst = start(&import, "wrong-type");
    let mut b = [0];
    assert_error(inst.get_boolean(&[vr("energy")], &mut b));

    for (name, h) in [("h-zero", 0.0), ("h-negative", -0.01), ("h-nan", f64::NAN)] {
        let inst = start(&import, name);
        assert_error(inst.do_step(0.0, h, true));
        assert!(
            messages(name).iter().any(|m| m.contains("step size")),
            "{name}: {:?}",
            messages(name)
        );
    }

    let mut inst = start(&import, "skip");
    inst.do_step(0.0, 0.01, true).unwrap();
    assert_error(inst.do_step(0.03, 0.01, true));
    assert!(messages("skip")
        .iter()
        .any(|m| m.contains("expected currentCommunicationPoint")));
    // After the error the instance is Terminated (as in the Reference-FMUs), but still readable.
    assert!((real(&mut inst, "base.x")).abs() < 1e-12);
    assert_error(inst.do_step(0.01, 0.01, true));
    Common::reset(&mut inst).unwrap();
    FmiInstance::enter_initialization_mode(&mut inst, None, 0.0, None).unwrap();
    FmiInstance::exit_initialization_mode(&mut inst).unwrap();
    inst.do_step(0.0, 0.01, true).unwrap();

    let mut inst = start(&import, "param-after-init");
    assert_error(inst.set_real(&[vr("base.m")], &[50.0]));
    assert!(messages("param-after-init")
        .iter()
        .any(|m| m.contains("cannot be set after initialization")));

    let mut inst = start(&import, "set-output");
    assert_error(inst.set_real(&[vr("energy")], &[1.0]));

    let mut inst = import.instantiate_cs("bad-params", false, true).unwrap();
    inst.set_real(&[vr("vsj.k_min"), vr("vsj.k_max")], &[3000.0, 500.0])
        .unwrap();
    FmiInstance::enter_initialization_mode(&mut inst, None, 0.0, None).unwrap();
    assert_error(FmiInstance::exit_initialization_mode(&mut inst));
    assert!(messages("bad-params").iter().any(|m| m.contains("k_min")));

    let mut inst = import.instantiate_cs("bad-mode", false, true).unwrap();
    assert_error(inst.set_integer(&[vr("stiffness_mode")], &[7]));

    fresh_instance_works(&import, "after-all");
}

#[test]
fn illegal_call_sequences_are_refused() {
    let import = import();
    let inst = import.instantiate_cs("sequence", false, true).unwrap();
    assert_error(inst.do_step(0.0, 0.01, true));
    assert!(messages("sequence")
        .iter()
        .any(|m| m.contains("Illegal call sequence")));
    let mut inst = import
        .instantiate_cs("terminate-early", false, true)
        .unwrap();
    assert_error(Common::terminate(&mut inst));
    let mut inst = import.instantiate_cs("get-early", false, true).unwrap();
    let mut v = [0.0];
    assert_error(inst.get_real(&[vr("energy")], &mut v));
    let mut inst = start(&import, "double-init");
    assert_error(FmiInstance::exit_initialization_mode(&mut inst));
    fresh_instance_works(&import, "after-sequence");
}

fn trajectory(inst: &mut InstanceCS, from: usize, to: usize) -> Vec<f64> {
    let mut out = vec![];
    for k in from..to {
        inst.do_step(k as f64 * 0.01, 0.01, true).unwrap();
        out.push(real(inst, "base.omega"));
        out.push(real(inst, "qd[2]"));
    }
    out
}

#[test]
fn fmu_state_round_trips_and_corruption_is_refused() {
    let import = import();
    let mut inst = start(&import, "state");
    inst.set_real(&[vr("tau_d[1]")], &[0.2]).unwrap();
    trajectory(&mut inst, 0, 195);
    let saved = inst.get_fmu_state().unwrap();
    let first = trajectory(&mut inst, 195, 260);
    inst.set_fmu_state(&saved).ok().unwrap();
    let again = trajectory(&mut inst, 195, 260);
    assert_eq!(
        first, again,
        "restoring a state gives the same trajectory bit for bit"
    );

    let bytes = inst.serialize_fmu_state(&saved).unwrap();
    let mut other = start(&import, "state-copy");
    let restored = other.deserialize_fmu_state(&bytes).unwrap();
    other.set_fmu_state(&restored).ok().unwrap();
    assert_eq!(
        trajectory(&mut other, 195, 260),
        first,
        "a deserialized state resumes identically"
    );

    let mut corrupt = bytes.clone();
    let middle = corrupt.len() / 2;
    corrupt[middle] ^= 0x10;
    let mut victim = start(&import, "state-corrupt");
    assert!(victim.deserialize_fmu_state(&corrupt).is_err());
    assert!(messages("state-corrupt")
        .iter()
        .any(|m| m.contains("checksum") || m.contains("malformed")));
    let mut victim = start(&import, "state-truncated");
    assert!(victim
        .deserialize_fmu_state(&bytes[..bytes.len() - 7])
        .is_err());
    let mut victim = start(&import, "state-random");
    let random: Vec<u8> = (0..bytes.len())
        .map(|i| (i * 2654435761usize % 251) as u8)
        .collect();
    assert!(victim.deserialize_fmu_state(&random).is_err());
    fresh_instance_works(&import, "after-state");
}

#[test]
fn two_instances_stepped_alternately_are_independent() {
    let import = import();
    let solo = {
        let mut a = start(&import, "solo");
        a.set_real(&[vr("tau_d[2]")], &[0.5]).unwrap();
        trajectory(&mut a, 0, 250)
    };
    let mut a = start(&import, "alt-a");
    let mut b = start(&import, "alt-b");
    a.set_real(&[vr("tau_d[2]")], &[0.5]).unwrap();
    b.set_real(&[vr("tau_d[2]")], &[-3.0]).unwrap();
    let mut ta = vec![];
    for k in 0..250 {
        ta.extend(trajectory(&mut a, k, k + 1));
        trajectory(&mut b, k, k + 1);
    }
    assert_eq!(ta, solo);
}
