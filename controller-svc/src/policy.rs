//! Control policies: what to command at each communication step, given the measured plant state.
//!
//! - [`SoftGrasp`]: the paper's self-learning soft-grasp loop (section III.B, steps 1-4): pre-impact it holds
//!   the joints with a PD on `tau_d` at k = 3000; from the first contact on it brakes the main motors (latched)
//!   and, every step, runs CDEOLOC on the eq. (30) rollout fitness ([`crate::rollout`]) to choose the joint
//!   stiffness, warm-starting from the previous step's population. In motor mode the chosen stiffness becomes a
//!   target angle by the inverse stiffness map, and ABSMC ([`crate::absmc`]) drives the adjustment motor there.
//! - [`FixedStiffness`]: the baseline: the same pre-impact PD, k held at 3000, brakes from the first contact on.
//!
//! The brakes engage at the first contact, as in the paper; by default the optimisation starts when the contact
//! ends (see [`SoftGraspConfig::optimize_during_contact`]), since the rollout cannot know the impact force.

use std::time::Instant;

use cdeoloc::{Bounds, Cdeoloc, CdeolocConfig};
use serde::{Deserialize, Serialize};
use thiserror::Error;
use vsj_dynamics::{ParamError, Params, StiffnessMap, StiffnessMode};
use vsj_protocol::{PlantState, StateError};

use crate::absmc::{Absmc, AbsmcConfig, AbsmcError};
use crate::prediction::DelayPredictor;
use crate::rollout::{RolloutConfig, RolloutError, RolloutTail, StiffnessRollout};

/// Optimiser statistics of one control step: the wire type itself (SPEC.md §3 `OptimizerStats`),
/// so that the service forwards it unchanged.
pub use vsj_protocol::OptimizerStats;

/// The plant inputs a policy commands for the next step (field names as SPEC.md §3 `StepReply`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Main-motor torque per joint, N m.
    pub tau_d: Vec<f64>,
    /// Main-motor brake per joint.
    pub brake: Vec<bool>,
    /// Adjustment-motor torque per joint, N m (0 in direct mode).
    pub tau_r: Vec<f64>,
    /// Stiffness command per joint (used by the plant in direct mode), N m/rad.
    pub k_cmd: Vec<f64>,
    /// Desired stiffness per joint, N m/rad.
    pub k_desired: Vec<f64>,
    /// Adjustment-motor angle of the desired stiffness (inverse stiffness map), rad.
    pub theta_r_desired: Vec<f64>,
    /// Statistics of this step's optimisation, if one ran.
    pub stats: Option<OptimizerStats>,
}

/// A controller that can be stepped once per communication step.
pub trait Policy {
    /// Forgets everything learned; the next step behaves like the first of a run.
    fn reset(&mut self);

    /// The command for `[t, t + dt)` (s), from the state measured at `t` (the wire's [`PlantState`], as a
    /// request carries it) and whether the impact is in contact.
    ///
    /// A state with a wrong vector length, a non-finite value where the policy uses it, or a bad `t`/`dt`,
    /// is refused with a typed error and leaves the policy as it was.
    fn step(
        &mut self,
        t: f64,
        dt: f64,
        contact: bool,
        measured: &PlantState,
    ) -> Result<Command, PolicyError>;
}

