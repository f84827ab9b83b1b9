//! Regression tests for what the fuzz targets found (docs/fuzzing.md). Each input is also in
//! the target's corpus under `fuzz/corpus/`.

mod common;

use fmi_sys::fmi2::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;
use std::ptr::{null, null_mut};
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::variables::{GUID, VARIABLES};

const OK: fmi2Status = fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// Counts the bytes each thread has allocated and not freed, so that a test sees its own leaks
/// while other tests run on other threads.
struct Counting;

thread_local! {
    static LIVE_BYTES: Cell<isize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE_BYTES.with(|b| b.set(b.get() + layout.size() as isize));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE_BYTES.with(|b| b.set(b.get() - layout.size() as isize));
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn live_bytes() -> isize {
    LIVE_BYTES.with(|b| b.get())
}

fn instantiate(name: &CString, guid: &CString) -> fmi2Component {
    let functions = fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    };
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            &functions,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    c
}

/// fuzz/corpus/fmi_calls/leak-states-left-to-free-instance: a master that frees the instance
/// without freeing its FMU states first leaked them. FMI 2.0 §2.1.5 has fmi2FreeInstance free
/// everything the FMU allocated.
#[test]
fn fmu_states_left_to_free_instance_are_freed() {
    let name = CString::new("leak").unwrap();
    let guid = CString::new(GUID).unwrap();
    // One full cycle first, so that lazily allocated runtime buffers do not count.
    for round in 0..2 {
        let before = live_bytes();
        let c = instantiate(&name, &guid);
        let mut states: [fmi2FMUstate; 3] = [null_mut(); 3];
        unsafe {
            assert_eq!(fmi2EnterInitializationMode(c), OK);
            assert_eq!(fmi2ExitInitializationMode(c), OK);
            assert_eq!(fmi2GetFMUstate(c, &mut states[0]), OK);
            assert_eq!(fmi2DoStep(c, 0.0, 0.01, 0), OK);
            assert_eq!(fmi2GetFMUstate(c, &mut states[1]), OK);
            let mut size = 0;
            assert_eq!(fmi2SerializedFMUstateSize(c, states[1], &mut size), OK);
            let mut bytes = vec![0u8; size];
            assert_eq!(
                fmi2SerializeFMUstate(c, states[1], bytes.as_mut_ptr().cast(), size),
                OK
            );
            assert_eq!(
                fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), size, &mut states[2]),
                OK
            );
            drop(bytes);
            // A reset keeps the states usable and owned.
            assert_eq!(fmi2Reset(c), OK);
            assert_eq!(fmi2SetFMUstate(c, states[2]), OK);
            // The master frees one state itself and leaves two to fmi2FreeInstance.
            assert_eq!(fmi2FreeFMUstate(c, &mut states[0]), OK);
            assert!(states[0].is_null());
            fmi2FreeInstance(c);
        }
        let leaked = live_bytes() - before;
        if round == 1 {
            assert_eq!(leaked, 0, "{leaked} bytes leaked by fmi2FreeInstance");
        }
    }
}

/// A state may only be freed by the instance that made it, so that fmi2FreeInstance of its
/// owner never frees it twice. Using it in another instance still works.
#[test]
fn a_state_is_freed_only_by_its_own_instance() {
    let guid = CString::new(GUID).unwrap();
    let a = instantiate(&CString::new("owner").unwrap(), &guid);
    let b = instantiate(&CString::new("other").unwrap(), &guid);
    let mut state: fmi2FMUstate = null_mut();
    unsafe {
        assert_eq!(fmi2GetFMUstate(a, &mut state), OK);
        assert_eq!(fmi2SetFMUstate(b, state), OK);
        assert_eq!(fmi2FreeFMUstate(b, &mut state), ERROR);
        assert!(!state.is_null());
        // b is Terminated now; it can still be freed, and a keeps working.
        fmi2FreeInstance(b);
        assert_eq!(fmi2SetFMUstate(a, state), OK);
        assert_eq!(fmi2FreeFMUstate(a, &mut state), OK);
        assert!(state.is_null());
        fmi2FreeInstance(a);
    }
}

