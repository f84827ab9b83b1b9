//! The paper's fig. 9 from a recorded motor-mode trajectory: (a) the position tracking of each
//! adjustment motor, (b) its tracking error, (c) the controller's torque; as a table and a plot.
//!
//! Two errors are reported, because the controller tracks a filtered reference, not the target:
//! - against ABSMC's own reference `theta_rd` (eq. 37's `e`), rebuilt here from the trajectory with
//!   the controller's prefilter ([`vsj_dynamics::reference_filter`]): started at rest at the first
//!   measured `theta_r` and advanced by each step's `dt` towards that step's `cmd.theta_r_desired`,
//!   as ABSMC does in every step of a run. It needs the prefilter's bandwidth: [`reference_bandwidth`]
//!   reads it from the scenario; the wire does not carry it, nor `theta_rd`;
//! - against the desired angle `cmd.theta_r_desired` itself (the inverse stiffness map of the
//!   policy's stiffness).
//!
//! Columns read: `time`, `theta_r[i]`, `cmd.theta_r_desired[i]`, `cmd.tau_r[i]` (this project's
//! plant and wire names).

use crate::plots::{ensure_font, COLORS};
use crate::record::Trajectory;
use crate::scenario::{PolicyKind, Scenario};
use anyhow::{anyhow, bail, Result};
use plotters::prelude::*;
use std::fmt::Write;
use std::path::Path;
use vsj_dynamics::reference_filter::{ReferenceFilter, DEFAULT_BANDWIDTH};

/// One adjustment motor's signals from `from_s` on (the rows that have a command).
#[derive(Clone, Debug, PartialEq)]
pub struct MotorTrack {
    /// 1-based joint
    pub joint: usize,
    /// measured angle, rad
    pub theta_r: Vec<f64>,
    /// the policy's desired angle, rad
    pub desired: Vec<f64>,
    /// ABSMC's filtered reference, rad
    pub reference: Vec<f64>,
    /// commanded torque, N m
    pub torque: Vec<f64>,
}

/// Max |x| and RMS of one signal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// max |x|
    pub max_abs: f64,
    /// sqrt(mean x^2)
    pub rms: f64,
}

impl Spread {
    /// Of `values` (none: NaN).
    pub fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let n = values.clone().count();
        if n == 0 {
            return Self {
                max_abs: f64::NAN,
                rms: f64::NAN,
            };
        }
        Self {
            max_abs: values.clone().fold(0.0, |m, v| m.max(v.abs())),
            rms: (values.map(|v| v * v).sum::<f64>() / n as f64).sqrt(),
        }
    }
}

/// One motor's figures: errors (rad) against its reference and its desired angle, torque (N m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorStats {
    /// 1-based joint
    pub joint: usize,
    /// theta_r - theta_rd
    pub error_reference: Spread,
    /// theta_r - theta_r_desired
    pub error_desired: Spread,
    /// tau_r
    pub torque: Spread,
}

/// Fig. 9's data: the time axis from `from_s` on and each motor's signals.
#[derive(Clone, Debug, PartialEq)]
pub struct Fig9 {
    /// s, where the figure starts
    pub from_s: f64,
    /// the prefilter's bandwidth the reference was rebuilt with, rad/s
    pub reference_bandwidth: f64,
    /// s
    pub time: Vec<f64>,
    /// one per joint
    pub motors: Vec<MotorTrack>,
}

/// The prefilter bandwidth (rad/s) of `policy`'s ABSMC in `scenario`: its
/// `[controller.settings.<table>.absmc] reference_bandwidth` (the table `fixed` for fixed,
/// `soft_grasp` for the others, as the controller reads them), or the controller's default.
pub fn reference_bandwidth(scenario: &Scenario, policy: PolicyKind) -> Result<f64> {
    let table = if policy == PolicyKind::Fixed {
        "fixed"
    } else {
        "soft_grasp"
    };
    let value = scenario
        .controller
        .settings
        .get(table)
        .and_then(|t| t.get("absmc"))
        .and_then(|t| t.get("reference_bandwidth"));
    let w = match value {
        None => DEFAULT_BANDWIDTH,
        Some(toml::Value::Float(w)) => *w,
        Some(toml::Value::Integer(w)) => *w as f64,
        Some(other) => {
            bail!("controller.settings.{table}.absmc.reference_bandwidth = {other} is not a number")
        }
    };
    if !(w.is_finite() && w > 0.0) {
        bail!("controller.settings.{table}.absmc.reference_bandwidth = {w} must be finite and > 0");
    }
    Ok(w)
}