/// Why a step was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum PolicyError {
    /// The measured state is unusable.
    #[error(transparent)]
    Measurement(#[from] StateError),
    /// `t` is not finite or `dt` is not finite and > 0.
    #[error("bad step time: t = {t} s, dt = {dt} s (t must be finite, dt finite and > 0)")]
    Time {
        /// s
        t: f64,
        /// s
        dt: f64,
    },
    /// The adjustment-motor controller refused its input.
    #[error(transparent)]
    Absmc(#[from] AbsmcError),
    /// The step's search box could not be built (a bug: it is widened to be valid).
    #[error("stiffness search bounds: {0}")]
    Bounds(cdeoloc::Error),
}

/// Why a policy configuration was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ConfigError {
    /// The controller's model parameters are invalid.
    #[error("controller model: {0}")]
    Params(#[from] ParamError),
    /// The rollout settings are invalid.
    #[error(transparent)]
    Rollout(#[from] RolloutError),
    /// The CDEOLOC settings are invalid.
    #[error("optimiser: {0}")]
    Optimizer(#[from] cdeoloc::Error),
    /// The ABSMC settings are invalid.
    #[error(transparent)]
    Absmc(#[from] AbsmcError),
    /// A PD gain or motor limit is negative, zero where it must not be, or not finite.
    #[error("{name} = {value} is invalid: it must be {requirement}")]
    Invalid {
        /// Setting name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
    /// A policy that commands the adjustment motors was given direct-mode settings.
    #[error("{policy} commands the adjustment motors: it needs soft_grasp.mode = \"motor\"")]
    MotorModeOnly {
        /// The policy's name.
        policy: &'static str,
    },
    /// A command delay to compensate in motor mode, where the stiffness follows the motor.
    #[error("command_delay_steps = {0} applies in direct mode only (mode = \"direct\")")]
    DelayInMotorMode(u32),
    /// The hold stiffness lies outside the mechanism's range.
    #[error("hold stiffness {value} N m/rad lies outside [k_min, k_max] = [{k_min}, {k_max}]")]
    HoldStiffness {
        /// Value given.
        value: f64,
        /// N m/rad
        k_min: f64,
        /// N m/rad
        k_max: f64,
    },
}

pub(crate) fn check(name: &'static str, value: f64, positive: bool) -> Result<(), ConfigError> {
    let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
    if ok {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            name,
            value,
            requirement: if positive {
                "finite and > 0"
            } else {
                "finite and >= 0"
            },
        })
    }
}

/// PD gains of the pre-impact joint hold, on the motor side:
/// `tau_d = kp (N q_hold - theta_d) - kd theta_d_dot`, with `q_hold` the joint angles measured at the first step.
///
/// The defaults are for the reference joint (J_d = 1e-4 kg m^2, N = 100, k = 3000) at a 10 ms step with the
/// torque held: the rotor alone, springs and PD together, has `w = sqrt((k/N^2 + kp)/J_d) = 59 rad/s`
/// (`w dt = 0.59`) and damping ratio about 0.25 (`kd` plus the rotor's own `phi_d`); the link sees
/// `kp N^2 = 500 N m/rad` of position gain through the spring. The policy tests check the hold is stable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PdGains {
    /// N m/rad of motor angle
    pub kp: f64,
    /// N m s/rad of motor rate
    pub kd: f64,
}

impl Default for PdGains {
    fn default() -> Self {
        Self {
            kp: 0.05,
            kd: 0.002,
        }
    }
}

impl PdGains {
    fn validate(&self) -> Result<(), ConfigError> {
        check("pd.kp", self.kp, false)?;
        check("pd.kd", self.kd, false)
    }
}

/// Adjustment-motor limits that bound the stiffness reachable within the horizon (motor mode).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorLimits {
    /// Largest adjustment-motor torque, N m (acceleration bound tau_max / J_r, damping and tau_R neglected).
    pub tau_max: f64,
    /// Largest adjustment-motor speed, rad/s.
    pub v_max: f64,
}

impl Default for MotorLimits {
    /// The reference adjustment motor's peak torque and top speed (`vsj_dynamics::params`).
    fn default() -> Self {
        Self {
            tau_max: vsj_dynamics::params::ADJUST_MOTOR_PEAK_TORQUE,
            v_max: vsj_dynamics::params::ADJUST_MOTOR_TOP_SPEED,
        }
    }
}

impl MotorLimits {
    fn validate(&self) -> Result<(), ConfigError> {
        check("motor_limits.tau_max", self.tau_max, true)?;
        check("motor_limits.v_max", self.v_max, true)
    }
}

/// Soft-grasp policy settings. Unknown keys are refused; missing ones take the defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoftGraspConfig {
    /// How the plant's stiffness is set: `direct` (k_cmd) or `motor` (ABSMC on tau_r).
    pub mode: StiffnessMode,
    /// Stiffness held before the impact, N m/rad.
    pub hold_stiffness: f64,
    /// Pre-impact joint hold.
    pub pd: PdGains,
    /// The eq. (30) rollout.
    pub rollout: RolloutConfig,
    /// CDEOLOC settings of each control step's solve.
    ///
    /// Default: the crate's defaults (np = 4, so NP = 16; evaluation budget 400) with `generations = 3`, about
    /// 106 rollouts per solve thanks to the population persisting between steps. 5 generations (about 170
    /// rollouts) gave the same metrics within the seed-to-seed spread; 2 were slightly worse on some seeds;
    /// np = 3 (NP = 9) lost the switching pattern (joint-rate RMS 0.4-0.9 of fixed).
    pub optimizer: CdeolocConfig,
    /// Adjustment-motor controller (motor mode).
    pub absmc: AbsmcConfig,
    /// Adjustment-motor limits for the reachable-stiffness bounds (motor mode).
    pub motor_limits: MotorLimits,
    /// The controller's own copy of the plant parameters (may differ from the plant's).
    pub model: Params,
    /// Whether to optimise during the contact too, or to hold `hold_stiffness` until the contact ends and
    /// optimise from then on (the default). The brakes engage at the first contact either way.
    ///
    /// Why not during contact by default: the rollout does not know the impact force, so during the contact it
    /// predicts a free oscillation that is not happening, and softens the joints while the force is still
    /// pushing; the arm then swings further, and in the paper's scenario the base-rate peak-to-peak was only
    /// 4-7 % below fixed stiffness, against 43-45 % when the optimisation starts as the contact ends.
    pub optimize_during_contact: bool,
    /// The command delay, in control steps, that the policy compensates: it rolls its model forward over the
    /// stiffness commands it sent and the plant has not applied yet, and chooses for the state its command will
    /// meet ([`crate::prediction`]). 0 (the default) takes each command to apply at once. Direct mode only;
    /// `switching` reads it too (it then applies the law to the predicted state).
    pub command_delay_steps: u32,
}

