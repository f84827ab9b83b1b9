//! What the exported functions of both versions share: finding the instance behind a pointer,
//! checking the call against the state table, running the safe body inside `catch_unwind`,
//! borrowing C arrays, and handing out, restoring and freeing saved states. FMI 2.0 and 3.0 give
//! OK, Warning, Discard and Error the same numbers (0 to 3), so one status type serves both.

use crate::instance::{Instance, Outcome, Refusal, Snapshot, INSTANCE_MAGIC};
use crate::logger::{Logger, Severity};
use crate::machine::{Call, State};
use crate::model::{variable, Model, Type, Value};
use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// `fmi2Status` or `fmi3Status`: OK 0, Warning 1, Discard 2, Error 3.
pub type Status = u32;
/// fmi2OK, fmi3OK
pub const OK: Status = 0;
/// fmi2Error, fmi3Error
pub const ERROR: Status = 3;

/// The status a call returns when it ends with a message of `severity`.
pub fn status(severity: Severity) -> Status {
    match severity {
        Severity::Ok => 0,
        Severity::Warning => 1,
        Severity::Discard => 2,
        Severity::Error => 3,
    }
}

/// The live instance behind `c`: `None` when `c` is null or its magic number is not (or no
/// longer) [`INSTANCE_MAGIC`].
///
/// # Safety
/// `c` is null or a pointer returned by this FMU's instantiate function and not yet freed.
pub unsafe fn instance<'a, M: Model>(c: *mut c_void) -> Option<&'a mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    let inst = unsafe { &mut *(c as *mut Instance<M>) };
    (inst.magic == INSTANCE_MAGIC).then_some(inst)
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `body` for a legal call on a live instance. A refusal is logged; an Error (an illegal
/// call included) leaves the instance Failed, as FMI asks.
///
/// # Safety
/// As [`instance`] for `c`.
pub unsafe fn run<M: Model>(
    c: *mut c_void,
    call: Call,
    name: &str,
    body: impl FnOnce(&mut Instance<M>) -> Outcome,
) -> Status {
    // SAFETY: the importer passes the pointer it got from instantiation (or null).
    let Some(inst) = (unsafe { instance::<M>(c) }) else {
        return ERROR;
    };
    if !call.is_allowed_in(inst.state) {
        inst.log(
            Severity::Error,
            &format!(
                "{name}: illegal call sequence (the instance is in state {:?})",
                inst.state
            ),
        );
        inst.state = State::Failed;
        return ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(Ok(())) => OK,
        Ok(Err(Refusal { severity, message })) => {
            inst.log(severity, &format!("{name}: {message}"));
            if severity == Severity::Error {
                inst.state = State::Failed;
            }
            status(severity)
        }
        Err(panic) => {
            inst.log(
                Severity::Error,
                &format!("{name}: internal error: {}", panic_text(&*panic)),
            );
            inst.state = State::Failed;
            ERROR
        }
    }
}

/// Borrows `n` elements at `p`; null is only allowed when `n == 0`.
///
/// # Safety
/// When non-null, `p` points to `n` valid elements.
pub unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Outcome<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Refusal::error(format!("argument {what} must not be NULL")));
    }
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Borrows `n` writable elements at `p`; null is only allowed when `n == 0`.
///
/// # Safety
/// As [`slice()`], for writable memory.
pub unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Outcome<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Refusal::error(format!("argument {what} must not be NULL")));
    }
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// The output argument at `p` (named `what` in the refusal when it is null).
///
/// # Safety
/// `p` is null or points to writable storage for a `T`.
pub unsafe fn out<'a, T>(p: *mut T, what: &str) -> Outcome<&'a mut T> {
    unsafe { p.as_mut() }.ok_or_else(|| Refusal::error(format!("argument {what} must not be NULL")))
}

