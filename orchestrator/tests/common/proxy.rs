//! A TCP proxy for link faults: it forwards loopback connections to a target port, and the test can
//! cut it (close every connection and refuse new ones) and restore it. An action can fire once the
//! client side has sent a number of bytes, which puts a fault at a reproducible point of a run.
#![allow(dead_code)]

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

type Action = Box<dyn FnOnce(&Proxy) + Send>;

struct Shared {
    target: u16,
    refusing: AtomicBool,
    stopped: AtomicBool,
    connections: Mutex<Vec<TcpStream>>,
    /// bytes forwarded from clients to the target
    upstream: AtomicUsize,
    trigger: Mutex<Option<(usize, Action)>>,
    /// connections accepted and forwarded
    pub accepted: AtomicUsize,
}

/// A handle on the proxy (cheap to clone). The [`ProxyGuard`] stops it.
#[derive(Clone)]
pub struct Proxy {
    pub port: u16,
    shared: Arc<Shared>,
}

/// Stops the proxy and closes its connections when dropped.
pub struct ProxyGuard(pub Proxy);

impl Drop for ProxyGuard {
    fn drop(&mut self) {
        self.0.shared.stopped.store(true, Ordering::SeqCst);
        self.0.cut();
        // wake the accept loop
        let _ = TcpStream::connect(("127.0.0.1", self.0.port));
    }
}

impl Proxy {
    /// Listens on a free loopback port and forwards to `127.0.0.1:{target}`.
    pub fn start(target: u16) -> ProxyGuard {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let proxy = Proxy {
            port,
            shared: Arc::new(Shared {
                target,
                refusing: AtomicBool::new(false),
                stopped: AtomicBool::new(false),
                connections: Mutex::new(vec![]),
                upstream: AtomicUsize::new(0),
                trigger: Mutex::new(None),
                accepted: AtomicUsize::new(0),
            }),
        };
        let accept = proxy.clone();
        std::thread::spawn(move || accept.accept_loop(listener));
        ProxyGuard(proxy)
    }

    /// Runs `action` once, on the forwarding thread, when clients have sent `bytes` in total,
    /// before that chunk is forwarded.
    pub fn on_upstream_bytes(&self, bytes: usize, action: impl FnOnce(&Proxy) + Send + 'static) {
        *self.shared.trigger.lock().unwrap() = Some((bytes, Box::new(action)));
    }

    /// Closes every connection and refuses new ones until [`Proxy::restore`].
    pub fn cut(&self) {
        self.shared.refusing.store(true, Ordering::SeqCst);
        for c in self.shared.connections.lock().unwrap().drain(..) {
            let _ = c.shutdown(Shutdown::Both);
        }
    }

    pub fn restore(&self) {
        self.shared.refusing.store(false, Ordering::SeqCst);
    }

    pub fn accepted(&self) -> usize {
        self.shared.accepted.load(Ordering::SeqCst)
    }

    fn accept_loop(self, listener: TcpListener) {
        for client in listener.incoming() {
            if self.shared.stopped.load(Ordering::SeqCst) {
                return;
            }
            let Ok(client) = client else { continue };
            if self.shared.refusing.load(Ordering::SeqCst) {
                let _ = client.shutdown(Shutdown::Both);
                continue;
            }
            let address = SocketAddr::from(([127, 0, 0, 1], self.shared.target));
            let Ok(server) = TcpStream::connect_timeout(&address, Duration::from_secs(1)) else {
                // the target is down: the client sees the connection close, and retries
                let _ = client.shutdown(Shutdown::Both);
                continue;
            };
            let _ = (client.set_nodelay(true), server.set_nodelay(true));
            {
                let mut connections = self.shared.connections.lock().unwrap();
                connections.push(client.try_clone().unwrap());
                connections.push(server.try_clone().unwrap());
            }
            self.shared.accepted.fetch_add(1, Ordering::SeqCst);
            let (c2, s2) = (client.try_clone().unwrap(), server.try_clone().unwrap());
            let up = self.clone();
            std::thread::spawn(move || up.pump(client, server, true));
            let down = self.clone();
            std::thread::spawn(move || down.pump(s2, c2, false));
        }
    }

    fn pump(&self, mut from: TcpStream, mut to: TcpStream, upstream: bool) {
        let mut buffer = [0u8; 16 * 1024];
        loop {
            let n = match from.read(&mut buffer) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            if upstream {
                let total = self.shared.upstream.fetch_add(n, Ordering::SeqCst) + n;
                let fire = {
                    let mut trigger = self.shared.trigger.lock().unwrap();
                    match trigger.as_ref() {
                        Some((at, _)) if total >= *at => trigger.take().map(|(_, a)| a),
                        _ => None,
                    }
                };
                if let Some(action) = fire {
                    action(self);
                }
            }
            if self.shared.refusing.load(Ordering::SeqCst) || to.write_all(&buffer[..n]).is_err() {
                break;
            }
        }
        let _ = from.shutdown(Shutdown::Both);
        let _ = to.shutdown(Shutdown::Both);
    }
}
