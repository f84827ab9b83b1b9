//! Inquiry, logging, creation and destruction; initialization, termination and reset.

use super::saved_state::SavedState;
use super::{instance, run, slice};
use crate::instance::Instance;
use crate::logger::{Logger, Severity};
use crate::machine::Call;
use crate::variables::GUID;
use fmi_sys::fmi2::*;
use std::ffi::{c_char, CStr};
use std::panic::catch_unwind;

/// The types platform of the headers this FMU was compiled against (`"default"`).
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    fmi2TypesPlatform.as_ptr() as *const c_char
}

/// The FMI version this FMU implements (`"2.0"`).
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    fmi2Version.as_ptr() as *const c_char
}

/// Switches the `logEvents` messages on or off; errors and warnings are always logged.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    run(c, Call::SetDebugLogging, |inst| {
        let raw = unsafe { slice(categories, nCategories, "categories") }?;
        let names: Vec<Option<String>> = raw
            .iter()
            .map(|&p| {
                (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
            })
            .collect();
        inst.set_debug_logging(loggingOn != 0, &names)
    })
}

/// A new instance, or null: silently when `functions` is null or has no logger, with a logged
/// message when the instance name is empty, `fmuType` is not fmi2CoSimulation or the GUID is
/// not this FMU's.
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
    let created = catch_unwind(|| {
        // SAFETY: a non-null `functions` points to the master's callback struct.
        let functions = unsafe { functions.as_ref() }?;
        functions.logger?;
        let name = if instanceName.is_null() {
            String::new()
        } else {
            unsafe { CStr::from_ptr(instanceName) }
                .to_string_lossy()
                .into_owned()
        };
        let logger = Logger::new(
            functions.logger,
            functions.componentEnvironment,
            if name.is_empty() { "?" } else { &name },
        );
        let refuse = |message: &str| {
            logger.log(
                Severity::Error,
                "logStatusError",
                &format!("fmi2Instantiate: {message}"),
            );
            None
        };
        if name.is_empty() {
            return refuse("missing instance name");
        }
        if fmuType != fmi2Type_fmi2CoSimulation {
            return refuse(
                "this FMU supports Co-Simulation only (fmuType must be fmi2CoSimulation)",
            );
        }
        let guid = (!fmuGUID.is_null()).then(|| {
            unsafe { CStr::from_ptr(fmuGUID) }
                .to_string_lossy()
                .into_owned()
        });
        if guid.as_deref() != Some(GUID) {
            return refuse(&format!("wrong GUID {guid:?}, expected {GUID}"));
        }
        let inst = Box::new(Instance::new(&name, logger, loggingOn != 0));
        Some(Box::into_raw(inst) as fmi2Component)
    });
    created.ok().flatten().unwrap_or(std::ptr::null_mut())
}

/// Frees the instance and every FMU state it saved that the master did not free.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = catch_unwind(|| {
        // SAFETY: see `instance`.
        let Some(inst) = (unsafe { instance(c) }) else {
            return;
        };
        if !Call::FreeInstance.is_allowed_in(inst.state) {
            inst.log(Severity::Error, "fmi2FreeInstance: Illegal call sequence");
            return;
        }
        inst.magic = 0;
        // FMI 2.0 §2.1.5: freeing an instance frees all it allocated, the FMU states the
        // master did not free included.
        for address in std::mem::take(&mut inst.saved_states) {
            let state = address as *mut SavedState;
            // SAFETY: every address in the list came from Box::into_raw in `store` and is
            // removed from it when fmi2FreeFMUstate frees it.
            unsafe { (*state).magic = 0 };
            drop(unsafe { Box::from_raw(state) });
        }
        // SAFETY: `c` came from Box::into_raw in fmi2Instantiate.
        drop(unsafe { Box::from_raw(c as *mut Instance) });
    });
}

// ---------------------------------------------------------------------------------------------
// Initialization, termination, reset

/// The start time and, when `stopTimeDefined`, the stop time (s); the tolerance is ignored.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _toleranceDefined: fmi2Boolean,
    _tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    run(c, Call::SetupExperiment, |inst| {
        inst.setup_experiment(startTime, (stopTimeDefined != 0).then_some(stopTime))
    })
}

/// Enters Initialization Mode, where parameters are set and the initial outputs read.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    run(
        c,
        Call::EnterInitializationMode,
        Instance::enter_initialization_mode,
    )
}

/// Builds the plant from the parameters at the start time; invalid parameters are refused.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    run(
        c,
        Call::ExitInitializationMode,
        Instance::exit_initialization_mode,
    )
}

/// Ends the simulation: the outputs stay readable.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    run(c, Call::Terminate, Instance::terminate)
}

/// Back to the state right after instantiation; the saved FMU states stay valid.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    run(c, Call::Reset, Instance::reset)
}
