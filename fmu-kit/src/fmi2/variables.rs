//! fmi2Get* and fmi2Set*: Real, Integer and Boolean through one generic getter and setter, String
//! on its own (the texts must outlive the call), and the conversions from a [`Value`] to each C
//! type.

use crate::abi::{self, run, slice, slice_mut, Status};
use crate::instance::Refusal;
use crate::machine::Call;
use crate::model::{Model, Type, Value};
use fmi_sys::fmi2::*;

/// fmi2GetReal, fmi2GetInteger, fmi2GetBoolean: `vr[i]` of type `ty` into `value[i]`.
pub unsafe fn get<M: Model, T>(
    c: fmi2Component,
    name: &str,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut T,
    ty: Type,
    convert: impl Fn(Value) -> Option<T>,
) -> Status {
    run::<M>(c, Call::Get, name, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        abi::get_values(inst, vrs, values, ty, convert)
    })
}

/// fmi2SetReal, fmi2SetInteger, fmi2SetBoolean.
pub unsafe fn set<M: Model, T: Copy>(
    c: fmi2Component,
    name: &str,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
    convert: impl Fn(T) -> Value,
) -> Status {
    run::<M>(c, Call::Set, name, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        abi::set_values(inst, vrs, values, convert)
    })
}

/// A Real's C value (`None` for any other type).
pub fn real(v: Value) -> Option<fmi2Real> {
    match v {
        Value::Float64(x) => Some(x),
        _ => None,
    }
}

/// An Integer's C value (`None` for any other type).
pub fn integer(v: Value) -> Option<fmi2Integer> {
    match v {
        Value::Int32(i) => Some(i),
        _ => None,
    }
}

/// A Boolean's C value, fmi2True or fmi2False (`None` for any other type).
pub fn boolean(v: Value) -> Option<fmi2Boolean> {
    match v {
        Value::Boolean(b) => Some(b as fmi2Boolean),
        _ => None,
    }
}

/// fmi2GetString: the texts stay valid until the next fmi2GetString on this instance.
pub unsafe fn get_strings<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> Status {
    run::<M>(c, Call::Get, "fmi2GetString", |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        let mut texts = Vec::with_capacity(vrs.len());
        for vr in vrs {
            let text = inst.get_string(*vr)?;
            texts.push(std::ffi::CString::new(text).map_err(|_| {
                Refusal::error(format!("value reference {vr}: the text holds a NUL byte"))
            })?);
        }
        for (slot, text) in values.iter_mut().zip(&texts) {
            *slot = text.as_ptr();
        }
        inst.returned_strings = texts;
        Ok(())
    })
}

/// fmi2SetString.
pub unsafe fn set_strings<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> Status {
    run::<M>(c, Call::Set, "fmi2SetString", |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        for (vr, &text) in vrs.iter().zip(values) {
            if text.is_null() {
                return Err(Refusal::error(format!(
                    "value reference {vr}: a String value must not be NULL"
                )));
            }
            // SAFETY: the master passes NUL-terminated strings.
            let text = unsafe { std::ffi::CStr::from_ptr(text) };
            let text = text.to_str().map_err(|_| {
                Refusal::error(format!("value reference {vr}: the text is not UTF-8"))
            })?;
            inst.set_string(*vr, text)?;
        }
        Ok(())
    })
}
