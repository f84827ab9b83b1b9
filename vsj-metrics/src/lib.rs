//! The closed-loop metrics of SPEC.md §5 (`peak_base_rate`, `base_rate_p2p`, `residual_base_osc`,
//! `joint_rate_rms`, `max_stiffness_rate`), as pure functions over sampled time series (one sample
//! per communication point, `t` ascending), with [`Metric`] naming each one.
//!
//! The controller's closed-loop tests and the orchestrator both compute them here, so a figure means
//! the same everywhere. The crate reads no files and knows nothing of FMUs, Zenoh or the plant: the
//! caller hands it the signals and the impact window (see [`impact_window`] to find it from a
//! sampled contact flag).
//!
//! [`stats`] holds the summary statistics that reports over many runs use (median, quantiles).
//!
//! Windows are closed intervals on the sample times: a sample at exactly `t0 + duration` or exactly
//! `T - 1 s` belongs to the window.

#![deny(missing_docs)]

pub mod stats;

use serde::{Deserialize, Serialize};

/// Samples whose time lies in `[from, to]`, with a tolerance of 1e-9 s for accumulated float times.
fn window<'a>(
    t: &'a [f64],
    values: &'a [f64],
    from: f64,
    to: f64,
) -> impl Iterator<Item = f64> + 'a {
    const SLACK: f64 = 1e-9;
    t.iter()
        .zip(values)
        .filter(move |(&ti, _)| ti >= from - SLACK && ti <= to + SLACK)
        .map(|(_, &v)| v)
}

/// `peak_base_rate`: max |omega0| over samples with `t >= t0`, rad/s. 0 if there are none.
pub fn peak_abs_from(t: &[f64], omega: &[f64], t0: f64) -> f64 {
    window(t, omega, t0, f64::INFINITY).fold(0.0, |m, v| m.max(v.abs()))
}

/// `base_rate_p2p`: max - min of `values` over samples in `[from, to]`. 0 if there are none.
pub fn peak_to_peak(t: &[f64], values: &[f64], from: f64, to: f64) -> f64 {
    let (lo, hi) = window(t, values, from, to)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo <= hi {
        hi - lo
    } else {
        0.0
    }
}

/// `residual_base_osc`: population standard deviation of `values` over `[from, to]`. 0 if there are none.
pub fn std_dev(t: &[f64], values: &[f64], from: f64, to: f64) -> f64 {
    let (n, sum) = window(t, values, from, to).fold((0usize, 0.0), |(n, s), v| (n + 1, s + v));
    if n == 0 {
        return 0.0;
    }
    let mean = sum / n as f64;
    let var = window(t, values, from, to)
        .map(|v| (v - mean) * (v - mean))
        .sum::<f64>()
        / n as f64;
    var.sqrt()
}

/// `joint_rate_rms`: root mean square over `[from, to]` of all joints' samples pooled, rad/s.
/// `series[i]` is joint i's time series. 0 if there are no samples.
pub fn pooled_rms(t: &[f64], series: &[Vec<f64>], from: f64, to: f64) -> f64 {
    let (n, sum_sq) = series
        .iter()
        .flat_map(|s| window(t, s, from, to))
        .fold((0usize, 0.0), |(n, s), v| (n + 1, s + v * v));
    if n == 0 {
        0.0
    } else {
        (sum_sq / n as f64).sqrt()
    }
}

/// `max_stiffness_rate`: max over joints and consecutive samples of |k(t_{j+1}) - k(t_j)| / (t_{j+1} - t_j),
/// N m/(rad s).
pub fn max_abs_rate(t: &[f64], series: &[Vec<f64>]) -> f64 {
    series
        .iter()
        .flat_map(|s| {
            t.windows(2)
                .zip(s.windows(2))
                .filter(|(dt, _)| dt[1] > dt[0])
                .map(|(dt, v)| ((v[1] - v[0]) / (dt[1] - dt[0])).abs())
        })
        .fold(0.0, f64::max)
}

/// The sampled signals the metrics need.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// s
    pub t: Vec<f64>,
    /// base angular velocity omega0, rad/s
    pub base_omega: Vec<f64>,
    /// `qd[i][j]`: joint i's rate at sample j, rad/s
    pub qd: Vec<Vec<f64>>,
    /// `k[i][j]`: joint i's stiffness at sample j, N m/rad
    pub k: Vec<Vec<f64>>,
}

