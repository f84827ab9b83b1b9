//! The live dashboard (`vsj-dashboard`): an HTTP server that joins the Zenoh network, subscribes
//! to every run's `telemetry`, `stiffness`, `optimizer` and `estimate` publications and to the
//! orchestrator's case announcements and true states, and pushes them to browsers over WebSocket.
//! The page (embedded in the binary, no CDN) draws the manipulator to scale with its joints
//! coloured by stiffness, plots the base rate, joint rates, stiffness, the optimiser and the
//! deflections (true, measured, estimated), shows the estimator's offsets and the passivity
//! guard, and gives the SPEC §5 metrics of finished cases (computed by `vsj-metrics`), fixed and
//! soft-grasp overlaid when a `compare` showed both.
//!
//! It only listens: it never publishes, queries or declares anything on Zenoh, and its HTTP side is
//! read only and bound to loopback unless told otherwise. Slow browsers cannot slow the Zenoh side:
//! every hand-off is bounded and non-blocking ([`ingest`], [`hub`]). It is a crate of its own so
//! that the orchestrator does not pull in the web stack; `orchestrator dashboard` runs this binary.

#![deny(missing_docs)]

pub mod hub;
pub mod ingest;
pub mod store;
pub mod web;

use anyhow::{anyhow, bail, Context, Result};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Wait;

/// The line printed on stdout once the server listens and the Zenoh session is open; the URL
/// follows it. The orchestrator and the tests wait for it.
pub const READY: &str = "vsj-dashboard: serving ";

/// The dashboard's settings (its command-line flags).
#[derive(Clone, Debug)]
pub struct Options {
    /// HTTP address to serve on
    pub http: SocketAddr,
    /// serve on an address that is not loopback (refused otherwise)
    pub allow_remote: bool,
    /// the Zenoh endpoints or config file (no endpoint: connect to [`DEFAULT_CONNECT`])
    pub zenoh: vsj_zenoh::ZenohArgs,
    /// what the store keeps
    pub limits: store::Limits,
    /// browsers served at once; one more is refused
    pub max_clients: usize,
    /// messages queued per browser before it is dropped as too slow
    pub client_queue: usize,
    /// payloads queued between Zenoh and the ingest thread before they are dropped (and counted)
    pub ingest_queue: usize,
    /// stop when standard input reaches its end
    pub stop_with_stdin: bool,
}

/// The endpoints of the session when none are given: connect to a controller on the default
/// port, as `orchestrator monitor` does.
pub const DEFAULT_CONNECT: &str = "tcp/127.0.0.1:7447";

/// Where a dashboard that is only told to connect to loopback endpoints also listens, so that the
/// peers it meets there can connect to it (docs/dashboard.md, "Which topologies carry the
/// announcements").
pub const GOSSIP_LISTEN: &str = "tcp/127.0.0.1:0";

/// Whether a Zenoh endpoint (`proto/host:port`, maybe with `#...` options) names a loopback host.
fn is_loopback_endpoint(endpoint: &str) -> bool {
    let address = endpoint.split('#').next().unwrap_or("");
    let Some((_, host_port)) = address.split_once('/') else {
        return false;
    };
    let host = host_port
        .rsplit_once(':')
        .map_or(host_port, |(host, _)| host)
        .trim_start_matches('[')
        .trim_end_matches(']');
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

fn endpoints(config: &zenoh::Config, key: &str) -> Vec<String> {
    config
        .get_json(key)
        .ok()
        .and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok())
        .map(|v| match v {
            serde_json::Value::Array(a) => a,
            // a config may give endpoints per mode ({router: [...], peer: [...], client: [...]})
            serde_json::Value::Object(m) => m
                .into_iter()
                .flat_map(|(_, v)| match v {
                    serde_json::Value::Array(a) => a,
                    _ => vec![],
                })
                .collect(),
            _ => vec![],
        })
        .unwrap_or_default()
        .into_iter()
        .filter_map(|e| e.as_str().map(str::to_string))
        .collect()
}

