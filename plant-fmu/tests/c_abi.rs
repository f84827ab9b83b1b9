//! The exported C ABI driven in-process (the same code as the packaged .so): every function in
//! every reachable state, null pointers, non-finite values for every variable, instantiation
//! refusals, and log messages that keep a '%' intact.

mod common;

use common::{capture_logs, messages};
use fmi_sys::fmi2::*;
use std::ffi::CString;
use std::ptr::{null, null_mut};
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::machine::{Call, State};
use vsj_space_manipulator::variables::{Causality, Kind, GUID, VARIABLES};

const OK: fmi2Status = fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2Status_fmi2Error;

fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    }
}

fn instantiate(name: &str) -> fmi2Component {
    capture_logs();
    let functions = callbacks();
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

/// An instance driven into `state`.
fn in_state(name: &str, state: State) -> fmi2Component {
    let c = instantiate(name);
    unsafe {
        match state {
            State::Instantiated => {}
            State::InitializationMode => {
                assert_eq!(fmi2EnterInitializationMode(c), OK);
            }
            State::StepComplete | State::Terminated => {
                assert_eq!(fmi2EnterInitializationMode(c), OK);
                assert_eq!(fmi2ExitInitializationMode(c), OK);
                if state == State::Terminated {
                    assert_eq!(fmi2Terminate(c), OK);
                }
            }
            other => panic!("{other:?} is not reachable by this FMU"),
        }
    }
    c
}

/// Calls `call` with valid arguments; returns its status.
unsafe fn invoke(c: fmi2Component, call: Call) -> fmi2Status {
    let vr = [VARIABLES.iter().find(|v| v.name == "tau_d[1]").unwrap().vr];
    let mut real = [0.0];
    let mut int = [0];
    let mut state: fmi2FMUstate = null_mut();
    let mut size = 0usize;
    let mut status: fmi2Status = 0;
    let mut strings: [fmi2String; 0] = [];
    unsafe {
        match call {
            Call::SetDebugLogging => fmi2SetDebugLogging(c, 1, 0, null()),
            Call::FreeInstance => unreachable!(),
            Call::SetupExperiment => fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            Call::EnterInitializationMode => fmi2EnterInitializationMode(c),
            Call::ExitInitializationMode => fmi2ExitInitializationMode(c),
            Call::Terminate => fmi2Terminate(c),
            Call::Reset => fmi2Reset(c),
            Call::GetReal => fmi2GetReal(c, vr.as_ptr(), 1, real.as_mut_ptr()),
            Call::GetInteger => fmi2GetInteger(c, null(), 0, int.as_mut_ptr()),
            Call::GetBoolean => fmi2GetBoolean(c, null(), 0, int.as_mut_ptr()),
            Call::GetString => fmi2GetString(c, null(), 0, strings.as_mut_ptr()),
            Call::SetReal => fmi2SetReal(c, vr.as_ptr(), 1, [0.1].as_ptr()),
            Call::SetInteger => fmi2SetInteger(c, null(), 0, null()),
            Call::SetBoolean => fmi2SetBoolean(c, null(), 0, null()),
            Call::SetString => fmi2SetString(c, null(), 0, null()),
            Call::GetFmuState => {
                let s = fmi2GetFMUstate(c, &mut state);
                if s == OK {
                    fmi2FreeFMUstate(c, &mut state);
                }
                s
            }
            Call::SetFmuState => fmi2SetFMUstate(c, null_mut()),
            Call::FreeFmuState => fmi2FreeFMUstate(c, &mut state),
            Call::SerializedFmuStateSize => fmi2SerializedFMUstateSize(c, null_mut(), &mut size),
            Call::SerializeFmuState => fmi2SerializeFMUstate(c, null_mut(), null_mut(), 0),
            Call::DeSerializeFmuState => fmi2DeSerializeFMUstate(c, null(), 0, &mut state),
            Call::GetDirectionalDerivative => {
                fmi2GetDirectionalDerivative(c, null(), 0, null(), 0, null(), null_mut())
            }
            Call::SetRealInputDerivatives => {
                fmi2SetRealInputDerivatives(c, null(), 0, null(), null())
            }
            Call::GetRealOutputDerivatives => {
                fmi2GetRealOutputDerivatives(c, null(), 0, null(), null_mut())
            }
            Call::DoStep => fmi2DoStep(c, 0.0, 0.01, 1),
            Call::CancelStep => fmi2CancelStep(c),
            Call::GetStatus => fmi2GetStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut status),
            Call::GetRealStatus => {
                fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, real.as_mut_ptr())
            }
            Call::GetIntegerStatus => {
                fmi2GetIntegerStatus(c, fmi2StatusKind_fmi2DoStepStatus, int.as_mut_ptr())
            }
            Call::GetBooleanStatus => {
                fmi2GetBooleanStatus(c, fmi2StatusKind_fmi2Terminated, int.as_mut_ptr())
            }
            Call::GetStringStatus => {
                fmi2GetStringStatus(c, fmi2StatusKind_fmi2DoStepStatus, strings.as_mut_ptr())
            }
        }
    }
}

