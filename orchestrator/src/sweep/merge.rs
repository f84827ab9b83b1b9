//! `orchestrator merge` of sweep shards: the `--out` directories of `sweep --shard I/N`, all N of
//! one study (same scenario, axes, samples, seed and policies). `sweep.csv` is every shard's rows
//! in plan order (the rows as the shards wrote them); `sweep.json`'s aggregates and points,
//! `sweep.png` and `heatmap.png` are recomputed from them with the sweep's own code. Only `run_id` (which names the pool member)
//! and the times depend on where a run ran.

use super::report;
use super::RunResult;
use crate::metrics::{Metric, Metrics};
use anyhow::{anyhow, bail, Context, Result};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use vsj_protocol::PolicyKind;

/// What identifies one study in `sweep.json`.
const STUDY_KEYS: [&str; 5] = ["scenario", "axes", "samples", "seed", "policies"];

/// Whether `dir` is the output of a sweep.
pub fn is_sweep(dir: &Path) -> bool {
    dir.join("sweep.json").exists() && !dir.join("manifest.json").exists()
}

fn summary_of(dir: &Path) -> Result<Value> {
    let path = dir.join("sweep.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a sweep summary", path.display()))
}

/// A row of sweep.csv as a run (for the aggregates and the chart).
fn run_of(header: &[String], row: &csv::StringRecord, axes: usize) -> Result<RunResult> {
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .and_then(|i| row.get(i))
            .ok_or_else(|| anyhow!("sweep.csv has no column {name}"))
    };
    let number = |text: &str| text.parse::<f64>().map_err(|e| anyhow!("{text:?}: {e}"));
    let values = (0..axes)
        .map(|k| number(row.get(2 + k).unwrap_or_default()))
        .collect::<Result<Vec<f64>>>()?;
    let error = col("error")?;
    let metrics = if error.is_empty() {
        let v = |m: Metric| col(m.name()).and_then(number);
        Ok(Metrics {
            peak_base_rate: v(Metric::PeakBaseRate)?,
            base_rate_p2p: v(Metric::BaseRateP2p)?,
            residual_base_osc: v(Metric::ResidualBaseOsc)?,
            joint_rate_rms: v(Metric::JointRateRms)?,
            max_stiffness_rate: v(Metric::MaxStiffnessRate)?,
        })
    } else {
        Err(error.to_string())
    };
    Ok(RunResult {
        index: col("run")?.parse()?,
        run_id: col("run_id")?.to_string(),
        values,
        policy: col("policy")?.parse().map_err(|e: String| anyhow!(e))?,
        metrics,
        wall_s: number(col("wall_s")?)?,
    })
}

/// Merges the sweep shards `dirs` into `out`; every check comes before anything is written.
pub fn run(dirs: &[PathBuf], out: &Path) -> Result<Value> {
    let summaries: Vec<Value> = dirs.iter().map(|d| summary_of(d)).collect::<Result<_>>()?;
    let first = &summaries[0];
    let count = first["shard"]["count"].as_u64().unwrap_or(1) as usize;
    let mut seen: Vec<Option<&Path>> = vec![None; count];
    for (dir, s) in dirs.iter().zip(&summaries) {
        for key in STUDY_KEYS {
            if s[key] != first[key] {
                bail!(
                    "{} and {} are not shards of one sweep: their {key} differ",
                    dirs[0].display(),
                    dir.display()
                );
            }
        }
        let (index, n) = (
            s["shard"]["index"].as_u64().unwrap_or(0) as usize,
            s["shard"]["count"].as_u64().unwrap_or(1) as usize,
        );
        if n != count {
            bail!(
                "{} splits the sweep in {count} shards, {} in {n}",
                dirs[0].display(),
                dir.display()
            );
        }
        if let Some(other) = seen[index].replace(dir) {
            bail!(
                "{} and {} are both shard {index}/{count}",
                other.display(),
                dir.display()
            );
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| seen[*i].is_none())
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        bail!("merge: shard {} missing", missing.join(", "));
    }
    let axes = first["axes"].as_array().map_or(0, Vec::len);
    let mut header: Option<Vec<String>> = None;
    let mut rows: Vec<(RunResult, csv::StringRecord)> = vec![];
    for dir in dirs {
        let path = dir.join("sweep.csv");
        let mut reader =
            csv::Reader::from_path(&path).with_context(|| format!("reading {}", path.display()))?;
        let h: Vec<String> = reader.headers()?.iter().map(String::from).collect();
        if header.get_or_insert_with(|| h.clone()) != &h {
            bail!(
                "{}: its columns differ from the other shards'",
                path.display()
            );
        }
        for record in reader.records() {
            let record = record?;
            let run = run_of(&h, &record, axes).with_context(|| format!("{}", path.display()))?;
            rows.push((run, record));
        }
    }
    rows.sort_by_key(|(r, _)| r.index);
    let plan_runs = first["plan_runs"].as_u64().unwrap_or(0) as usize;
    if rows.len() != plan_runs || rows.iter().enumerate().any(|(i, (r, _))| r.index != i) {
        bail!(
            "the shards hold {} runs of a plan of {plan_runs}: a shard is incomplete",
            rows.len()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut w = csv::Writer::from_path(out.join("sweep.csv"))?;
    w.write_record(header.unwrap_or_default())?;
    for (_, record) in &rows {
        w.write_record(record)?;
    }
    w.flush()?;
    let runs: Vec<RunResult> = rows.into_iter().map(|(r, _)| r).collect();
    let policies: Vec<PolicyKind> = serde_json::from_value(first["policies"].clone())?;
    let mut merged = first.clone();
    merged["shard"] = json!(crate::shard::Shard::ALL);
    merged["runs"] = json!(runs.len());
    merged["failed"] = json!(runs.iter().filter(|r| r.metrics.is_err()).count());
    merged["workers"] = json!(summaries
        .iter()
        .filter_map(|s| s["workers"].as_u64())
        .sum::<u64>());
    merged["pool"] =
        json!({"shards": summaries.iter().map(|s| s["pool"].clone()).collect::<Vec<_>>()});
    merged["wall_s"] = json!(summaries
        .iter()
        .filter_map(|s| s["wall_s"].as_f64())
        .fold(0.0, f64::max));
    merged["aggregate"] = report::aggregate(&runs, &policies);
    merged["ratio_to"] = json!(report::RATIO_TO);
    merged["points"] = report::points(&runs, &policies);
    std::fs::write(
        out.join("sweep.json"),
        serde_json::to_string_pretty(&merged)? + "\n",
    )?;
    let axis = &first["axes"][0];
    let x_label = match (axis["column"].as_str(), axis["name"].as_str()) {
        (Some(column), _) => column.to_string(),
        (None, Some(name)) if axis["kind"] == "mismatch" => format!("mismatch.{name}"),
        (None, name) => name.unwrap_or_default().to_string(),
    };
    super::chart(out, &x_label, &policies, &runs)?;
    super::heatmap::write_if_grid(out, &merged)?;
    Ok(merged)
}