/// Fig. 9 of `trajectory` from `from_s` (s) on, with ABSMC's reference rebuilt at
/// `reference_bandwidth` (rad/s; see the module doc). Refused: a trajectory without commands or
/// without the motor columns, or no commanded row from `from_s` on.
pub fn fig9(trajectory: &Trajectory, from_s: f64, reference_bandwidth: f64) -> Result<Fig9> {
    let joints = trajectory
        .joints
        .ok_or_else(|| anyhow!("fig. 9 needs a trajectory with a controller's commands"))?;
    if !(reference_bandwidth.is_finite() && reference_bandwidth > 0.0) {
        bail!("the reference bandwidth {reference_bandwidth} rad/s must be finite and > 0");
    }
    let column = |name: String| {
        trajectory
            .column(&name)
            .ok_or_else(|| anyhow!("fig. 9: the trajectory has no column {name}"))
    };
    let time = column("time".into())?;
    // The rows with a command (all but the last point) and the step that follows each.
    let commanded = trajectory
        .rows
        .iter()
        .take_while(|r| r.command.is_some())
        .count()
        .min(time.len().saturating_sub(1));
    let keep: Vec<usize> = (0..commanded).filter(|k| time[*k] >= from_s).collect();
    if keep.is_empty() {
        bail!("fig. 9: no commanded step at or after t = {from_s} s");
    }
    let mut motors = vec![];
    for i in 1..=joints {
        let theta_r = column(format!("theta_r[{i}]"))?;
        let desired = column(format!("cmd.theta_r_desired[{i}]"))?;
        let torque = column(format!("cmd.tau_r[{i}]"))?;
        let mut filter = ReferenceFilter::new(reference_bandwidth, theta_r[0]);
        let reference: Vec<f64> = (0..commanded)
            .map(|k| filter.advance(time[k + 1] - time[k], desired[k]).theta)
            .collect();
        let pick = |v: &[f64]| keep.iter().map(|&k| v[k]).collect::<Vec<f64>>();
        motors.push(MotorTrack {
            joint: i,
            theta_r: pick(&theta_r),
            desired: pick(&desired),
            reference: pick(&reference),
            torque: pick(&torque),
        });
    }
    Ok(Fig9 {
        from_s,
        reference_bandwidth,
        time: keep.iter().map(|&k| time[k]).collect(),
        motors,
    })
}

impl Fig9 {
    /// Each motor's errors and torque.
    pub fn stats(&self) -> Vec<MotorStats> {
        self.motors
            .iter()
            .map(|m| {
                let diff =
                    |other: &[f64]| Spread::of(m.theta_r.iter().zip(other).map(|(a, b)| a - b));
                MotorStats {
                    joint: m.joint,
                    error_reference: diff(&m.reference),
                    error_desired: diff(&m.desired),
                    torque: Spread::of(m.torque.iter().copied()),
                }
            })
            .collect()
    }

