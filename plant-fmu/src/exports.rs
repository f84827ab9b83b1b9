//! The exported FMI 2.0 C functions. Each is a thin shell: check the pointer, check the state
//! table, run the safe method inside `catch_unwind`, log a refusal. No panic crosses the ABI.
//! Every function is also assigned to its `fmi2*TYPE` typedef below, so the compiler checks
//! each signature against the standard's headers.

#![allow(non_snake_case, non_upper_case_globals)]

use crate::fmu_state::{self, StateRecord};
use crate::instance::{Instance, Outcome, Refusal, INSTANCE_MAGIC};
use crate::logger::{Logger, Severity};
use crate::machine::{Call, State};
use crate::variables::GUID;
use fmi_sys::fmi2::*;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

const STATE_MAGIC: u64 = 0x5653_4a5f_5354_4154;

/// A saved FMU state as handed to the master.
struct SavedState {
    magic: u64,
    record: StateRecord,
}

const OK: fmi2Status = fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// # Safety
/// `c` is null or a pointer returned by `fmi2Instantiate` and not yet freed.
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    if c.is_null() {
        return None;
    }
    let inst = unsafe { &mut *(c as *mut Instance) };
    (inst.magic == INSTANCE_MAGIC).then_some(inst)
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `body` for a legal call on a live instance; refusals are logged and, as in the
/// Reference-FMUs, an error leaves the instance Terminated.
fn run(c: fmi2Component, call: Call, body: impl FnOnce(&mut Instance) -> Outcome) -> fmi2Status {
    // SAFETY: the master passes the component it got from fmi2Instantiate (or null).
    let Some(inst) = (unsafe { instance(c) }) else {
        return ERROR;
    };
    if !call.is_allowed_in(inst.state) {
        inst.log(
            Severity::Error,
            &format!(
                "{}: Illegal call sequence (the instance is in state {:?})",
                call.name(),
                inst.state
            ),
        );
        inst.state = State::Terminated;
        return ERROR;
    }
    let result = catch_unwind(AssertUnwindSafe(|| body(&mut *inst)));
    match result {
        Ok(Ok(())) => OK,
        Ok(Err(Refusal { severity, message })) => {
            inst.log(severity, &format!("{}: {message}", call.name()));
            if severity == Severity::Error {
                inst.state = State::Terminated;
            }
            severity.status()
        }
        Err(panic) => {
            inst.log(
                Severity::Error,
                &format!("{}: internal error: {}", call.name(), panic_text(&*panic)),
            );
            inst.state = State::Terminated;
            ERROR
        }
    }
}

/// Borrows `n` elements at `p`; a null pointer is only allowed when `n == 0`.
///
/// # Safety
/// When non-null, `p` points to `n` valid elements.
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Outcome<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Refusal::error(format!("argument {what} must not be NULL")));
    }
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// As [`slice`], for writable memory.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Outcome<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Refusal::error(format!("argument {what} must not be NULL")));
    }
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn out_ptr<'a, T>(p: *mut T, what: &str) -> Outcome<&'a mut T> {
    // SAFETY: non-null pointers from the master point to writable storage of type T.
    unsafe { p.as_mut() }.ok_or_else(|| Refusal::error(format!("argument {what} must not be NULL")))
}

