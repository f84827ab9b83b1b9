//! fmi3Get* and fmi3Set*: the scalar getters and setters of the types the models have, the refusal
//! of the types they do not have, and the conversions from a [`Value`] to each C type.

use crate::abi::{self, run, slice, slice_mut, Status};
use crate::instance::Refusal;
use crate::machine::Call;
use crate::model::{Model, Type, Value};
use fmi_sys::fmi3::*;

fn scalars(nvr: usize, nValues: usize) -> Result<(), Refusal> {
    if nValues != nvr {
        return Err(Refusal::error(format!(
            "nValues = {nValues}, but this FMU has scalar variables only, so it must equal \
             nValueReferences = {nvr}"
        )));
    }
    Ok(())
}

/// fmi3Get{Float64,Int32,UInt64,Boolean}: `vrs[i]` of type `ty` into `values[i]`.
pub unsafe fn get<M: Model, T>(
    c: fmi3Instance,
    name: &str,
    vrs: *const fmi3ValueReference,
    nvr: usize,
    values: *mut T,
    nValues: usize,
    ty: Type,
    convert: impl Fn(Value) -> Option<T>,
) -> Status {
    run::<M>(c, Call::Get, name, |inst| {
        scalars(nvr, nValues)?;
        let vrs = unsafe { slice(vrs, nvr, "valueReferences") }?;
        let values = unsafe { slice_mut(values, nValues, "values") }?;
        abi::get_values(inst, vrs, values, ty, convert)
    })
}

/// fmi3Set{Float64,Int32,UInt64,Boolean}.
pub unsafe fn set<M: Model, T: Copy>(
    c: fmi3Instance,
    name: &str,
    vrs: *const fmi3ValueReference,
    nvr: usize,
    values: *const T,
    nValues: usize,
    convert: impl Fn(T) -> Value,
) -> Status {
    run::<M>(c, Call::Set, name, |inst| {
        scalars(nvr, nValues)?;
        let vrs = unsafe { slice(vrs, nvr, "valueReferences") }?;
        let values = unsafe { slice(values, nValues, "values") }?;
        abi::set_values(inst, vrs, values, convert)
    })
}

/// A getter or setter of a type these models have no variable of.
pub unsafe fn no_such_type<M: Model>(
    c: fmi3Instance,
    name: &str,
    call: Call,
    vrs: *const fmi3ValueReference,
    nvr: usize,
    type_label: &str,
) -> Status {
    run::<M>(c, call, name, |_| {
        let vrs = unsafe { slice(vrs, nvr, "valueReferences") }?;
        abi::no_such_type::<M>(vrs, type_label)
    })
}

/// A Float64's C value (`None` for any other type).
pub fn float64(v: Value) -> Option<fmi3Float64> {
    match v {
        Value::Float64(x) => Some(x),
        _ => None,
    }
}

/// An Int32's C value (`None` for any other type).
pub fn int32(v: Value) -> Option<fmi3Int32> {
    match v {
        Value::Int32(i) => Some(i),
        _ => None,
    }
}

/// A UInt64's C value (`None` for any other type).
pub fn uint64(v: Value) -> Option<fmi3UInt64> {
    match v {
        Value::UInt64(u) => Some(u),
        _ => None,
    }
}

/// FMI 3.0 reads and writes enumerations as Int64 (these models have no other Int64 variable).
pub fn enumeration(v: Value) -> Option<fmi3Int64> {
    match v {
        Value::Enumeration(i) => Some(i),
        _ => None,
    }
}

/// A Boolean's C value (`None` for any other type).
pub fn boolean(v: Value) -> Option<fmi3Boolean> {
    match v {
        Value::Boolean(b) => Some(b),
        _ => None,
    }
}
