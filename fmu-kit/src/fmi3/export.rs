//! [`export_fmi3!`] and its parts: inquiry, life cycle, saved states and the step here; the
//! getters and setters in `export_variables`; what this FMU refuses in `export_refused`. Each
//! part is its own macro so that each file stays short; all of them expand into the one module
//! that `export_fmi3!` writes.

/// Exports the FMI 3.0 API of the model type `$model` (Co-Simulation) from this cdylib.
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        mod fmi3_exports {
            // The names, the argument counts (fmi3InstantiateCoSimulation takes 10) and the raw pointers are
            // fmi3Functions.h's: the C ABI fixes them, so these lints cannot apply here.
            #![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
            use $crate::fmi3 as k;
            use $crate::machine::Call;
            use $crate::model::{Type, Value};
            use $crate::sys::fmi3::*;
            type M = $model;

            $crate::__fmi3_export_lifecycle!();
            $crate::__fmi3_export_variables!();
            $crate::__fmi3_export_refused!();
            $crate::__fmi3_signature_checks!();
        }
    };
}

/// Part of [`export_fmi3!`]: inquiry, logging, creation and destruction, the modes, the saved
/// states and the step. It expands inside `export_fmi3!`'s module and uses its names (`k`, `M`,
/// `Call`, the `fmi3*` types).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_export_lifecycle {
    () => {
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
    };
}

/// Part of [`export_fmi3!`]: every exported function, checked against its `fmi3*TYPE` typedef at
/// compile time.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_signature_checks {
    () => {
        // Compile-time signature checks against the standard's typedefs.
        const _: fmi3GetVersionTYPE = Some(fmi3GetVersion);
        const _: fmi3SetDebugLoggingTYPE = Some(fmi3SetDebugLogging);
        const _: fmi3InstantiateModelExchangeTYPE = Some(fmi3InstantiateModelExchange);
        const _: fmi3InstantiateCoSimulationTYPE = Some(fmi3InstantiateCoSimulation);
        const _: fmi3InstantiateScheduledExecutionTYPE = Some(fmi3InstantiateScheduledExecution);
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
        const _: fmi3GetContinuousStateDerivativesTYPE = Some(fmi3GetContinuousStateDerivatives);
        const _: fmi3GetEventIndicatorsTYPE = Some(fmi3GetEventIndicators);
        const _: fmi3GetContinuousStatesTYPE = Some(fmi3GetContinuousStates);
        const _: fmi3GetNominalsOfContinuousStatesTYPE = Some(fmi3GetNominalsOfContinuousStates);
        const _: fmi3GetNumberOfEventIndicatorsTYPE = Some(fmi3GetNumberOfEventIndicators);
        const _: fmi3GetNumberOfContinuousStatesTYPE = Some(fmi3GetNumberOfContinuousStates);
        const _: fmi3EnterStepModeTYPE = Some(fmi3EnterStepMode);
        const _: fmi3GetOutputDerivativesTYPE = Some(fmi3GetOutputDerivatives);
        const _: fmi3DoStepTYPE = Some(fmi3DoStep);
        const _: fmi3ActivateModelPartitionTYPE = Some(fmi3ActivateModelPartition);
    };
}