impl Default for SoftGraspConfig {
    fn default() -> Self {
        Self {
            mode: StiffnessMode::Direct,
            hold_stiffness: 3000.0,
            pd: PdGains::default(),
            rollout: RolloutConfig::default(),
            optimizer: CdeolocConfig {
                generations: 3,
                ..CdeolocConfig::default()
            },
            absmc: AbsmcConfig::default(),
            motor_limits: MotorLimits::default(),
            model: Params::default(),
            optimize_during_contact: false,
            command_delay_steps: 0,
        }
    }
}

/// Fixed-stiffness baseline settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixedStiffnessConfig {
    /// How the plant's stiffness is set.
    pub mode: StiffnessMode,
    /// Stiffness held throughout, N m/rad.
    pub stiffness: f64,
    /// Pre-impact joint hold.
    pub pd: PdGains,
    /// Adjustment-motor controller (motor mode), holding the angle of `stiffness`.
    pub absmc: AbsmcConfig,
    /// The controller's copy of the plant parameters (for N and the stiffness map).
    pub model: Params,
}

impl Default for FixedStiffnessConfig {
    fn default() -> Self {
        Self {
            mode: StiffnessMode::Direct,
            stiffness: 3000.0,
            pd: PdGains::default(),
            absmc: AbsmcConfig::default(),
            model: Params::default(),
        }
    }
}

/// What every policy shares: the pre-impact hold, the contact latch and the stiffness actuation.
#[derive(Clone, Debug)]
pub(crate) struct Actuation {
    pub(crate) mode: StiffnessMode,
    pub(crate) map: StiffnessMap,
    pub(crate) reduction: Vec<f64>,
    pd: PdGains,
    absmc: Vec<Absmc>,
    q_hold: Option<Vec<f64>>,
    pub(crate) braked: bool,
}

impl Actuation {
    pub(crate) fn new(
        mode: StiffnessMode,
        model: &Params,
        pd: PdGains,
        absmc: &AbsmcConfig,
    ) -> Result<Self, ConfigError> {
        model.validate()?;
        pd.validate()?;
        let controller = Absmc::new(absmc.clone())?;
        Ok(Self {
            mode,
            map: StiffnessMap::new(&model.vsj),
            reduction: model.joints.iter().map(|j| j.n).collect(),
            pd,
            absmc: vec![controller; model.n()],
            q_hold: None,
            braked: false,
        })
    }

    pub(crate) fn n(&self) -> usize {
        self.reduction.len()
    }

    pub(crate) fn check_hold_stiffness(&self, k: f64) -> Result<(), ConfigError> {
        if k.is_finite() && k >= self.map.k_min() && k <= self.map.k_max() {
            Ok(())
        } else {
            Err(ConfigError::HoldStiffness {
                value: k,
                k_min: self.map.k_min(),
                k_max: self.map.k_max(),
            })
        }
    }

    pub(crate) fn reset(&mut self) {
        self.q_hold = None;
        self.braked = false;
        for controller in &mut self.absmc {
            controller.reset();
        }
    }