const CALLS: [Call; 30] = [
    Call::SetDebugLogging,
    Call::SetupExperiment,
    Call::EnterInitializationMode,
    Call::ExitInitializationMode,
    Call::Terminate,
    Call::Reset,
    Call::GetReal,
    Call::GetInteger,
    Call::GetBoolean,
    Call::GetString,
    Call::SetReal,
    Call::SetInteger,
    Call::SetBoolean,
    Call::SetString,
    Call::GetFmuState,
    Call::SetFmuState,
    Call::FreeFmuState,
    Call::SerializedFmuStateSize,
    Call::SerializeFmuState,
    Call::DeSerializeFmuState,
    Call::GetDirectionalDerivative,
    Call::SetRealInputDerivatives,
    Call::GetRealOutputDerivatives,
    Call::DoStep,
    Call::CancelStep,
    Call::GetStatus,
    Call::GetRealStatus,
    Call::GetIntegerStatus,
    Call::GetBooleanStatus,
    Call::GetStringStatus,
];

#[test]
fn every_function_in_every_wrong_state_is_refused() {
    let states = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::Terminated,
    ];
    for (si, state) in states.into_iter().enumerate() {
        for (ci, call) in CALLS.into_iter().enumerate() {
            let name = format!("seq-{si}-{ci}");
            let c = in_state(&name, state);
            let status = unsafe { invoke(c, call) };
            let illegal = messages(&name)
                .iter()
                .any(|m| m.contains("Illegal call sequence"));
            if call.is_allowed_in(state) {
                assert!(
                    !illegal,
                    "{} in {state:?} is legal: {:?}",
                    call.name(),
                    messages(&name)
                );
            } else {
                assert_eq!(status, ERROR, "{} in {state:?}", call.name());
                assert!(
                    illegal,
                    "{} in {state:?} must log the illegal sequence",
                    call.name()
                );
                // The instance lives on: it can be reset and used again.
                unsafe {
                    assert_eq!(fmi2Reset(c), OK);
                    assert_eq!(fmi2EnterInitializationMode(c), OK);
                    assert_eq!(fmi2ExitInitializationMode(c), OK);
                    assert_eq!(fmi2DoStep(c, 0.0, 0.01, 1), OK);
                }
            }
            unsafe { fmi2FreeInstance(c) };
        }
    }
}

