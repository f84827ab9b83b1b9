//! [`export_fmi2!`]: the exported FMI 2.0 C functions of one model, each a short call into the
//! functions of [`crate::fmi2`], and their signature checks.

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
