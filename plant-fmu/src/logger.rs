//! The master's logger callback. Messages are always passed as `"%s"` plus the text, so a `%`
//! in a message can never be read as a format directive.

use fmi_sys::fmi2::{fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status};
use std::ffi::CString;

/// Severity, as fmi2Status.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// fmi2OK: an event, logged only when the master turned logging on
    Ok,
    /// fmi2Warning: the call succeeded with a caveat
    Warning,
    /// fmi2Discard: the call's result is to be thrown away; the instance stays usable
    Discard,
    /// fmi2Error: the call was refused and the instance is left Terminated
    Error,
}

impl Severity {
    /// The fmi2Status a call returns with a message of this severity.
    pub fn status(self) -> fmi2Status {
        use fmi_sys::fmi2::*;
        match self {
            Severity::Ok => fmi2Status_fmi2OK,
            Severity::Warning => fmi2Status_fmi2Warning,
            Severity::Discard => fmi2Status_fmi2Discard,
            Severity::Error => fmi2Status_fmi2Error,
        }
    }
}

/// Where an instance's messages go: the master's `fmi2CallbackFunctions::logger`, with the
/// environment and the instance name it passes back with every message.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
}

fn c_text(text: &str) -> CString {
    CString::new(text.replace('\0', " ")).unwrap_or_default()
}

impl Logger {
    /// A logger that calls `callback` (none: messages are dropped) for the instance `name`.
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        name: &str,
    ) -> Self {
        Self {
            callback,
            environment,
            instance_name: c_text(name),
        }
    }

    /// Sends `message` under the log `category` with the status of `severity`.
    pub fn log(&self, severity: Severity, category: &str, message: &str) {
        let Some(callback) = self.callback else {
            return;
        };
        let category = c_text(category);
        let message = c_text(message);
        // SAFETY: the master gave us this callback and environment at instantiation; every
        // pointer passed is a valid NUL-terminated string that outlives the call.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                severity.status(),
                category.as_ptr(),
                c"%s".as_ptr(),
                message.as_ptr(),
            );
        }
    }
}