#[test]
fn instantiate_refuses_wrong_guid_type_logger_and_name() {
    capture_logs();
    let functions = callbacks();
    let guid = CString::new(GUID).unwrap();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    unsafe {
        let c = fmi2Instantiate(
            c"bad-guid".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            wrong.as_ptr(),
            null(),
            &functions,
            0,
            0,
        );
        assert!(c.is_null());
        assert!(messages("bad-guid")
            .iter()
            .any(|m| m.contains("wrong GUID")));
        let c = fmi2Instantiate(
            c"bad-type".as_ptr(),
            fmi2Type_fmi2ModelExchange,
            guid.as_ptr(),
            null(),
            &functions,
            0,
            0,
        );
        assert!(c.is_null());
        assert!(messages("bad-type")
            .iter()
            .any(|m| m.contains("Co-Simulation only")));
        let c = fmi2Instantiate(
            c"no-guid".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            null(),
            null(),
            &functions,
            0,
            0,
        );
        assert!(c.is_null());
        let no_logger = fmi2CallbackFunctions {
            logger: None,
            ..callbacks()
        };
        let c = fmi2Instantiate(
            c"no-logger".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            &no_logger,
            0,
            0,
        );
        assert!(c.is_null());
        let c = fmi2Instantiate(
            c"no-functions".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            null(),
            0,
            0,
        );
        assert!(c.is_null());
        let c = fmi2Instantiate(
            c"".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            &functions,
            0,
            0,
        );
        assert!(c.is_null());
        let c = fmi2Instantiate(
            null(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            &functions,
            0,
            0,
        );
        assert!(c.is_null());
        // null components are refused without touching memory
        assert_eq!(fmi2DoStep(null_mut(), 0.0, 0.01, 1), ERROR);
        fmi2FreeInstance(null_mut());
    }
}

#[test]
fn non_finite_values_are_refused_for_every_real_input_and_parameter() {
    for v in VARIABLES
        .iter()
        .filter(|v| v.kind == Kind::Real && v.causality != Causality::Output)
    {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let name = format!("nonfinite-{}-{bad}", v.vr);
            let c = in_state(&name, State::Instantiated);
            let mut before = [0.0];
            unsafe {
                assert_eq!(fmi2EnterInitializationMode(c), OK);
                assert_eq!(fmi2GetReal(c, &v.vr, 1, before.as_mut_ptr()), OK);
                assert_eq!(fmi2SetReal(c, &v.vr, 1, &bad), ERROR, "{} = {bad}", v.name);
                let mut after = [0.0];
                assert_eq!(fmi2GetReal(c, &v.vr, 1, after.as_mut_ptr()), OK);
                assert_eq!(before, after, "{}: a refused value is not applied", v.name);
                fmi2FreeInstance(c);
            }
            assert!(
                messages(&name)
                    .iter()
                    .any(|m| m.contains(v.name) && m.contains("non-finite")),
                "{:?}",
                messages(&name)
            );
        }
    }
}

#[test]
fn a_batch_with_one_bad_value_applies_none() {
    let c = in_state("batch", State::StepComplete);
    let vrs: Vec<u32> = ["tau_d[1]", "tau_d[2]"]
        .iter()
        .map(|n| VARIABLES.iter().find(|v| v.name == *n).unwrap().vr)
        .collect();
    let mut got = [0.0; 2];
    unsafe {
        assert_eq!(
            fmi2SetReal(c, vrs.as_ptr(), 2, [0.5, f64::NAN].as_ptr()),
            ERROR
        );
        assert_eq!(fmi2GetReal(c, vrs.as_ptr(), 2, got.as_mut_ptr()), OK);
        fmi2FreeInstance(c);
    }
    assert_eq!(got, [0.0, 0.0]);
}

#[test]
fn null_array_pointers_are_refused() {
    let vr = [0u32];
    let mut value = [0.0];
    type Call = unsafe fn(fmi2Component, &[u32], &mut [f64]) -> fmi2Status;
    let cases: [(&str, Call); 4] = [
        ("get-null-vr", |c, _, v| unsafe {
            fmi2GetReal(c, null(), 1, v.as_mut_ptr())
        }),
        ("get-null-value", |c, r, _| unsafe {
            fmi2GetReal(c, r.as_ptr(), 1, null_mut())
        }),
        ("set-null-vr", |c, _, v| unsafe {
            fmi2SetReal(c, null(), 1, v.as_ptr())
        }),
        ("set-null-value", |c, r, _| unsafe {
            fmi2SetReal(c, r.as_ptr(), 1, null())
        }),
    ];
    for (name, f) in cases {
        let c = in_state(name, State::StepComplete);
        unsafe {
            assert_eq!(f(c, &vr, &mut value), ERROR, "{name}");
            fmi2FreeInstance(c);
        }
        assert!(
            messages(name)
                .iter()
                .any(|m| m.contains("must not be NULL")),
            "{name}"
        );
    }
    let c = in_state("status-null", State::StepComplete);
    unsafe {
        assert_eq!(
            fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, null_mut()),
            ERROR
        );
        assert_eq!(fmi2GetFMUstate(c, null_mut()), ERROR);
        fmi2FreeInstance(c);
    }
}

