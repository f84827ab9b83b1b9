//! PNG figures in the manner of the paper's figs. 6-9, every case overlaid: base angle and rate,
//! joint angles and rates, stiffness, and adjustment-motor tracking and torque.

use crate::metrics::{Metric, Metrics};
use crate::record::Trajectory;
use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Registers a system TrueType font for the labels (Debian: fonts-dejavu-core).
pub(crate) fn ensure_font() -> Result<()> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = std::env::var("VSJ_PLOT_FONT").ok().map(PathBuf::from).or_else(|| FONT_PATHS.iter().map(PathBuf::from).find(|p| p.exists()));
        let path = path.ok_or_else(|| "no TrueType font found for plot labels: install fonts-dejavu-core or set VSJ_PLOT_FONT".to_string())?;
        let bytes: &'static [u8] = Box::leak(std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{} is not a usable font", path.display()))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

const COLORS: [RGBColor; 4] = [
    RGBColor(200, 40, 40),
    RGBColor(30, 90, 200),
    RGBColor(20, 150, 60),
    RGBColor(140, 60, 160),
];

/// One panel: a title, a y label, and the (case, column) series to draw.
struct Panel<'a> {
    title: String,
    y_label: &'a str,
    series: Vec<(String, String)>,
}

fn figure(path: &Path, cases: &[(&str, &Trajectory)], panels: &[Panel]) -> Result<()> {
    let height = 260 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1000, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let mut lines: Vec<(String, Vec<(f64, f64)>, RGBColor, bool)> = vec![];
        for (ci, (case, traj)) in cases.iter().enumerate() {
            let time = traj.column("time").unwrap_or_default();
            for (si, (label, column)) in panel.series.iter().enumerate() {
                let Some(values) = traj.column(column) else {
                    continue;
                };
                let points: Vec<(f64, f64)> = time
                    .iter()
                    .zip(values)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(t, v)| (*t, v))
                    .collect();
                if !points.is_empty() {
                    let name = if label.is_empty() {
                        case.to_string()
                    } else {
                        format!("{case}: {label}")
                    };
                    lines.push((name, points, COLORS[ci % COLORS.len()], si > 0));
                }
            }
        }
        let (mut t0, mut t1, mut lo, mut hi) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (_, pts, _, _) in &lines {
            for (t, v) in pts {
                t0 = t0.min(*t);
                t1 = t1.max(*t);
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
        if lines.is_empty() || t1 <= t0 {
            continue;
        }
        let pad = ((hi - lo) * 0.05).max(1e-12 + hi.abs() * 1e-6);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(panel.y_label)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (name, pts, color, dashed) in lines {
            let style = if dashed {
                color.mix(0.5).stroke_width(1)
            } else {
                color.stroke_width(2)
            };
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(|e| anyhow!("{e}"))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
    }
    root.present()
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}

fn panel(title: &str, y_label: &'static str, columns: &[(&str, String)]) -> Panel<'static> {
    Panel {
        title: title.into(),
        y_label,
        series: columns
            .iter()
            .map(|(l, c)| (l.to_string(), c.clone()))
            .collect(),
    }
}

/// Writes base.png, joints.png, stiffness.png and adjust_motor.png into `dir`.
pub fn write_all(dir: &Path, cases: &[(&str, &Trajectory)], joints: usize) -> Result<Vec<PathBuf>> {
    ensure_font()?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = vec![];
    let mut out = |name: &str, panels: Vec<Panel>| -> Result<()> {
        let path = dir.join(name);
        figure(&path, cases, &panels).with_context(|| format!("plotting {}", path.display()))?;
        written.push(path);
        Ok(())
    };
    out(
        "base.png",
        vec![
            panel(
                "Base angle (fig. 6a)",
                "theta0 [rad]",
                &[("", "base.theta".into())],
            ),
            panel(
                "Base angular velocity (fig. 7a)",
                "omega0 [rad/s]",
                &[("", "base.omega".into())],
            ),
        ],
    )?;
    let mut jp = vec![];
    for i in 1..=joints {
        jp.push(panel(
            &format!("Joint {i} angle (fig. 6)"),
            "q [rad]",
            &[("", format!("q[{i}]"))],
        ));
    }
    for i in 1..=joints {
        jp.push(panel(
            &format!("Joint {i} angular velocity (fig. 7)"),
            "qd [rad/s]",
            &[("", format!("qd[{i}]"))],
        ));
    }
    out("joints.png", jp)?;
    out(
        "stiffness.png",
        (1..=joints)
            .map(|i| {
                panel(
                    &format!("Joint {i} stiffness (fig. 8)"),
                    "k [N m/rad]",
                    &[
                        ("k", format!("k[{i}]")),
                        ("desired", format!("cmd.k_desired[{i}]")),
                    ],
                )
            })
            .collect(),
    )?;
    let mut mp = vec![];
    for i in 1..=joints {
        mp.push(panel(
            &format!("Adjustment motor {i} tracking (fig. 9a)"),
            "theta_r [rad]",
            &[
                ("theta_r", format!("theta_r[{i}]")),
                ("desired", format!("cmd.theta_r_desired[{i}]")),
            ],
        ));
    }
    for i in 1..=joints {
        mp.push(panel(
            &format!("Adjustment motor {i} torque (fig. 9c)"),
            "tau_r [N m]",
            &[("", format!("cmd.tau_r[{i}]"))],
        ));
    }
    out("adjust_motor.png", mp)?;
    Ok(written)
}

/// One series of a sweep chart: a label (the policy) and, per successful run, the swept value and
/// the run's metrics.
pub struct SweepSeries {
    /// the legend's label
    pub label: String,
    /// (x, metrics) per run
    pub points: Vec<(f64, Metrics)>,
}

/// sweep.png: base_rate_p2p and joint_rate_rms against the swept value `x_label`, a colour per
/// series; the points of each run, and the median at each value of the axis joined by a line.
pub fn sweep_chart(path: &Path, x_label: &str, all_series: &[SweepSeries]) -> Result<()> {
    ensure_font()?;
    let panels = [
        (
            Metric::BaseRateP2p,
            "base-rate peak-to-peak after the impact",
        ),
        (Metric::JointRateRms, "joint-rate RMS, last second"),
    ];
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (metric, title)) in areas.iter().zip(panels) {
        let series: Vec<(&String, Vec<(f64, f64)>)> = all_series
            .iter()
            .map(|s| {
                let pts = s
                    .points
                    .iter()
                    .map(|(x, m)| (*x, m.get(metric)))
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
                (&s.label, pts)
            })
            .collect();
        let all: Vec<&(f64, f64)> = series.iter().flat_map(|(_, pts)| pts).collect();
        if all.is_empty() {
            continue;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in &all {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
        let xpad = ((x1 - x0) * 0.05).max(1e-9 + x0.abs() * 0.01);
        let ypad = ((y1 - y0) * 0.1).max(1e-9 + y1.abs() * 0.05);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 - xpad)..(x1 + xpad), (y0 - ypad).min(0.0)..(y1 + ypad))
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(format!("{metric} [{}]", metric.unit()))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (i, (policy, pts)) in series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let mut by_x: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
            for (x, y) in pts {
                by_x.entry(x.to_bits()).or_insert((*x, vec![])).1.push(*y);
            }
            let mut medians: Vec<(f64, f64)> = by_x
                .into_values()
                .map(|(x, ys)| (x, vsj_metrics::stats::median(&ys).unwrap_or(f64::NAN)))
                .collect();
            medians.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(
                    pts.iter()
                        .map(|(x, y)| Circle::new((*x, *y), 3, color.filled())),
                )
                .map_err(|e| anyhow!("{e}"))?
                .label(policy.as_str())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
            if medians.len() > 1 && medians.len() < pts.len() + 1 {
                chart
                    .draw_series(LineSeries::new(medians, color.mix(0.6).stroke_width(1)))
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
    }
    root.present()
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}
