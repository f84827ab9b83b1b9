//! What a sweep writes: `sweep.csv` (one row per run) and the per-policy aggregates of
//! `sweep.json`. The plot is `plots::sweep_chart`.

use super::axes::Axis;
use super::RunResult;
use crate::metrics::{Metric, Metrics};
use anyhow::{Context, Result};
use serde_json::json;
use std::path::Path;
use vsj_protocol::PolicyKind;

/// `sweep.csv`: index, run id, swept values, policy, the five metrics, wall time, error.
pub fn write_csv(path: &Path, axes: &[Axis], runs: &[RunResult]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut header: Vec<String> = vec!["run".into(), "run_id".into()];
    header.extend(axes.iter().map(Axis::column));
    header.push("policy".into());
    header.extend(Metric::ALL.iter().map(|m| m.name().to_string()));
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
