//! The part of [`export_fmi3!`](crate::export_fmi3!) that exports what this FMU refuses: event,
//! configuration and continuous-time modes, variable dependencies, serialized states, derivatives,
//! clocks, Model Exchange and Scheduled Execution.

/// Part of [`export_fmi3!`](crate::export_fmi3!): the functions of capabilities and interfaces this
/// FMU does not declare, each refusing with the reason. It expands inside `export_fmi3!`'s module
/// and uses its names.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_export_refused {
    () => {
        /// Functions taking only the instance that this FMU refuses.
        macro_rules! refuse {
            ($name:ident, $why:literal) => {
                #[no_mangle]
                pub unsafe extern "C" fn $name(c: fmi3Instance) -> fmi3Status {
                    k::unsupported::<M>(c, stringify!($name), $why)
                }
            };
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
        pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, _time: fmi3Float64) -> fmi3Status {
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
    };
}
