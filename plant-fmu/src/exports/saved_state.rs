//! FMU states: saving, restoring and freeing them, and their serialization. A saved state is only
//! ever read after its magic number is checked, and only freed by the instance that owns it.

use super::{out_ptr, run, slice, slice_mut};
use crate::fmu_state::{self, StateRecord};
use crate::instance::{Instance, Outcome, Refusal};
use crate::machine::Call;
use fmi_sys::fmi2::*;

const STATE_MAGIC: u64 = 0x5653_4a5f_5354_4154;

/// A saved FMU state as handed to the master.
pub(super) struct SavedState {
    pub(super) magic: u64,
    record: StateRecord,
}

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

/// Saves the instance's state into `*FMUstate`: in place when it is a state this instance
/// owns, else into a new one.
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

/// Restores a state saved by this FMU, after checking it whole.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    run(c, Call::SetFmuState, |inst| {
        let saved = unsafe { saved(FMUstate) }?;
        inst.restore(&saved.record)
    })
}

/// Frees a state this instance saved and sets `*FMUstate` to null (null is a no-op).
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

/// The size in bytes of the serialized form of `FMUstate`.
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

/// Writes the serialized form of `FMUstate` (exactly `size` bytes, see
/// fmi2SerializedFMUstateSize) into `serializedState`.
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

/// Reads a serialized state into `*FMUstate` (reused when this instance owns it); a buffer that
/// is corrupt, truncated or of another model or format version is refused.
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
