//! The importer's logger callback, in either FMI version. FMI 2.0's is C-variadic and reads the
//! message as a printf format, so the text always goes as the argument of `"%s"`.

use fmi_sys::{fmi2, fmi3};
use std::ffi::CString;

/// Severity of a message, as the status it comes with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    Ok,
    Warning,
    Discard,
    Error,
}

pub enum Logger {
    Fmi2 {
        callback: fmi2::fmi2CallbackLogger,
        environment: fmi2::fmi2ComponentEnvironment,
        instance_name: CString,
    },
    Fmi3 {
        callback: fmi3::fmi3LogMessageCallback,
        environment: fmi3::fmi3InstanceEnvironment,
    },
}

/// A C string of `text`, with any NUL replaced (it would cut the message short).
pub fn c_text(text: &str) -> CString {
    CString::new(text.replace('\0', " ")).unwrap_or_default()
}

impl Logger {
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
