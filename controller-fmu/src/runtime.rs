//! Where the commands come from: the policy itself, in this process ([`Runtime::Embedded`]), or a
//! running controller over Zenoh ([`Runtime::Zenoh`]), through the same step client the
//! orchestrator uses (`vsj_zenoh::step`). Either way one step is one [`StepRequest`] and one
//! [`StepReply`], so the two transports give the FMU the same values.

use controller::policy::{Command, Policy};
use controller::service::Settings;
use std::time::Duration;
use vsj_protocol::{Encoding, PolicyKind, StepReply, StepRequest, VERSION};
use vsj_zenoh::step::Controller;
use zenoh::Wait;

/// The parameters of the zenoh transport.
#[derive(Clone, Debug, PartialEq)]
pub struct ZenohParams {
    /// where the controller listens (`zenoh.endpoint`), e.g. `tcp/127.0.0.1:7447`
    pub endpoint: String,
    /// the `{run}` of the keys (`zenoh.run`)
    pub run: String,
    /// the wire encoding of requests and replies (`zenoh.encoding`)
    pub encoding: Encoding,
    /// the wait for each reply (`zenoh.timeout_ms`)
    pub timeout: Duration,
    /// the wait for the controller's liveliness token and queryable at initialization
    /// (`zenoh.wait_ms`)
    pub wait: Duration,
}

/// A running controller's session, and the client of its step key.
pub struct ZenohLink {
    controller: Option<Controller>,
    session: zenoh::Session,
    run: String,
}

impl Drop for ZenohLink {
    /// Closes the session (Zenoh bounds it by 10 s, reached only with a stuck peer): the run's
    /// `orchestrator/alive` token goes with it, so the controller frees the run.
    fn drop(&mut self) {
        drop(self.controller.take());
        let _ = self.session.close().wait();
    }
}

/// The source of the commands.
pub enum Runtime {
    /// the policy, stepped here
    Embedded(Box<dyn Policy + Send>),
    /// a controller on Zenoh (boxed: a session is large)
    Zenoh(Box<ZenohLink>),
}

/// The wire reply of a policy's command, as controller-svc sends it.
pub fn reply_of(seq: u64, command: Command) -> StepReply {
    StepReply {
        version: VERSION,
        seq,
        tau_d: command.tau_d,
        brake: command.brake,
        tau_r: command.tau_r,
        k_cmd: command.k_cmd,
        k_desired: command.k_desired,
        theta_r_desired: command.theta_r_desired,
        stats: command.stats,
    }
}

/// The policy `kind` with the TOML `settings` (the controller-svc `--config` format).
pub fn embedded(kind: PolicyKind, settings: &str) -> Result<Runtime, String> {
    let settings: Settings =
        toml::from_str(settings).map_err(|e| format!("settings: {}", e.message()))?;
    let policy = settings
        .policy(kind)
        .map_err(|e| format!("policy {kind}: {e:#}"))?;
    Ok(Runtime::Embedded(policy))
}

/// Connects to the controller of `params.run` at `params.endpoint`, waiting up to `params.wait`
/// for its liveliness token and its queryable.
pub fn zenoh(params: &ZenohParams) -> Result<Runtime, String> {
    pin_library();
    let config = vsj_zenoh::config(&[], std::slice::from_ref(&params.endpoint), None)
        .map_err(|e| format!("zenoh.endpoint {:?}: {e:#}", params.endpoint))?;
    let session = vsj_zenoh::open(config).map_err(|e| format!("{e:#}"))?;
    let controller = Controller::connect(
        &session,
        &params.run,
        params.encoding,
        params.timeout,
        params.wait,
    );
    match controller {
        Ok(controller) => Ok(Runtime::Zenoh(Box::new(ZenohLink {
            controller: Some(controller),
            session,
            run: params.run.clone(),
        }))),
        Err(e) => {
            let _ = session.close().wait();
            Err(format!(
                "{e:#} (zenoh.endpoint = {:?}, zenoh.wait_ms = {})",
                params.endpoint,
                params.wait.as_millis()
            ))
        }
    }
}

impl Runtime {
    /// The command of `request`.
    pub fn step(&mut self, request: &StepRequest, joints: usize) -> Result<StepReply, String> {
        match self {
            Runtime::Embedded(policy) => policy
                .step(request.t, request.dt, request.contact, &request.state)
                .map(|command| reply_of(request.seq, command))
                .map_err(|e| format!("the policy refused the state at t = {}: {e}", request.t)),
            Runtime::Zenoh(link) => {
                let controller = link.controller.as_ref().expect("held until drop");
                controller
                    .step(request, joints)
                    .map_err(|e| format!("{e} (zenoh.run = {:?})", link.run))
            }
        }
    }
}

/// Keeps this library mapped after the importer unloads it. Zenoh's runtime threads are
/// process-wide and outlive every session (they cannot be stopped and restarted), so an importer
/// that frees the instance and then `dlclose`s the library (fmpy does) would otherwise leave
/// those threads running unmapped code. `RTLD_NODELETE` on an already loaded library makes its
/// `dlclose` leave it in memory; it costs nothing when the library stays loaded.
fn pin_library() {
    static PINNED: std::sync::Once = std::sync::Once::new();
    PINNED.call_once(|| {
        let mut info: libc::Dl_info = unsafe { std::mem::zeroed() };
        let here = pin_library as *const libc::c_void;
        // SAFETY: dladdr fills `info` for an address inside a loaded object; dli_fname then
        // points to that object's path, which stays valid while it is loaded.
        unsafe {
            if libc::dladdr(here, &mut info) != 0 && !info.dli_fname.is_null() {
                // The handle is never closed: that is the point.
                let _ = libc::dlopen(
                    info.dli_fname,
                    libc::RTLD_NOW | libc::RTLD_NOLOAD | libc::RTLD_NODELETE,
                );
            }
        }
    });
}
