//! The exported FMI 2.0 C functions. Each is a thin shell: check the pointer, check the state
//! table, run the safe method inside `catch_unwind`, log a refusal. No panic crosses the ABI.
//! Every function is also assigned to its `fmi2*TYPE` typedef below, so the compiler checks
//! each signature against the standard's headers.
//!
//! This module holds what every function shares (finding the instance, `run`, borrowing the
//! C arrays); the functions themselves are grouped as in the standard: `lifecycle` (inquiry,
//! logging, creation, initialization, termination, reset), `variables` (getters and setters),
//! `saved_state` (FMU states and their serialization) and `co_simulation` (the step, the status
//! inquiries and the refused derivatives).
//!
//! # Safety
//!
//! Every function takes its arguments as FMI 2.0 defines them, and the master keeps that
//! contract: `c` is null or an instance from fmi2Instantiate that is not yet freed, and each
//! non-null array pointer points to as many elements as its count says. Null pointers are
//! refused; stale or foreign instances and FMU states are told apart by their magic numbers (best
//! effort) and refused; an FMU state is only freed or overwritten by the instance that saved it.

#![allow(non_snake_case, non_upper_case_globals, clippy::missing_safety_doc)]

mod co_simulation;
mod lifecycle;
mod saved_state;
mod variables;

pub use co_simulation::*;
pub use lifecycle::*;
pub use saved_state::*;
pub use variables::*;

use crate::instance::{Instance, Outcome, Refusal, INSTANCE_MAGIC};
use crate::logger::Severity;
use crate::machine::{Call, State};
use fmi_sys::fmi2::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

const OK: fmi2Status = fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// # Safety
/// `c` is null or a pointer returned by `fmi2Instantiate` and not yet freed.
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    if c.is_null() {
        return None;
    }
    let inst = unsafe { &mut *(c as *mut Instance) };
    (inst.magic == INSTANCE_MAGIC).then_some(inst)
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `body` for a legal call on a live instance; refusals are logged and, as in the
/// Reference-FMUs, an error leaves the instance Terminated.
fn run(c: fmi2Component, call: Call, body: impl FnOnce(&mut Instance) -> Outcome) -> fmi2Status {
    // SAFETY: the master passes the component it got from fmi2Instantiate (or null).
    let Some(inst) = (unsafe { instance(c) }) else {
        return ERROR;
    };
    if !call.is_allowed_in(inst.state) {
        inst.log(
            Severity::Error,
            &format!(
                "{}: Illegal call sequence (the instance is in state {:?})",
                call.name(),
                inst.state
            ),
        );
        inst.state = State::Terminated;
        return ERROR;
    }
    let result = catch_unwind(AssertUnwindSafe(|| body(&mut *inst)));
    match result {
        Ok(Ok(())) => OK,
        Ok(Err(Refusal { severity, message })) => {
            inst.log(severity, &format!("{}: {message}", call.name()));
            if severity == Severity::Error {
                inst.state = State::Terminated;
            }
            severity.status()
        }
        Err(panic) => {
            inst.log(
                Severity::Error,
                &format!("{}: internal error: {}", call.name(), panic_text(&*panic)),
            );
            inst.state = State::Terminated;
            ERROR
        }
    }
}

/// Borrows `n` elements at `p`; a null pointer is only allowed when `n == 0`.
///
/// # Safety
/// When non-null, `p` points to `n` valid elements.
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Outcome<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Refusal::error(format!("argument {what} must not be NULL")));
    }
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// As [`slice`], for writable memory.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Outcome<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Refusal::error(format!("argument {what} must not be NULL")));
    }
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn out_ptr<'a, T>(p: *mut T, what: &str) -> Outcome<&'a mut T> {
    // SAFETY: non-null pointers from the master point to writable storage of type T.
    unsafe { p.as_mut() }.ok_or_else(|| Refusal::error(format!("argument {what} must not be NULL")))
}

// ---------------------------------------------------------------------------------------------
// Compile-time signature checks against the standard's typedefs.

const _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
const _: fmi2GetVersionTYPE = Some(fmi2GetVersion);
const _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
const _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
const _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
const _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
const _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
const _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
const _: fmi2TerminateTYPE = Some(fmi2Terminate);
const _: fmi2ResetTYPE = Some(fmi2Reset);
const _: fmi2GetRealTYPE = Some(fmi2GetReal);
const _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
const _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
const _: fmi2GetStringTYPE = Some(fmi2GetString);
const _: fmi2SetRealTYPE = Some(fmi2SetReal);
const _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
const _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
const _: fmi2SetStringTYPE = Some(fmi2SetString);
const _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
const _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
const _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
const _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
const _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
const _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
const _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
const _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
const _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
const _: fmi2DoStepTYPE = Some(fmi2DoStep);
const _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
const _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
const _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
const _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
const _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
const _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
