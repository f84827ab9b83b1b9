//! The controller as a Zenoh service (SPEC.md §3): a queryable on `vsj/*/controller/step` (or one
//! run's key), per-run policy state (`seq == 0` starts or resets a run), the `stiffness`,
//! `telemetry` and `optimizer` publications, and the liveliness token.
//!
//! A bad request gets an `ErrorReply` through `reply_err` naming the problem; the service goes on
//! serving every run. Replies and publications use the encoding the run's requests came in.
//!
//! Lifetime of a run's state (additive to SPEC §3):
//! - an orchestrator may hold the liveliness token `vsj/{run}/orchestrator/alive` while its run goes on;
//!   when the token goes away, the run's state is freed once the run has been quiet for
//!   [`Limits::end_grace`] and the token has not come back (so that a late withdrawal cannot free a
//!   run restarted under the same id, nor a short link drop a run that goes on);
//! - a run without that token (a Python orchestrator, say) is freed after [`Limits::idle_timeout`] without
//!   requests, and so are per-run settings that no `seq == 0` ever used.
//!
//! One idea per module:
//! - [`settings`]: the `--config` file and the per-run settings waiting for their run;
//! - [`registry`]: the pure run registry ([`Service::handle_at`] is a state machine, tested without Zenoh);
//! - [`publish`]: the step's publications, on their own thread;
//! - `shard`: a worker's part of the registry, and the gate that lets a cheap step be served where it
//!   arrives without passing the worker's queued events;
//! - [`serve`]: the queryables, the tokens and the workers.

pub mod publish;
pub mod registry;
pub mod serve;
pub mod settings;
mod shard;

pub use registry::{Answer, Freed, Limits, Refusal, Served, Service, Status};
pub use serve::{echo, serve, serve_scope};
pub use settings::{
    PendingSettings, RunSettings, Settings, MAX_PENDING_SETTINGS, MAX_SETTINGS_BYTES,
};
pub use vsj_protocol::keys::Scope;
pub use vsj_protocol::PolicyKind;
