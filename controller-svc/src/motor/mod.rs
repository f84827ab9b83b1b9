//! Motor-mode policies (issue 12 item 5): policies that command the adjustment motors' torque `tau_r`
//! themselves, or hold a stiffness the motors can actually reach, in the full system (SPEC.md §1,
//! `stiffness_mode = 0`).
//!
//! - [`Softest`] (`softest`): the "just soften" reference: after the contact, ABSMC drives every motor to
//!   `theta_r = 0` (k_min) and holds it there;
//! - [`MotorBangBang`] (`motor-bang-bang`): `tau_r = +-tau_max` by the sign of deflection x joint rate, the
//!   semi-active switching law put on the motor torque, with an optional phase lead: the sign taken on the
//!   state the controller's model predicts `lead_s` ahead;
//! - [`MotorPlan`] (`motor-plan`): CDEOLOC over a piecewise-constant torque profile of each motor over the
//!   horizon, on the eq. (30) fitness of a rollout with the motors' dynamics ([`TorqueRollout`]); the first
//!   piece is sent as `tau_r` (or, with `tracking = "absmc"`, the planned angle is tracked by ABSMC).
//!
//! Everything else (the pre-impact PD hold, the brakes latched at the first contact, when to start, the
//! ABSMC gains, the controller's model) is the soft-grasp policy's, from the same `[soft_grasp]` table, so
//! that the motor-mode policies differ from soft-grasp only in how the motors are driven. Their own
//! settings are the `[motor]` table ([`MotorConfig`]). Before the contact and during it (unless
//! `soft_grasp.optimize_during_contact`), each holds `soft_grasp.hold_stiffness` with ABSMC, as the fixed
//! baseline does.

mod bang_bang;
mod plan;
mod softest;
pub mod torque_rollout;

pub use bang_bang::MotorBangBang;
pub use plan::MotorPlan;
pub use softest::Softest;
pub use torque_rollout::{TorqueRollout, TorqueRolloutConfig};

use cdeoloc::CdeolocConfig;
use serde::{Deserialize, Serialize};
use vsj_dynamics::StiffnessMode;

use crate::policy::{check, ConfigError, SoftGraspConfig};

/// The `[motor]` table: the motor-mode policies' own settings. Unknown keys are refused; missing ones take
/// the defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorConfig {
    /// The largest torque these policies command, N m: the bang-bang level and the plan's bound. Default:
    /// the reference motor's peak, 20 N m (`vsj_dynamics::params::ADJUST_MOTOR_PEAK_TORQUE`).
    pub tau_max: f64,
    /// `motor-bang-bang`.
    pub bang_bang: BangBangConfig,
    /// `motor-plan`.
    pub plan: PlanConfig,
}

impl Default for MotorConfig {
    fn default() -> Self {
        Self {
            tau_max: vsj_dynamics::params::ADJUST_MOTOR_PEAK_TORQUE,
            bang_bang: BangBangConfig::default(),
            plan: PlanConfig::default(),
        }
    }
}

/// `[motor.bang_bang]`: the bang-bang law on the motor torque.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BangBangConfig {
    /// Phase lead, s: the sign of `s qd` is taken on the state the controller's model predicts this far
    /// ahead (the motors' torque held at the last command). 0 (the default) is the plain law on the
    /// measured state. Finite, >= 0, at most 1 s.
    pub lead_s: f64,
    /// Whether the law is inverted: `-tau_max` while a spring loads, `+tau_max` while it unloads. At twice
    /// a joint's frequency the motor's speed lags its torque by nearly 90 degrees (`omega J_r / phi_r` of
    /// about 10), so `k_dot` follows the integral of the torque: the plain law makes k rise fastest when
    /// `|s|` is largest (pumping energy in), the inverted one makes it fall then (`dE = 0.5 s^2 dk`).
    pub invert: bool,
}

impl Default for BangBangConfig {
    fn default() -> Self {
        Self {
            lead_s: 0.0,
            invert: false,
        }
    }
}

/// How `motor-plan` turns its plan into the motor command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tracking {
    /// The plan's first torque piece is sent as `tau_r` (ABSMC is not in the loop).
    #[default]
    Torque,
    /// The planned motor angle at the end of the first piece becomes ABSMC's target.
    Absmc,
}

/// `[motor.plan]`: CDEOLOC over the torque profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanConfig {
    /// The rollout: horizon, RK4 steps, torque pieces, eq. (30) weights, aggregation.
    pub rollout: TorqueRolloutConfig,
    /// CDEOLOC settings of each step's solve (the population persists between steps). Default: the crate's
    /// defaults (np = 4, NP = 16) with 3 generations, as soft-grasp.
    pub optimizer: CdeolocConfig,
    /// How the plan reaches the motor.
    pub tracking: Tracking,
    /// Whether each step's solve also scores the constant profiles `+tau_max`, `-tau_max`, `0` and the
    /// previous plan shifted by one control step, and keeps the best of those and CDEOLOC's answer.
    pub anchors: bool,
}

impl Default for PlanConfig {
    fn default() -> Self {
        Self {
            rollout: TorqueRolloutConfig::default(),
            optimizer: CdeolocConfig {
                generations: 3,
                ..CdeolocConfig::default()
            },
            tracking: Tracking::Torque,
            anchors: false,
        }
    }
}

impl MotorConfig {
    /// Checks every setting for a plant of `n` joints.
    pub fn validate(&self, n: usize) -> Result<(), ConfigError> {
        check("motor.tau_max", self.tau_max, true)?;
        let lead = self.bang_bang.lead_s;
        if !(lead.is_finite() && (0.0..=1.0).contains(&lead)) {
            return Err(ConfigError::Invalid {
                name: "motor.bang_bang.lead_s",
                value: lead,
                requirement: "finite, >= 0 and <= 1 s",
            });
        }
        let rollout = &self.plan.rollout;
        if rollout.pieces == 0 || !rollout.substeps.is_multiple_of(rollout.pieces.max(1)) {
            return Err(ConfigError::Invalid {
                name: "motor.plan.rollout.pieces",
                value: f64::from(rollout.pieces),
                requirement: "at least 1, and a divisor of motor.plan.rollout.substeps",
            });
        }
        rollout.validate(n)?;
        self.plan.optimizer.validate()?;
        Ok(())
    }
}

/// Refuses direct-mode settings for a policy that drives the motors.
fn require_motor_mode(
    policy: &'static str,
    soft_grasp: &SoftGraspConfig,
) -> Result<(), ConfigError> {
    if soft_grasp.mode == StiffnessMode::Motor {
        Ok(())
    } else {
        Err(ConfigError::MotorModeOnly { policy })
    }
}

#[cfg(test)]
mod tests;
