//! PNG figures in the manner of the paper's figs. 6-9, every case overlaid: base angle and rate,
//! joint angles and rates, stiffness, and adjustment-motor tracking and torque.

use crate::metrics::{Metric, Metrics};
use crate::record::Trajectory;
use crate::scenario::Connections;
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

pub(crate) const COLORS: [RGBColor; 4] = [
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

/// One drawn line: its legend name, its (t, value) points, its colour, and whether it is dashed.
type Line = (String, Vec<(f64, f64)>, RGBColor, bool);

fn figure(path: &Path, cases: &[(&str, &Trajectory)], panels: &[Panel]) -> Result<()> {
    let height = 260 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1000, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let mut lines: Vec<Line> = vec![];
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

/// How many FMU outputs `outputs.png` draws, a panel each, when no standard figure can be drawn.
pub const MAX_OUTPUT_PANELS: usize = 12;

/// What [`write_all`] drew.
#[derive(Debug, Default)]
pub struct Figures {
    /// the PNG files written
    pub written: Vec<PathBuf>,
    /// each figure not drawn, with why
    pub skipped: Vec<String>,
}

/// The trajectory column of state field `field` for 0-based joint `i`, if it is connected and the
/// FMU has it.
fn state_column(
    cases: &[(&str, &Trajectory)],
    connections: &Connections,
    field: &str,
    i: usize,
) -> Option<String> {
    let pattern = connections.state.get(field)?;
    let name = Connections::variable(pattern, i)?;
    cases
        .iter()
        .any(|(_, t)| t.outputs.contains(&name))
        .then_some(name)
}

/// Writes base.png, joints.png, stiffness.png and adjust_motor.png into `dir` (the paper's figs.
/// 6-9, every case overlaid), from the FMU outputs the scenario's `[connections]` connects to each
/// state field; a panel whose signals are not connected is left out, and a figure with none is
/// skipped, with the reason in [`Figures::skipped`]. When none of the four can be drawn (another
/// FMU without connections), `outputs.png` draws the FMU's outputs instead, a panel each, up to
/// [`MAX_OUTPUT_PANELS`].
pub fn write_all(
    dir: &Path,
    cases: &[(&str, &Trajectory)],
    connections: &Connections,
) -> Result<Figures> {
    ensure_font()?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let joints = connections.joints;
    let mut figures = Figures::default();
    let has_command = |column: &str| cases.iter().any(|(_, t)| t.column(column).is_some());
    let mut out = |name: &str, needs: &str, panels: Vec<Panel>| -> Result<()> {
        let panels: Vec<Panel> = panels
            .into_iter()
            .filter(|p| !p.series.is_empty())
            .collect();
        if panels.is_empty() {
            figures.skipped.push(format!(
                "{name}: no FMU output is connected to {needs} ([connections.state])"
            ));
            return Ok(());
        }
        let path = dir.join(name);
        figure(&path, cases, &panels).with_context(|| format!("plotting {}", path.display()))?;
        figures.written.push(path);
        Ok(())
    };
    let col = |field: &str, i: usize| state_column(cases, connections, field, i);
    let series = |pairs: Vec<(&str, Option<String>)>| -> Vec<(String, String)> {
        pairs
            .into_iter()
            .filter_map(|(label, c)| Some((label.to_string(), c?)))
            .collect()
    };
    let cmd = |field: &str, i: usize| {
        let column = format!("cmd.{field}[{}]", i + 1);
        has_command(&column).then_some(column)
    };
    out(
        "base.png",
        "base_theta or base_omega",
        vec![
            Panel {
                title: "Base angle (fig. 6a)".into(),
                y_label: "theta0 [rad]",
                series: series(vec![("", col("base_theta", 0))]),
            },
            Panel {
                title: "Base angular velocity (fig. 7a)".into(),
                y_label: "omega0 [rad/s]",
                series: series(vec![("", col("base_omega", 0))]),
            },
        ],
    )?;
    let mut jp = vec![];
    for i in 0..joints {
        jp.push(Panel {
            title: format!("Joint {} angle (fig. 6)", i + 1),
            y_label: "q [rad]",
            series: series(vec![("", col("q", i))]),
        });
    }
    for i in 0..joints {
        jp.push(Panel {
            title: format!("Joint {} angular velocity (fig. 7)", i + 1),
            y_label: "qd [rad/s]",
            series: series(vec![("", col("qd", i))]),
        });
    }
    out("joints.png", "q or qd", jp)?;
    out(
        "stiffness.png",
        "k",
        (0..joints)
            .map(|i| Panel {
                title: format!("Joint {} stiffness (fig. 8)", i + 1),
                y_label: "k [N m/rad]",
                series: match col("k", i) {
                    Some(k) => series(vec![("k", Some(k)), ("desired", cmd("k_desired", i))]),
                    None => vec![],
                },
            })
            .collect(),
    )?;
    let mut mp = vec![];
    for i in 0..joints {
        mp.push(Panel {
            title: format!("Adjustment motor {} tracking (fig. 9a)", i + 1),
            y_label: "theta_r [rad]",
            series: match col("theta_r", i) {
                Some(theta) => series(vec![
                    ("theta_r", Some(theta)),
                    ("desired", cmd("theta_r_desired", i)),
                ]),
                None => vec![],
            },
        });
    }
    for i in 0..joints {
        mp.push(Panel {
            title: format!("Adjustment motor {} torque (fig. 9c)", i + 1),
            y_label: "tau_r [N m]",
            series: match col("theta_r", i) {
                Some(_) => series(vec![("", cmd("tau_r", i))]),
                None => vec![],
            },
        });
    }
    out("adjust_motor.png", "theta_r", mp)?;
    if figures.written.is_empty() {
        let outputs: Vec<String> = cases
            .first()
            .map(|(_, t)| t.outputs.clone())
            .unwrap_or_default();
        let shown = outputs.len().min(MAX_OUTPUT_PANELS);
        let panels: Vec<Panel> = outputs[..shown]
            .iter()
            .map(|name| Panel {
                title: name.clone(),
                y_label: "",
                series: vec![(String::new(), name.clone())],
            })
            .collect();
        if outputs.len() > shown {
            figures.skipped.push(format!(
                "outputs.png: {} of the FMU's {} outputs drawn (the limit is {MAX_OUTPUT_PANELS}): {}",
                shown,
                outputs.len(),
                outputs[shown..].join(", ")
            ));
        }
        if !panels.is_empty() {
            let path = dir.join("outputs.png");
            figure(&path, cases, &panels)
                .with_context(|| format!("plotting {}", path.display()))?;
            figures.written.push(path);
        }
    }
    Ok(figures)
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
