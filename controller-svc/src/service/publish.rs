//! The step's publications (SPEC.md §3): `stiffness` and `telemetry` every step, `optimizer`
//! every solve, on a thread of their own, in order, so that the reply loop goes back to the next
//! request at once. They use the encoding of the request they belong to.

use super::registry::Served;
use anyhow::{anyhow, Result};
use vsj_protocol::codec;
use vsj_protocol::{keys, OptimizerSample, StiffnessSample, Telemetry, VERSION};
use zenoh::{Session, Wait};

/// Publishes `stiffness`, `optimizer` and `telemetry` on its own thread, in order, so that the
/// reply loop goes back to the next request at once.
pub(crate) struct Publisher {
    queue: Option<std::sync::mpsc::SyncSender<Served>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Publisher {
    pub(crate) fn start(session: &Session) -> Self {
        let (queue, work) = std::sync::mpsc::sync_channel::<Served>(1024);
        let session = session.clone();
        let thread = std::thread::spawn(move || {
            for p in work {
                if let Err(e) = publish(&session, p) {
                    eprintln!("controller-svc: {e:#}");
                }
            }
        });
        Self {
            queue: Some(queue),
            thread: Some(thread),
        }
    }

    pub(crate) fn send(&self, p: Served) {
        if let Some(q) = &self.queue {
            let _ = q.send(p);
        }
    }
}

impl Drop for Publisher {
    fn drop(&mut self) {
        self.queue.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn publish(session: &Session, p: Served) -> Result<()> {
    let Served {
        run,
        reply,
        request,
        encoding,
        refusals,
    } = p;
    let put = |key: String, bytes: Vec<u8>| {
        session
            .put(key, bytes)
            .encoding(encoding.mime())
            .wait()
            .map_err(|e| anyhow!("publish: {e}"))
    };
    let sample = StiffnessSample {
        version: VERSION,
        run: run.clone(),
        seq: reply.seq,
        t: request.t,
        k_actual: request.state.k.clone(),
        k_desired: reply.k_desired.clone(),
    };
    put(
        keys::stiffness(&run),
        codec::encode(&sample, encoding).map_err(|e| anyhow!("{e}"))?,
    )?;
    if let Some(stats) = reply.stats {
        let o = OptimizerSample {
            t: request.t,
            best_fitness: stats.fitness,
            generations: stats.generations,
            evaluations: stats.evaluations,
            solve_us: stats.solve_us,
        };
        put(
            keys::optimizer(&run),
            codec::encode(&o, encoding).map_err(|e| anyhow!("{e}"))?,
        )?;
    }
    let telemetry = Telemetry {
        version: VERSION,
        run: run.clone(),
        seq: reply.seq,
        t: request.t,
        state: request.state,
        command: reply,
        refusals,
    };
    put(
        keys::telemetry(&run),
        codec::encode(&telemetry, encoding).map_err(|e| anyhow!("{e}"))?,
    )?;
    Ok(())
}
