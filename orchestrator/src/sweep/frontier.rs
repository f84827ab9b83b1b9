//! The frontier of a two-axis grid sweep: for each value of one axis, the smallest value of the
//! other at which a policy's metric, as a ratio to fixed, is at most a threshold; and the product
//! of the two values there. For a motor sweep of peak torque (N m) x top speed (rad/s), that
//! product is the motor's peak mechanical power, W.
//!
//! It reads `sweep.json` only (as `sweep` and `merge` write it), so that a results generator can
//! call it on a stored study.

use super::heatmap::{axis_column, axis_values, compared_policies, ratio_at};
use crate::metrics::Metric;
use anyhow::{anyhow, bail, Result};
use serde_json::Value;
use std::fmt::Write;

fn number(v: f64) -> String {
    if v == v.round() && v.abs() < 1e6 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// One direction of the frontier: rows are the values of `row_axis`, the search runs along the
/// other axis from its smallest value up.
fn direction(
    out: &mut String,
    summary: &Value,
    policy: &str,
    metric: Metric,
    threshold: f64,
    row_axis: usize,
) -> Result<()> {
    let other = 1 - row_axis;
    let (rows, along) = (axis_values(summary, row_axis), axis_values(summary, other));
    let (row_name, along_name) = (axis_column(summary, row_axis), axis_column(summary, other));
    writeln!(
        out,
        "| {row_name} | smallest {along_name} with ratio <= {threshold} | ratio there | \
         {} x {} there | best ratio (at {along_name}) |",
        axis_column(summary, 0),
        axis_column(summary, 1)
    )?;
    writeln!(out, "|---|---|---|---|---|")?;
    for r in &rows {
        let at = |a: f64| {
            let (x, y) = if row_axis == 0 { (*r, a) } else { (a, *r) };
            ratio_at(summary, policy, metric, x, y)
        };
        let ratios: Vec<(f64, f64)> = along.iter().filter_map(|a| Some((*a, at(*a)?))).collect();
        let best = ratios.iter().min_by(|p, q| p.1.total_cmp(&q.1));
        let best = best.map_or("no run".to_string(), |(a, v)| {
            format!("{v:.3} ({})", number(*a))
        });
        match ratios.iter().find(|(_, v)| *v <= threshold) {
            Some((a, v)) => writeln!(
                out,
                "| {} | {} | {v:.3} | {} | {best} |",
                number(*r),
                number(*a),
                number(r * a)
            )?,
            None => writeln!(out, "| {} | not reached | - | - | {best} |", number(*r))?,
        }
    }
    Ok(())
}

/// The frontier of `sweep_json` (a two-axis grid sweep with fixed among its policies) as markdown:
/// for each policy other than fixed, two tables, one per axis: for each value of that axis, the
/// smallest value of the other with `metric`'s ratio to fixed at most `threshold`, the ratio
/// there, the product of the two values (peak torque x top speed: the peak mechanical power, W),
/// and the best ratio of the row. `metric` is a metric name (`base_rate_p2p`, ...).
pub fn frontier_table(sweep_json: &Value, metric: &str, threshold: f64) -> Result<String> {
    let metric: Metric = Metric::ALL
        .iter()
        .copied()
        .find(|m| m.name() == metric)
        .ok_or_else(|| anyhow!("unknown metric {metric:?}"))?;
    if !threshold.is_finite() {
        bail!("the threshold {threshold} is not finite");
    }
    let policies = compared_policies(sweep_json).ok_or_else(|| {
        anyhow!(
            "a frontier needs a two-axis grid sweep (no --samples) with fixed and another policy"
        )
    })?;
    let mut out = String::new();
    for policy in &policies {
        writeln!(
            out,
            "**{policy}: {metric} / fixed <= {threshold}**, by {}:\n",
            axis_column(sweep_json, 0)
        )?;
        direction(&mut out, sweep_json, policy, metric, threshold, 0)?;
        writeln!(out, "\nby {}:\n", axis_column(sweep_json, 1))?;
        direction(&mut out, sweep_json, policy, metric, threshold, 1)?;
        writeln!(out)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// A 3 x 3 grid of torque (10, 20, 40) x speed (30, 60, 90) with the ratio 0.25 + 4 / T + 8 / V:
    /// by hand, at T = 10 the ratios are 0.917, 0.783, 0.739; at T = 20, 0.717, 0.583, 0.539; at
    /// T = 40, 0.617, 0.483 (and 0.439, but that point's fixed run failed: no ratio).
    fn synthetic() -> Value {
        let mut points = vec![];
        for (i, t) in [10.0, 20.0, 40.0].iter().enumerate() {
            for (j, v) in [30.0, 60.0, 90.0].iter().enumerate() {
                let r: f64 = 0.25 + 4.0 / t + 8.0 / v;
                let ratio = if (i, j) == (2, 2) {
                    json!({})
                } else {
                    json!({"soft-grasp": {"base_rate_p2p": r, "joint_rate_rms": 1.0}})
                };
                points.push(json!({"point": i * 3 + j, "values": [t, v], "ratio": ratio}));
            }
        }
        json!({
            "axes": [{"column": "peak_torque"}, {"column": "top_speed"}],
            "samples": null,
            "policies": ["fixed", "soft-grasp"],
            "points": points,
        })
    }

    #[test]
    fn the_frontier_is_the_first_value_reaching_the_threshold_and_its_product() {
        let table = frontier_table(&synthetic(), "base_rate_p2p", 0.6).unwrap();
        let lines: Vec<&str> = table.lines().collect();
        for row in [
            // by torque: T = 10 never reaches 0.6; T = 20 at V = 60 (1200 W); T = 40 at V = 60
            "| 10 | not reached | - | - | 0.739 (90) |",
            "| 20 | 60 | 0.583 | 1200 | 0.539 (90) |",
            "| 40 | 60 | 0.483 | 2400 | 0.483 (60) |",
            // by speed: V = 30 never; V = 60 from T = 20; V = 90 from T = 20 (1800 W)
            "| 30 | not reached | - | - | 0.617 (40) |",
            "| 60 | 20 | 0.583 | 1200 | 0.483 (40) |",
            "| 90 | 20 | 0.539 | 1800 | 0.539 (20) |",
        ] {
            assert!(lines.contains(&row), "{row} not in\n{table}");
        }
        assert_eq!(
            lines.iter().filter(|l| l.starts_with("| ")).count(),
            2 * (1 + 3)
        );
        // A threshold below every ratio: not reached anywhere.
        let none = frontier_table(&synthetic(), "base_rate_p2p", 0.4).unwrap();
        assert_eq!(none.matches("not reached").count(), 6, "{none}");
        // joint_rate_rms is 1 everywhere: reached everywhere at threshold 1, at the smallest value.
        let flat = frontier_table(&synthetic(), "joint_rate_rms", 1.0).unwrap();
        assert!(
            flat.contains("| 10 | 30 | 1.000 | 300 | 1.000 (30) |"),
            "{flat}"
        );
    }

    #[test]
    fn bad_requests_are_refused_with_the_reason() {
        let s = synthetic();
        let e = frontier_table(&s, "base_rate", 0.6)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown metric"), "{e}");
        assert!(frontier_table(&s, "base_rate_p2p", f64::NAN).is_err());
        let mut one_axis = s.clone();
        one_axis["axes"] = json!([{"column": "peak_torque"}]);
        let e = frontier_table(&one_axis, "base_rate_p2p", 0.6)
            .unwrap_err()
            .to_string();
        assert!(e.contains("two-axis grid"), "{e}");
        let mut no_fixed = s.clone();
        no_fixed["policies"] = json!(["soft-grasp"]);
        assert!(frontier_table(&no_fixed, "base_rate_p2p", 0.6).is_err());
        let mut sampled = s;
        sampled["samples"] = json!(9);
        assert!(frontier_table(&sampled, "base_rate_p2p", 0.6).is_err());
    }
}
