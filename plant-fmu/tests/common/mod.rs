//! Shared test helpers: a `log` sink that keeps FMU messages per instance name, and the path
//! of the packaged FMU.
#![allow(dead_code)]

use std::sync::{Mutex, OnceLock};

struct Capture;

static MESSAGES: Mutex<Vec<(String, String)>> = Mutex::new(Vec::new());

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, record: &log::Record) {
        MESSAGES
            .lock()
            .unwrap()
            .push((record.target().to_string(), record.args().to_string()));
    }
    fn flush(&self) {}
}

/// Installs the capturing logger once per test binary.
pub fn capture_logs() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        log::set_boxed_logger(Box::new(Capture)).expect("logger");
        log::set_max_level(log::LevelFilter::Trace);
    });
}

/// Messages logged so far by the instance called `name`.
pub fn messages(name: &str) -> Vec<String> {
    MESSAGES
        .lock()
        .unwrap()
        .iter()
        .filter(|(t, _)| t == name)
        .map(|(_, m)| m.clone())
        .collect()
}

/// The packaged FMU; `cargo xtask fmu` builds it (the README's test command runs that first).
pub fn fmu_path() -> std::path::PathBuf {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../target/fmu/vsj_space_manipulator.fmu");
    assert!(
        path.exists(),
        "{} is missing: run `cargo xtask fmu` first",
        path.display()
    );
    path
}