    pub(crate) fn check_step(
        &self,
        t: f64,
        dt: f64,
        measured: &PlantState,
    ) -> Result<(), PolicyError> {
        if !(t.is_finite() && dt.is_finite() && dt > 0.0) {
            return Err(PolicyError::Time { t, dt });
        }
        measured.check_lengths(Some(self.n()))?;
        // What the main motors and ABSMC read; the rollout checks the whole state it converts.
        for (name, values) in [
            ("q", &measured.q),
            ("theta_d", &measured.theta_d),
            ("theta_d_dot", &measured.theta_d_dot),
            ("theta_r", &measured.theta_r),
            ("theta_r_dot", &measured.theta_r_dot),
        ] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(StateError::NonFinite(format!("{name}[{i}]")).into());
            }
        }
        Ok(())
    }

    /// Main-motor commands: the PD hold before the first contact, brakes from then on (latched).
    pub(crate) fn main_motors(
        &mut self,
        contact: bool,
        measured: &PlantState,
    ) -> (Vec<f64>, Vec<bool>) {
        self.braked |= contact;
        let n = self.n();
        if self.braked {
            return (vec![0.0; n], vec![true; n]);
        }
        let q_hold = self.q_hold.get_or_insert_with(|| measured.q.clone());
        let tau_d = (0..n)
            .map(|i| {
                self.pd.kp * (self.reduction[i] * q_hold[i] - measured.theta_d[i])
                    - self.pd.kd * measured.theta_d_dot[i]
            })
            .collect();
        (tau_d, vec![false; n])
    }

    /// The desired stiffness as plant inputs: `(tau_r, k_cmd, theta_r_desired)`.
    #[allow(clippy::type_complexity)]
    pub(crate) fn stiffness(
        &mut self,
        dt: f64,
        k_desired: &[f64],
        measured: &PlantState,
    ) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>), PolicyError> {
        let n = self.n();
        let theta_r_desired: Vec<f64> = k_desired
            .iter()
            .map(|&k| self.map.theta_for_stiffness(k))
            .collect();
        let mut tau_r = vec![0.0; n];
        if self.mode == StiffnessMode::Motor {
            for i in 0..n {
                tau_r[i] = self.absmc[i].update(
                    dt,
                    measured.theta_r[i],
                    measured.theta_r_dot[i],
                    theta_r_desired[i],
                )?;
            }
        }
        Ok((tau_r, k_desired.to_vec(), theta_r_desired))
    }
}

/// The fixed-stiffness baseline.
#[derive(Clone, Debug)]
pub struct FixedStiffness {
    stiffness: f64,
    actuation: Actuation,
}

impl FixedStiffness {
    /// Checks `config` and builds the policy.
    pub fn new(config: FixedStiffnessConfig) -> Result<Self, ConfigError> {
        let actuation = Actuation::new(config.mode, &config.model, config.pd, &config.absmc)?;
        actuation.check_hold_stiffness(config.stiffness)?;
        Ok(Self {
            stiffness: config.stiffness,
            actuation,
        })
    }
}

impl Policy for FixedStiffness {
    fn reset(&mut self) {
        self.actuation.reset();
    }

    fn step(
        &mut self,
        t: f64,
        dt: f64,
        contact: bool,
        measured: &PlantState,
    ) -> Result<Command, PolicyError> {
        self.actuation.check_step(t, dt, measured)?;
        let (tau_d, brake) = self.actuation.main_motors(contact, measured);
        let k_desired = vec![self.stiffness; self.actuation.n()];
        let (tau_r, k_cmd, theta_r_desired) = self.actuation.stiffness(dt, &k_desired, measured)?;
        Ok(Command {
            tau_d,
            brake,
            tau_r,
            k_cmd,
            k_desired,
            theta_r_desired,
            stats: None,
        })
    }
}

/// The soft-grasp policy: CDEOLOC on the eq. (30) rollout after the first contact.
#[derive(Debug)]
pub struct SoftGrasp {
    config: SoftGraspConfig,
    actuation: Actuation,
    rollout: StiffnessRollout,
    solver: Cdeoloc,
    predictor: DelayPredictor,
}

