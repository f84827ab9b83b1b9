//! Spawning controller-svc on a free loopback port, and stopping it by its PID.

use anyhow::{anyhow, Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// A child process that is killed and reaped when dropped. It remembers how it was started, so
/// that [`ChildGuard::restart`] can start it again on the same port.
pub struct ChildGuard {
    /// the process
    pub child: Child,
    /// the Zenoh endpoint it listens on (`tcp/127.0.0.1:PORT` when spawned here)
    pub endpoint: String,
    port: u16,
    binary: PathBuf,
    args: Vec<std::ffi::OsString>,
    log: Option<PathBuf>,
}

impl ChildGuard {
    /// Guards a process started elsewhere; it cannot be restarted.
    pub fn adopt(child: Child, endpoint: String) -> Self {
        Self {
            child,
            endpoint,
            port: 0,
            binary: PathBuf::new(),
            args: vec![],
            log: None,
        }
    }

    /// Whether the process has exited (it is reaped if so).
    pub fn exited(&mut self) -> bool {
        !matches!(self.child.try_wait(), Ok(None))
    }

    /// Stops the process if it still runs, and starts it again with the same arguments on the
    /// same port; its log, if any, is appended to.
    pub fn restart(&mut self) -> Result<()> {
        if self.port == 0 {
            return Err(anyhow!("this process was not started by spawn_controller"));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        let mut cmd = Command::new(&self.binary);
        cmd.args(&self.args)
            .stdin(Stdio::piped())
            .stdout(Stdio::null());
        match &self.log {
            Some(path) => {
                let file = std::fs::OpenOptions::new()
                    .append(true)
                    .create(true)
                    .open(path)
                    .with_context(|| format!("opening {}", path.display()))?;
                cmd.stderr(file);
            }
            None => {
                cmd.stderr(Stdio::inherit());
            }
        }
        self.child = cmd
            .spawn()
            .map_err(|e| anyhow!("restarting the controller {}: {e}", self.binary.display()))?;
        let port = self.port;
        wait_for_port(self, port, std::time::Duration::from_secs(10))
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The controller-svc binary: $VSJ_CONTROLLER_SVC, else next to this executable, else on PATH.
pub fn controller_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("VSJ_CONTROLLER_SVC") {
        return PathBuf::from(p);
    }
    let sibling = std::env::current_exe().ok().and_then(|e| {
        let dir = e.parent()?;
        // test binaries live in target/<profile>/deps
        [
            dir.join("controller-svc"),
            dir.parent()?.join("controller-svc"),
        ]
        .into_iter()
        .find(|p| p.exists())
    });
    sibling.unwrap_or_else(|| PathBuf::from("controller-svc"))
}

/// A loopback TCP port that was free a moment ago.
pub fn free_port() -> Result<u16> {
    let listener =
        std::net::TcpListener::bind("127.0.0.1:0").context("finding a free loopback port")?;
    Ok(listener.local_addr()?.port())
}

/// Starts controller-svc listening on a fresh loopback port with `policy` and `config`.
pub fn spawn_controller(
    policy: &str,
    config: Option<&Path>,
    log: Option<&Path>,
) -> Result<ChildGuard> {
    spawn_controller_with(policy, config, log, &[])
}

/// As [`spawn_controller`], with extra controller-svc arguments (such as `--run-prefix P`).
pub fn spawn_controller_with(
    policy: &str,
    config: Option<&Path>,
    log: Option<&Path>,
    extra: &[String],
) -> Result<ChildGuard> {
    let port = free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let binary = controller_binary();
    // --stop-with-stdin: the child's stdin is a pipe whose write end only this process holds
    // (Rust opens it close-on-exec), so the controller stops when this process ends, even by
    // SIGKILL, when no Drop runs.
    let mut args: Vec<std::ffi::OsString> = [
        "--listen",
        &endpoint,
        "--policy",
        policy,
        "--stop-with-stdin",
    ]
    .iter()
    .map(Into::into)
    .collect();
    args.extend(extra.iter().map(Into::into));
    if let Some(config) = config {
        args.push("--config".into());
        args.push(config.into());
    }
    let mut cmd = Command::new(&binary);
    cmd.args(&args).stdin(Stdio::piped()).stdout(Stdio::null());
    match log {
        Some(path) => {
            let file = std::fs::File::create(path)
                .with_context(|| format!("creating {}", path.display()))?;
            cmd.stderr(file);
        }
        None => {
            cmd.stderr(Stdio::inherit());
        }
    }
    let child = cmd.spawn().map_err(|e| anyhow!("starting the controller {}: {e} (build it with cargo build --release -p controller-svc, or set VSJ_CONTROLLER_SVC)", binary.display()))?;
    let mut guard = ChildGuard {
        child,
        endpoint,
        port,
        binary,
        args,
        log: log.map(Path::to_path_buf),
    };
    wait_for_port(&mut guard, port, std::time::Duration::from_secs(10))?;
    Ok(guard)
}

/// Waits until the child listens on `port`, so that the first Zenoh connect succeeds instead of
/// waiting out Zenoh's reconnection period.
fn wait_for_port(guard: &mut ChildGuard, port: u16, wait: std::time::Duration) -> Result<()> {
    let deadline = std::time::Instant::now() + wait;
    let address = std::net::SocketAddr::from(([127, 0, 0, 1], port));
    loop {
        if std::net::TcpStream::connect_timeout(&address, std::time::Duration::from_millis(50))
            .is_ok()
        {
            return Ok(());
        }
        if let Some(status) = guard.child.try_wait()? {
            return Err(anyhow!("the controller exited during start-up ({status})"));
        }
        if std::time::Instant::now() > deadline {
            return Err(anyhow!(
                "the controller did not listen on 127.0.0.1:{port} within {} s",
                wait.as_secs()
            ));
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}