impl Trajectory {
    /// An empty trajectory for `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            t: Vec::new(),
            base_omega: Vec::new(),
            qd: vec![Vec::new(); n],
            k: vec![Vec::new(); n],
        }
    }

    /// Appends one sample. `qd` and `k` have one entry per joint.
    pub fn push(&mut self, t: f64, base_omega: f64, qd: &[f64], k: &[f64]) {
        self.t.push(t);
        self.base_omega.push(base_omega);
        for (series, &v) in self.qd.iter_mut().zip(qd) {
            series.push(v);
        }
        for (series, &v) in self.k.iter_mut().zip(k) {
            series.push(v);
        }
    }
}

/// SPEC.md §5's metrics of one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// max |omega0| for t >= t0, rad/s
    pub peak_base_rate: f64,
    /// peak-to-peak of omega0 over [t0 + duration, T], rad/s
    pub base_rate_p2p: f64,
    /// std of omega0 over the last second, rad/s
    pub residual_base_osc: f64,
    /// RMS of qd_i over the last second, all joints pooled, rad/s
    pub joint_rate_rms: f64,
    /// max |dk/dt| by finite differences between samples, N m/(rad s)
    pub max_stiffness_rate: f64,
}

impl Metrics {
    /// The metrics of `trajectory` for an impact starting at `t0` (s) and lasting `duration` (s); `T` is the last
    /// sample's time.
    pub fn compute(trajectory: &Trajectory, t0: f64, duration: f64) -> Self {
        let t = &trajectory.t;
        let end = t.last().copied().unwrap_or(0.0);
        let last_second = end - 1.0;
        Self {
            peak_base_rate: peak_abs_from(t, &trajectory.base_omega, t0),
            base_rate_p2p: peak_to_peak(t, &trajectory.base_omega, t0 + duration, end),
            residual_base_osc: std_dev(t, &trajectory.base_omega, last_second, end),
            joint_rate_rms: pooled_rms(t, &trajectory.qd, last_second, end),
            max_stiffness_rate: max_abs_rate(t, &trajectory.k),
        }
    }
}

/// One of SPEC.md §5's metrics. Its serde name is [`Metric::name`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// max |omega0| for t >= t0, rad/s
    PeakBaseRate,
    /// peak-to-peak of omega0 over [t0 + duration, T], rad/s
    BaseRateP2p,
    /// std of omega0 over the last second, rad/s
    ResidualBaseOsc,
    /// RMS of qd_i over the last second, all joints pooled, rad/s
    JointRateRms,
    /// max |dk/dt| between samples, N m/(rad s)
    MaxStiffnessRate,
}

impl Metric {
    /// Every metric, in SPEC.md §5's order.
    pub const ALL: [Metric; 5] = [
        Metric::PeakBaseRate,
        Metric::BaseRateP2p,
        Metric::ResidualBaseOsc,
        Metric::JointRateRms,
        Metric::MaxStiffnessRate,
    ];

    /// The metric's name in `summary.json` and the CSVs.
    pub fn name(self) -> &'static str {
        match self {
            Metric::PeakBaseRate => "peak_base_rate",
            Metric::BaseRateP2p => "base_rate_p2p",
            Metric::ResidualBaseOsc => "residual_base_osc",
            Metric::JointRateRms => "joint_rate_rms",
            Metric::MaxStiffnessRate => "max_stiffness_rate",
        }
    }

    /// The unit of its values.
    pub fn unit(self) -> &'static str {
        match self {
            Metric::MaxStiffnessRate => "N m/(rad s)",
            _ => "rad/s",
        }
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Metric {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Metric::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown metric {s:?}"))
    }
}

impl Metrics {
    /// The value of `metric`.
    pub fn get(&self, metric: Metric) -> f64 {
        match metric {
            Metric::PeakBaseRate => self.peak_base_rate,
            Metric::BaseRateP2p => self.base_rate_p2p,
            Metric::ResidualBaseOsc => self.residual_base_osc,
            Metric::JointRateRms => self.joint_rate_rms,
            Metric::MaxStiffnessRate => self.max_stiffness_rate,
        }
    }

    /// Every metric with its value, in SPEC.md §5's order.
    pub fn iter(&self) -> impl Iterator<Item = (Metric, f64)> + '_ {
        Metric::ALL.into_iter().map(|m| (m, self.get(m)))
    }
}