impl SoftGrasp {
    /// Checks every setting and builds the policy (see [`ConfigError`]).
    pub fn new(config: SoftGraspConfig) -> Result<Self, ConfigError> {
        let actuation =
            Actuation::new(config.mode, &config.model, config.pd.clone(), &config.absmc)?;
        actuation.check_hold_stiffness(config.hold_stiffness)?;
        config.motor_limits.validate()?;
        check_delay(&config)?;
        let mut rollout_config = config.rollout.clone();
        if config.mode == StiffnessMode::Motor {
            // The adjustment motor cannot switch at the joints' oscillation rate (RolloutTail::Switching).
            rollout_config.tail = RolloutTail::Held;
        }
        let rollout = StiffnessRollout::new(&config.model, rollout_config)?;
        let bounds = direct_bounds(&actuation.map, actuation.n())?;
        let solver = Cdeoloc::new(config.optimizer.clone(), &bounds)?;
        let predictor = DelayPredictor::new(config.command_delay_steps);
        Ok(Self {
            config,
            actuation,
            rollout,
            solver,
            predictor,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &SoftGraspConfig {
        &self.config
    }

    /// The search box of the next solve for the measured state: `[k_min, k_max]` in direct mode, the stiffness
    /// reachable within the horizon in motor mode (see [`reachable_stiffness`]).
    pub fn search_bounds(&self, measured: &PlantState) -> Result<Bounds, PolicyError> {
        let map = &self.actuation.map;
        match self.config.mode {
            StiffnessMode::Direct => {
                direct_bounds(map, self.actuation.n()).map_err(PolicyError::Bounds)
            }
            StiffnessMode::Motor => {
                let horizon = self.config.rollout.horizon_s;
                let limits = &self.config.motor_limits;
                let (lo, hi): (Vec<f64>, Vec<f64>) = (0..self.actuation.n())
                    .map(|i| {
                        let accel = limits.tau_max / self.config.model.joints[i].jr;
                        reachable_stiffness(
                            map,
                            measured.theta_r[i],
                            measured.theta_r_dot[i],
                            accel,
                            limits.v_max,
                            horizon,
                        )
                    })
                    .unzip();
                Bounds::new(lo, hi).map_err(PolicyError::Bounds)
            }
        }
    }
}

/// `[k_min, k_max]` for each of `n` joints.
fn direct_bounds(map: &StiffnessMap, n: usize) -> Result<Bounds, cdeoloc::Error> {
    Bounds::uniform(n, map.k_min(), map.k_max())
}

impl Policy for SoftGrasp {
    fn reset(&mut self) {
        self.actuation.reset();
        self.predictor.reset();
        // A fresh solver (same seed): the next solve re-initialises by opposition-based learning. Both the
        // settings and the box were accepted at construction, so this cannot fail.
        let fresh = direct_bounds(&self.actuation.map, self.actuation.n())
            .and_then(|bounds| Cdeoloc::new(self.config.optimizer.clone(), &bounds));
        if let Ok(solver) = fresh {
            self.solver = solver;
        }
    }

    fn step(
        &mut self,
        t: f64,
        dt: f64,
        contact: bool,
        measured: &PlantState,
    ) -> Result<Command, PolicyError> {
        self.actuation.check_step(t, dt, measured)?;
        let (tau_d, brake) = self.actuation.main_motors(contact, measured);
        let n = self.actuation.n();
        let optimize = self.actuation.braked && (self.config.optimize_during_contact || !contact);
        let (k_desired, stats) = if optimize {
            let bounds = self.search_bounds(measured)?;
            self.rollout.set_state(measured)?;
            self.predictor.predict(&mut self.rollout, dt);
            let started = Instant::now();
            let rollout = &self.rollout;
            let solution = self.solver.solve(&|k: &[f64]| rollout.cost(k), &bounds);
            let solve_us = u32::try_from(started.elapsed().as_micros()).unwrap_or(u32::MAX);
            let stats = OptimizerStats {
                fitness: solution.fitness,
                generations: solution.generations,
                evaluations: solution.evaluations,
                solve_us,
            };
            (solution.best, Some(stats))
        } else {
            (vec![self.config.hold_stiffness; n], None)
        };
        let (tau_r, k_cmd, theta_r_desired) = self.actuation.stiffness(dt, &k_desired, measured)?;
        self.predictor.sent(&k_cmd);
        Ok(Command {
            tau_d,
            brake,
            tau_r,
            k_cmd,
            k_desired,
            theta_r_desired,
            stats,
        })
    }
}

/// Refuses a command delay to compensate in motor mode.
pub(crate) fn check_delay(config: &SoftGraspConfig) -> Result<(), ConfigError> {
    if config.mode == StiffnessMode::Motor && config.command_delay_steps > 0 {
        return Err(ConfigError::DelayInMotorMode(config.command_delay_steps));
    }
    Ok(())
}

/// Largest displacement in the + direction within `horizon` (s) from rate `v0` (rad/s) under `|thdd| <= accel`
/// (rad/s^2) and `|thd| <= v_max` (rad/s): accelerate at `accel` until `v_max`, then cruise.
pub fn reachable_displacement(v0: f64, accel: f64, v_max: f64, horizon: f64) -> f64 {
    let v0 = v0.clamp(-v_max, v_max);
    let t_cruise = (v_max - v0) / accel;
    if t_cruise >= horizon {
        v0 * horizon + 0.5 * accel * horizon * horizon
    } else {
        v0 * t_cruise + 0.5 * accel * t_cruise * t_cruise + v_max * (horizon - t_cruise)
    }
}

/// The stiffness interval `(lo, hi)`, N m/rad, reachable within `horizon` (s) from adjustment-motor angle
/// `theta_r` (rad) and rate `theta_r_dot` (rad/s) under the acceleration and speed bounds: the reachable angle
/// interval, clipped to the stops `[0, theta_r_max]`, mapped through `k(theta_r)` and clipped to
/// `[k_min, k_max]`. The result always has `lo < hi`: an interval narrower than 1e-6 (k_max - k_min) (e.g. on a
/// stop with the motor pushing into it) is widened minimally about its middle, inside `[k_min, k_max]`.
pub fn reachable_stiffness(
    map: &StiffnessMap,
    theta_r: f64,
    theta_r_dot: f64,
    accel: f64,
    v_max: f64,
    horizon: f64,
) -> (f64, f64) {
    let top = map.theta_r_max();
    let up = (theta_r + reachable_displacement(theta_r_dot, accel, v_max, horizon)).clamp(0.0, top);
    let down =
        (theta_r - reachable_displacement(-theta_r_dot, accel, v_max, horizon)).clamp(0.0, top);
    let (k_min, k_max) = (map.k_min(), map.k_max());
    let mut lo = map.stiffness(down.min(up)).clamp(k_min, k_max);
    let mut hi = map.stiffness(up.max(down)).clamp(k_min, k_max);
    let min_width = 1e-6 * (k_max - k_min);
    if hi - lo < min_width {
        let mid = 0.5 * (lo + hi);
        lo = mid - 0.5 * min_width;
        hi = mid + 0.5 * min_width;
        if lo < k_min {
            hi += k_min - lo;
            lo = k_min;
        }
        if hi > k_max {
            lo -= hi - k_max;
            hi = k_max;
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulation::{plant_state, run_closed_loop};
    use vsj_dynamics::Plant;

    fn measured_at_rest() -> PlantState {
        plant_state(&Plant::new(Params::default(), 0.0).unwrap().outputs())
    }

    #[test]
    fn every_bad_setting_is_refused_at_construction() {
        let base = SoftGraspConfig::default();
        let mut bad_weights = base.clone();
        bad_weights.rollout.weights = vec![0.5, 0.3, 0.3];
        let mut few_weights = base.clone();
        few_weights.rollout.weights = vec![0.5, 0.5];
        let mut nan_horizon = base.clone();
        nan_horizon.rollout.horizon_s = f64::NAN;
        let mut small_grid = base.clone();
        small_grid.optimizer.np = 2;
        let mut zero_budget = base.clone();
        zero_budget.optimizer.eval_budget = 0;
        let mut unstable = base.clone();
        unstable.absmc.beta = 0.01;
        let mut bad_pd = base.clone();
        bad_pd.pd.kp = f64::NAN;
        let mut bad_limit = base.clone();
        bad_limit.motor_limits.v_max = 0.0;
        let mut bad_hold = base.clone();
        bad_hold.hold_stiffness = 4000.0;
        let mut bad_model = base.clone();
        bad_model.model.vsj.k_min = 5000.0; // k_min >= k_max: empty stiffness bounds
        let mut nan_model = base.clone();
        nan_model.model.links[0].m = f64::NAN;
        type Expect = fn(&ConfigError) -> bool;
        let cases: Vec<(SoftGraspConfig, Expect)> = vec![
            (bad_weights, |e| {
                matches!(e, ConfigError::Rollout(RolloutError::WeightSum(_)))
            }),
            (few_weights, |e| {
                matches!(e, ConfigError::Rollout(RolloutError::WeightCount { .. }))
            }),
            (nan_horizon, |e| {
                matches!(e, ConfigError::Rollout(RolloutError::Horizon(_)))
            }),
            (small_grid, |e| {
                matches!(e, ConfigError::Optimizer(cdeoloc::Error::GridTooSmall(2)))
            }),
            (zero_budget, |e| {
                matches!(e, ConfigError::Optimizer(cdeoloc::Error::ZeroBudget))
            }),
            (unstable, |e| {
                matches!(e, ConfigError::Absmc(AbsmcError::Unstable { .. }))
            }),
            (bad_pd, |e| {
                matches!(e, ConfigError::Invalid { name: "pd.kp", .. })
            }),
            (bad_limit, |e| {
                matches!(
                    e,
                    ConfigError::Invalid {
                        name: "motor_limits.v_max",
                        ..
                    }
                )
            }),
            (bad_hold, |e| matches!(e, ConfigError::HoldStiffness { .. })),
            (bad_model, |e| matches!(e, ConfigError::Params(_))),
            (nan_model, |e| matches!(e, ConfigError::Params(_))),
        ];
        for (config, expected) in cases {
            let err = SoftGrasp::new(config).unwrap_err();
            assert!(expected(&err), "unexpected error: {err}");
        }
        assert!(SoftGrasp::new(base).is_ok());
        let fixed_bad = FixedStiffnessConfig {
            stiffness: f64::NAN,
            ..FixedStiffnessConfig::default()
        };
        assert!(matches!(
            FixedStiffness::new(fixed_bad),
            Err(ConfigError::HoldStiffness { .. })
        ));
    }

    #[test]
    fn serde_config_refuses_unknown_keys_and_fills_defaults() {
        let config: SoftGraspConfig =
            serde_json::from_str(r#"{"mode": "motor", "rollout": {"horizon_s": 0.1}}"#).unwrap();
        assert_eq!(config.mode, StiffnessMode::Motor);
        assert_eq!(config.rollout.horizon_s, 0.1);
        assert_eq!(config.rollout.weights, RolloutConfig::default().weights);
        assert!(serde_json::from_str::<SoftGraspConfig>(r#"{"horizon": 0.1}"#).is_err());
        assert!(serde_json::from_str::<SoftGraspConfig>(r#"{"pd": {"kp": 1, "ki": 2}}"#).is_err());
        let back: SoftGraspConfig =
            serde_json::from_str(&serde_json::to_string(&config).unwrap()).unwrap();
        assert_eq!(back, config);
    }

    #[test]
    fn bad_measurements_are_refused_and_the_policy_keeps_working() {
        let mut policy = SoftGrasp::new(SoftGraspConfig::default()).unwrap();
        let good = measured_at_rest();
        let mut short = good.clone();
        short.theta_r.truncate(1);
        assert!(matches!(
            policy.step(0.0, 0.01, false, &short),
            Err(PolicyError::Measurement(StateError::Length {
                field: "theta_r",
                ..
            }))
        ));
        let mut nan = good.clone();
        nan.theta_d[0] = f64::NAN;
        assert!(matches!(
            policy.step(0.0, 0.01, true, &nan),
            Err(PolicyError::Measurement(StateError::NonFinite(_)))
        ));
        assert!(matches!(
            policy.step(0.0, 0.0, false, &good),
            Err(PolicyError::Time { .. })
        ));
        assert!(matches!(
            policy.step(f64::NAN, 0.01, false, &good),
            Err(PolicyError::Time { .. })
        ));
        // The refused contact above did not latch the brakes.
        let command = policy.step(0.0, 0.01, false, &good).unwrap();
        assert_eq!(command.brake, vec![false; 2]);
        assert_eq!(command.k_cmd, vec![3000.0; 2]);
        let command = policy.step(0.01, 0.01, true, &good).unwrap();
        assert_eq!(command.brake, vec![true; 2]);
        // Latched: braked after the contact too, and optimising.
        let command = policy.step(0.02, 0.01, false, &good).unwrap();
        assert_eq!(command.brake, vec![true; 2]);
        let stats = command.stats.unwrap();
        assert!(stats.evaluations > 0 && stats.generations > 0);
        assert!(command.k_cmd.iter().all(|k| (500.0..=3000.0).contains(k)));
        // Reset releases the latch.
        policy.reset();
        assert_eq!(
            policy.step(0.0, 0.01, false, &good).unwrap().brake,
            vec![false; 2]
        );
    }

    /// The pre-impact PD hold must be stable at the 10 ms step: a 0.5 s tip push well before any impact, then
    /// the joints must come back to rest near the hold angles, with no growth.
    #[test]
    fn pre_impact_hold_is_stable() {
        let mut params = Params {
            stiffness_mode: StiffnessMode::Direct,
            ..Params::default()
        };
        params.impact.t0 = 100.0;
        let mut plant = Plant::new(params, 0.0).unwrap();
        let mut policy = FixedStiffness::new(FixedStiffnessConfig::default()).unwrap();
        let mut late_peak = 0.0f64;
        let mut push_peak = 0.0f64;
        for j in 0..1000 {
            let t = j as f64 * 0.01;
            let out = plant.outputs();
            let command = policy
                .step(t, 0.01, out.contact, &plant_state(&out))
                .unwrap();
            assert_eq!(command.brake, vec![false; 2]);
            let inputs = plant.inputs_mut();
            inputs.tau_d.clone_from(&command.tau_d);
            inputs.f_ext = if (0.5..1.0).contains(&t) {
                [0.0, 2.0]
            } else {
                [0.0, 0.0]
            };
            plant.advance(0.01).unwrap();
            let swing = out
                .q
                .iter()
                .chain(&out.qd)
                .fold(0.0f64, |m, v| m.max(v.abs()));
            if t < 2.0 {
                push_peak = push_peak.max(swing);
            } else if t > 8.0 {
                late_peak = late_peak.max(swing);
            }
        }
        assert!(
            push_peak > 1e-3,
            "the push must move the joints: {push_peak}"
        );
        assert!(
            late_peak < 0.1 * push_peak,
            "hold not settling: {late_peak} vs {push_peak}"
        );
    }

    #[test]
    fn reachable_stiffness_respects_the_motor_limits() {
        let map = StiffnessMap::new(&Params::default().vsj);
        let top = map.theta_r_max();
        // From rest: +- a H^2 / 2 about the current angle.
        assert!((reachable_displacement(0.0, 10.0, 100.0, 0.1) - 0.05).abs() < 1e-12);
        // Speed-limited: accelerate 0 -> 1 in 0.1 s (0.05 rad), then cruise 0.9 s at 1 rad/s.
        assert!((reachable_displacement(0.0, 10.0, 1.0, 1.0) - 0.95).abs() < 1e-12);
        let mid = 0.5 * top;
        let (lo, hi) = reachable_stiffness(&map, mid, 0.0, 94.0, 30.0, 0.12);
        let d = 0.5 * 94.0 * 0.12 * 0.12;
        assert!(
            (lo - map.stiffness(mid - d)).abs() < 1e-9
                && (hi - map.stiffness(mid + d)).abs() < 1e-9
        );
        // Moving fast upward: the lower end is above the current stiffness.
        let (lo, _) = reachable_stiffness(&map, mid, 20.0, 94.0, 30.0, 0.12);
        assert!(lo > map.stiffness(mid));
        // On the upper stop pushing outward: the interval collapses onto k_max and is widened inside the range.
        let (lo, hi) = reachable_stiffness(&map, top, 30.0, 1.0, 30.0, 0.01);
        assert!(lo < hi && hi <= 3000.0 && lo >= 500.0, "{lo} {hi}");
        let (lo, hi) = reachable_stiffness(&map, 0.0, -30.0, 1.0, 30.0, 0.01);
        assert!(lo < hi && lo >= 500.0 && hi <= 3000.0, "{lo} {hi}");
        assert!(Bounds::new(vec![lo], vec![hi]).is_ok());
    }

    #[test]
    fn fixed_policy_brakes_from_first_contact_and_holds_3000() {
        let params = Params {
            stiffness_mode: StiffnessMode::Direct,
            ..Params::default()
        };
        let mut policy = FixedStiffness::new(FixedStiffnessConfig::default()).unwrap();
        let samples = run_closed_loop(&mut policy, params, 250, 0.01).unwrap();
        for s in samples
            .iter()
            .filter_map(|s| Some((s.t, s.command.as_ref()?)))
        {
            let (t, c) = s;
            assert_eq!(c.k_cmd, vec![3000.0; 2]);
            assert_eq!(c.brake, vec![t >= 2.0 - 1e-9; 2], "t = {t}");
            assert!(c.stats.is_none());
        }
    }
}
