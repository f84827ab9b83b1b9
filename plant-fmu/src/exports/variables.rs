//! Getters and setters: Real, Integer and Boolean through the variable table; String refused
//! (this FMU has no String variable).

use super::{run, slice, slice_mut};
use crate::instance::Refusal;
use crate::machine::Call;
use fmi_sys::fmi2::*;

/// Reads the Real variables `vr[0..nvr]` into `value`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    run(c, Call::GetReal, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        inst.get_real(vrs, values)
    })
}

/// Reads the Integer variables `vr[0..nvr]` into `value`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    run(c, Call::GetInteger, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        inst.get_integer(vrs, values)
    })
}

/// Reads the Boolean variables `vr[0..nvr]` into `value`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    run(c, Call::GetBoolean, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        let mut flags = vec![false; nvr];
        inst.get_boolean(vrs, &mut flags)?;
        for (out, flag) in values.iter_mut().zip(flags) {
            *out = flag as fmi2Boolean;
        }
        Ok(())
    })
}

/// Refuses any value reference: this FMU has no String variable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    run(c, Call::GetString, |_| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        unsafe { slice_mut(value, nvr, "value") }?;
        match vrs.first() {
            Some(vr) => Err(Refusal::error(format!(
                "value reference {vr} is not a String variable (this FMU has none)"
            ))),
            None => Ok(()),
        }
    })
}

/// Sets the Real parameters or inputs `vr[0..nvr]`; all values are checked before any is set.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    run(c, Call::SetReal, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        inst.set_real(vrs, values)
    })
}

/// Sets the Integer parameters `vr[0..nvr]`, all or none.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    run(c, Call::SetInteger, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        inst.set_integer(vrs, values)
    })
}

/// Sets the Boolean inputs `vr[0..nvr]`, all or none.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    run(c, Call::SetBoolean, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        let flags: Vec<bool> = values.iter().map(|&v| v != 0).collect();
        inst.set_boolean(vrs, &flags)
    })
}

/// Refuses any value reference: this FMU has no String variable.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    run(c, Call::SetString, |_| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        unsafe { slice(value, nvr, "value") }?;
        match vrs.first() {
            Some(vr) => Err(Refusal::error(format!(
                "value reference {vr} is not a String variable (this FMU has none)"
            ))),
            None => Ok(()),
        }
    })
}
