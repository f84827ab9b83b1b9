//! The FMI 3.0 Co-Simulation functions, generic over the model, without event mode, early return,
//! intermediate update or clocks. [`export_fmi3!`](crate::export_fmi3!) exports every function of
//! `fmi3Functions.h` (those of Model Exchange and Scheduled Execution refuse) and checks each
//! against its `fmi3*TYPE` typedef.
//!
//! This module holds the calls on the instance's life (creation, modes, saved states, the step);
//! `variables` holds the getters and setters; `export`, `export_variables` and
//! `export_refused` hold the macros that write the C functions.

// The names, the argument counts (fmi3InstantiateCoSimulation takes 10) and the raw pointers are
// fmi3Functions.h's: the C ABI fixes them, so these lints cannot apply here.
#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]

mod export;
mod export_refused;
mod export_variables;
mod variables;

pub use variables::{boolean, enumeration, float64, get, int32, no_such_type, set, uint64};

use crate::abi::{self, run, slice, Status};
use crate::instance::{Instance, Refusal};
use crate::logger::{Logger, Severity};
use crate::machine::Call;
use crate::model::Model;
use fmi_sys::fmi3::*;

/// fmi3InstantiateCoSimulation: a new instance, or null when the instance name or token is wrong,
/// or when the importer asks for event mode or intermediate variables (each logged).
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

/// fmi3SetDebugLogging ([`Instance::set_debug_logging`]).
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

/// fmi3EnterInitializationMode: the start time and, when `stopTimeDefined`, the stop time (s).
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

/// fmi3ExitInitializationMode ([`Instance::exit_initialization_mode`]).
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> Status {
    run::<M>(
        c,
        Call::ExitInitializationMode,
        "fmi3ExitInitializationMode",
        Instance::exit_initialization_mode,
    )
}

/// fmi3Terminate.
pub unsafe fn terminate<M: Model>(c: fmi3Instance) -> Status {
    run::<M>(c, Call::Terminate, "fmi3Terminate", Instance::terminate)
}

/// fmi3Reset ([`Instance::reset`]).
pub unsafe fn reset<M: Model>(c: fmi3Instance) -> Status {
    run::<M>(c, Call::Reset, "fmi3Reset", Instance::reset)
}

/// fmi3GetFMUState ([`abi::get_state`]).
pub unsafe fn get_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> Status {
    run::<M>(c, Call::GetFmuState, "fmi3GetFMUState", |inst| unsafe {
        abi::get_state(inst, state)
    })
}

/// fmi3SetFMUState ([`abi::set_state`]).
pub unsafe fn set_fmu_state<M: Model>(c: fmi3Instance, state: fmi3FMUState) -> Status {
    run::<M>(c, Call::SetFmuState, "fmi3SetFMUState", |inst| unsafe {
        abi::set_state(inst, state)
    })
}

/// fmi3FreeFMUState ([`abi::free_state`]).
pub unsafe fn free_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> Status {
    run::<M>(c, Call::FreeFmuState, "fmi3FreeFMUState", |inst| unsafe {
        abi::free_state(inst, state)
    })
}

/// fmi3DoStep: advances from the communication point `t` by `h` (s). It never asks for event
/// handling and never returns early; it sets `terminateSimulation` when the model asks to end the
/// simulation ([`Model::end_requested`]). `lastSuccessfulTime` is the instance's time after the
/// step (s): the time the model reached when it asked to end.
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
        *terminate = matches!(stepped, Ok(Some(_)));
        *early = false;
        *last = inst.time();
        stepped.map(|_| ())
    })
}

/// A function of a capability or interface this FMU does not declare.
pub unsafe fn unsupported<M: Model>(c: fmi3Instance, name: &str, why: &str) -> Status {
    run::<M>(c, Call::Unsupported, name, |_| {
        Err(Refusal::error(format!("not supported: {why}")))
    })
}
