//! The FMI 3.0 Co-Simulation functions, generic over the model, without event mode, early return,
//! intermediate update or clocks. [`export_fmi3!`] exports every function of `fmi3Functions.h`
//! (those of Model Exchange and Scheduled Execution refuse) and checks each against its
//! `fmi3*TYPE` typedef.

#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]

use crate::abi::{self, run, slice, slice_mut, Status};
use crate::instance::{Instance, Refusal};
use crate::logger::{Logger, Severity};
use crate::machine::Call;
use crate::model::{Model, Type, Value};
use fmi_sys::fmi3::*;

pub unsafe fn instantiate_co_simulation<M: Model>(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    loggingOn: fmi3Boolean,
    eventModeUsed: fmi3Boolean,
    nRequiredIntermediateVariables: usize,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    abi::instantiate::<M>(
        instanceName,
        instantiationToken,
        |_| {
            Some(Logger::Fmi3 {
                callback: logMessage,
                environment: instanceEnvironment,
            })
        },
        loggingOn,
        || {
            if eventModeUsed {
                return Err("eventModeUsed must be false: this FMU has no event mode \
                            (hasEventMode=\"false\")"
                    .into());
            }
            if nRequiredIntermediateVariables > 0 {
                return Err("no variable has intermediateUpdate=\"true\": \
                            requiredIntermediateVariables must be empty"
                    .into());
            }
            Ok(())
        },
    )
}

/// Model Exchange and Scheduled Execution: there is no instance to log through, so the message
/// goes to the callback directly.
pub fn refuse_interface(logMessage: fmi3LogMessageCallback, env: fmi3InstanceEnvironment) {
    let _ = std::panic::catch_unwind(|| {
        Logger::Fmi3 {
            callback: logMessage,
            environment: env,
        }
        .log(
            Severity::Error,
            "logStatusError",
            "this FMU supports Co-Simulation only",
        )
    });
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi3Instance,
    loggingOn: fmi3Boolean,
    nCategories: usize,
    categories: *const fmi3String,
) -> Status {
    run::<M>(c, Call::SetDebugLogging, "fmi3SetDebugLogging", |inst| {
        let raw = unsafe { slice(categories, nCategories, "categories") }?;
        let names: Vec<Option<String>> = raw.iter().map(|&p| unsafe { abi::text(p) }).collect();
        inst.set_debug_logging(loggingOn, &names)
    })
}

pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    startTime: fmi3Float64,
    stopTimeDefined: fmi3Boolean,
    stopTime: fmi3Float64,
) -> Status {
    run::<M>(
        c,
        Call::EnterInitializationMode,
        "fmi3EnterInitializationMode",
        |inst| {
            inst.setup_experiment(startTime, stopTimeDefined.then_some(stopTime))?;
            inst.enter_initialization_mode()
        },
    )
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> Status {
    run::<M>(
        c,
        Call::ExitInitializationMode,
        "fmi3ExitInitializationMode",
        Instance::exit_initialization_mode,
    )
}

pub unsafe fn terminate<M: Model>(c: fmi3Instance) -> Status {
    run::<M>(c, Call::Terminate, "fmi3Terminate", Instance::terminate)
}

pub unsafe fn reset<M: Model>(c: fmi3Instance) -> Status {
    run::<M>(c, Call::Reset, "fmi3Reset", Instance::reset)
}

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

pub fn float64(v: Value) -> Option<fmi3Float64> {
    match v {
        Value::Float64(x) => Some(x),
        _ => None,
    }
}

pub fn int32(v: Value) -> Option<fmi3Int32> {
    match v {
        Value::Int32(i) => Some(i),
        _ => None,
    }
}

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

pub fn boolean(v: Value) -> Option<fmi3Boolean> {
    match v {
        Value::Boolean(b) => Some(b),
        _ => None,
    }
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> Status {
    run::<M>(c, Call::GetFmuState, "fmi3GetFMUState", |inst| unsafe {
        abi::get_state(inst, state)
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi3Instance, state: fmi3FMUState) -> Status {
    run::<M>(c, Call::SetFmuState, "fmi3SetFMUState", |inst| unsafe {
        abi::set_state(inst, state)
    })
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> Status {
    run::<M>(c, Call::FreeFmuState, "fmi3FreeFMUState", |inst| unsafe {
        abi::free_state(inst, state)
    })
}

pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: fmi3Float64,
    h: fmi3Float64,
    eventHandlingNeeded: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    earlyReturn: *mut fmi3Boolean,
    lastSuccessfulTime: *mut fmi3Float64,
) -> Status {
    run::<M>(c, Call::DoStep, "fmi3DoStep", |inst| {
        let event = unsafe { abi::out(eventHandlingNeeded, "eventHandlingNeeded") }?;
        let terminate = unsafe { abi::out(terminateSimulation, "terminateSimulation") }?;
        let early = unsafe { abi::out(earlyReturn, "earlyReturn") }?;
        let last = unsafe { abi::out(lastSuccessfulTime, "lastSuccessfulTime") }?;
        let stepped = inst.do_step(t, h);
        *event = false;
        *terminate = false;
        *early = false;
        *last = inst.time();
        stepped
    })
}

/// A function of a capability or interface this FMU does not declare.
pub unsafe fn unsupported<M: Model>(c: fmi3Instance, name: &str, why: &str) -> Status {
    run::<M>(c, Call::Unsupported, name, |_| {
        Err(Refusal::error(format!("not supported: {why}")))
    })
}

/// Exports the FMI 3.0 API of the model type `$model` (Co-Simulation) from this cdylib.
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        mod fmi3_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
            use $crate::fmi3 as k;
            use $crate::machine::Call;
            use $crate::model::{Type, Value};
            use $crate::sys::fmi3::*;
            type M = $model;

            /// Getters and setters of a type the model has no variable of.
            macro_rules! absent_type {
                ($get:ident, $set:ident, $t:ty, $label:literal) => {
                    #[no_mangle]
                    pub unsafe extern "C" fn $get(
                        c: fmi3Instance,
                        vrs: *const fmi3ValueReference,
                        nvr: usize,
                        _values: *mut $t,
                        _nValues: usize,
                    ) -> fmi3Status {
                        unsafe {
                            k::no_such_type::<M>(c, stringify!($get), Call::Get, vrs, nvr, $label)
                        }
                    }
                    #[no_mangle]
                    pub unsafe extern "C" fn $set(
                        c: fmi3Instance,
                        vrs: *const fmi3ValueReference,
                        nvr: usize,
                        _values: *const $t,
                        _nValues: usize,
                    ) -> fmi3Status {
                        unsafe {
                            k::no_such_type::<M>(c, stringify!($set), Call::Set, vrs, nvr, $label)
                        }
                    }
                };
            }

            /// Functions taking only the instance that this FMU refuses.
            macro_rules! refuse {
                ($name:ident, $why:literal) => {
                    #[no_mangle]
                    pub unsafe extern "C" fn $name(c: fmi3Instance) -> fmi3Status {
                        k::unsupported::<M>(c, stringify!($name), $why)
                    }
                };
            }

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const ::std::ffi::c_char {
                fmi3Version.as_ptr() as *const ::std::ffi::c_char
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                loggingOn: fmi3Boolean,
                nCategories: usize,
                categories: *const fmi3String,
            ) -> fmi3Status {
                unsafe { k::set_debug_logging::<M>(c, loggingOn, nCategories, categories) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                _instanceName: fmi3String,
                _instantiationToken: fmi3String,
                _resourcePath: fmi3String,
                _visible: fmi3Boolean,
                _loggingOn: fmi3Boolean,
                instanceEnvironment: fmi3InstanceEnvironment,
                logMessage: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                k::refuse_interface(logMessage, instanceEnvironment);
                ::std::ptr::null_mut()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                instanceName: fmi3String,
                instantiationToken: fmi3String,
                _resourcePath: fmi3String,
                _visible: fmi3Boolean,
                loggingOn: fmi3Boolean,
                eventModeUsed: fmi3Boolean,
                _earlyReturnAllowed: fmi3Boolean,
                _requiredIntermediateVariables: *const fmi3ValueReference,
                nRequiredIntermediateVariables: usize,
                instanceEnvironment: fmi3InstanceEnvironment,
                logMessage: fmi3LogMessageCallback,
                _intermediateUpdate: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                unsafe {
                    k::instantiate_co_simulation::<M>(
                        instanceName,
                        instantiationToken,
                        loggingOn,
                        eventModeUsed,
                        nRequiredIntermediateVariables,
                        instanceEnvironment,
                        logMessage,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _instanceName: fmi3String,
                _instantiationToken: fmi3String,
                _resourcePath: fmi3String,
                _visible: fmi3Boolean,
                _loggingOn: fmi3Boolean,
                instanceEnvironment: fmi3InstanceEnvironment,
                logMessage: fmi3LogMessageCallback,
                _clockUpdate: fmi3ClockUpdateCallback,
                _lockPreemption: fmi3LockPreemptionCallback,
                _unlockPreemption: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                k::refuse_interface(logMessage, instanceEnvironment);
                ::std::ptr::null_mut()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                $crate::abi::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                _toleranceDefined: fmi3Boolean,
                _tolerance: fmi3Float64,
                startTime: fmi3Float64,
                stopTimeDefined: fmi3Boolean,
                stopTime: fmi3Float64,
            ) -> fmi3Status {
                k::enter_initialization_mode::<M>(c, startTime, stopTimeDefined, stopTime)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                k::exit_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                k::terminate::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                k::reset::<M>(c)
            }
            refuse!(fmi3EnterEventMode, "this FMU has no event mode");
            refuse!(
                fmi3EnterConfigurationMode,
                "this FMU has no structural parameters"
            );
            refuse!(
                fmi3ExitConfigurationMode,
                "this FMU has no structural parameters"
            );
            refuse!(fmi3EvaluateDiscreteStates, "this FMU has no event mode");
            refuse!(
                fmi3EnterContinuousTimeMode,
                "Model Exchange is not supported"
            );
            refuse!(
                fmi3EnterStepMode,
                "this FMU has no event mode, so it is always in step mode"
            );

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *mut fmi3Float64,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::get::<M, _>(
                        c,
                        "fmi3GetFloat64",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Type::Float64,
                        k::float64,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *mut fmi3Int32,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::get::<M, _>(
                        c,
                        "fmi3GetInt32",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Type::Int32,
                        k::int32,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt64(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *mut fmi3UInt64,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::get::<M, _>(
                        c,
                        "fmi3GetUInt64",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Type::UInt64,
                        k::uint64,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *mut fmi3Int64,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::get::<M, _>(
                        c,
                        "fmi3GetInt64",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Type::Enumeration,
                        k::enumeration,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *mut fmi3Boolean,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::get::<M, _>(
                        c,
                        "fmi3GetBoolean",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Type::Boolean,
                        k::boolean,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *const fmi3Float64,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::set::<M, _>(
                        c,
                        "fmi3SetFloat64",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Value::Float64,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *const fmi3Int32,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::set::<M, _>(c, "fmi3SetInt32", vrs, nvr, values, nValues, Value::Int32)
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt64(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *const fmi3UInt64,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::set::<M, _>(c, "fmi3SetUInt64", vrs, nvr, values, nValues, Value::UInt64)
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *const fmi3Int64,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::set::<M, _>(
                        c,
                        "fmi3SetInt64",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Value::Enumeration,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                values: *const fmi3Boolean,
                nValues: usize,
            ) -> fmi3Status {
                unsafe {
                    k::set::<M, _>(
                        c,
                        "fmi3SetBoolean",
                        vrs,
                        nvr,
                        values,
                        nValues,
                        Value::Boolean,
                    )
                }
            }
            absent_type!(fmi3GetFloat32, fmi3SetFloat32, fmi3Float32, "Float32");
            absent_type!(fmi3GetInt8, fmi3SetInt8, fmi3Int8, "Int8");
            absent_type!(fmi3GetUInt8, fmi3SetUInt8, fmi3UInt8, "UInt8");
            absent_type!(fmi3GetInt16, fmi3SetInt16, fmi3Int16, "Int16");
            absent_type!(fmi3GetUInt16, fmi3SetUInt16, fmi3UInt16, "UInt16");
            absent_type!(fmi3GetUInt32, fmi3SetUInt32, fmi3UInt32, "UInt32");
            absent_type!(fmi3GetString, fmi3SetString, fmi3String, "String");

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                _valueSizes: *mut usize,
                _values: *mut fmi3Binary,
                _nValues: usize,
            ) -> fmi3Status {
                unsafe { k::no_such_type::<M>(c, "fmi3GetBinary", Call::Get, vrs, nvr, "Binary") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                _valueSizes: *const usize,
                _values: *const fmi3Binary,
                _nValues: usize,
            ) -> fmi3Status {
                unsafe { k::no_such_type::<M>(c, "fmi3SetBinary", Call::Set, vrs, nvr, "Binary") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                _values: *mut fmi3Clock,
            ) -> fmi3Status {
                unsafe { k::no_such_type::<M>(c, "fmi3GetClock", Call::Get, vrs, nvr, "Clock") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                c: fmi3Instance,
                vrs: *const fmi3ValueReference,
                nvr: usize,
                _values: *const fmi3Clock,
            ) -> fmi3Status {
                unsafe { k::no_such_type::<M>(c, "fmi3SetClock", Call::Set, vrs, nvr, "Clock") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
                c: fmi3Instance,
                _valueReference: fmi3ValueReference,
                _nDependencies: *mut usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetNumberOfVariableDependencies",
                    "the dependencies are in modelDescription.xml",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(
                c: fmi3Instance,
                _dependent: fmi3ValueReference,
                _elementIndicesOfDependent: *mut usize,
                _independents: *mut fmi3ValueReference,
                _elementIndicesOfIndependents: *mut usize,
                _dependencyKinds: *mut fmi3DependencyKind,
                _nDependencies: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetVariableDependencies",
                    "the dependencies are in modelDescription.xml",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(
                c: fmi3Instance,
                FMUState: *mut fmi3FMUState,
            ) -> fmi3Status {
                unsafe { k::get_fmu_state::<M>(c, FMUState) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(
                c: fmi3Instance,
                FMUState: fmi3FMUState,
            ) -> fmi3Status {
                unsafe { k::set_fmu_state::<M>(c, FMUState) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(
                c: fmi3Instance,
                FMUState: *mut fmi3FMUState,
            ) -> fmi3Status {
                unsafe { k::free_fmu_state::<M>(c, FMUState) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                _FMUState: fmi3FMUState,
                _size: *mut usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3SerializedFMUStateSize",
                    "canSerializeFMUState is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                _FMUState: fmi3FMUState,
                _serializedState: *mut fmi3Byte,
                _size: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3SerializeFMUState",
                    "canSerializeFMUState is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                _serializedState: *const fmi3Byte,
                _size: usize,
                _FMUState: *mut fmi3FMUState,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3DeserializeFMUState",
                    "canSerializeFMUState is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: fmi3Instance,
                _unknowns: *const fmi3ValueReference,
                _nUnknowns: usize,
                _knowns: *const fmi3ValueReference,
                _nKnowns: usize,
                _seed: *const fmi3Float64,
                _nSeed: usize,
                _sensitivity: *mut fmi3Float64,
                _nSensitivity: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetDirectionalDerivative",
                    "providesDirectionalDerivatives is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(
                c: fmi3Instance,
                _unknowns: *const fmi3ValueReference,
                _nUnknowns: usize,
                _knowns: *const fmi3ValueReference,
                _nKnowns: usize,
                _seed: *const fmi3Float64,
                _nSeed: usize,
                _sensitivity: *mut fmi3Float64,
                _nSensitivity: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetAdjointDerivative",
                    "providesAdjointDerivatives is not true",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalDecimal(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _intervals: *mut fmi3Float64,
                _qualifiers: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3GetIntervalDecimal", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalFraction(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _counters: *mut fmi3UInt64,
                _resolutions: *mut fmi3UInt64,
                _qualifiers: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3GetIntervalFraction", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftDecimal(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _shifts: *mut fmi3Float64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3GetShiftDecimal", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftFraction(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _counters: *mut fmi3UInt64,
                _resolutions: *mut fmi3UInt64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3GetShiftFraction", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalDecimal(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _intervals: *const fmi3Float64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3SetIntervalDecimal", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalFraction(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _counters: *const fmi3UInt64,
                _resolutions: *const fmi3UInt64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3SetIntervalFraction", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftDecimal(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _shifts: *const fmi3Float64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3SetShiftDecimal", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftFraction(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _counters: *const fmi3UInt64,
                _resolutions: *const fmi3UInt64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3SetShiftFraction", "this FMU has no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: fmi3Instance,
                _discreteStatesNeedUpdate: *mut fmi3Boolean,
                _terminateSimulation: *mut fmi3Boolean,
                _nominalsOfContinuousStatesChanged: *mut fmi3Boolean,
                _valuesOfContinuousStatesChanged: *mut fmi3Boolean,
                _nextEventTimeDefined: *mut fmi3Boolean,
                _nextEventTime: *mut fmi3Float64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3UpdateDiscreteStates", "this FMU has no event mode")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: fmi3Instance,
                _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
                _enterEventMode: *mut fmi3Boolean,
                _terminateSimulation: *mut fmi3Boolean,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3CompletedIntegratorStep",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(
                c: fmi3Instance,
                _time: fmi3Float64,
            ) -> fmi3Status {
                k::unsupported::<M>(c, "fmi3SetTime", "Model Exchange is not supported")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                c: fmi3Instance,
                _continuousStates: *const fmi3Float64,
                _nContinuousStates: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3SetContinuousStates",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                c: fmi3Instance,
                _derivatives: *mut fmi3Float64,
                _nContinuousStates: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetContinuousStateDerivatives",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(
                c: fmi3Instance,
                _eventIndicators: *mut fmi3Float64,
                _nEventIndicators: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetEventIndicators",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(
                c: fmi3Instance,
                _continuousStates: *mut fmi3Float64,
                _nContinuousStates: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetContinuousStates",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                c: fmi3Instance,
                _nominals: *mut fmi3Float64,
                _nContinuousStates: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetNominalsOfContinuousStates",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
                c: fmi3Instance,
                _nEventIndicators: *mut usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetNumberOfEventIndicators",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
                c: fmi3Instance,
                _nContinuousStates: *mut usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetNumberOfContinuousStates",
                    "Model Exchange is not supported",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(
                c: fmi3Instance,
                _vrs: *const fmi3ValueReference,
                _nvr: usize,
                _orders: *const fmi3Int32,
                _values: *mut fmi3Float64,
                _nValues: usize,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3GetOutputDerivatives",
                    "maxOutputDerivativeOrder is 0",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                currentCommunicationPoint: fmi3Float64,
                communicationStepSize: fmi3Float64,
                _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
                eventHandlingNeeded: *mut fmi3Boolean,
                terminateSimulation: *mut fmi3Boolean,
                earlyReturn: *mut fmi3Boolean,
                lastSuccessfulTime: *mut fmi3Float64,
            ) -> fmi3Status {
                unsafe {
                    k::do_step::<M>(
                        c,
                        currentCommunicationPoint,
                        communicationStepSize,
                        eventHandlingNeeded,
                        terminateSimulation,
                        earlyReturn,
                        lastSuccessfulTime,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(
                c: fmi3Instance,
                _clockReference: fmi3ValueReference,
                _activationTime: fmi3Float64,
            ) -> fmi3Status {
                k::unsupported::<M>(
                    c,
                    "fmi3ActivateModelPartition",
                    "Scheduled Execution is not supported",
                )
            }

            // Compile-time signature checks against the standard's typedefs.
            const _: fmi3GetVersionTYPE = Some(fmi3GetVersion);
            const _: fmi3SetDebugLoggingTYPE = Some(fmi3SetDebugLogging);
            const _: fmi3InstantiateModelExchangeTYPE = Some(fmi3InstantiateModelExchange);
            const _: fmi3InstantiateCoSimulationTYPE = Some(fmi3InstantiateCoSimulation);
            const _: fmi3InstantiateScheduledExecutionTYPE =
                Some(fmi3InstantiateScheduledExecution);
            const _: fmi3FreeInstanceTYPE = Some(fmi3FreeInstance);
            const _: fmi3EnterInitializationModeTYPE = Some(fmi3EnterInitializationMode);
            const _: fmi3ExitInitializationModeTYPE = Some(fmi3ExitInitializationMode);
            const _: fmi3EnterEventModeTYPE = Some(fmi3EnterEventMode);
            const _: fmi3TerminateTYPE = Some(fmi3Terminate);
            const _: fmi3ResetTYPE = Some(fmi3Reset);
            const _: fmi3GetFloat32TYPE = Some(fmi3GetFloat32);
            const _: fmi3GetFloat64TYPE = Some(fmi3GetFloat64);
            const _: fmi3GetInt8TYPE = Some(fmi3GetInt8);
            const _: fmi3GetUInt8TYPE = Some(fmi3GetUInt8);
            const _: fmi3GetInt16TYPE = Some(fmi3GetInt16);
            const _: fmi3GetUInt16TYPE = Some(fmi3GetUInt16);
            const _: fmi3GetInt32TYPE = Some(fmi3GetInt32);
            const _: fmi3GetUInt32TYPE = Some(fmi3GetUInt32);
            const _: fmi3GetInt64TYPE = Some(fmi3GetInt64);
            const _: fmi3GetUInt64TYPE = Some(fmi3GetUInt64);
            const _: fmi3GetBooleanTYPE = Some(fmi3GetBoolean);
            const _: fmi3GetStringTYPE = Some(fmi3GetString);
            const _: fmi3GetBinaryTYPE = Some(fmi3GetBinary);
            const _: fmi3GetClockTYPE = Some(fmi3GetClock);
            const _: fmi3SetFloat32TYPE = Some(fmi3SetFloat32);
            const _: fmi3SetFloat64TYPE = Some(fmi3SetFloat64);
            const _: fmi3SetInt8TYPE = Some(fmi3SetInt8);
            const _: fmi3SetUInt8TYPE = Some(fmi3SetUInt8);
            const _: fmi3SetInt16TYPE = Some(fmi3SetInt16);
            const _: fmi3SetUInt16TYPE = Some(fmi3SetUInt16);
            const _: fmi3SetInt32TYPE = Some(fmi3SetInt32);
            const _: fmi3SetUInt32TYPE = Some(fmi3SetUInt32);
            const _: fmi3SetInt64TYPE = Some(fmi3SetInt64);
            const _: fmi3SetUInt64TYPE = Some(fmi3SetUInt64);
            const _: fmi3SetBooleanTYPE = Some(fmi3SetBoolean);
            const _: fmi3SetStringTYPE = Some(fmi3SetString);
            const _: fmi3SetBinaryTYPE = Some(fmi3SetBinary);
            const _: fmi3SetClockTYPE = Some(fmi3SetClock);
            const _: fmi3GetNumberOfVariableDependenciesTYPE =
                Some(fmi3GetNumberOfVariableDependencies);
            const _: fmi3GetVariableDependenciesTYPE = Some(fmi3GetVariableDependencies);
            const _: fmi3GetFMUStateTYPE = Some(fmi3GetFMUState);
            const _: fmi3SetFMUStateTYPE = Some(fmi3SetFMUState);
            const _: fmi3FreeFMUStateTYPE = Some(fmi3FreeFMUState);
            const _: fmi3SerializedFMUStateSizeTYPE = Some(fmi3SerializedFMUStateSize);
            const _: fmi3SerializeFMUStateTYPE = Some(fmi3SerializeFMUState);
            const _: fmi3DeserializeFMUStateTYPE = Some(fmi3DeserializeFMUState);
            const _: fmi3GetDirectionalDerivativeTYPE = Some(fmi3GetDirectionalDerivative);
            const _: fmi3GetAdjointDerivativeTYPE = Some(fmi3GetAdjointDerivative);
            const _: fmi3EnterConfigurationModeTYPE = Some(fmi3EnterConfigurationMode);
            const _: fmi3ExitConfigurationModeTYPE = Some(fmi3ExitConfigurationMode);
            const _: fmi3GetIntervalDecimalTYPE = Some(fmi3GetIntervalDecimal);
            const _: fmi3GetIntervalFractionTYPE = Some(fmi3GetIntervalFraction);
            const _: fmi3GetShiftDecimalTYPE = Some(fmi3GetShiftDecimal);
            const _: fmi3GetShiftFractionTYPE = Some(fmi3GetShiftFraction);
            const _: fmi3SetIntervalDecimalTYPE = Some(fmi3SetIntervalDecimal);
            const _: fmi3SetIntervalFractionTYPE = Some(fmi3SetIntervalFraction);
            const _: fmi3SetShiftDecimalTYPE = Some(fmi3SetShiftDecimal);
            const _: fmi3SetShiftFractionTYPE = Some(fmi3SetShiftFraction);
            const _: fmi3EvaluateDiscreteStatesTYPE = Some(fmi3EvaluateDiscreteStates);
            const _: fmi3UpdateDiscreteStatesTYPE = Some(fmi3UpdateDiscreteStates);
            const _: fmi3EnterContinuousTimeModeTYPE = Some(fmi3EnterContinuousTimeMode);
            const _: fmi3CompletedIntegratorStepTYPE = Some(fmi3CompletedIntegratorStep);
            const _: fmi3SetTimeTYPE = Some(fmi3SetTime);
            const _: fmi3SetContinuousStatesTYPE = Some(fmi3SetContinuousStates);
            const _: fmi3GetContinuousStateDerivativesTYPE =
                Some(fmi3GetContinuousStateDerivatives);
            const _: fmi3GetEventIndicatorsTYPE = Some(fmi3GetEventIndicators);
            const _: fmi3GetContinuousStatesTYPE = Some(fmi3GetContinuousStates);
            const _: fmi3GetNominalsOfContinuousStatesTYPE =
                Some(fmi3GetNominalsOfContinuousStates);
            const _: fmi3GetNumberOfEventIndicatorsTYPE = Some(fmi3GetNumberOfEventIndicators);
            const _: fmi3GetNumberOfContinuousStatesTYPE = Some(fmi3GetNumberOfContinuousStates);
            const _: fmi3EnterStepModeTYPE = Some(fmi3EnterStepMode);
            const _: fmi3GetOutputDerivativesTYPE = Some(fmi3GetOutputDerivatives);
            const _: fmi3DoStepTYPE = Some(fmi3DoStep);
            const _: fmi3ActivateModelPartitionTYPE = Some(fmi3ActivateModelPartition);
        }
    };
}
