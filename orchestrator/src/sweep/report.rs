//! What a sweep writes: `sweep.csv` (one row per run) and the per-policy aggregates and per-point
//! ratios of `sweep.json`. The plots are `plots::sweep_chart` and [`super::heatmap`].
//!
//! A run's ratio to fixed is its metric over the metric of the fixed run of the same point (same
//! values on every axis): the measure of a policy that does not depend on how hard the point's
//! case is. It is empty when fixed is not among the policies or its run failed.

use super::axes::Axis;
use super::RunResult;
use crate::metrics::{Metric, Metrics};
use anyhow::{Context, Result};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::Path;
use vsj_protocol::PolicyKind;

/// The policy the ratios are relative to.
pub const RATIO_TO: PolicyKind = PolicyKind::Fixed;

/// The point of a run (plan index `index`) when each point runs `policies` policies.
fn point_of(index: usize, policies: usize) -> usize {
    index / policies.max(1)
}

/// The metrics of each point's fixed run, by point.
fn baselines<'a>(runs: &'a [RunResult], policies: &[PolicyKind]) -> BTreeMap<usize, &'a Metrics> {
    runs.iter()
        .filter(|r| r.policy == RATIO_TO)
        .filter_map(|r| Some((point_of(r.index, policies.len()), r.metrics.as_ref().ok()?)))
        .collect()
}

/// Each metric of `m` over the same metric of `base`.
fn ratio(m: &Metrics, base: &Metrics) -> Vec<(Metric, f64)> {
    Metric::ALL
        .iter()
        .map(|&metric| (metric, m.get(metric) / base.get(metric)))
        .collect()
}

/// `sweep.csv`: index, run id, swept values, policy, the five metrics, each metric's ratio to
/// fixed at the run's point (`ratio.<metric>`), wall time, error.
pub fn write_csv(
    path: &Path,
    axes: &[Axis],
    runs: &[RunResult],
    policies: &[PolicyKind],
) -> Result<()> {
    let base = baselines(runs, policies);
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut header: Vec<String> = vec!["run".into(), "run_id".into()];
    header.extend(axes.iter().map(Axis::column));
    header.push("policy".into());
    header.extend(Metric::ALL.iter().map(|m| m.name().to_string()));
    header.extend(Metric::ALL.iter().map(|m| format!("ratio.{}", m.name())));
    header.extend(["wall_s".to_string(), "error".to_string()]);
    w.write_record(&header)?;
    for r in runs {
        let mut row: Vec<String> = vec![r.index.to_string(), r.run_id.clone()];
        row.extend(r.values.iter().map(|v| v.to_string()));
        row.push(r.policy.to_string());
        match &r.metrics {
            Ok(m) => row.extend(m.iter().map(|(_, v)| v.to_string())),
            Err(_) => row.extend(Metric::ALL.iter().map(|_| String::new())),
        }
        let b = base.get(&point_of(r.index, policies.len()));
        match (&r.metrics, b) {
            (Ok(m), Some(b)) => row.extend(ratio(m, b).iter().map(|(_, v)| v.to_string())),
            _ => row.extend(Metric::ALL.iter().map(|_| String::new())),
        }
        row.push(format!("{:.4}", r.wall_s));
        row.push(r.metrics.as_ref().err().cloned().unwrap_or_default());
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

/// `{policy: {metric: {median, min, max}}}` over the successful runs.
pub fn aggregate(runs: &[RunResult], policies: &[PolicyKind]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for policy in policies {
        let ok: Vec<&Metrics> = runs
            .iter()
            .filter(|r| r.policy == *policy)
            .filter_map(|r| r.metrics.as_ref().ok())
            .collect();
        let mut by_metric = serde_json::Map::new();
        for metric in Metric::ALL {
            let mut v: Vec<f64> = ok.iter().map(|m| m.get(metric)).collect();
            v.sort_by(f64::total_cmp);
            by_metric.insert(
                metric.name().into(),
                if v.is_empty() {
                    serde_json::Value::Null
                } else {
                    json!({"median": vsj_metrics::stats::median(&v), "min": v[0], "max": v[v.len() - 1]})
                },
            );
        }
        by_metric.insert("runs".into(), json!(ok.len()));
        out.insert(policy.to_string(), serde_json::Value::Object(by_metric));
    }
    serde_json::Value::Object(out)
}

/// The points of `sweep.json`, in plan order: `{"point", "values", "metrics": {policy: {metric}},
/// "ratio": {policy: {metric: ratio to fixed}}}`; a failed run's metrics and ratios are absent,
/// and `ratio` is empty without fixed.
pub fn points(runs: &[RunResult], policies: &[PolicyKind]) -> serde_json::Value {
    let base = baselines(runs, policies);
    let mut by_point: BTreeMap<usize, serde_json::Value> = BTreeMap::new();
    for r in runs {
        let p = point_of(r.index, policies.len());
        let entry = by_point
            .entry(p)
            .or_insert_with(|| json!({"point": p, "values": r.values, "metrics": {}, "ratio": {}}));
        let Ok(m) = &r.metrics else { continue };
        let metrics: serde_json::Map<_, _> = m
            .iter()
            .map(|(k, v)| (k.name().to_string(), json!(v)))
            .collect();
        entry["metrics"][r.policy.to_string()] = json!(metrics);
        if let Some(b) = base.get(&p) {
            let ratios: serde_json::Map<_, _> = ratio(m, b)
                .into_iter()
                .map(|(k, v)| (k.name().to_string(), json!(v)))
                .collect();
            entry["ratio"][r.policy.to_string()] = json!(ratios);
        }
    }
    json!(by_point.into_values().collect::<Vec<_>>())
}
