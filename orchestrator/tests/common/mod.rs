//! Helpers shared by the orchestrator's integration tests: paths of the built binaries, free
//! loopback ports, and child processes that are stopped by their PID when dropped.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Child;

/// The workspace root (scenario paths are relative to it).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The text of a shipped scenario (`scenarios/{name}.toml`) for a copy written elsewhere: its
/// relative `[fmu] path` (relative to `scenarios/`) made absolute.
#[allow(dead_code)]
pub fn shipped_scenario(name: &str) -> String {
    let text = std::fs::read_to_string(root().join("scenarios").join(format!("{name}.toml")))
        .expect("a shipped scenario");
    let relative = "path = \"../target/fmu/";
    assert!(
        text.contains(relative),
        "scenarios/{name}.toml: the fmu path moved"
    );
    text.replace(
        relative,
        &format!("path = \"{}/target/fmu/", root().display()),
    )
}

/// controller-svc, built next to the orchestrator binary.
pub fn controller_binary() -> PathBuf {
    let path = PathBuf::from(env!("CARGO_BIN_EXE_orchestrator")).with_file_name("controller-svc");
    assert!(
        path.exists(),
        "{} missing: cargo build --release -p controller-svc",
        path.display()
    );
    path
}

/// A loopback port that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A process killed (by its PID, through its handle) and reaped when dropped.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Waits up to `limit` for the process to exit; panics with `what` if it does not.
pub fn wait_exit(
    proc: &mut Proc,
    limit: std::time::Duration,
    what: &str,
) -> std::process::ExitStatus {
    let deadline = std::time::Instant::now() + limit;
    loop {
        if let Some(status) = proc.0.try_wait().unwrap() {
            return status;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "{what} (after {limit:?})"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Waits up to 10 s until a queryable serves `querier`'s key.
pub fn wait_served(querier: &zenoh::query::Querier<'_>) {
    use zenoh::Wait;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while !querier.matching_status().wait().unwrap().matching() {
        assert!(
            std::time::Instant::now() < deadline,
            "controller never came up"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}
