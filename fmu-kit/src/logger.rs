//! The importer's logger callback, in either FMI version. FMI 2.0's is C-variadic and reads the
//! message as a printf format, so the text always goes as the argument of `"%s"`.

use fmi_sys::{fmi2, fmi3};
use std::ffi::CString;

/// Severity of a message, as the status it comes with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// an event, logged under `logEvents` when the master asked for it
    Ok,
    /// a call that succeeded with a caveat
    Warning,
    /// a call whose result is to be thrown away; the instance stays usable
    Discard,
    /// a call refused; the instance is left Failed
    Error,
}

/// Where an instance's messages go: the logger callback the importer gave at instantiation. A
/// `None` callback drops every message.
pub enum Logger {
    /// `fmi2CallbackFunctions::logger` (C-variadic)
    Fmi2 {
        /// the importer's logger, from the callback functions given to fmi2Instantiate
        callback: fmi2::fmi2CallbackLogger,
        /// `componentEnvironment`, passed back with every message
        environment: fmi2::fmi2ComponentEnvironment,
        /// the instance name, passed with every message
        instance_name: CString,
    },
    /// the `logMessage` callback of fmi3InstantiateCoSimulation
    Fmi3 {
        /// the importer's callback
        callback: fmi3::fmi3LogMessageCallback,
        /// `instanceEnvironment`, passed back with every message
        environment: fmi3::fmi3InstanceEnvironment,
    },
}

/// A C string of `text`, with any NUL replaced (it would cut the message short).
pub fn c_text(text: &str) -> CString {
    CString::new(text.replace('\0', " ")).unwrap_or_default()
}

impl Logger {
    /// Sends `message` under the log `category` with the status of `severity`; nothing when there
    /// is no callback.
    pub fn log(&self, severity: Severity, category: &str, message: &str) {
        let category = c_text(category);
        let message = c_text(message);
        match self {
            Logger::Fmi2 {
                callback: Some(callback),
                environment,
                instance_name,
            } => {
                let status = match severity {
                    Severity::Ok => fmi2::fmi2Status_fmi2OK,
                    Severity::Warning => fmi2::fmi2Status_fmi2Warning,
                    Severity::Discard => fmi2::fmi2Status_fmi2Discard,
                    Severity::Error => fmi2::fmi2Status_fmi2Error,
                };
                // SAFETY: the importer gave this callback and environment at instantiation; every
                // pointer is a NUL-terminated string that outlives the call.
                unsafe {
                    callback(
                        *environment,
                        instance_name.as_ptr(),
                        status,
                        category.as_ptr(),
                        c"%s".as_ptr(),
                        message.as_ptr(),
                    )
                }
            }
            Logger::Fmi3 {
                callback: Some(callback),
                environment,
            } => {
                let status = match severity {
                    Severity::Ok => fmi3::fmi3Status_fmi3OK,
                    Severity::Warning => fmi3::fmi3Status_fmi3Warning,
                    Severity::Discard => fmi3::fmi3Status_fmi3Discard,
                    Severity::Error => fmi3::fmi3Status_fmi3Error,
                };
                // SAFETY: as above.
                unsafe { callback(*environment, status, category.as_ptr(), message.as_ptr()) }
            }
            _ => {}
        }
    }
}
