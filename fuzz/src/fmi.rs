//! Driving the FMU's exported C ABI in-process: instantiation with a real logger callback, a
//! count of the errors it logs, and a look at the instance's machine state.

use fmi_sys::fmi2::*;
use std::ffi::CString;
use std::ptr::null_mut;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Once;
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::instance::Instance;
use vsj_space_manipulator::machine::State;
use vsj_space_manipulator::variables::GUID;

pub const OK: fmi2Status = fmi2Status_fmi2OK;
pub const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
pub const ERROR: fmi2Status = fmi2Status_fmi2Error;

static ERRORS_LOGGED: AtomicUsize = AtomicUsize::new(0);
static MESSAGES_LOGGED: AtomicUsize = AtomicUsize::new(0);

/// Counts what the FMU logs through fmi-sys's logger callback (which forwards to `log`).
struct Counter;

impl log::Log for Counter {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, record: &log::Record) {
        let text = record.args().to_string();
        assert!(!text.is_empty(), "an empty log message");
        MESSAGES_LOGGED.fetch_add(1, Ordering::Relaxed);
        if record.level() == log::Level::Error {
            ERRORS_LOGGED.fetch_add(1, Ordering::Relaxed);
        }
    }
    fn flush(&self) {}
}

/// Error-level messages logged so far, by every instance of this process.
pub fn errors_logged() -> usize {
    ERRORS_LOGGED.load(Ordering::Relaxed)
}

pub fn callbacks() -> fmi2CallbackFunctions {
    static LOGGER: Once = Once::new();
    LOGGER.call_once(|| {
        log::set_logger(&Counter).expect("one logger");
        log::set_max_level(log::LevelFilter::Trace);
    });
    fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    }
}

/// A Co-Simulation instance with the right GUID and a resource location, as a master makes it.
pub fn instantiate(name: &str, logging_on: bool) -> fmi2Component {
    let functions = callbacks();
    let name = CString::new(name).expect("no NUL");
    let guid = CString::new(GUID).expect("no NUL");
    let resources = CString::new("file:///tmp/vsj-fuzz/resources").expect("no NUL");
    // SAFETY: every pointer is valid for the duration of the call.
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            resources.as_ptr(),
            &functions,
            0,
            logging_on as fmi2Boolean,
        )
    };
    assert!(!c.is_null(), "a valid instantiation failed");
    c
}

/// The machine state of a live instance.
///
/// # Safety
/// `c` came from [`instantiate`] and has not been freed.
pub unsafe fn machine_state(c: fmi2Component) -> State {
    unsafe { (*(c as *const Instance)).state }
}

/// The current communication point of a StepComplete instance, through the ABI.
///
/// # Safety
/// As [`machine_state`].
pub unsafe fn current_time(c: fmi2Component) -> f64 {
    let mut t = f64::NAN;
    let status = unsafe { fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) };
    assert_eq!(
        status, OK,
        "LastSuccessfulTime is always available after initialization"
    );
    t
}

/// Drives a fresh instance to StepComplete at t = 0 with the default parameters.
///
/// # Safety
/// As [`machine_state`].
pub unsafe fn initialize(c: fmi2Component) {
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
    }
}
