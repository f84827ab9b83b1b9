//! A sweep's controller pool: each member is a controller-svc serving the runs of its own id
//! prefix (`--run-prefix P`), so that every run has exactly one controller. Without a router the
//! pool is spawned here on loopback; with `--connect` (a Zenoh router) or a config file, it is
//! whatever members are reachable there, found by their liveliness tokens.

use crate::app::Network;
use crate::process::{spawn_controller_with, ChildGuard};
use anyhow::{anyhow, Result};
use std::path::Path;
use std::time::Duration;
use vsj_protocol::PolicyKind;
use vsj_zenoh::Pool as Found;
use zenoh::Session;

/// The controllers a sweep runs its cases on, and the session that reaches them.
pub struct Pool {
    /// the session of every run of the sweep
    pub session: Session,
    /// the run-id prefix of each member ("" for controllers that serve every run)
    pub prefixes: Vec<String>,
    /// whether the pool was found through a router rather than spawned
    pub remote: bool,
    /// the members spawned here, stopped by their PID when the pool is dropped
    _children: Vec<ChildGuard>,
}

impl Pool {
    /// The remote pool (`net` names a router or a config file), or `size` members spawned on
    /// loopback, each logging to `logs/w<k>.log`.
    pub fn start(
        net: &Network,
        size: usize,
        default_policy: PolicyKind,
        logs: &Path,
        wait: Duration,
        want: Option<usize>,
    ) -> Result<Self> {
        let remote = !net.zenoh.connect.is_empty() || net.zenoh.zenoh_config.is_some();
        if remote {
            let mut config = net.zenoh.config()?;
            if net.zenoh.zenoh_config.is_none() && net.zenoh.listen.is_empty() {
                // A router does not relay between two peers (zenoh 1.10, peer_to_peer routing), and
                // the pool members, connected to it without listeners, cannot reach us directly: be
                // its client.
                config
                    .insert_json5("mode", "\"client\"")
                    .map_err(|e| anyhow!("Zenoh config mode: {e}"))?;
            }
            let session = vsj_zenoh::open(config)?;
            let prefixes = match vsj_zenoh::discover_pool(&session, want.unwrap_or(1), wait)? {
                Found::Prefixes(prefixes) => prefixes,
                Found::ServeAll => vec![String::new()],
            };
            return Ok(Self {
                session,
                prefixes,
                remote,
                _children: vec![],
            });
        }
        std::fs::create_dir_all(logs)?;
        let prefixes: Vec<String> = (0..size).map(|k| format!("w{k}-")).collect();
        let mut children = vec![];
        for (k, prefix) in prefixes.iter().enumerate() {
            children.push(spawn_controller_with(
                default_policy.name(),
                None,
                Some(&logs.join(format!("w{k}.log"))),
                &["--run-prefix".to_string(), prefix.clone()],
            )?);
        }
        let mut zenoh = net.zenoh.clone();
        zenoh.connect = children.iter().map(|c| c.endpoint.clone()).collect();
        zenoh.zenoh_config = None;
        let session = vsj_zenoh::open(zenoh.config()?)?;
        Ok(Self {
            session,
            prefixes,
            remote,
            _children: children,
        })
    }

    /// Whether the pool is controllers that serve every run (found remotely, with no prefix).
    pub fn serves_all(&self) -> bool {
        self.prefixes.first().is_some_and(String::is_empty)
    }
}