#[test]
fn statuses_are_answered() {
    let c = in_state("status", State::StepComplete);
    let (mut t, mut flag) = (0.0, 7);
    unsafe {
        assert_eq!(fmi2DoStep(c, 0.0, 0.25, 1), OK);
        assert_eq!(
            fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t),
            OK
        );
        assert_eq!(
            fmi2GetBooleanStatus(c, fmi2StatusKind_fmi2Terminated, &mut flag),
            OK
        );
        let mut s = 0;
        assert_eq!(
            fmi2GetStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut s),
            fmi2Status_fmi2Discard
        );
        fmi2FreeInstance(c);
    }
    assert_eq!((t, flag), (0.25, 0));
}

#[test]
fn log_messages_keep_percent_signs_literally() {
    let c = in_state("percent", State::StepComplete);
    let category = CString::new("100%s%n%d").unwrap();
    let categories = [category.as_ptr()];
    unsafe {
        assert_eq!(fmi2SetDebugLogging(c, 1, 1, categories.as_ptr()), ERROR);
        fmi2FreeInstance(c);
    }
    assert!(
        messages("percent")
            .iter()
            .any(|m| m.contains("\"100%s%n%d\"")),
        "{:?}",
        messages("percent")
    );
}

#[test]
fn deserializing_garbage_is_refused() {
    let c = in_state("garbage", State::StepComplete);
    let mut state: fmi2FMUstate = null_mut();
    unsafe {
        for len in [0usize, 1, 7, 64, 4096] {
            let bytes: Vec<i8> = (0..len)
                .map(|i| (i as u32).wrapping_mul(2654435761) as i8)
                .collect();
            assert_eq!(
                fmi2DeSerializeFMUstate(c, bytes.as_ptr(), len, &mut state),
                ERROR,
                "{len} bytes"
            );
            assert!(state.is_null());
            assert_eq!(fmi2SetFMUstate(c, null_mut()), ERROR);
            assert_eq!(fmi2Reset(c), OK);
        }
        // A real state serializes only into a buffer of exactly its size.
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        assert_eq!(fmi2GetFMUstate(c, &mut state), OK);
        let mut size = 0;
        assert_eq!(fmi2SerializedFMUstateSize(c, state, &mut size), OK);
        let mut buffer = vec![0i8; size + 1];
        assert_eq!(
            fmi2SerializeFMUstate(c, state, buffer.as_mut_ptr(), size + 1),
            ERROR
        );
        assert_eq!(fmi2Reset(c), OK);
        assert_eq!(
            fmi2SerializeFMUstate(c, state, buffer.as_mut_ptr(), size),
            OK
        );
        let mut copy: fmi2FMUstate = null_mut();
        assert_eq!(
            fmi2DeSerializeFMUstate(c, buffer.as_ptr(), size, &mut copy),
            OK
        );
        assert_eq!(fmi2SetFMUstate(c, copy), OK);
        assert_eq!(
            fmi2DoStep(c, 0.0, 0.01, 1),
            OK,
            "the restored state is StepComplete at t = 0"
        );
        assert_eq!(fmi2FreeFMUstate(c, &mut copy), OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut state), OK);
        assert!(copy.is_null() && state.is_null());
        fmi2FreeInstance(c);
    }
}
