//! The FMI 2.0 Co-Simulation functions, generic over the model. [`export_fmi2!`] exports them
//! under their C names (and checks each against its `fmi2*TYPE` typedef); each is a short call
//! into [`crate::abi::run`] and the safe [`Instance`].

#![allow(non_snake_case, clippy::missing_safety_doc)]

use crate::abi::{self, run, slice, slice_mut, Status};
use crate::instance::{Instance, Refusal};
use crate::logger::Logger;
use crate::machine::Call;
use crate::model::{Model, Type, Value};
use fmi_sys::fmi2::*;

pub unsafe fn instantiate<M: Model>(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    functions: *const fmi2CallbackFunctions,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: a non-null `functions` points to the importer's callback struct.
    let Some(functions) = (unsafe { functions.as_ref() }) else {
        return std::ptr::null_mut();
    };
    abi::instantiate::<M>(
        instanceName,
        fmuGUID,
        |name| {
            functions.logger?;
            Some(Logger::Fmi2 {
                callback: functions.logger,
                environment: functions.componentEnvironment,
                instance_name: crate::logger::c_text(name),
            })
        },
        loggingOn != 0,
        || {
            (fmuType == fmi2Type_fmi2CoSimulation)
                .then_some(())
                .ok_or_else(|| "this FMU supports Co-Simulation only".to_string())
        },
    )
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> Status {
    run::<M>(c, Call::SetDebugLogging, "fmi2SetDebugLogging", |inst| {
        let raw = unsafe { slice(categories, nCategories, "categories") }?;
        let names: Vec<Option<String>> = raw.iter().map(|&p| unsafe { abi::text(p) }).collect();
        inst.set_debug_logging(loggingOn != 0, &names)
    })
}

pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> Status {
    run::<M>(c, Call::SetupExperiment, "fmi2SetupExperiment", |inst| {
        inst.setup_experiment(startTime, (stopTimeDefined != 0).then_some(stopTime))
    })
}

pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> Status {
    run::<M>(
        c,
        Call::EnterInitializationMode,
        "fmi2EnterInitializationMode",
        Instance::enter_initialization_mode,
    )
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> Status {
    run::<M>(
        c,
        Call::ExitInitializationMode,
        "fmi2ExitInitializationMode",
        Instance::exit_initialization_mode,
    )
}

pub unsafe fn terminate<M: Model>(c: fmi2Component) -> Status {
    run::<M>(c, Call::Terminate, "fmi2Terminate", Instance::terminate)
}

pub unsafe fn reset<M: Model>(c: fmi2Component) -> Status {
    run::<M>(c, Call::Reset, "fmi2Reset", Instance::reset)
}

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

pub fn real(v: Value) -> Option<fmi2Real> {
    match v {
        Value::Float64(x) => Some(x),
        _ => None,
    }
}

pub fn integer(v: Value) -> Option<fmi2Integer> {
    match v {
        Value::Int32(i) => Some(i),
        _ => None,
    }
}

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

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    run::<M>(c, Call::GetFmuState, "fmi2GetFMUstate", |inst| unsafe {
        abi::get_state(inst, state)
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> Status {
    run::<M>(c, Call::SetFmuState, "fmi2SetFMUstate", |inst| unsafe {
        abi::set_state(inst, state)
    })
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    run::<M>(c, Call::FreeFmuState, "fmi2FreeFMUstate", |inst| unsafe {
        abi::free_state(inst, state)
    })
}

/// A function of a capability this FMU does not declare.
pub unsafe fn unsupported<M: Model>(c: fmi2Component, name: &str, why: &str) -> Status {
    run::<M>(c, Call::Unsupported, name, |_| {
        Err(Refusal::error(format!("not supported: {why}")))
    })
}

pub unsafe fn do_step<M: Model>(c: fmi2Component, t: fmi2Real, h: fmi2Real) -> Status {
    run::<M>(c, Call::DoStep, "fmi2DoStep", |inst| inst.do_step(t, h))
}

fn not_available(kind: fmi2StatusKind) -> Refusal {
    Refusal::discard(format!(
        "status kind {kind} is not available: this FMU never returns fmi2Pending"
    ))
}

pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> Status {
    run::<M>(c, Call::Status, "fmi2GetRealStatus", |inst| {
        if kind != fmi2StatusKind_fmi2LastSuccessfulTime {
            return Err(not_available(kind));
        }
        *unsafe { abi::out(value, "value") }? = inst.time();
        Ok(())
    })
}

pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> Status {
    run::<M>(c, Call::Status, "fmi2GetBooleanStatus", |_| {
        if kind != fmi2StatusKind_fmi2Terminated {
            return Err(not_available(kind));
        }
        // these models never ask to end the simulation
        *unsafe { abi::out(value, "value") }? = fmi2False as fmi2Boolean;
        Ok(())
    })
}

pub unsafe fn other_status<M: Model>(c: fmi2Component, name: &str, kind: fmi2StatusKind) -> Status {
    run::<M>(c, Call::Status, name, |_| Err(not_available(kind)))
}

/// Exports the FMI 2.0 Co-Simulation API of the model type `$model` from this cdylib.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        mod fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use $crate::fmi2 as k;
            use $crate::machine::Call;
            use $crate::model::Type;
            use $crate::sys::fmi2::*;
            type M = $model;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
                fmi2TypesPlatform.as_ptr() as *const ::std::ffi::c_char
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
                fmi2Version.as_ptr() as *const ::std::ffi::c_char
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                loggingOn: fmi2Boolean,
                nCategories: usize,
                categories: *const fmi2String,
            ) -> fmi2Status {
                unsafe { k::set_debug_logging::<M>(c, loggingOn, nCategories, categories) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                instanceName: fmi2String,
                fmuType: fmi2Type,
                fmuGUID: fmi2String,
                _fmuResourceLocation: fmi2String,
                functions: *const fmi2CallbackFunctions,
                _visible: fmi2Boolean,
                loggingOn: fmi2Boolean,
            ) -> fmi2Component {
                unsafe { k::instantiate::<M>(instanceName, fmuType, fmuGUID, functions, loggingOn) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                $crate::abi::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                _toleranceDefined: fmi2Boolean,
                _tolerance: fmi2Real,
                startTime: fmi2Real,
                stopTimeDefined: fmi2Boolean,
                stopTime: fmi2Real,
            ) -> fmi2Status {
                unsafe { k::setup_experiment::<M>(c, startTime, stopTimeDefined, stopTime) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                k::enter_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                k::exit_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                k::terminate::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                k::reset::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { k::get::<M, _>(c, "fmi2GetReal", vr, nvr, value, Type::Float64, k::real) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2Integer,
            ) -> fmi2Status {
                unsafe {
                    k::get::<M, _>(c, "fmi2GetInteger", vr, nvr, value, Type::Int32, k::integer)
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe {
                    k::get::<M, _>(
                        c,
                        "fmi2GetBoolean",
                        vr,
                        nvr,
                        value,
                        Type::Boolean,
                        k::boolean,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2String,
            ) -> fmi2Status {
                unsafe { k::get_strings::<M>(c, vr, nvr, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2Real,
            ) -> fmi2Status {
                unsafe {
                    k::set::<M, _>(
                        c,
                        "fmi2SetReal",
                        vr,
                        nvr,
                        value,
                        $crate::model::Value::Float64,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2Integer,
            ) -> fmi2Status {
                unsafe {
                    k::set::<M, _>(
                        c,
                        "fmi2SetInteger",
                        vr,
                        nvr,
                        value,
                        $crate::model::Value::Int32,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2Boolean,
            ) -> fmi2Status {
                unsafe {
                    k::set::<M, _>(c, "fmi2SetBoolean", vr, nvr, value, |b: fmi2Boolean| {
                        $crate::model::Value::Boolean(b != 0)
                    })
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2String,
            ) -> fmi2Status {
                unsafe { k::set_strings::<M>(c, vr, nvr, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: fmi2Component,
                state: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { k::get_fmu_state::<M>(c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: fmi2Component,
                state: fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { k::set_fmu_state::<M>(c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: fmi2Component,
                state: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { k::free_fmu_state::<M>(c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                _state: fmi2FMUstate,
                _size: *mut usize,
            ) -> fmi2Status {
                k::unsupported::<M>(
                    c,
                    "fmi2SerializedFMUstateSize",
                    "canSerializeFMUstate is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                _state: fmi2FMUstate,
                _serializedState: *mut fmi2Byte,
                _size: usize,
            ) -> fmi2Status {
                k::unsupported::<M>(
                    c,
                    "fmi2SerializeFMUstate",
                    "canSerializeFMUstate is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                _serializedState: *const fmi2Byte,
                _size: usize,
                _state: *mut fmi2FMUstate,
            ) -> fmi2Status {
                k::unsupported::<M>(
                    c,
                    "fmi2DeSerializeFMUstate",
                    "canSerializeFMUstate is not true",
                )
            }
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
                k::unsupported::<M>(
                    c,
                    "fmi2GetDirectionalDerivative",
                    "providesDirectionalDerivative is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _nvr: usize,
                _order: *const fmi2Integer,
                _value: *const fmi2Real,
            ) -> fmi2Status {
                k::unsupported::<M>(
                    c,
                    "fmi2SetRealInputDerivatives",
                    "canInterpolateInputs is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _nvr: usize,
                _order: *const fmi2Integer,
                _value: *mut fmi2Real,
            ) -> fmi2Status {
                k::unsupported::<M>(
                    c,
                    "fmi2GetRealOutputDerivatives",
                    "maxOutputDerivativeOrder is 0",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                currentCommunicationPoint: fmi2Real,
                communicationStepSize: fmi2Real,
                _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
            ) -> fmi2Status {
                k::do_step::<M>(c, currentCommunicationPoint, communicationStepSize)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                k::unsupported::<M>(c, "fmi2CancelStep", "no step runs asynchronously")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                s: fmi2StatusKind,
                _value: *mut fmi2Status,
            ) -> fmi2Status {
                k::other_status::<M>(c, "fmi2GetStatus", s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                s: fmi2StatusKind,
                value: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { k::get_real_status::<M>(c, s, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                s: fmi2StatusKind,
                _value: *mut fmi2Integer,
            ) -> fmi2Status {
                k::other_status::<M>(c, "fmi2GetIntegerStatus", s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                s: fmi2StatusKind,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { k::get_boolean_status::<M>(c, s, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                s: fmi2StatusKind,
                _value: *mut fmi2String,
            ) -> fmi2Status {
                k::other_status::<M>(c, "fmi2GetStringStatus", s)
            }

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
        }
    };
}