/// Found in review: fmi2GetFMUstate into a slot that holds another instance's state overwrote
/// that state, which the other instance then freed, leaving a dangling pointer. It now gets a new
/// state of its own, and the other instance's state is untouched.
#[test]
fn getting_a_state_into_another_instances_state_makes_a_new_one() {
    let guid = CString::new(GUID).unwrap();
    let a = instantiate(&CString::new("owner").unwrap(), &guid);
    let b = instantiate(&CString::new("other").unwrap(), &guid);
    let mut from_a: fmi2FMUstate = null_mut();
    unsafe {
        assert_eq!(fmi2GetFMUstate(a, &mut from_a), OK);
        let mut slot = from_a;
        assert_eq!(fmi2GetFMUstate(b, &mut slot), OK);
        assert!(!slot.is_null());
        assert_ne!(slot, from_a, "b wrote into a's state");
        // b owns the new one, a still owns its own
        assert_eq!(fmi2FreeFMUstate(b, &mut slot), OK);
        assert_eq!(fmi2SetFMUstate(a, from_a), OK);
        assert_eq!(fmi2FreeFMUstate(a, &mut from_a), OK);
        fmi2FreeInstance(b);
        fmi2FreeInstance(a);
    }
}

/// Runs `body` on a thread and fails if it has not finished within `seconds`.
fn within<T: Send + 'static>(seconds: u64, body: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(body()).unwrap());
    rx.recv_timeout(std::time::Duration::from_secs(seconds))
        .unwrap_or_else(|_| panic!("did not return within {seconds} s"))
}

/// fuzz/corpus/fmi_calls/timeout-huge-step: doStep(0, 1e300) integrated 0.01 s substeps
/// for ever. The integrator now gives up after DOPRI5's NMAX (100000) attempts, and the
/// doStep returns fmi2Error.
#[test]
fn a_huge_step_returns_an_error_instead_of_hanging() {
    let status = within(60, || {
        let guid = CString::new(GUID).unwrap();
        let c = instantiate(&CString::new("huge-step").unwrap(), &guid);
        unsafe {
            assert_eq!(fmi2EnterInitializationMode(c), OK);
            assert_eq!(fmi2ExitInitializationMode(c), OK);
            let mut before: fmi2FMUstate = null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut before), OK);
            let status = fmi2DoStep(c, 0.0, 1e300, 0);
            // The instance is Terminated, and a saved state brings it back.
            assert_eq!(fmi2SetFMUstate(c, before), OK);
            assert_eq!(fmi2DoStep(c, 0.0, 0.01, 0), OK);
            assert_eq!(fmi2FreeFMUstate(c, &mut before), OK);
            fmi2FreeInstance(c);
            status
        }
    });
    assert_eq!(status, ERROR);
}

/// The fmu_state input in the envelope the fuzz target gives it: magic, version, GUID, length,
/// CRC-32 around the payload that follows the mode byte.
fn wrapped(input: &[u8]) -> Vec<u8> {
    let payload = &input[1..];
    let mut out = Vec::new();
    out.extend_from_slice(vsj_space_manipulator::fmu_state::MAGIC);
    out.extend_from_slice(&vsj_space_manipulator::fmu_state::FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(GUID.len() as u32).to_le_bytes());
    out.extend_from_slice(GUID.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// fuzz/corpus/fmu_state/crash-subnormal-lever-length: a well-formed state whose plant has
/// vsj.L = 5.18067e-319 made fmi2SetFMUstate panic (caught at the ABI as "internal error").
/// The same parameter through fmi2SetReal made fmi2ExitInitializationMode panic. Both now
/// refuse with a message about the stiffness map.
#[test]
fn a_degenerate_stiffness_map_is_refused_without_a_panic() {
    common::capture_logs();
    let input = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fuzz/corpus/fmu_state/crash-subnormal-lever-length"
    ))
    .unwrap();
    let bytes = wrapped(&input);
    let guid = CString::new(GUID).unwrap();
    let c = instantiate(&CString::new("degenerate-state").unwrap(), &guid);
    let mut state: fmi2FMUstate = null_mut();
    unsafe {
        assert_eq!(
            fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut state),
            OK
        );
        assert_eq!(fmi2SetFMUstate(c, state), ERROR);
        assert_eq!(fmi2FreeFMUstate(c, &mut state), OK);
        fmi2FreeInstance(c);
    }
    let logged = common::messages("degenerate-state").join("\n");
    assert!(logged.contains("stiffness map"), "{logged}");
    assert!(!logged.contains("internal error"), "{logged}");

    let c = instantiate(&CString::new("degenerate-param").unwrap(), &guid);
    let lever = VARIABLES.iter().find(|v| v.name == "vsj.L").unwrap().vr;
    unsafe {
        assert_eq!(fmi2SetReal(c, &lever, 1, &5.18067e-319), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), ERROR);
        fmi2FreeInstance(c);
    }
    let logged = common::messages("degenerate-param").join("\n");
    assert!(logged.contains("stiffness map"), "{logged}");
    assert!(!logged.contains("internal error"), "{logged}");
}