/// The impact window `(t0, duration)`, s, from a contact flag sampled at `time` (non-zero while in
/// contact): from the first sample in contact to the sample after the last one. Without contact it
/// is `(time[0], 0)`.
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn serde_names_are_the_metric_names() {
        for m in Metric::ALL {
            let json = serde_json::to_value(m).unwrap();
            assert_eq!(json, serde_json::json!(m.name()));
            assert_eq!(serde_json::from_value::<Metric>(json).unwrap(), m);
        }
    }

    fn grid(n: usize, dt: f64) -> Vec<f64> {
        (0..=n).map(|j| j as f64 * dt).collect()
    }

    #[test]
    fn sine_has_known_p2p_std_and_rms() {
        // 5 s at 1 ms, 2 Hz sine of amplitude 3 plus offset 1: whole periods in every window.
        let t = grid(5000, 0.001);
        let a = 3.0;
        let s: Vec<f64> = t
            .iter()
            .map(|&t| 1.0 + a * (2.0 * PI * 2.0 * t).sin())
            .collect();
        assert!((peak_to_peak(&t, &s, 2.1, 5.0) - 2.0 * a).abs() < 1e-3);
        // Population std of a sine sampled over whole periods: a / sqrt(2) (the closed window adds one sample).
        assert!((std_dev(&t, &s, 4.0, 5.0) - a / 2f64.sqrt()).abs() < 2e-3);
        let zero_mean: Vec<f64> = s.iter().map(|v| v - 1.0).collect();
        let rms = pooled_rms(&t, &[zero_mean.clone(), zero_mean], 4.0, 5.0);
        assert!((rms - a / 2f64.sqrt()).abs() < 2e-3);
        assert!((peak_abs_from(&t, &s, 0.0) - 4.0).abs() < 1e-3);
    }

    #[test]
    fn windows_select_the_right_samples() {
        let t = grid(10, 1.0); // 0..10 s
        let v: Vec<f64> = t.iter().map(|&t| if t < 5.0 { 100.0 } else { t }).collect();
        assert_eq!(peak_to_peak(&t, &v, 5.0, 10.0), 5.0);
        assert_eq!(peak_abs_from(&t, &v, 5.0), 10.0);
        assert_eq!(peak_abs_from(&t, &v, 0.0), 100.0);
        // The pooled RMS of constants 3 and 4 over the same window is sqrt(12.5).
        let three = vec![3.0; t.len()];
        let four = vec![4.0; t.len()];
        assert!((pooled_rms(&t, &[three, four], 9.0, 10.0) - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(std_dev(&t, &v, 20.0, 30.0), 0.0);
        assert_eq!(peak_to_peak(&t, &v, 20.0, 30.0), 0.0);
    }

    #[test]
    fn stiffness_rate_is_the_steepest_difference() {
        let t = grid(4, 0.01);
        let k0 = vec![3000.0, 3000.0, 500.0, 500.0, 600.0];
        let k1 = vec![3000.0; 5];
        assert!((max_abs_rate(&t, &[k1.clone(), k0]) - 250_000.0).abs() < 1e-6);
        assert_eq!(max_abs_rate(&t, &[k1]), 0.0);
    }

    #[test]
    fn compute_uses_the_spec_windows() {
        let mut traj = Trajectory::new(2);
        for j in 0..=500 {
            let t = j as f64 * 0.01;
            // A spike inside the impact window is in peak_base_rate but not in base_rate_p2p.
            let omega = if (200..210).contains(&j) {
                9.0
            } else {
                0.1 * (t * 7.0).sin()
            };
            traj.push(t, omega, &[0.5, -0.5], &[3000.0, 3000.0 - j as f64]);
        }
        let m = Metrics::compute(&traj, 2.0, 0.1);
        assert_eq!(m.peak_base_rate, 9.0);
        assert!(m.base_rate_p2p <= 0.2 + 1e-12 && m.base_rate_p2p > 0.19);
        assert!((m.joint_rate_rms - 0.5).abs() < 1e-12);
        assert!((m.max_stiffness_rate - 100.0).abs() < 1e-6);
        assert!(m.residual_base_osc > 0.0 && m.residual_base_osc < 0.1);
    }

    #[test]
    fn metrics_are_named_and_read_by_their_enum() {
        let m = Metrics {
            peak_base_rate: 1.0,
            base_rate_p2p: 2.0,
            residual_base_osc: 3.0,
            joint_rate_rms: 4.0,
            max_stiffness_rate: 5.0,
        };
        // summary.json writes the struct with serde: its keys must be the metrics' names.
        let json = serde_json::to_value(m).unwrap();
        assert_eq!(json.as_object().unwrap().len(), Metric::ALL.len());
        for (metric, value) in m.iter() {
            assert_eq!(metric.name().parse::<Metric>(), Ok(metric));
            assert_eq!(json[metric.name()], value, "{metric}");
        }
        assert_eq!(
            m.iter().map(|(_, v)| v).collect::<Vec<_>>(),
            [1.0, 2.0, 3.0, 4.0, 5.0]
        );
        assert!("peak".parse::<Metric>().is_err());
    }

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
