//! The Co-Simulation state machine as a table, for both versions: FMI 2.0's StepComplete and FMI
//! 3.0's Step Mode are [`State::Stepping`] (no event mode, no asynchronous steps, no
//! configuration mode). Each call has the bit mask of the states in which it is legal.

/// Instance states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum State {
    /// after instantiation or reset: parameters and inputs may be set, nothing read
    Instantiated = 1 << 0,
    /// between entering and exiting Initialization Mode
    InitializationMode = 1 << 1,
    /// FMI 2.0's StepComplete, FMI 3.0's Step Mode: between steps
    Stepping = 1 << 2,
    /// after Terminate: reading values and status, saving and restoring states, Reset and
    /// FreeInstance are left
    Terminated = 1 << 3,
    /// after a call returned Error: only Reset, FreeInstance, getters (for diagnosis) and
    /// restoring a saved state are left
    Failed = 1 << 4,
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

const ANY: u32 = mask(&[
    Instantiated,
    InitializationMode,
    Stepping,
    Terminated,
    Failed,
]);

/// The calls that take an instance, grouped by the states they need.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    /// fmi2SetDebugLogging, fmi3SetDebugLogging
    SetDebugLogging,
    /// fmi2FreeInstance, fmi3FreeInstance
    FreeInstance,
    /// fmi2Reset, fmi3Reset
    Reset,
    /// fmi2SetupExperiment (FMI 3.0 passes the times to fmi3EnterInitializationMode)
    SetupExperiment,
    /// fmi2EnterInitializationMode, fmi3EnterInitializationMode
    EnterInitializationMode,
    /// fmi2ExitInitializationMode, fmi3ExitInitializationMode
    ExitInitializationMode,
    /// fmi2Terminate, fmi3Terminate
    Terminate,
    /// every getter of a variable's value, whatever its type
    Get,
    /// every setter of a variable's value, whatever its type
    Set,
    /// fmi2GetFMUstate, fmi3GetFMUState
    GetFmuState,
    /// fmi2SetFMUstate, fmi3SetFMUState
    SetFmuState,
    /// fmi2FreeFMUstate, fmi3FreeFMUState
    FreeFmuState,
    /// fmi2DoStep, fmi3DoStep
    DoStep,
    /// the fmi2Get*Status inquiries
    Status,
    /// a function of a capability this FMU does not have: legal anywhere, and refused
    Unsupported,
}

impl Call {
    /// The bit mask of the [`State`]s in which the call is legal.
    pub const fn allowed(self) -> u32 {
        match self {
            Call::SetDebugLogging | Call::FreeInstance | Call::Reset => ANY,
            Call::FreeFmuState | Call::Unsupported => ANY,
            Call::SetupExperiment | Call::EnterInitializationMode => Instantiated as u32,
            Call::ExitInitializationMode => InitializationMode as u32,
            Call::Terminate => Stepping as u32,
            Call::Get => mask(&[InitializationMode, Stepping, Terminated, Failed]),
            Call::Set => mask(&[Instantiated, InitializationMode, Stepping]),
            Call::GetFmuState => mask(&[Instantiated, InitializationMode, Stepping, Terminated]),
            Call::SetFmuState => mask(&[
                Instantiated,
                InitializationMode,
                Stepping,
                Terminated,
                Failed,
            ]),
            Call::DoStep => Stepping as u32,
            Call::Status => mask(&[Stepping, Terminated]),
        }
    }

    /// Whether the call is legal in `state`.
    pub fn is_allowed_in(self, state: State) -> bool {
        self.allowed() & state as u32 != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_follows_the_lifecycle() {
        assert!(Call::EnterInitializationMode.is_allowed_in(Instantiated));
        assert!(!Call::DoStep.is_allowed_in(Instantiated));
        assert!(!Call::DoStep.is_allowed_in(InitializationMode));
        assert!(Call::DoStep.is_allowed_in(Stepping));
        assert!(!Call::DoStep.is_allowed_in(Failed));
        assert!(
            !Call::Terminate.is_allowed_in(Instantiated),
            "OMSimulator calls it"
        );
        assert!(!Call::Get.is_allowed_in(Instantiated));
        assert!(Call::Get.is_allowed_in(Terminated));
        assert!(!Call::Set.is_allowed_in(Terminated));
        assert!(Call::SetFmuState.is_allowed_in(Failed));
        assert!(!Call::GetFmuState.is_allowed_in(Failed));
        for state in [
            Instantiated,
            InitializationMode,
            Stepping,
            Terminated,
            Failed,
        ] {
            assert!(Call::FreeInstance.is_allowed_in(state));
            assert!(Call::Reset.is_allowed_in(state));
        }
    }
}
