//! The SPEC.md §5 metrics of a recorded trajectory, from the FMU outputs the scenario's
//! `[connections]` connects to `base_omega`, `qd` and `k`, and the impact window from its `contact`
//! output. The computation is `vsj_metrics` (one implementation for the closed-loop tests and the
//! orchestrator), so no plant parameter needs to be known. A metric whose signal is not connected
//! is not computed: it is NaN (`null` in summary.json) and [`CaseMetrics::unavailable`] says why.

use crate::record::Trajectory;
use crate::scenario::Connections;
use std::collections::BTreeMap;
pub use vsj_metrics::{impact_window, Metric, Metrics};

/// A case's metrics, and the reason for each one that could not be computed.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseMetrics {
    /// the values; NaN where unavailable
    pub metrics: Metrics,
    /// why a metric is unavailable, by metric
    pub unavailable: BTreeMap<Metric, String>,
}

impl CaseMetrics {
    /// The value of `metric`, if it was computed.
    pub fn get(&self, metric: Metric) -> Option<f64> {
        (!self.unavailable.contains_key(&metric)).then(|| self.metrics.get(metric))
    }
}

/// The signal each metric reads.
fn field_of(metric: Metric) -> &'static str {
    match metric {
        Metric::PeakBaseRate | Metric::BaseRateP2p | Metric::ResidualBaseOsc => "base_omega",
        Metric::JointRateRms => "qd",
        Metric::MaxStiffnessRate => "k",
    }
}

/// The metrics of a trajectory, through its connections.
pub fn of_trajectory(t: &Trajectory, connections: &Connections) -> CaseMetrics {
    let rows = t.rows.len();
    let time = t.column("time").unwrap_or_default();
    // The columns of a connected field, one per joint (one for a scalar); None when it is not
    // connected or the FMU has no such output.
    let columns = |field: &str, count: usize| -> Result<Vec<Vec<f64>>, String> {
        let pattern = connections.state.get(field).map_or("", String::as_str);
        (0..count)
            .map(|i| {
                let name = Connections::variable(pattern, i).ok_or_else(|| {
                    format!("no FMU output is connected to {field} ([connections.state] {field} = \"...\")")
                })?;
                t.column(&name)
                    .ok_or_else(|| format!("the FMU has no output {name:?} (connected to {field})"))
            })
            .collect()
    };
    let contact = Connections::variable(&connections.contact, 0)
        .and_then(|name| t.column(&name))
        .unwrap_or_else(|| vec![0.0; rows]);
    let (t0, duration) = impact_window(&time, &contact);
    let mut unavailable = BTreeMap::new();
    let mut take = |field: &str, count: usize| match columns(field, count) {
        Ok(columns) => columns,
        Err(why) => {
            for metric in Metric::ALL.into_iter().filter(|m| field_of(*m) == field) {
                unavailable.insert(metric, why.clone());
            }
            vec![vec![f64::NAN; rows]; count]
        }
    };
    let joints = connections.joints;
    let base_omega = take("base_omega", 1).pop().unwrap_or_default();
    let qd = take("qd", joints);
    let k = take("k", joints);
    let series = vsj_metrics::Trajectory {
        t: time,
        base_omega,
        qd,
        k,
    };
    let mut metrics = Metrics::compute(&series, t0, duration);
    for metric in unavailable.keys() {
        match metric {
            Metric::PeakBaseRate => metrics.peak_base_rate = f64::NAN,
            Metric::BaseRateP2p => metrics.base_rate_p2p = f64::NAN,
            Metric::ResidualBaseOsc => metrics.residual_base_osc = f64::NAN,
            Metric::JointRateRms => metrics.joint_rate_rms = f64::NAN,
            Metric::MaxStiffnessRate => metrics.max_stiffness_rate = f64::NAN,
        }
    }
    CaseMetrics {
        metrics,
        unavailable,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trajectory(outputs: &[&str], rows: usize) -> Trajectory {
        let mut t = Trajectory::new(outputs.iter().map(|s| s.to_string()).collect(), None);
        for j in 0..rows {
            let time = j as f64 * 0.01;
            let values: Vec<f64> = (0..outputs.len())
                .map(|c| (time * (c + 1) as f64).sin())
                .collect();
            t.push(time, &values, None);
        }
        t
    }

    #[test]
    fn metrics_follow_the_connections_and_say_what_is_missing() {
        // Another FMU: its base rate is called "w", it has no joints' rates and no stiffness.
        let t = trajectory(&["w", "x"], 300);
        let mut c = Connections {
            joints: 1,
            ..Connections::default()
        };
        c.state = BTreeMap::from([("base_omega".to_string(), "w".to_string())]);
        c.contact = String::new();
        let m = of_trajectory(&t, &c);
        let w = t.column("w").unwrap();
        let peak = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert_eq!(m.get(Metric::PeakBaseRate), Some(peak));
        assert!(m.get(Metric::BaseRateP2p).unwrap() > 0.0);
        assert_eq!(m.get(Metric::JointRateRms), None);
        assert!(m.unavailable[&Metric::JointRateRms].contains("qd"));
        assert!(
            m.unavailable[&Metric::MaxStiffnessRate].contains("no FMU output is connected to k")
        );
        assert!(m.metrics.joint_rate_rms.is_nan());
        // summary.json writes an unavailable metric as null.
        let json = serde_json::to_value(m.metrics).unwrap();
        assert!(json["joint_rate_rms"].is_null() && json["peak_base_rate"].is_number());
        // A connection to an output the FMU does not have is named.
        c.state.insert("qd".into(), "v[{i}]".into());
        let m = of_trajectory(&t, &c);
        assert!(
            m.unavailable[&Metric::JointRateRms].contains("\"v[1]\""),
            "{:?}",
            m.unavailable
        );
    }
}
