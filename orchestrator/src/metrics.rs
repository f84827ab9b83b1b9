//! The SPEC.md §5 metrics of a recorded trajectory. The computation is `vsj_metrics` (one
//! implementation for the closed-loop tests and the orchestrator); here the impact window is found
//! from the FMU's `contact` output, so no plant parameter needs to be known.

use crate::record::Trajectory;
pub use vsj_metrics::{impact_window, Metric, Metrics};

/// Metrics of a trajectory of this project's plant (or of one mapped to its output names).
pub fn of_trajectory(t: &Trajectory, joints: usize) -> Metrics {
    let col = |name: &str| t.column(name).unwrap_or_else(|| vec![0.0; t.rows.len()]);
    let time = col("time");
    let (t0, duration) = impact_window(&time, &col("contact"));
    let series = vsj_metrics::Trajectory {
        base_omega: col("base.omega"),
        qd: (1..=joints).map(|i| col(&format!("qd[{i}]"))).collect(),
        k: (1..=joints).map(|i| col(&format!("k[{i}]"))).collect(),
        t: time,
    };
    Metrics::compute(&series, t0, duration)
}
