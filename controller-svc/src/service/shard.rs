//! A worker's shard of the run registry, and the gate that decides whether a step may be served
//! where it arrives, on Zenoh's receive thread, or must queue behind its worker's events.
//!
//! The rule that keeps a run's events in order: a step is served where it arrives only while none
//! of the worker's events is queued or in progress (counted from before it is queued until the
//! worker has finished it), and only if no other thread holds the shard. Zenoh hands one link's
//! messages to the callbacks one at a time, so a later request of that link cannot pass an earlier
//! one that is waiting for, or being handled by, the worker.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Mutex, MutexGuard, TryLockError};

/// A worker's part of the registry (`T`), and the count of its events queued or in progress.
pub(crate) struct Shard<T> {
    registry: Mutex<T>,
    queued: AtomicUsize,
}

impl<T> Shard<T> {
    pub(crate) fn new(registry: T) -> Self {
        Self {
            registry: Mutex::new(registry),
            queued: AtomicUsize::new(0),
        }
    }

    /// The registry, waiting for another thread that holds it. A panic while it was held does not
    /// lose it: every method leaves it consistent between statements.
    pub(crate) fn lock(&self) -> MutexGuard<'_, T> {
        self.registry.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The registry, to serve a step where it arrived: only if none of the worker's events is
    /// queued or in progress and no other thread holds it.
    pub(crate) fn inline(&self) -> Option<MutexGuard<'_, T>> {
        if self.queued.load(Ordering::SeqCst) != 0 {
            return None;
        }
        let guard = match self.registry.try_lock() {
            Ok(guard) => guard,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return None,
        };
        // an event may have been queued while the lock was taken
        (self.queued.load(Ordering::SeqCst) == 0).then_some(guard)
    }

    /// Queues `event` for the worker, counted until the worker calls [`Shard::done`]; gives it
    /// back, uncounted, if the queue is full or the worker has gone.
    pub(crate) fn queue<E>(&self, queue: &SyncSender<E>, event: E) -> Result<(), TrySendError<E>> {
        self.queued.fetch_add(1, Ordering::SeqCst);
        queue.try_send(event).inspect_err(|_| {
            self.queued.fetch_sub(1, Ordering::SeqCst);
        })
    }

    /// The worker has finished an event it took from the queue (and released the registry).
    pub(crate) fn done(&self) {
        self.queued.fetch_sub(1, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_served_where_it_arrives_only_with_nothing_of_its_worker_queued_or_in_progress() {
        let shard = Shard::new(0u32);
        let (queue, inbox) = std::sync::mpsc::sync_channel::<u32>(1);
        assert!(shard.inline().is_some(), "idle and free");

        shard.queue(&queue, 1).unwrap();
        assert!(shard.inline().is_none(), "an event waits in the queue");
        let event = inbox.recv().unwrap();
        // The worker has taken the event but not yet the registry: a step arriving now must not
        // overtake it, although the registry is free.
        assert!(
            shard.inline().is_none(),
            "the worker's event is in progress"
        );
        *shard.lock() += event;
        assert!(
            shard.inline().is_none(),
            "not done until the worker says so"
        );
        shard.done();
        assert_eq!(*shard.inline().expect("idle again"), 1);

        // Another thread holds the registry (the worker sweeping, a status query).
        let held = shard.lock();
        assert!(shard.inline().is_none());
        drop(held);

        // A full queue gives the event back and leaves the count as it was.
        shard.queue(&queue, 2).unwrap();
        assert!(matches!(shard.queue(&queue, 3), Err(TrySendError::Full(3))));
        assert_eq!(inbox.recv().unwrap(), 2);
        shard.done();
        assert!(
            shard.inline().is_some(),
            "the refused event was not counted"
        );

        // So does a queue whose worker has gone.
        drop(inbox);
        assert!(matches!(
            shard.queue(&queue, 4),
            Err(TrySendError::Disconnected(4))
        ));
        assert!(shard.inline().is_some());
    }

    #[test]
    fn a_panic_while_the_registry_was_held_does_not_lose_it() {
        let shard = std::sync::Arc::new(Shard::new(7u32));
        let holder = shard.clone();
        let _ = std::thread::spawn(move || {
            let _guard = holder.lock();
            panic!("a policy bug");
        })
        .join();
        assert_eq!(*shard.lock(), 7);
        assert_eq!(*shard.inline().expect("poisoned, yet usable"), 7);
    }
}