/// Serves until SIGINT or SIGTERM.
pub fn serve(options: Options) -> Result<()> {
    if !options.http.ip().is_loopback() && !options.allow_remote {
        bail!(
            "refusing to serve on {}, which is not a loopback address: the dashboard shows every \
             run's telemetry to whoever reaches it. Pass --allow-remote to do it anyway",
            options.http
        );
    }
    let mut zenoh = options.zenoh.clone();
    if zenoh.listen.is_empty() && zenoh.connect.is_empty() {
        zenoh.connect = vec![DEFAULT_CONNECT.to_string()];
    }
    if zenoh.zenoh_config.is_none()
        && zenoh.listen.is_empty()
        && zenoh.connect.iter().all(|e| is_loopback_endpoint(e))
    {
        // Zenoh peers do not relay for peers: an orchestrator that connects to the same controller
        // reaches this dashboard only over a link of its own. Listening on a free loopback port
        // makes one: the controller's gossip tells the orchestrator where, and it connects.
        zenoh.listen = vec![GOSSIP_LISTEN.to_string()];
    }
    let config = zenoh.config()?;
    let mode = config
        .get_json("mode")
        .ok()
        .and_then(|m| serde_json::from_str::<String>(&m).ok())
        .unwrap_or_else(|| "peer".into());
    let (listen, connect) = (
        endpoints(&config, "listen/endpoints"),
        endpoints(&config, "connect/endpoints"),
    );
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("opening the Zenoh session: {e}"))?;
    let shared = Arc::new(Mutex::new(ingest::Shared {
        store: store::Store::new(options.limits),
        hub: hub::Hub::new(options.max_clients, options.client_queue),
    }));
    let links = Arc::new(ingest::LinkState::default());
    let _subscribers = ingest::start(
        &session,
        shared.clone(),
        links.clone(),
        options.ingest_queue,
    )?;
    ingest::watch_links(session.clone(), links.clone(), Duration::from_millis(100));

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the HTTP runtime")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(options.http)
            .await
            .with_context(|| format!("binding {}", options.http))?;
        let bound = listener.local_addr()?;
        let port = bound.port();
        let allowed_hosts = (!options.allow_remote).then(|| {
            vec![
                bound.to_string(),
                format!("localhost:{port}"),
                format!("127.0.0.1:{port}"),
                format!("[::1]:{port}"),
            ]
        });
        let app = Arc::new(web::App {
            shared,
            links,
            allowed_hosts,
            expects_peer: !connect.is_empty(),
            zenoh: serde_json::json!({ "mode": mode, "listen": listen, "connect": connect }),
        });
        tokio::spawn(web::tick(app.clone()));
        println!("{READY}http://{bound}/");
        // One write for the whole line: an orchestrator that started this dashboard shares its
        // stderr, and eprintln! writes piece by piece, so their lines could interleave.
        let line = format!(
            "vsj-dashboard: Zenoh {mode}, listening on {listen:?}, connecting to {connect:?}; \
             subscribed to {:?}\n",
            ingest::KEYS
        );
        {
            use std::io::Write;
            let _ = std::io::stderr().write_all(line.as_bytes());
        }
        axum::serve(listener, web::router(app))
            .with_graceful_shutdown(stopped(options.stop_with_stdin))
            .await
            .context("serving HTTP")
    })?;
    // Zenoh's close can wait 10 s on a stuck peer: bound it.
    let closer = std::thread::spawn(move || {
        let _ = session.close().wait();
    });
    let deadline = std::time::Instant::now() + Duration::from_secs(2);
    while !closer.is_finished() && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

/// Resolves on SIGINT or SIGTERM, or (with `stdin`) when standard input ends.
async fn stopped(stdin: bool) {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .expect("installing the SIGTERM handler");
    let (tx, eof) = tokio::sync::oneshot::channel::<()>();
    if stdin {
        std::thread::spawn(move || {
            let mut sink = [0u8; 256];
            while matches!(std::io::Read::read(&mut std::io::stdin(), &mut sink), Ok(n) if n > 0) {}
            let _ = tx.send(());
        });
    } else {
        std::mem::forget(tx);
    }
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
        _ = eof => {}
    }
    eprintln!("vsj-dashboard: stopping");
}

#[cfg(test)]
mod tests {
    use super::is_loopback_endpoint;

    #[test]
    fn loopback_endpoints_are_told_from_others() {
        for e in [
            "tcp/127.0.0.1:7447",
            "tcp/localhost:7447",
            "tcp/[::1]:7447",
            "tls/127.0.0.1:7447#iface=lo",
            "udp/127.0.0.2:9",
        ] {
            assert!(is_loopback_endpoint(e), "{e}");
        }
        for e in [
            "tcp/10.0.0.5:7447",
            "tcp/[::]:7447",
            "tcp/example.org:7447",
            "7447",
        ] {
            assert!(!is_loopback_endpoint(e), "{e}");
        }
    }
}
