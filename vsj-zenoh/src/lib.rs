//! The Zenoh side that every binary of the project shares, so that each does it the same way:
//!
//! - [`ZenohArgs`]: the `--listen`, `--connect` and `--zenoh-config` flags (one struct, flattened
//!   into each binary's command line, as Zenoh's own examples share one `CommonArgs`), and
//!   [`config`], which turns them into a `zenoh::Config`: a loopback-friendly peer with multicast
//!   scouting off, or the given JSON5 file, whose named files are checked first ([`files`]);
//! - [`open`]: a session, with the error said plainly;
//! - [`configure_run`]: the client of the per-run settings key (`vsj/{run}/controller/settings`);
//! - [`discover_pool`]: the controllers reachable on a session, from their liveliness tokens;
//! - [`step`]: the client of a controller's step key (liveliness, one query per step on a reused
//!   querier, timeouts, a lost controller), shared by the orchestrator and the controller FMU.
//!
//! Key expressions come from `vsj_protocol::keys`; message encoding is `vsj_protocol::codec`.
//! This crate holds no control or co-simulation logic.

#![deny(missing_docs)]

pub mod files;
pub mod step;

use anyhow::{anyhow, bail, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vsj_protocol::keys::{self, Scope};
use zenoh::{Session, Wait};

/// The Zenoh flags of every binary of the project.
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct ZenohArgs {
    /// Zenoh endpoint to listen on (repeatable)
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable)
    #[arg(long)]
    pub connect: Vec<String>,
    /// a Zenoh JSON5 config that overrides the endpoint options
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
}

impl ZenohArgs {
    /// The session configuration these flags describe (see [`config`]).
    pub fn config(&self) -> Result<zenoh::Config> {
        config(&self.listen, &self.connect, self.zenoh_config.as_deref())
    }

    /// Whether no endpoint and no config file is given.
    pub fn is_empty(&self) -> bool {
        self.listen.is_empty() && self.connect.is_empty() && self.zenoh_config.is_none()
    }
}

/// A loopback-friendly Zenoh configuration: peer mode, multicast scouting off, the given
/// endpoints, and a refused connection retried soon. A config file, when given, replaces all of
/// it, after a check that the files it names can be read ([`files::check_files`]).
pub fn config(listen: &[String], connect: &[String], file: Option<&Path>) -> Result<zenoh::Config> {
    if let Some(file) = file {
        let config = zenoh::Config::from_file(file)
            .map_err(|e| anyhow!("reading Zenoh config {}: {e}", file.display()))?;
        files::check_files(&config, file)?;
        return Ok(config);
    }
    let mut config = zenoh::Config::default();
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow!("Zenoh config {key} = {value}: {e}"))
    };
    set("mode", "\"peer\"".into())?;
    set("scouting/multicast/enabled", "false".into())?;
    set("listen/endpoints", serde_json::to_string(listen)?)?;
    set("connect/endpoints", serde_json::to_string(connect)?)?;
    // Retry a refused connection soon rather than after Zenoh's default second.
    set(
        "connect/retry",
        "{period_init_ms: 50, period_max_ms: 1000, period_increase_factor: 2}".into(),
    )?;
    Ok(config)
}

/// Opens a session.
pub fn open(config: zenoh::Config) -> Result<Session> {
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("opening the Zenoh session: {e}"))
}

/// Sends a run's settings (TOML text, docs/wire-format.md) on `vsj/{run}/controller/settings`
/// and waits up to `timeout` for the controller's `ok`; a refusal carries the controller's reason.
pub fn configure_run(session: &Session, run: &str, text: &str, timeout: Duration) -> Result<()> {
    let key = keys::settings(run);
    let replies = session
        .get(&key)
        .payload(text.to_string())
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow!("sending the run settings on {key}: {e}"))?;
    match replies.recv_timeout(timeout + Duration::from_millis(100)) {
        Ok(Some(reply)) => match reply.result() {
            Ok(_) => Ok(()),
            Err(err) => Err(anyhow!(
                "the controller refused the run settings: {}",
                String::from_utf8_lossy(&err.payload().to_bytes())
            )),
        },
        _ => Err(anyhow!(
            "no controller answered on {key} (a controller-svc without per-run settings?)"
        )),
    }
}

/// The controllers of a pool, as their liveliness tokens announce them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Pool {
    /// members that each serve the runs of one prefix (`controller-svc --run-prefix P`)
    Prefixes(Vec<String>),
    /// no prefixed member, but controllers that serve every run
    ServeAll,
}

/// The pool reachable on `session`: waits up to `wait` until `want` prefixed members hold their
/// tokens (`vsj/{P}$*/controller/alive`), then takes one more look, since tokens can still be
/// arriving through a router. With fewer, it settles for those found; with none, for controllers
/// that serve every run; with nothing at all, it fails.
pub fn discover_pool(session: &Session, want: usize, wait: Duration) -> Result<Pool> {
    let deadline = Instant::now() + wait;
    let mut found = BTreeSet::new();
    let mut serve_all = false;
    let mut settled = false;
    loop {
        let replies = session
            .liveliness()
            .get(keys::alive(&Scope::All.chunk()))
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|e| anyhow!("querying the controllers' liveliness: {e}"))?;
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            match Scope::of_alive(sample.key_expr().as_str()) {
                Some(Scope::All) => serve_all = true,
                Some(Scope::Prefix(prefix)) => {
                    found.insert(prefix.to_string());
                }
                Some(Scope::Run(_)) | None => {}
            }
        }
        if found.len() >= want {
            if settled {
                break;
            }
            settled = true;
            std::thread::sleep(Duration::from_millis(300));
            continue;
        }
        if Instant::now() >= deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    if !found.is_empty() {
        if found.len() < want {
            log::warn!(
                "found {} pool members, fewer than the {want} asked for",
                found.len()
            );
        }
        return Ok(Pool::Prefixes(found.into_iter().collect()));
    }
    if serve_all {
        log::warn!("no controller-svc --run-prefix found: using the controllers that serve every run (each answers every run it hears)");
        return Ok(Pool::ServeAll);
    }
    bail!(
        "no controller reachable within {} ms (no liveliness token on {}); start the pool with controller-svc --connect <router> --run-prefix <P>",
        wait.as_millis(),
        keys::alive(&Scope::All.chunk())
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        zenoh: ZenohArgs,
    }

    #[test]
    fn the_flags_build_a_loopback_peer_config() {
        let cli = Cli::parse_from([
            "x",
            "--listen",
            "tcp/127.0.0.1:7001",
            "--connect",
            "tcp/127.0.0.1:7002",
            "--connect",
            "tcp/127.0.0.1:7003",
        ]);
        assert!(!cli.zenoh.is_empty());
        let config = cli.zenoh.config().unwrap();
        let get = |key: &str| config.get_json(key).unwrap();
        assert_eq!(get("mode"), "\"peer\"");
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("listen/endpoints"), "[\"tcp/127.0.0.1:7001\"]");
        assert_eq!(
            get("connect/endpoints"),
            "[\"tcp/127.0.0.1:7002\",\"tcp/127.0.0.1:7003\"]"
        );
        assert!(Cli::parse_from(["x"]).zenoh.is_empty());
    }

    #[test]
    fn a_config_file_that_is_missing_is_named() {
        let err = config(&[], &[], Some(Path::new("no/such/zenoh.json5")))
            .unwrap_err()
            .to_string();
        assert!(err.contains("no/such/zenoh.json5"), "{err}");
    }
}
