//! The Co-Simulation state machine as a table, for both versions: FMI 2.0's StepComplete and FMI
//! 3.0's Step Mode are [`State::Stepping`] (no event mode, no asynchronous steps, no
//! configuration mode). Each call has the bit mask of the states in which it is legal.

/// Instance states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum State {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    Stepping = 1 << 2,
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
    SetDebugLogging,
    FreeInstance,
    Reset,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Get,
    Set,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    DoStep,
    Status,
    /// a function of a capability this FMU does not have: legal anywhere, and refused
    Unsupported,
}

impl Call {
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
