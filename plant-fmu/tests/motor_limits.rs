//! The adjustment motors' peak torque `joint[i].tau_r_max` through the C ABI: a non-positive or
//! non-finite limit is refused at initialization with fmi2Error and a log line naming it (and the
//! instance works again after a reset); a torque beyond the limit is saturated there and logged
//! once per instance and joint; and a state saved by the FMU before the stop modes (format
//! version 1) is refused with a clear error, never misread.

mod common;

use common::{capture_logs, messages};
use fmi_sys::fmi2::*;
use std::ffi::CString;
use std::ptr::{null, null_mut};
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::variables::{GUID, VARIABLES};

const OK: fmi2Status = fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2Status_fmi2Error;

fn vr(name: &str) -> fmi2ValueReference {
    VARIABLES.iter().find(|v| v.name == name).unwrap().vr
}

fn instantiate(name: &str) -> fmi2Component {
    capture_logs();
    let functions = fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    };
    let name = CString::new(name).unwrap();
    let guid = CString::new(GUID).unwrap();
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            &functions,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    c
}

unsafe fn set(c: fmi2Component, name: &str, value: f64) -> fmi2Status {
    unsafe { fmi2SetReal(c, [vr(name)].as_ptr(), 1, [value].as_ptr()) }
}

unsafe fn get(c: fmi2Component, name: &str) -> f64 {
    let mut value = [0.0];
    unsafe {
        assert_eq!(
            fmi2GetReal(c, [vr(name)].as_ptr(), 1, value.as_mut_ptr()),
            OK
        );
    }
    value[0]
}

#[test]
fn non_positive_or_non_finite_limits_are_refused_by_name() {
    for (i, bad) in [0.0, -20.0].into_iter().enumerate() {
        let name = format!("bad-limit-{i}");
        let c = instantiate(&name);
        unsafe {
            assert_eq!(fmi2EnterInitializationMode(c), OK);
            assert_eq!(set(c, "joint[2].tau_r_max", bad), OK);
            assert_eq!(fmi2ExitInitializationMode(c), ERROR);
            let log = messages(&name).join("\n");
            assert!(log.contains("joint[2].tau_r_max"), "{log}");
            // Nothing is lost: after a reset the instance initializes and steps.
            assert_eq!(fmi2Reset(c), OK);
            assert_eq!(fmi2EnterInitializationMode(c), OK);
            assert_eq!(fmi2ExitInitializationMode(c), OK);
            assert_eq!(fmi2DoStep(c, 0.0, 0.01, 1), OK);
            fmi2FreeInstance(c);
        }
    }
    for bad in [f64::NAN, f64::INFINITY] {
        let c = instantiate("non-finite-limit");
        unsafe {
            assert_eq!(set(c, "joint[1].tau_r_max", bad), ERROR);
            let log = messages("non-finite-limit").join("\n");
            assert!(log.contains("joint[1].tau_r_max"), "{log}");
            fmi2FreeInstance(c);
        }
    }
}

/// With a 20 N m peak, a -50 N m command moves the motor exactly as a -20 N m one does, and the
/// saturation is logged once per joint however often it recurs.
#[test]
fn a_torque_beyond_the_limit_is_saturated_and_logged_once() {
    let run = |name: &str, tau: f64| unsafe {
        let c = instantiate(name);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(set(c, "joint[1].tau_r_max", 20.0), OK);
        assert_eq!(set(c, "joint[2].tau_r_max", 20.0), OK);
        assert_eq!(set(c, "init.k[1]", 1500.0), OK);
        assert_eq!(set(c, "init.k[2]", 1500.0), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let mut trace = Vec::new();
        for k in 0..30 {
            assert_eq!(set(c, "tau_r[1]", tau), OK);
            assert_eq!(set(c, "tau_r[2]", -tau), OK);
            assert_eq!(fmi2DoStep(c, k as f64 * 0.01, 0.01, 1), OK);
            trace.push((get(c, "theta_r[1]"), get(c, "theta_r[2]")));
        }
        fmi2FreeInstance(c);
        trace
    };
    let saturated = run("saturated", -50.0);
    let at_limit = run("at-limit", -20.0);
    assert_eq!(saturated, at_limit);
    assert!(
        saturated.last().unwrap().0 < saturated[0].0,
        "the motor moves"
    );
    let log = messages("saturated");
    for joint in [1, 2] {
        let lines: Vec<_> = log
            .iter()
            .filter(|m| m.contains(&format!("tau_r[{joint}]")) && m.contains("saturated"))
            .collect();
        assert_eq!(lines.len(), 1, "joint {joint}: {log:?}");
        assert!(lines[0].contains(&format!("joint[{joint}].tau_r_max")));
    }
    assert!(
        !messages("at-limit").iter().any(|m| m.contains("saturated")),
        "a torque at the limit is not beyond it"
    );
}

/// `tests/data/fmu-state-v1.bin` was serialized by the FMU of commit c9d03e2 (format version 1,
/// before the stop modes) after ten 0.01 s steps, with fmpy.
#[test]
fn a_version_1_state_is_refused_with_a_clear_error() {
    let bytes = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fmu-state-v1.bin"),
    )
    .unwrap();
    assert_eq!(&bytes[..12], b"VSJSTATE\x01\0\0\0");
    let c = instantiate("old-state");
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let mut state: fmi2FMUstate = null_mut();
        let status = fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut state);
        assert_eq!(status, ERROR);
        assert!(state.is_null());
        let log = messages("old-state").join("\n");
        assert!(
            log.contains("version 1") && log.contains("older build"),
            "{log}"
        );
        assert_eq!(fmi2Reset(c), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.01, 1), OK);
        fmi2FreeInstance(c);
    }
}
