//! The browsers connected over WebSocket, each with a bounded queue of outgoing messages.
//!
//! Messages are handed over with `try_send`, never awaited: a client whose queue is full is
//! dropped (its queue closes, so its task ends the connection) and counted. So a slow or stuck
//! browser costs at most its queue's memory, and never slows the Zenoh side or the other clients.

use serde::Serialize;
use std::sync::Arc;
use tokio::sync::mpsc::{self, error::TrySendError};

/// One message's JSON text, shared by every client it goes to.
pub type Message = Arc<str>;

struct Client {
    id: u64,
    /// the run whose samples it gets
    watching: Option<String>,
    queue: mpsc::Sender<Message>,
}

/// Counters of the clients.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct ClientCounters {
    /// browsers connected now
    pub connected: usize,
    /// connections accepted since start-up
    pub accepted: u64,
    /// connections refused because `max_clients` were connected
    pub refused: u64,
    /// clients dropped because their queue was full (too slow, or stuck)
    pub dropped_slow: u64,
}

/// Every connected client.
pub struct Hub {
    clients: Vec<Client>,
    next_id: u64,
    max_clients: usize,
    queue: usize,
    counters: ClientCounters,
}

impl Hub {
    /// At most `max_clients` at once, each with a queue of `queue` messages.
    pub fn new(max_clients: usize, queue: usize) -> Self {
        Self {
            clients: vec![],
            next_id: 0,
            max_clients,
            queue: queue.max(1),
            counters: ClientCounters::default(),
        }
    }

    /// A new client's id and queue, or None when `max_clients` are connected.
    pub fn join(&mut self) -> Option<(u64, mpsc::Receiver<Message>)> {
        if self.clients.len() >= self.max_clients {
            self.counters.refused += 1;
            return None;
        }
        let (tx, rx) = mpsc::channel(self.queue);
        self.next_id += 1;
        self.clients.push(Client {
            id: self.next_id,
            watching: None,
            queue: tx,
        });
        self.counters.accepted += 1;
        Some((self.next_id, rx))
    }

    /// Forgets client `id` (its connection ended).
    pub fn leave(&mut self, id: u64) {
        self.clients.retain(|c| c.id != id);
    }

    /// Sets the run whose samples client `id` gets; false if it was dropped meanwhile.
    pub fn watch(&mut self, id: u64, run: Option<String>) -> bool {
        match self.clients.iter_mut().find(|c| c.id == id) {
            Some(c) => {
                c.watching = run;
                true
            }
            None => false,
        }
    }

    /// Queues `message` for the clients `to` selects, dropping those whose queue is full.
    fn send_where(&mut self, message: &Message, to: impl Fn(&Client) -> bool) {
        let mut dropped = 0;
        self.clients.retain(|c| {
            if !to(c) {
                return true;
            }
            match c.queue.try_send(message.clone()) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) => {
                    dropped += 1;
                    false
                }
                Err(TrySendError::Closed(_)) => false,
            }
        });
        self.counters.dropped_slow += dropped;
    }

    /// Queues `message` for the clients watching `run`.
    pub fn send_run(&mut self, run: &str, message: &Message) {
        self.send_where(message, |c| c.watching.as_deref() == Some(run));
    }

    /// Queues `message` for every client.
    pub fn send_all(&mut self, message: &Message) {
        self.send_where(message, |_| true);
    }

    /// The clients' counters now.
    pub fn counters(&self) -> ClientCounters {
        ClientCounters {
            connected: self.clients.len(),
            ..self.counters
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stuck_client_is_dropped_and_the_others_keep_getting_messages() {
        let mut hub = Hub::new(4, 3);
        let (stuck, _stuck_rx) = hub.join().unwrap();
        let (reader, mut reader_rx) = hub.join().unwrap();
        hub.watch(stuck, Some("r".into()));
        hub.watch(reader, Some("r".into()));
        for i in 0..10 {
            hub.send_run("r", &Message::from(format!("{i}")));
            // the reader keeps up; the stuck one never reads
            assert_eq!(reader_rx.try_recv().unwrap().as_ref(), format!("{i}"));
        }
        let c = hub.counters();
        assert_eq!((c.connected, c.dropped_slow), (1, 1));
        // the dropped client's queue is closed once drained: its task ends the connection
        assert!(!hub.watch(stuck, None));
    }

    #[test]
    fn clients_get_only_their_run_and_past_the_limit_are_refused() {
        let mut hub = Hub::new(2, 8);
        let (a, mut a_rx) = hub.join().unwrap();
        let (_b, mut b_rx) = hub.join().unwrap();
        assert!(hub.join().is_none());
        assert_eq!(hub.counters().refused, 1);
        hub.watch(a, Some("x".into()));
        hub.send_run("x", &Message::from("to x"));
        hub.send_run("y", &Message::from("to y"));
        hub.send_all(&Message::from("status"));
        assert_eq!(a_rx.try_recv().unwrap().as_ref(), "to x");
        assert_eq!(a_rx.try_recv().unwrap().as_ref(), "status");
        assert_eq!(b_rx.try_recv().unwrap().as_ref(), "status");
        assert!(a_rx.try_recv().is_err() && b_rx.try_recv().is_err());
        hub.leave(a);
        assert!(hub.join().is_some(), "leaving frees a place");
    }
}
