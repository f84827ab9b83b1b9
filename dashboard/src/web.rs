//! The HTTP side: the page and its assets (embedded in the binary), a read-only JSON API, and a
//! WebSocket per browser that pushes the watched run's samples and a status four times a second.
//!
//! Read only: every route is a GET, and the one thing a browser may say on its WebSocket is which
//! run it watches. The `Host` header must name the server's own loopback address (so a DNS
//! rebinding page cannot read it), unless remote access was allowed; a WebSocket's `Origin`, when
//! given, must be the page's own.

use crate::ingest::{now_us, LinkState, Shared};
use axum::body::Body;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::json;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");

/// The largest message a browser may send (a `{"watch": run}`), bytes.
const MAX_CLIENT_MESSAGE: usize = 1024;
/// Messages coalesced into one WebSocket frame at most.
const MAX_BATCH: usize = 256;
/// Period of the status message.
pub const STATUS_PERIOD: Duration = Duration::from_millis(250);

/// What the handlers share.
pub struct App {
    /// the store and the clients, behind one lock
    pub shared: Arc<Mutex<Shared>>,
    /// the Zenoh session's links
    pub links: Arc<LinkState>,
    /// `Host` values accepted; None accepts any (remote access allowed)
    pub allowed_hosts: Option<Vec<String>>,
    /// the session's mode and endpoints, for the page
    pub zenoh: serde_json::Value,
    /// whether the session was told to connect somewhere: no connection is then a lost link
    pub expects_peer: bool,
}

impl App {
    fn lock(&self) -> std::sync::MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The status message: the Zenoh link, the counters and the runs (without samples).
    pub fn status(&self) -> serde_json::Value {
        let now = now_us();
        let shared = self.lock();
        let connected = self.links.connected();
        let lost = !connected && (self.expects_peer || shared.store.any_case_in_progress(now));
        let limits = shared.store.limits();
        json!({
            "type": "status",
            "now_us": now,
            "zenoh": {
                "connected": connected,
                "lost": lost,
                "peers": self.links.peers.load(Ordering::Relaxed),
                "routers": self.links.routers.load(Ordering::Relaxed),
                "losses": self.links.losses.load(Ordering::Relaxed),
                "session": self.zenoh,
            },
            "server": {
                "samples": shared.store.counters,
                "ingest_dropped": self.links.ingest_dropped.load(Ordering::Relaxed),
                "clients": shared.hub.counters(),
                "limits": {"max_runs": limits.max_runs, "max_samples": limits.max_samples},
                "runs_held": shared.store.run_count(),
            },
            "runs": shared.store.briefs(now),
        })
    }
}

/// The routes.
pub fn router(app: Arc<App>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { asset(INDEX_HTML, "text/html; charset=utf-8") }),
        )
        .route(
            "/app.js",
            get(|| async { asset(APP_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/style.css",
            get(|| async { asset(STYLE_CSS, "text/css; charset=utf-8") }),
        )
        .route("/api/status", get(status))
        .route("/api/runs", get(runs))
        .route("/api/runs/{run}", get(run))
        .route("/ws", get(websocket))
        .layer(middleware::from_fn_with_state(app.clone(), guard))
        .with_state(app)
}

fn asset(body: &'static str, mime: &'static str) -> Response {
    ([(header::CONTENT_TYPE, mime)], body).into_response()
}

fn refuse(status: StatusCode, why: &str) -> Response {
    (status, Json(json!({ "error": why }))).into_response()
}

/// The `Host` check, and the headers every answer carries.
async fn guard(State(app): State<Arc<App>>, request: Request, next: Next) -> Response {
    if let Some(allowed) = &app.allowed_hosts {
        let host = request
            .headers()
            .get(header::HOST)
            .and_then(|h| h.to_str().ok())
            .unwrap_or("");
        if !allowed.iter().any(|a| a.eq_ignore_ascii_case(host)) {
            return refuse(
                StatusCode::FORBIDDEN,
                &format!("Host {host:?} is not this dashboard's address"),
            );
        }
    }
    let mut response = next.run(request).await;
    let headers = response.headers_mut();
    for (name, value) in [
        (
            header::CONTENT_SECURITY_POLICY,
            "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; \
             img-src 'self' data:; base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
        ),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        (header::REFERRER_POLICY, "no-referrer"),
        (header::CACHE_CONTROL, "no-store"),
        (header::X_FRAME_OPTIONS, "DENY"),
    ] {
        headers.insert(name, HeaderValue::from_static(value));
    }
    response
}

async fn status(State(app): State<Arc<App>>) -> Response {
    Json(app.status()).into_response()
}

async fn runs(State(app): State<Arc<App>>) -> Response {
    let now = now_us();
    Json(json!({ "runs": app.lock().store.summaries(now) })).into_response()
}

async fn run(State(app): State<Arc<App>>, Path(id): Path<String>) -> Response {
    let now = now_us();
    // Serialised under the lock, which the ingest thread waits for (never the Zenoh side).
    let body = app.lock().store.snapshot(&id, now).map(|s| s.to_string());
    match body {
        Some(body) => (
            [(header::CONTENT_TYPE, "application/json")],
            Body::from(body),
        )
            .into_response(),
        None => refuse(StatusCode::NOT_FOUND, &format!("unknown run {id:?}")),
    }
}

/// Whether a WebSocket's `Origin` (if any) is the page's own: the same host and port as `Host`.
fn same_origin(headers: &HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return true;
    };
    let host = headers.get(header::HOST).and_then(|h| h.to_str().ok());
    let origin = origin.to_str().ok().and_then(|o| o.strip_prefix("http://"));
    matches!((origin, host), (Some(o), Some(h)) if o.eq_ignore_ascii_case(h))
}

async fn websocket(
    State(app): State<Arc<App>>,
    headers: HeaderMap,
    upgrade: WebSocketUpgrade,
) -> Response {
    if !same_origin(&headers) {
        return refuse(StatusCode::FORBIDDEN, "cross-origin WebSocket refused");
    }
    let joined = app.lock().hub.join();
    match joined {
        None => refuse(
            StatusCode::SERVICE_UNAVAILABLE,
            "too many browsers connected (--max-clients)",
        ),
        Some((id, queue)) => upgrade
            .max_message_size(MAX_CLIENT_MESSAGE)
            .max_frame_size(MAX_CLIENT_MESSAGE)
            .on_upgrade(move |socket| client(socket, app, id, queue)),
    }
}

/// What a browser may say.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Watch {
    /// the run to get the samples of (None: none)
    watch: Option<String>,
}

