//! Co-Simulation: the step, the status inquiries, and the derivatives this FMU does not provide
//! (directional derivatives, input and output derivatives).

use super::{out_ptr, run};
use crate::instance::{Outcome, Refusal};
use crate::machine::Call;
use fmi_sys::fmi2::*;

/// Refused: `providesDirectionalDerivative` is false.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    run(c, Call::GetDirectionalDerivative, |_| {
        Err(Refusal::error(
            "directional derivatives are not provided (providesDirectionalDerivative=false)",
        ))
    })
}

/// Refused: `canInterpolateInputs` is false.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    run(c, Call::SetRealInputDerivatives, |_| {
        Err(Refusal::error(
            "inputs cannot be interpolated (canInterpolateInputs=false)",
        ))
    })
}

/// Refused: `maxOutputDerivativeOrder` is 0.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    run(c, Call::GetRealOutputDerivatives, |_| {
        Err(Refusal::error(
            "output derivatives are not provided (maxOutputDerivativeOrder=0)",
        ))
    })
}

/// Advances the plant from `currentCommunicationPoint` by `communicationStepSize` (s), with the
/// inputs set so far; it returns once the step is done.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    run(c, Call::DoStep, |inst| {
        inst.do_step(currentCommunicationPoint, communicationStepSize)
    })
}

/// Refused: no step runs asynchronously.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    run(c, Call::CancelStep, |_| {
        Err(Refusal::error("no asynchronous step is in progress"))
    })
}

fn status_kind_name(s: fmi2StatusKind) -> String {
    match s {
        fmi2StatusKind_fmi2DoStepStatus => "fmi2DoStepStatus".into(),
        fmi2StatusKind_fmi2PendingStatus => "fmi2PendingStatus".into(),
        fmi2StatusKind_fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime".into(),
        fmi2StatusKind_fmi2Terminated => "fmi2Terminated".into(),
        other => format!("unknown status kind {other}"),
    }
}

fn not_available(s: fmi2StatusKind) -> Outcome {
    Err(Refusal::discard(format!(
        "{} is not available: this FMU never returns fmi2Pending",
        status_kind_name(s)
    )))
}

/// Discarded: this FMU never returns fmi2Pending, so no status kind applies.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Status,
) -> fmi2Status {
    run(c, Call::GetStatus, |_| not_available(s))
}

/// fmi2LastSuccessfulTime: the plant's time (s); every other kind is discarded.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    run(c, Call::GetRealStatus, |inst| {
        if s != fmi2StatusKind_fmi2LastSuccessfulTime {
            return not_available(s);
        }
        *out_ptr(value, "value")? = inst.last_successful_time();
        Ok(())
    })
}

/// Discarded: no Integer status kind applies to this FMU.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    run(c, Call::GetIntegerStatus, |_| not_available(s))
}

/// fmi2Terminated: whether the plant asks to end the simulation; every other kind is
/// discarded.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    run(c, Call::GetBooleanStatus, |inst| {
        if s != fmi2StatusKind_fmi2Terminated {
            return not_available(s);
        }
        *out_ptr(value, "value")? = inst.terminate_simulation() as fmi2Boolean;
        Ok(())
    })
}

/// Discarded: no String status kind applies to this FMU.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    run(c, Call::GetStringStatus, |_| not_available(s))
}
