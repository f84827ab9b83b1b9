//! The FMI 2.0 Co-Simulation state machine as a table: each function has the bit mask of the
//! states in which it may be called (after the Modelica Reference-FMUs' `fmi2Functions.c`).

use serde::{Deserialize, Serialize};

/// Instance states (FMI 2.0 §4.2.4, Co-Simulation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u32)]
pub enum State {
    /// before fmi2Instantiate and after fmi2FreeInstance: no instance exists
    StartAndEnd = 1 << 0,
    /// after fmi2Instantiate or fmi2Reset: parameters and inputs may be set
    Instantiated = 1 << 1,
    /// between fmi2EnterInitializationMode and fmi2ExitInitializationMode
    InitializationMode = 1 << 2,
    /// between steps: the last fmi2DoStep (if any) succeeded
    StepComplete = 1 << 3,
    /// an asynchronous fmi2DoStep runs (this FMU never enters it: its steps are synchronous)
    StepInProgress = 1 << 4,
    /// the last fmi2DoStep could not complete its step (this FMU never enters it: a failed step
    /// returns Error, which leaves the instance Terminated)
    StepFailed = 1 << 5,
    /// fmi2CancelStep stopped an asynchronous step (this FMU never enters it)
    StepCanceled = 1 << 6,
    /// after fmi2Terminate, or after a call returned Error
    Terminated = 1 << 7,
}

use State::*;

const fn mask(states: &[State]) -> u32 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i] as u32;
        i += 1;
    }
    m
}

/// The functions that take an instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    /// fmi2SetDebugLogging
    SetDebugLogging,
    /// fmi2FreeInstance
    FreeInstance,
    /// fmi2SetupExperiment
    SetupExperiment,
    /// fmi2EnterInitializationMode
    EnterInitializationMode,
    /// fmi2ExitInitializationMode
    ExitInitializationMode,
    /// fmi2Terminate
    Terminate,
    /// fmi2Reset
    Reset,
    /// fmi2GetReal
    GetReal,
    /// fmi2GetInteger
    GetInteger,
    /// fmi2GetBoolean
    GetBoolean,
    /// fmi2GetString
    GetString,
    /// fmi2SetReal
    SetReal,
    /// fmi2SetInteger
    SetInteger,
    /// fmi2SetBoolean
    SetBoolean,
    /// fmi2SetString
    SetString,
    /// fmi2GetFMUstate
    GetFmuState,
    /// fmi2SetFMUstate
    SetFmuState,
    /// fmi2FreeFMUstate
    FreeFmuState,
    /// fmi2SerializedFMUstateSize
    SerializedFmuStateSize,
    /// fmi2SerializeFMUstate
    SerializeFmuState,
    /// fmi2DeSerializeFMUstate
    DeSerializeFmuState,
    /// fmi2GetDirectionalDerivative
    GetDirectionalDerivative,
    /// fmi2SetRealInputDerivatives
    SetRealInputDerivatives,
    /// fmi2GetRealOutputDerivatives
    GetRealOutputDerivatives,
    /// fmi2DoStep
    DoStep,
    /// fmi2CancelStep
    CancelStep,
    /// fmi2GetStatus
    GetStatus,
    /// fmi2GetRealStatus
    GetRealStatus,
    /// fmi2GetIntegerStatus
    GetIntegerStatus,
    /// fmi2GetBooleanStatus
    GetBooleanStatus,
    /// fmi2GetStringStatus
    GetStringStatus,
}

const ANY_BUT_START: u32 = mask(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
]);
const FREE: u32 = mask(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
]);
const GET: u32 = mask(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
]);
const STATUS: u32 = mask(&[StepComplete, StepInProgress, StepFailed, Terminated]);

