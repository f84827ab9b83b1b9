//! The FMI 2.0 Co-Simulation functions, generic over the model.
//! [`export_fmi2!`](crate::export_fmi2!) exports them under their C names (and checks each against
//! its `fmi2*TYPE` typedef); each is a short call into [`crate::abi::run`] and the safe
//! [`Instance`].
//!
//! This module holds the calls on the instance's life (creation, modes, saved states, the step and
//! the status inquiries); `variables` holds the getters and setters; `export` holds the macro
//! that writes the C functions.

#![allow(non_snake_case, clippy::missing_safety_doc)]

mod export;
mod variables;

pub use variables::{boolean, get, get_strings, integer, real, set, set_strings};

use crate::abi::{self, run, slice, Status};
use crate::instance::{Instance, Refusal};
use crate::logger::Logger;
use crate::machine::Call;
use crate::model::Model;
use fmi_sys::fmi2::*;

/// fmi2Instantiate: a new instance, or null: silently when `functions` is null or has no logger,
/// with a logged message when the instance name or GUID is wrong or the type is not
/// Co-Simulation.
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

/// fmi2SetDebugLogging ([`Instance::set_debug_logging`]).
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

/// fmi2SetupExperiment: the start time and, when `stopTimeDefined`, the stop time (s).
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

/// fmi2EnterInitializationMode.
pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> Status {
    run::<M>(
        c,
        Call::EnterInitializationMode,
        "fmi2EnterInitializationMode",
        Instance::enter_initialization_mode,
    )
}

/// fmi2ExitInitializationMode ([`Instance::exit_initialization_mode`]).
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> Status {
    run::<M>(
        c,
        Call::ExitInitializationMode,
        "fmi2ExitInitializationMode",
        Instance::exit_initialization_mode,
    )
}

/// fmi2Terminate.
pub unsafe fn terminate<M: Model>(c: fmi2Component) -> Status {
    run::<M>(c, Call::Terminate, "fmi2Terminate", Instance::terminate)
}

/// fmi2Reset ([`Instance::reset`]).
pub unsafe fn reset<M: Model>(c: fmi2Component) -> Status {
    run::<M>(c, Call::Reset, "fmi2Reset", Instance::reset)
}

/// fmi2GetFMUstate ([`abi::get_state`]).
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    run::<M>(c, Call::GetFmuState, "fmi2GetFMUstate", |inst| unsafe {
        abi::get_state(inst, state)
    })
}

/// fmi2SetFMUstate ([`abi::set_state`]).
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> Status {
    run::<M>(c, Call::SetFmuState, "fmi2SetFMUstate", |inst| unsafe {
        abi::set_state(inst, state)
    })
}

/// fmi2FreeFMUstate ([`abi::free_state`]).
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

/// fmi2DoStep: advances from the communication point `t` by `h` (s). When the model asks to end
/// the simulation ([`Model::end_requested`]) the step returns Discard: `fmi2Terminated` is then
/// true and `fmi2LastSuccessfulTime` the time the model reached (FMI 2.0 §4.2.3).
pub unsafe fn do_step<M: Model>(c: fmi2Component, t: fmi2Real, h: fmi2Real) -> Status {
    run::<M>(c, Call::DoStep, "fmi2DoStep", |inst| {
        match inst.do_step(t, h)? {
            None => Ok(()),
            Some(at) => Err(Refusal::discard(format!(
                "the model asks to end the simulation at t = {at} (fmi2Terminated is true)"
            ))),
        }
    })
}

fn not_available(kind: fmi2StatusKind) -> Refusal {
    Refusal::discard(format!(
        "status kind {kind} is not available: this FMU never returns fmi2Pending"
    ))
}

/// fmi2GetRealStatus: the last successful time (s); every other kind is discarded.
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

/// fmi2GetBooleanStatus: whether the model asks to terminate ([`Model::end_requested`]); every
/// other kind is discarded.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> Status {
    run::<M>(c, Call::Status, "fmi2GetBooleanStatus", |inst| {
        if kind != fmi2StatusKind_fmi2Terminated {
            return Err(not_available(kind));
        }
        let ended = inst.end_requested().is_some();
        *unsafe { abi::out(value, "value") }? =
            (if ended { fmi2True } else { fmi2False }) as fmi2Boolean;
        Ok(())
    })
}

/// fmi2GetStatus, fmi2GetIntegerStatus, fmi2GetStringStatus (named `name`): discarded, since
/// this FMU never returns fmi2Pending.
pub unsafe fn other_status<M: Model>(c: fmi2Component, name: &str, kind: fmi2StatusKind) -> Status {
    run::<M>(c, Call::Status, name, |_| Err(not_available(kind)))
}