async fn send_text(socket: &mut WebSocket, text: String) -> bool {
    socket.send(Message::Text(text.into())).await.is_ok()
}

/// One browser: the hello, then its queue (coalesced into frames) and its `watch` requests.
async fn client(
    mut socket: WebSocket,
    app: Arc<App>,
    id: u64,
    mut queue: tokio::sync::mpsc::Receiver<crate::hub::Message>,
) {
    let hello = json!({
        "type": "hello",
        "server": concat!("vsj-dashboard ", env!("CARGO_PKG_VERSION")),
        "status_period_ms": STATUS_PERIOD.as_millis() as u64,
        "metrics": vsj_metrics::Metric::ALL
            .iter()
            .map(|m| json!({"name": m.name(), "unit": m.unit()}))
            .collect::<Vec<_>>(),
    });
    let mut open = send_text(&mut socket, hello.to_string()).await
        && send_text(&mut socket, app.status().to_string()).await;
    while open {
        tokio::select! {
            next = queue.recv() => match next {
                Some(first) => {
                    let mut batch = vec![first];
                    while batch.len() < MAX_BATCH {
                        match queue.try_recv() {
                            Ok(m) => batch.push(m),
                            Err(_) => break,
                        }
                    }
                    let text = if batch.len() == 1 {
                        batch[0].to_string()
                    } else {
                        format!("[{}]", batch.join(","))
                    };
                    open = send_text(&mut socket, text).await;
                }
                None => {
                    // dropped by the hub: the browser did not keep up
                    let _ = socket
                        .send(Message::Close(Some(CloseFrame {
                            code: 4000,
                            reason: "too slow: the queue filled up; reconnect".into(),
                        })))
                        .await;
                    open = false;
                }
            },
            said = socket.recv() => match said {
                Some(Ok(Message::Text(text))) => {
                    let reply = match serde_json::from_str::<Watch>(&text) {
                        Ok(w) => watch(&app, id, w.watch),
                        Err(e) => Some(json!({"type": "error", "error": format!("not understood: {e}")}).to_string()),
                    };
                    if let Some(reply) = reply {
                        open = send_text(&mut socket, reply).await;
                    }
                }
                Some(Ok(Message::Close(_))) | Some(Err(_)) | None => open = false,
                Some(Ok(_)) => {}
            },
        }
    }
    app.lock().hub.leave(id);
}

/// Registers what client `id` watches and returns the snapshot to send first: under one lock, so
/// that the updates queued after it are exactly those that follow it.
fn watch(app: &App, id: u64, run: Option<String>) -> Option<String> {
    let now = now_us();
    let mut shared = app.lock();
    if !shared.hub.watch(id, run.clone()) {
        return None;
    }
    let run = run?;
    Some(match shared.store.snapshot(&run, now) {
        Some(snapshot) => snapshot.to_string(),
        None => json!({"type": "unknown_run", "run": run}).to_string(),
    })
}

/// Sends the status to every client every [`STATUS_PERIOD`].
pub async fn tick(app: Arc<App>) {
    let mut every = tokio::time::interval(STATUS_PERIOD);
    loop {
        every.tick().await;
        let message: crate::hub::Message = app.status().to_string().into();
        app.lock().hub.send_all(&message);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn websocket_origins_must_be_the_pages() {
        let mut h = HeaderMap::new();
        h.insert(header::HOST, "127.0.0.1:8080".parse().unwrap());
        assert!(same_origin(&h), "no Origin: not a browser page");
        h.insert(header::ORIGIN, "http://127.0.0.1:8080".parse().unwrap());
        assert!(same_origin(&h));
        h.insert(header::ORIGIN, "http://evil.example".parse().unwrap());
        assert!(!same_origin(&h));
        h.insert(header::ORIGIN, "null".parse().unwrap());
        assert!(!same_origin(&h));
    }
}