// ---------------------------------------------------------------------------------------------
// Inquiry, logging, creation and destruction

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    fmi2TypesPlatform.as_ptr() as *const c_char
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    fmi2Version.as_ptr() as *const c_char
}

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
        let name = (!instanceName.is_null())
            .then(|| {
                unsafe { CStr::from_ptr(instanceName) }
                    .to_string_lossy()
                    .into_owned()
            })
            .unwrap_or_default();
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

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    run(
        c,
        Call::EnterInitializationMode,
        Instance::enter_initialization_mode,
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    run(
        c,
        Call::ExitInitializationMode,
        Instance::exit_initialization_mode,
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    run(c, Call::Terminate, Instance::terminate)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    run(c, Call::Reset, Instance::reset)
}

// ---------------------------------------------------------------------------------------------
// Getters and setters

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    run(c, Call::GetReal, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        inst.get_real(vrs, values)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    run(c, Call::GetInteger, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        inst.get_integer(vrs, values)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    run(c, Call::GetBoolean, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice_mut(value, nvr, "value") }?;
        let mut flags = vec![false; nvr];
        inst.get_boolean(vrs, &mut flags)?;
        for (out, flag) in values.iter_mut().zip(flags) {
            *out = flag as fmi2Boolean;
        }
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    run(c, Call::GetString, |_| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        unsafe { slice_mut(value, nvr, "value") }?;
        match vrs.first() {
            Some(vr) => Err(Refusal::error(format!(
                "value reference {vr} is not a String variable (this FMU has none)"
            ))),
            None => Ok(()),
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    run(c, Call::SetReal, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        inst.set_real(vrs, values)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    run(c, Call::SetInteger, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        inst.set_integer(vrs, values)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    run(c, Call::SetBoolean, |inst| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        let values = unsafe { slice(value, nvr, "value") }?;
        let flags: Vec<bool> = values.iter().map(|&v| v != 0).collect();
        inst.set_boolean(vrs, &flags)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    run(c, Call::SetString, |_| {
        let vrs = unsafe { slice(vr, nvr, "vr") }?;
        unsafe { slice(value, nvr, "value") }?;
        match vrs.first() {
            Some(vr) => Err(Refusal::error(format!(
                "value reference {vr} is not a String variable (this FMU has none)"
            ))),
            None => Ok(()),
        }
    })
}

// ---------------------------------------------------------------------------------------------
// FMU state

/// # Safety
/// `state` is null or a pointer this FMU returned and has not freed.
unsafe fn saved<'a>(state: fmi2FMUstate) -> Outcome<&'a mut SavedState> {
    let s = unsafe { (state as *mut SavedState).as_mut() }
        .ok_or_else(|| Refusal::error("argument FMUstate must not be NULL"))?;
    if s.magic != STATE_MAGIC {
        return Err(Refusal::error(
            "FMUstate was not created by this FMU, or was freed",
        ));
    }
    Ok(s)
}

/// Puts `record` into the state at `*slot` if `inst` owns it, or else into a new state that `inst`
/// owns. A state of another instance is never overwritten: that instance frees it, which would
/// leave this instance's master with a dangling pointer.
fn store(inst: &mut Instance, slot: &mut fmi2FMUstate, record: StateRecord) {
    let owned = !slot.is_null() && inst.saved_states.contains(&(*slot as usize));
    // SAFETY: an owned state is alive: it leaves the list when it is freed.
    if let (true, Ok(existing)) = (owned, unsafe { saved(*slot) }) {
        existing.record = record;
    } else {
        let state = Box::into_raw(Box::new(SavedState {
            magic: STATE_MAGIC,
            record,
        }));
        inst.saved_states.push(state as usize);
        *slot = state as fmi2FMUstate;
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    run(c, Call::GetFmuState, |inst| {
        let slot = out_ptr(FMUstate, "FMUstate")?;
        let record = inst.record();
        store(inst, slot, record);
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    run(c, Call::SetFmuState, |inst| {
        let saved = unsafe { saved(FMUstate) }?;
        inst.restore(&saved.record)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    run(c, Call::FreeFmuState, |inst| {
        let slot = out_ptr(FMUstate, "FMUstate")?;
        if slot.is_null() {
            return Ok(());
        }
        // Ownership first, so that a pointer this instance does not own is never dereferenced.
        let address = *slot as usize;
        let Some(at) = inst.saved_states.iter().position(|&a| a == address) else {
            return Err(Refusal::error(
                "FMUstate belongs to another instance: free it with the instance that made it",
            ));
        };
        let saved = unsafe { saved(*slot) }?;
        inst.saved_states.swap_remove(at);
        saved.magic = 0;
        // SAFETY: created by Box::into_raw in `store`.
        drop(unsafe { Box::from_raw(*slot as *mut SavedState) });
        *slot = std::ptr::null_mut();
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    run(c, Call::SerializedFmuStateSize, |_| {
        let saved = unsafe { saved(FMUstate) }?;
        let bytes = fmu_state::serialize(&saved.record).map_err(Refusal::error)?;
        *out_ptr(size, "size")? = bytes.len();
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    run(c, Call::SerializeFmuState, |_| {
        let saved = unsafe { saved(FMUstate) }?;
        let bytes = fmu_state::serialize(&saved.record).map_err(Refusal::error)?;
        if size != bytes.len() {
            return Err(Refusal::error(format!(
                "size is {size} but the serialized state has {} bytes (see fmi2SerializedFMUstateSize)",
                bytes.len()
            )));
        }
        let out = unsafe { slice_mut(serializedState as *mut u8, size, "serializedState") }?;
        out.copy_from_slice(&bytes);
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    run(c, Call::DeSerializeFmuState, |inst| {
        let slot = out_ptr(FMUstate, "FMUstate")?;
        let bytes = unsafe { slice(serializedState as *const u8, size, "serializedState") }?;
        let record = fmu_state::deserialize(bytes).map_err(Refusal::error)?;
        store(inst, slot, record);
        Ok(())
    })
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
    run(c, Call::GetDirectionalDerivative, |_| {
        Err(Refusal::error(
            "directional derivatives are not provided (providesDirectionalDerivative=false)",
        ))
    })
}

// ---------------------------------------------------------------------------------------------
// Co-Simulation

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    run(c, Call::SetRealInputDerivatives, |_| {
        Err(Refusal::error(
            "inputs cannot be interpolated (canInterpolateInputs=false)",
        ))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    run(c, Call::GetRealOutputDerivatives, |_| {
        Err(Refusal::error(
            "output derivatives are not provided (maxOutputDerivativeOrder=0)",
        ))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    run(c, Call::DoStep, |inst| {
        inst.do_step(currentCommunicationPoint, communicationStepSize)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    run(c, Call::CancelStep, |_| {
        Err(Refusal::error("no asynchronous step is in progress"))
    })
}

fn status_kind_name(s: fmi2StatusKind) -> String {
    match s {
        fmi2StatusKind_fmi2DoStepStatus => "fmi2DoStepStatus".into(),
        fmi2StatusKind_fmi2PendingStatus => "fmi2PendingStatus".into(),
        fmi2StatusKind_fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime".into(),
        fmi2StatusKind_fmi2Terminated => "fmi2Terminated".into(),
        other => format!("unknown status kind {other}"),
    }
}

fn not_available(s: fmi2StatusKind) -> Outcome {
    Err(Refusal::discard(format!(
        "{} is not available: this FMU never returns fmi2Pending",
        status_kind_name(s)
    )))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Status,
) -> fmi2Status {
    run(c, Call::GetStatus, |_| not_available(s))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    run(c, Call::GetRealStatus, |inst| {
        if s != fmi2StatusKind_fmi2LastSuccessfulTime {
            return not_available(s);
        }
        *out_ptr(value, "value")? = inst.last_successful_time();
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    run(c, Call::GetIntegerStatus, |_| not_available(s))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    run(c, Call::GetBooleanStatus, |inst| {
        if s != fmi2StatusKind_fmi2Terminated {
            return not_available(s);
        }
        *out_ptr(value, "value")? = inst.terminate_simulation() as fmi2Boolean;
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    run(c, Call::GetStringStatus, |_| not_available(s))
}

// ---------------------------------------------------------------------------------------------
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
