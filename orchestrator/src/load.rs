//! Load: many runs against one controller at once. Each run has its own thread, FMU instance and run
//! id, and all of them share one Zenoh session, as the runs of a sweep do. The load test
//! (`tests/load.rs`) uses it to check that concurrent runs do not see each other and that the
//! controller frees their state, and to measure the throughput against the same runs one at a time.
//!
//! It measures; it asserts nothing and writes no files.

use crate::record::Trajectory;
use crate::scenario::Scenario;
use crate::sweep;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;
use zenoh::Session;

/// One run of a wave.
#[derive(Clone, Debug)]
pub struct LoadRun {
    /// its `{run}`: distinct within a wave
    pub run_id: String,
    /// the scenario it runs
    pub scenario: Scenario,
    /// per-run settings text for `vsj/{run}/controller/settings`, sent before the first step
    pub settings: Option<String>,
}

/// What a wave did.
pub struct Wave {
    /// per run, in the order given: its trajectory, or the error that stopped it
    pub trajectories: Vec<Result<Trajectory, String>>,
    /// lockstep steps (request and reply) of the runs that finished
    pub steps: usize,
    /// s, from the first FMU load to the end of the last run
    pub wall_s: f64,
}

impl Wave {
    /// Lockstep steps per second of wall time, over all runs.
    pub fn steps_per_s(&self) -> f64 {
        self.steps as f64 / self.wall_s
    }

    /// How many runs failed.
    pub fn failed(&self) -> usize {
        self.trajectories.iter().filter(|t| t.is_err()).count()
    }
}

/// Runs `runs` on `session`, at most `concurrency` at a time: 1 runs them one after the other (the
/// solo baseline), `runs.len()` starts them all at once.
pub fn wave(session: &Session, runs: &[LoadRun], concurrency: usize) -> Wave {
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Trajectory, String>>>> =
        Mutex::new(vec![None; runs.len()]);
    std::thread::scope(|scope| {
        for _ in 0..concurrency.clamp(1, runs.len().max(1)) {
            let (next, results) = (&next, &results);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(run) = runs.get(i) else { break };
                let outcome = sweep::run_trajectory(
                    &run.scenario,
                    session,
                    &run.run_id,
                    run.settings.as_deref(),
                )
                .map_err(|e| format!("run {}: {e:#}", run.run_id));
                results.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(outcome);
            });
        }
    });
    let wall_s = started.elapsed().as_secs_f64();
    let trajectories: Vec<Result<Trajectory, String>> = results
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("not run".into())))
        .collect();
    // Every row but the last (the stop time) is one request and its reply.
    let steps = trajectories
        .iter()
        .flatten()
        .map(|t| t.rows.len().saturating_sub(1))
        .sum();
    Wave {
        trajectories,
        steps,
        wall_s,
    }
}

/// The first difference between two trajectories, compared bit for bit (so that -0.0 differs from
/// 0.0, and NaN equals the same NaN), or None if they are identical.
pub fn first_difference(a: &Trajectory, b: &Trajectory) -> Option<String> {
    if a.outputs != b.outputs || a.joints != b.joints {
        return Some("the columns differ".into());
    }
    if a.rows.len() != b.rows.len() {
        return Some(format!("{} rows against {}", a.rows.len(), b.rows.len()));
    }
    let columns = a.header();
    for (k, (x, y)) in a.rows.iter().zip(&b.rows).enumerate() {
        let xs = std::iter::once(x.time)
            .chain(x.outputs.iter().copied())
            .chain(x.command.iter().flatten().copied());
        let ys = std::iter::once(y.time)
            .chain(y.outputs.iter().copied())
            .chain(y.command.iter().flatten().copied());
        if x.command.is_some() != y.command.is_some() {
            return Some(format!("row {k}: a command on one side only"));
        }
        for (column, (u, v)) in columns.iter().zip(xs.zip(ys)) {
            if u.to_bits() != v.to_bits() {
                return Some(format!(
                    "row {k} (t = {}), {column}: {u:?} against {v:?}",
                    x.time
                ));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsj_protocol::StepReply;

    fn trajectory(k_cmd: f64) -> Trajectory {
        let mut t = Trajectory::new(vec!["q[1]".into()], Some(1));
        let reply = StepReply {
            version: 1,
            seq: 0,
            tau_d: vec![0.0],
            brake: vec![false],
            tau_r: vec![0.0],
            k_cmd: vec![k_cmd],
            k_desired: vec![k_cmd],
            theta_r_desired: vec![0.0],
            stats: None,
        };
        t.push(0.0, &[0.0], Some(&reply));
        t.push(0.01, &[0.5], None);
        t
    }

    #[test]
    fn trajectories_are_compared_bit_for_bit() {
        assert_eq!(
            first_difference(&trajectory(3000.0), &trajectory(3000.0)),
            None
        );
        let diff = first_difference(&trajectory(3000.0), &trajectory(3000.0 + 1e-9)).unwrap();
        assert!(diff.contains("cmd.k_cmd[1]"), "{diff}");
        let diff = first_difference(&trajectory(0.0), &trajectory(-0.0)).unwrap();
        assert!(diff.contains("row 0"), "{diff}");
        let mut short = trajectory(1.0);
        short.rows.pop();
        assert!(first_difference(&trajectory(1.0), &short).is_some());
        let mut moved = trajectory(1.0);
        moved.rows[1].outputs[0] = 0.25;
        let diff = first_difference(&trajectory(1.0), &moved).unwrap();
        assert!(diff.contains("row 1") && diff.contains("q[1]"), "{diff}");
    }
}