impl Call {
    /// The states in which this call is legal.
    pub const fn allowed(self) -> u32 {
        match self {
            Call::SetDebugLogging => ANY_BUT_START,
            Call::FreeInstance | Call::Reset => FREE,
            Call::SetupExperiment | Call::EnterInitializationMode => Instantiated as u32,
            Call::ExitInitializationMode => InitializationMode as u32,
            Call::Terminate => mask(&[StepComplete, StepFailed]),
            Call::GetReal | Call::GetInteger | Call::GetBoolean | Call::GetString => GET,
            Call::SetReal => mask(&[Instantiated, InitializationMode, StepComplete]),
            Call::SetInteger | Call::SetBoolean | Call::SetString => {
                mask(&[Instantiated, InitializationMode, StepComplete])
            }
            Call::GetFmuState
            | Call::SetFmuState
            | Call::FreeFmuState
            | Call::SerializedFmuStateSize
            | Call::SerializeFmuState
            | Call::DeSerializeFmuState => FREE,
            Call::GetDirectionalDerivative => GET,
            Call::SetRealInputDerivatives => {
                mask(&[Instantiated, InitializationMode, StepComplete])
            }
            Call::GetRealOutputDerivatives => {
                mask(&[StepComplete, StepFailed, StepCanceled, Terminated])
            }
            Call::DoStep => StepComplete as u32,
            Call::CancelStep => StepInProgress as u32,
            Call::GetStatus
            | Call::GetRealStatus
            | Call::GetIntegerStatus
            | Call::GetBooleanStatus
            | Call::GetStringStatus => STATUS,
        }
    }

    /// Whether the call is legal in `state`.
    pub fn is_allowed_in(self, state: State) -> bool {
        self.allowed() & state as u32 != 0
    }

    /// The C name, for log messages.
    pub fn name(self) -> &'static str {
        match self {
            Call::SetDebugLogging => "fmi2SetDebugLogging",
            Call::FreeInstance => "fmi2FreeInstance",
            Call::SetupExperiment => "fmi2SetupExperiment",
            Call::EnterInitializationMode => "fmi2EnterInitializationMode",
            Call::ExitInitializationMode => "fmi2ExitInitializationMode",
            Call::Terminate => "fmi2Terminate",
            Call::Reset => "fmi2Reset",
            Call::GetReal => "fmi2GetReal",
            Call::GetInteger => "fmi2GetInteger",
            Call::GetBoolean => "fmi2GetBoolean",
            Call::GetString => "fmi2GetString",
            Call::SetReal => "fmi2SetReal",
            Call::SetInteger => "fmi2SetInteger",
            Call::SetBoolean => "fmi2SetBoolean",
            Call::SetString => "fmi2SetString",
            Call::GetFmuState => "fmi2GetFMUstate",
            Call::SetFmuState => "fmi2SetFMUstate",
            Call::FreeFmuState => "fmi2FreeFMUstate",
            Call::SerializedFmuStateSize => "fmi2SerializedFMUstateSize",
            Call::SerializeFmuState => "fmi2SerializeFMUstate",
            Call::DeSerializeFmuState => "fmi2DeSerializeFMUstate",
            Call::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Call::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Call::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Call::DoStep => "fmi2DoStep",
            Call::CancelStep => "fmi2CancelStep",
            Call::GetStatus => "fmi2GetStatus",
            Call::GetRealStatus => "fmi2GetRealStatus",
            Call::GetIntegerStatus => "fmi2GetIntegerStatus",
            Call::GetBooleanStatus => "fmi2GetBooleanStatus",
            Call::GetStringStatus => "fmi2GetStringStatus",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_follows_the_standard_lifecycle() {
        assert!(Call::SetupExperiment.is_allowed_in(Instantiated));
        assert!(!Call::DoStep.is_allowed_in(Instantiated));
        assert!(!Call::DoStep.is_allowed_in(InitializationMode));
        assert!(Call::DoStep.is_allowed_in(StepComplete));
        assert!(!Call::DoStep.is_allowed_in(Terminated));
        assert!(
            !Call::Terminate.is_allowed_in(Instantiated),
            "OMSimulator calls this; it must fail"
        );
        assert!(!Call::GetReal.is_allowed_in(Instantiated));
        assert!(Call::GetReal.is_allowed_in(Terminated));
        assert!(Call::Reset.is_allowed_in(Terminated));
        assert!(!Call::ExitInitializationMode.is_allowed_in(StepComplete));
        for call in [Call::GetFmuState, Call::SetFmuState, Call::FreeInstance] {
            assert!(call.is_allowed_in(Terminated));
            assert!(!call.is_allowed_in(StartAndEnd));
        }
    }
}
