//! `heatmap.png` of a two-axis grid sweep with fixed among its policies: for each other policy, a
//! panel per metric ([`METRICS`]) whose cells are the metric's ratio to fixed at each grid point
//! (first axis across, second axis up), coloured on a log scale (blue below 1, red above),
//! labelled with the ratio, and outlined where the ratio is at most [`PAPER_RATIO`].
//!
//! It reads only `sweep.json` (its `axes`, `samples`, `policies` and `points`), so that `sweep`
//! and `merge` draw the same figure.

use crate::metrics::Metric;
use crate::plots::ensure_font;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The paper's result as a ratio to fixed: the base-rate amplitude down by 40 % (section V.A).
pub const PAPER_RATIO: f64 = 0.60;

/// The metrics drawn, a panel each.
pub const METRICS: [Metric; 2] = [Metric::BaseRateP2p, Metric::JointRateRms];

/// The distinct values of axis `k` among the points, ascending.
pub(crate) fn axis_values(summary: &Value, k: usize) -> Vec<f64> {
    let mut v: Vec<f64> = summary["points"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|p| p["values"][k].as_f64())
        .collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// The column of axis `k` in `sweep.json`.
pub(crate) fn axis_column(summary: &Value, k: usize) -> String {
    let axis = &summary["axes"][k];
    axis["column"]
        .as_str()
        .or(axis["name"].as_str())
        .unwrap_or("?")
        .to_string()
}

/// The ratio of `policy`'s `metric` at the point with values `(x, y)`, if it ran.
pub(crate) fn ratio_at(
    summary: &Value,
    policy: &str,
    metric: Metric,
    x: f64,
    y: f64,
) -> Option<f64> {
    summary["points"].as_array()?.iter().find_map(|p| {
        (p["values"][0].as_f64()? == x && p["values"][1].as_f64()? == y)
            .then(|| p["ratio"][policy][metric.name()].as_f64())
            .flatten()
    })
}

/// The policies compared with fixed, if `summary` is a two-axis grid with fixed among them.
pub(crate) fn compared_policies(summary: &Value) -> Option<Vec<String>> {
    let two_axes = summary["axes"].as_array().is_some_and(|a| a.len() == 2);
    let grid = summary["samples"].is_null();
    let policies: Vec<String> = summary["policies"]
        .as_array()?
        .iter()
        .filter_map(|p| p.as_str().map(String::from))
        .collect();
    let ratio_to = super::report::RATIO_TO.to_string();
    let others: Vec<String> = policies
        .iter()
        .filter(|p| **p != ratio_to)
        .cloned()
        .collect();
    (two_axes && grid && policies.contains(&ratio_to) && !others.is_empty()).then_some(others)
}

/// Blue (ratio 1/2 or below) through white (1) to red (2 or above), on log2 of the ratio.
fn colour(ratio: f64) -> RGBColor {
    let t = ratio.log2().clamp(-1.0, 1.0);
    let fade = |c: u8, t: f64| (255.0 + (c as f64 - 255.0) * t.abs()) as u8;
    if t < 0.0 {
        RGBColor(fade(40, t), fade(90, t), fade(200, t))
    } else {
        RGBColor(fade(200, t), fade(40, t), fade(40, t))
    }
}

fn short(v: f64) -> String {
    if v == v.round() && v.abs() < 1e6 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// Writes `out/heatmap.png` when `summary` is a two-axis grid with fixed and another policy;
/// returns its path, or None when the sweep is not such a grid.
pub fn write_if_grid(out: &Path, summary: &Value) -> Result<Option<PathBuf>> {
    let Some(policies) = compared_policies(summary) else {
        return Ok(None);
    };
    ensure_font()?;
    let (xs, ys) = (axis_values(summary, 0), axis_values(summary, 1));
    let (x_label, y_label) = (axis_column(summary, 0), axis_column(summary, 1));
    let path = out.join("heatmap.png");
    let panels: Vec<(&String, Metric)> = policies
        .iter()
        .flat_map(|p| METRICS.iter().map(move |m| (p, *m)))
        .collect();
    let root = BitMapBackend::new(
        &path,
        (560 * METRICS.len() as u32, 520 * policies.len() as u32),
    )
    .into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((policies.len(), METRICS.len()));
    let (nx, ny) = (xs.len() as i32, ys.len() as i32);
    for (area, (policy, metric)) in areas.iter().zip(panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{policy} / fixed: {metric} (outlined: <= {PAPER_RATIO})"),
                ("sans-serif", 17),
            )
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            // (0..n - 1) segmented is n cells: plotters' segments include the range's end.
            .build_cartesian_2d((0..nx - 1).into_segmented(), (0..ny - 1).into_segmented())
            .map_err(|e| anyhow!("{e}"))?;
        let label = |values: &[f64], v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) => {
                values.get(*i as usize).map_or(String::new(), |v| short(*v))
            }
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&x_label)
            .y_desc(&y_label)
            .x_labels(xs.len())
            .y_labels(ys.len())
            .x_label_formatter(&|v| label(&xs, v))
            .y_label_formatter(&|v| label(&ys, v))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (i, x) in xs.iter().enumerate() {
            for (j, y) in ys.iter().enumerate() {
                let (i, j) = (i as i32, j as i32);
                let corners = [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j + 1)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j)),
                ];
                let ratio = ratio_at(summary, policy, metric, *x, *y);
                let fill = ratio.map_or(RGBColor(200, 200, 200), colour);
                chart
                    .draw_series([Rectangle::new(corners.clone(), fill.filled())])
                    .map_err(|e| anyhow!("{e}"))?;
                if ratio.is_some_and(|r| r <= PAPER_RATIO) {
                    chart
                        .draw_series([Rectangle::new(corners.clone(), BLACK.stroke_width(3))])
                        .map_err(|e| anyhow!("{e}"))?;
                }
                let text = ratio.map_or("failed".to_string(), |r| format!("{r:.2}"));
                let style = TextStyle::from(("sans-serif", 16).into_font()).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ),
                );
                chart
                    .draw_series([Text::new(
                        text,
                        (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)),
                        style,
                    )])
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
    }
    root.present()
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    Ok(Some(out.join("heatmap.png")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_colour_scale_is_white_at_one_and_saturates_at_half_and_double() {
        assert_eq!(colour(1.0), RGBColor(255, 255, 255));
        assert_eq!(colour(0.5), RGBColor(40, 90, 200));
        assert_eq!(colour(0.1), colour(0.5));
        assert_eq!(colour(2.0), RGBColor(200, 40, 40));
        assert!(colour(0.8).2 > colour(0.8).0, "blue below 1");
    }
}
