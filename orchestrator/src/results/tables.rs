//! The tables of the results page, built from what [`super::Measured`] holds, as Markdown.

use super::spec::TableSpec;
use super::{sig, Measured};
use crate::metrics::Metric;
use crate::scenario::PolicyKind;
use anyhow::{anyhow, Result};

/// The Markdown of table `name`.
pub fn render(m: &Measured, name: &str) -> Result<String> {
    let spec = m
        .spec
        .tables
        .iter()
        .find(|t| t.name() == name)
        .ok_or_else(|| anyhow!("no table {name:?} in the spec"))?;
    match spec {
        TableSpec::Policies {
            experiment,
            metrics,
            ..
        } => policies(m, experiment, metrics),
        TableSpec::Ratios {
            policy,
            against,
            metrics,
            rows,
            ..
        } => {
            let to = against.map_or("fixed", |a| a.name());
            let mut out = header(
                "",
                metrics.iter().map(|metric| format!("`{metric}` / {to}")),
            );
            for row in rows {
                let p = row.policy.unwrap_or(*policy);
                let cells = metrics
                    .iter()
                    .map(|metric| {
                        match against {
                            None => m.ratio(&row.experiment, p, *metric),
                            Some(a) => m.ratio_to(&row.experiment, p, *a, *metric),
                        }
                        .map(sig)
                    })
                    .collect::<Result<Vec<_>>>()?;
                out.push_str(&line(&row.label, cells));
            }
            Ok(out)
        }
        TableSpec::Benchmark {
            benchmark, metrics, ..
        } => {
            let (summary, _) = m.benchmark(benchmark)?;
            let mut out = header(
                "policy",
                metrics
                    .iter()
                    .map(|metric| format!("`{metric}` / fixed, median [95 %]"))
                    .chain(["runs (failed)".to_string()]),
            );
            for policy in benchmark_policies(m, benchmark)? {
                let mut cells = vec![];
                for metric in metrics {
                    cells.push(if policy == PolicyKind::Fixed {
                        "1".to_string()
                    } else {
                        let (median, lo, hi) = m.bench_ratio(benchmark, policy, *metric)?;
                        format!("{} [{}, {}]", sig(median), sig(lo), sig(hi))
                    });
                }
                let p = &summary["policies"][policy.name()];
                cells.push(format!("{} ({})", p["runs"], p["failed"]));
                out.push_str(&line(&format!("`{policy}`"), cells));
            }
            Ok(out)
        }
        TableSpec::Wins {
            benchmark, metric, ..
        } => {
            let (summary, _) = m.benchmark(benchmark)?;
            let policies = benchmark_policies(m, benchmark)?;
            let mut out = header(
                "policy wins against",
                policies.iter().map(|p| format!("`{p}`")),
            );
            for policy in &policies {
                let cells = policies
                    .iter()
                    .map(|other| {
                        if other == policy {
                            return Ok("-".to_string());
                        }
                        let w = &summary["policies"][policy.name()]["win_rate"][other.name()]
                            [metric.name()];
                        w.as_f64().map(sig).ok_or_else(|| {
                            anyhow!("benchmark.json has no win rate of {policy} against {other}")
                        })
                    })
                    .collect::<Result<Vec<_>>>()?;
                out.push_str(&line(&format!("`{policy}`"), cells));
            }
            Ok(out)
        }
    }
}

fn benchmark_policies(m: &Measured, name: &str) -> Result<Vec<PolicyKind>> {
    Ok(m.spec
        .benchmark(name)
        .ok_or_else(|| anyhow!("no benchmark {name:?} in the spec"))?
        .policies
        .clone())
}

/// A row per policy: each metric's value (with its unit in the header) and, beside it, the ratio
/// to fixed.
fn policies(m: &Measured, experiment: &str, metrics: &[Metric]) -> Result<String> {
    let e = m
        .spec
        .experiment(experiment)
        .ok_or_else(|| anyhow!("no experiment {experiment:?}"))?;
    let mut out = header(
        "policy",
        metrics
            .iter()
            .map(|metric| format!("`{metric}`, {} (/ fixed)", metric.unit())),
    );
    for policy in &e.policies {
        let cells = metrics
            .iter()
            .map(|metric| {
                let value = m.value(experiment, *policy, *metric)?;
                let ratio = m.ratio(experiment, *policy, *metric)?;
                Ok(if *policy == PolicyKind::Fixed || ratio.is_nan() {
                    sig(value)
                } else {
                    format!("{} ({})", sig(value), sig(ratio))
                })
            })
            .collect::<Result<Vec<_>>>()?;
        out.push_str(&line(&format!("`{policy}`"), cells));
    }
    Ok(out)
}

fn header(first: &str, rest: impl Iterator<Item = String>) -> String {
    let cells: Vec<String> = std::iter::once(first.to_string()).chain(rest).collect();
    format!(
        "| {} |\n|{}\n",
        cells.join(" | "),
        "---|".repeat(cells.len())
    )
}

fn line(first: &str, cells: Vec<String>) -> String {
    format!("| {first} | {} |\n", cells.join(" | "))
}