    /// The table (markdown): per motor, max / RMS of the error against ABSMC's reference and
    /// against the desired angle (rad), and of the torque (N m).
    pub fn table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "| motor | e = theta_r - theta_rd (ABSMC's reference), max / RMS | theta_r - theta_r_desired, max / RMS | tau_r, max / RMS |"
        );
        let _ = writeln!(out, "|---|---|---|---|");
        for s in self.stats() {
            let _ = writeln!(
                out,
                "| {} | {:.4} / {:.4} rad | {:.3} / {:.3} rad | {:.2} / {:.2} N m |",
                s.joint,
                s.error_reference.max_abs,
                s.error_reference.rms,
                s.error_desired.max_abs,
                s.error_desired.rms,
                s.torque.max_abs,
                s.torque.rms
            );
        }
        let _ = writeln!(
            out,
            "\nFrom t = {} s; theta_rd rebuilt with the prefilter at {} rad/s.",
            self.from_s, self.reference_bandwidth
        );
        out
    }

    /// The figure (PNG): (a) theta_r with the desired angle and ABSMC's reference, (b) both
    /// errors, (c) the torque; a colour per motor.
    pub fn plot(&self, path: &Path) -> Result<()> {
        ensure_font()?;
        let root = BitMapBackend::new(path, (1000, 840)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let areas = root.split_evenly((3, 1));
        type Line = (String, Vec<f64>, RGBColor, bool);
        let mut panels: Vec<(&str, &str, Vec<Line>)> = vec![
            (
                "(a) position tracking of the adjustment motors",
                "theta_r [rad]",
                vec![],
            ),
            ("(b) tracking error", "error [rad]", vec![]),
            ("(c) controller torque", "tau_r [N m]", vec![]),
        ];
        for (c, m) in self.motors.iter().enumerate() {
            let color = COLORS[c % COLORS.len()];
            let diff = |other: &[f64]| m.theta_r.iter().zip(other).map(|(a, b)| a - b).collect();
            let j = m.joint;
            panels[0]
                .2
                .push((format!("theta_r[{j}]"), m.theta_r.clone(), color, false));
            panels[0].2.push((
                format!("theta_rd[{j}] (ABSMC)"),
                m.reference.clone(),
                color,
                true,
            ));
            panels[0].2.push((
                format!("desired[{j}]"),
                m.desired.clone(),
                RGBColor(120, 120, 120),
                true,
            ));
            panels[1].2.push((
                format!("theta_r - theta_rd [{j}]"),
                diff(&m.reference),
                color,
                false,
            ));
            panels[1].2.push((
                format!("theta_r - desired [{j}]"),
                diff(&m.desired),
                color,
                true,
            ));
            panels[2]
                .2
                .push((format!("tau_r[{j}]"), m.torque.clone(), color, false));
        }
        let (t0, t1) = (self.time[0], *self.time.last().unwrap_or(&self.time[0]));
        let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
        for (area, (title, y_label, lines)) in areas.iter().zip(&panels) {
            let values = lines
                .iter()
                .flat_map(|l| l.1.iter())
                .filter(|v| v.is_finite());
            let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
            let pad = ((hi - lo) * 0.05).max(1e-9 + hi.abs() * 1e-6);
            let mut chart = ChartBuilder::on(area)
                .caption(*title, ("sans-serif", 20))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc("time [s]")
                .y_desc(*y_label)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            for (name, ys, color, thin) in lines {
                let color = *color;
                let style = if *thin {
                    color.stroke_width(1)
                } else {
                    color.stroke_width(2)
                };
                let points = self.time.iter().copied().zip(ys.iter().copied());
                chart
                    .draw_series(LineSeries::new(points, style))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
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
}

/// `orchestrator fig9`: runs `policy` (default: the scenario's) on the scenario with a spawned
/// controller into `out` (default `results/<scenario>/fig9`), then writes `out/fig9.png` and
/// `out/fig9.md` (the table) from its trajectory, from `from_s` (s) on.
pub fn run(
    scenario_path: &Path,
    policy: Option<PolicyKind>,
    from_s: f64,
    net: &crate::app::Network,
    out: Option<&Path>,
) -> Result<(Fig9, std::path::PathBuf)> {
    let scenario = Scenario::load(scenario_path)?;
    let policy = policy.unwrap_or(scenario.controller.policy);
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| {
        std::path::PathBuf::from("results")
            .join(Scenario::name(scenario_path))
            .join("fig9")
    });
    let w = reference_bandwidth(&scenario, policy)?;
    let case = crate::app::run_case(
        &scenario,
        policy.name(),
        crate::app::ControllerMode::Spawn,
        net,
        &out,
        false,
    )?;
    let fig = fig9(&case.trajectory, from_s, w)?;
    fig.plot(&out.join("fig9.png"))?;
    std::fs::write(out.join("fig9.md"), fig.table())?;
    Ok((fig, out))
}

#[cfg(test)]
#[path = "fig9_tests.rs"]
mod tests;