/// The C string at `p` (`None` when null), with any invalid UTF-8 replaced.
///
/// # Safety
/// `p` is null or a NUL-terminated string.
pub unsafe fn text(p: *const c_char) -> Option<String> {
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// Gets `vrs` of type `ty` into `values`, converted by `convert`.
pub fn get_values<M: Model, T>(
    inst: &mut Instance<M>,
    vrs: &[u32],
    values: &mut [T],
    ty: Type,
    convert: impl Fn(Value) -> Option<T>,
) -> Outcome {
    for (vr, slot) in vrs.iter().zip(values) {
        let value = inst.get(*vr, ty)?;
        *slot = convert(value).ok_or_else(|| Refusal::error("internal: mistyped value"))?;
    }
    Ok(())
}

/// Sets `vrs` to `values`, each made a [`Value`] by `convert`.
pub fn set_values<M: Model, T: Copy>(
    inst: &mut Instance<M>,
    vrs: &[u32],
    values: &[T],
    convert: impl Fn(T) -> Value,
) -> Outcome {
    for (vr, value) in vrs.iter().zip(values) {
        inst.set(*vr, convert(*value))?;
    }
    Ok(())
}

/// Refuses access to `vrs` through a type the model has no variable of (`type_label`, as the C
/// function names it).
pub fn no_such_type<M: Model>(vrs: &[u32], type_label: &str) -> Outcome {
    match vrs.first() {
        None => Ok(()),
        Some(vr) => Err(Refusal::error(match variable::<M>(*vr) {
            Some(v) => format!(
                "{} (value reference {vr}) is {}, not {type_label} (this FMU has no \
                 {type_label} variables)",
                v.name,
                crate::instance::type_name::<M>(v.ty)
            ),
            None => format!("there is no variable with value reference {vr}"),
        })),
    }
}

/// Creates an instance for `instanceName` if `token` is `M`'s, and `accept` agrees.
///
/// # Safety
/// `instance_name` and `token` are null or NUL-terminated strings.
pub unsafe fn instantiate<M: Model>(
    instance_name: *const c_char,
    token: *const c_char,
    logger: impl FnOnce(&str) -> Option<Logger>,
    logging_on: bool,
    accept: impl FnOnce() -> Result<(), String>,
) -> *mut c_void {
    let created = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the importer passes NUL-terminated strings or null.
        let name = unsafe { text(instance_name) }.unwrap_or_default();
        let logger = logger(if name.is_empty() { "?" } else { &name })?;
        let refuse = |message: &str| {
            logger.log(
                Severity::Error,
                "logStatusError",
                &format!("instantiate: {message}"),
            );
            None
        };
        if name.trim().is_empty() {
            return refuse("the instance name must not be empty");
        }
        let token = unsafe { text(token) };
        if token.as_deref() != Some(M::INFO.token) {
            return refuse(&format!(
                "wrong GUID or instantiation token {token:?}, expected {}",
                M::INFO.token
            ));
        }
        if let Err(message) = accept() {
            return refuse(&message);
        }
        let inst = Box::new(Instance::<M>::new(logger, logging_on));
        Some(Box::into_raw(inst) as *mut c_void)
    }));
    created.ok().flatten().unwrap_or(std::ptr::null_mut())
}

/// Frees the instance and every saved state it still owns.
///
/// # Safety
/// As [`instance`] for `c`.
pub unsafe fn free_instance<M: Model>(c: *mut c_void) {
    let _ = catch_unwind(|| {
        // SAFETY: see `instance`.
        let Some(inst) = (unsafe { instance::<M>(c) }) else {
            return;
        };
        inst.magic = 0;
        for address in std::mem::take(&mut inst.saved_states) {
            // SAFETY: every listed address came from Box::into_raw in `get_state` and leaves the
            // list when `free_state` frees it.
            drop(unsafe { Box::from_raw(address as *mut Snapshot<M>) });
        }
        // SAFETY: `c` came from Box::into_raw in `instantiate`.
        drop(unsafe { Box::from_raw(c as *mut Instance<M>) });
    });
}

/// Saves the instance's state into `*slot`: in place when `*slot` is a state this instance owns,
/// else into a new one. A state of another instance is never written to.
///
/// # Safety
/// `slot` is null or points to a writable state pointer.
pub unsafe fn get_state<M: Model>(inst: &mut Instance<M>, slot: *mut *mut c_void) -> Outcome {
    inst.check_state_capability()?;
    let slot = unsafe { out(slot, "FMUstate") }?;
    let snapshot = inst.snapshot();
    let address = *slot as usize;
    if !slot.is_null() && inst.saved_states.contains(&address) {
        // SAFETY: the address is one of ours and live (it is in the list).
        unsafe { *(address as *mut Snapshot<M>) = snapshot };
    } else {
        let fresh = Box::into_raw(Box::new(snapshot));
        inst.saved_states.push(fresh as usize);
        *slot = fresh as *mut c_void;
    }
    Ok(())
}

/// Restores the instance to the saved state `state`, which it must own.
///
/// # Safety
/// `state` is any pointer: only one this instance owns is read.
pub unsafe fn set_state<M: Model>(inst: &mut Instance<M>, state: *mut c_void) -> Outcome {
    inst.check_state_capability()?;
    if !inst.saved_states.contains(&(state as usize)) {
        return Err(Refusal::error(
            "FMUstate was not saved by this instance, or was freed",
        ));
    }
    // SAFETY: listed, so live and ours.
    let snapshot = unsafe { &*(state as *const Snapshot<M>) }.clone();
    inst.restore(&snapshot);
    Ok(())
}

/// Frees the saved state at `*slot`, which the instance must own, and sets `*slot` to null (a
/// null `*slot` is a no-op).
///
/// # Safety
/// `slot` is null or points to a writable state pointer.
pub unsafe fn free_state<M: Model>(inst: &mut Instance<M>, slot: *mut *mut c_void) -> Outcome {
    inst.check_state_capability()?;
    let slot = unsafe { out(slot, "FMUstate") }?;
    if slot.is_null() {
        return Ok(());
    }
    let address = *slot as usize;
    let Some(index) = inst.saved_states.iter().position(|&a| a == address) else {
        return Err(Refusal::error(
            "FMUstate was not saved by this instance, or was already freed",
        ));
    };
    inst.saved_states.swap_remove(index);
    // SAFETY: it was listed, so it came from Box::into_raw in `get_state`.
    drop(unsafe { Box::from_raw(address as *mut Snapshot<M>) });
    *slot = std::ptr::null_mut();
    Ok(())
}
