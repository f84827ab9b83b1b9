//! The SPEC.md §5 metrics of a recorded trajectory. The computation is `controller::metrics`
//! (one implementation for the closed-loop tests and the orchestrator); here the impact window
//! is found from the FMU's `contact` output, so no plant parameter needs to be known.

use crate::record::Trajectory;
pub use controller::metrics::Metrics;

pub const NAMES: [&str; 5] = [
    "peak_base_rate",
    "base_rate_p2p",
    "residual_base_osc",
    "joint_rate_rms",
    "max_stiffness_rate",
];

pub fn get(m: &Metrics, name: &str) -> f64 {
    match name {
        "peak_base_rate" => m.peak_base_rate,
        "base_rate_p2p" => m.base_rate_p2p,
        "residual_base_osc" => m.residual_base_osc,
        "joint_rate_rms" => m.joint_rate_rms,
        "max_stiffness_rate" => m.max_stiffness_rate,
        _ => f64::NAN,
    }
}

/// The impact window `(t0, duration)` from a contact flag sampled at `time`.
pub fn impact_window(time: &[f64], contact: &[f64]) -> (f64, f64) {
    let first = contact.iter().position(|&c| c != 0.0);
    let last = contact.iter().rposition(|&c| c != 0.0);
    match (first, last) {
        (Some(a), Some(b)) => {
            let end = time.get(b + 1).copied().unwrap_or(time[b]);
            (time[a], end - time[a])
        }
        _ => (time.first().copied().unwrap_or(0.0), 0.0),
    }
}

/// Metrics of a trajectory of this project's plant (or of one mapped to its output names).
pub fn of_trajectory(t: &Trajectory, joints: usize) -> Metrics {
    let col = |name: &str| t.column(name).unwrap_or_else(|| vec![0.0; t.rows.len()]);
    let time = col("time");
    let (t0, duration) = impact_window(&time, &col("contact"));
    let series = controller::metrics::Trajectory {
        base_omega: col("base.omega"),
        qd: (1..=joints).map(|i| col(&format!("qd[{i}]"))).collect(),
        k: (1..=joints).map(|i| col(&format!("k[{i}]"))).collect(),
        t: time,
    };
    Metrics::compute(&series, t0, duration)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_impact_window_comes_from_contact() {
        let time: Vec<f64> = (0..=500).map(|i| i as f64 * 0.01).collect();
        let contact: Vec<f64> = time
            .iter()
            .map(|&t| {
                if (2.0 - 1e-9..2.1 - 1e-9).contains(&t) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let (t0, d) = impact_window(&time, &contact);
        assert!(
            (t0 - 2.0).abs() < 1e-12 && (d - 0.1).abs() < 1e-12,
            "{t0} {d}"
        );
        assert_eq!(impact_window(&time, &vec![0.0; time.len()]), (0.0, 0.0));
    }
}
