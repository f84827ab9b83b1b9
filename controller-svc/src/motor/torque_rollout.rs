//! The eq. (30) fitness of an adjustment-motor torque profile: a rollout of the controller's own copy of
//! the plant in motor mode (SPEC.md §1), the motors' dynamics and stops included, from the measured state.
//!
//! Model of the rollout (what the motor-mode policies assume about the next `horizon_s` seconds):
//! - the stiffness follows the adjustment motors, `k_i = k(theta_r,i)`, and each motor obeys
//!   `J_r thdd_r + phi_r thd_r = tau_r - tau_R` with its inelastic stops: vsj-dynamics'
//!   [`vsj_dynamics::Model::derivatives`] and [`vsj_dynamics::Model::settle_motors`], the plant's own
//!   equations and stop rule (no second motor model here);
//! - the torque of motor `i` is piecewise constant: the horizon is cut into `pieces` equal pieces and
//!   piece `p` holds `profile[i * pieces + p]` (N m), saturated at the motor's peak (`joint[i].tau_r_max`
//!   of the controller's model);
//! - the main motors are braked (post-impact), so their rotors are at rest; no impact, external force or
//!   base torque acts;
//! - integration: classic RK4 at `horizon_s / substeps`, with the stop rule applied after every step (the
//!   plant locates stops in time as events; here a stop is found to within one RK4 step).
//!
//! Each evaluation takes a preallocated scratch from a small pool, as [`crate::rollout`] does.

use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use vsj_dynamics::integrator::{OdeSystem, Rk4};
use vsj_dynamics::{Drive, Model, MotorMode, Params, StiffnessMode, Workspace};
use vsj_protocol::{PlantState, StateError};

use crate::rollout::{braked_state, validate_weights, CostAggregate, RolloutError};

/// Settings of a torque-profile rollout.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TorqueRolloutConfig {
    /// Prediction horizon H, s.
    pub horizon_s: f64,
    /// Fixed RK4 steps over the horizon (also the cost samples of [`CostAggregate::Mean`]); a multiple of
    /// `pieces`.
    pub substeps: u32,
    /// Pieces of the piecewise-constant torque profile of each motor.
    pub pieces: u32,
    /// Weights of eq. (30): `[eta_0 (base), eta_1, ..., eta_n]`; finite, >= 0, summing to 1.
    pub weights: Vec<f64>,
    /// How the samples are aggregated.
    pub cost: CostAggregate,
}

impl Default for TorqueRolloutConfig {
    /// H = 0.5 s (longer than the motor's time constant J_r / phi_r = 0.21 s, so that a torque shows its
    /// effect on k within the horizon), 20 RK4 steps (h = 25 ms) and 10 pieces of 50 ms per motor, eq. (30) on
    /// the joints only (as the motor-mode soft-grasp of `scenarios/paper-motor.toml`), mean cost. On
    /// `scenarios/paper-motor.toml` this gave joint_rate_rms 0.715 of fixed, against 0.737-0.785 for 0.3 s with
    /// 1, 3 or 6 pieces and 0.741-0.762 for 0.5-0.8 s with 4 pieces; base_rate_p2p was 0.925-0.930 in all
    /// (docs/motor-policies.md has the table).
    fn default() -> Self {
        Self {
            horizon_s: 0.5,
            substeps: 20,
            pieces: 10,
            weights: vec![0.0, 0.5, 0.5],
            cost: CostAggregate::Mean,
        }
    }
}

impl TorqueRolloutConfig {
    /// Checks the settings for a plant of `n` joints.
    pub fn validate(&self, n: usize) -> Result<(), RolloutError> {
        if !(self.horizon_s.is_finite() && self.horizon_s > 0.0) {
            return Err(RolloutError::Horizon(self.horizon_s));
        }
        if self.substeps == 0 || self.pieces == 0 || !self.substeps.is_multiple_of(self.pieces) {
            return Err(RolloutError::Substeps);
        }
        validate_weights(&self.weights, n)
    }

    /// RK4 steps per piece.
    fn steps_per_piece(&self) -> u32 {
        self.substeps / self.pieces
    }
}

/// One evaluation's buffers.
#[derive(Clone, Debug)]
struct Scratch {
    ws: Workspace,
    drive: Drive,
    y: Vec<f64>,
    rk4: Rk4,
}

impl Scratch {
    fn new(model: &Model) -> Self {
        let n = model.n();
        let dim = model.layout.dim();
        let mut drive = Drive::idle(n, 0.0);
        drive.brake.fill(true);
        Self {
            ws: Workspace::new(model),
            drive,
            y: vec![0.0; dim],
            rk4: Rk4::new(dim),
        }
    }
}

/// The model under a held drive, as the integrator sees it.
struct HeldDrive<'a> {
    model: &'a Model,
    ws: &'a mut Workspace,
    drive: &'a Drive,
}

impl OdeSystem for HeldDrive<'_> {
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        self.model.derivatives(self.ws, y, self.drive, dy);
    }
}

/// The eq. (30) fitness of torque profiles on the controller's model in motor mode, from the latest
/// measured state.
#[derive(Debug)]
pub struct TorqueRollout {
    model: Model,
    config: TorqueRolloutConfig,
    start: Vec<f64>,
    pool: Mutex<Vec<Scratch>>,
}

impl TorqueRollout {
    /// Builds the rollout model from the controller's `params` (its stiffness mode is replaced by motor
    /// mode) and checks `config`. The start state is the model's initial state until [`Self::set_state`].
    pub fn new(params: &Params, config: TorqueRolloutConfig) -> Result<Self, RolloutError> {
        let mut motor = params.clone();
        motor.stiffness_mode = StiffnessMode::Motor;
        let model = Model::new(&motor)?;
        config.validate(model.n())?;
        let start = model.initial_state(&motor);
        let pool = Mutex::new(vec![Scratch::new(&model)]);
        Ok(Self {
            model,
            config,
            start,
            pool,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &TorqueRolloutConfig {
        &self.config
    }

    /// The controller's model (motor mode).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The state the rollouts start from (layout: [`vsj_dynamics::StateLayout`]).
    pub fn start_state(&self) -> &[f64] {
        &self.start
    }

    /// Length of a profile: `n * pieces`.
    pub fn dim(&self) -> usize {
        self.model.n() * self.config.pieces as usize
    }

    /// Takes the start state from a measurement ([`braked_state`]); a refusal keeps the previous one.
    pub fn set_state(&mut self, measured: &PlantState) -> Result<(), StateError> {
        braked_state(&self.model, measured, &mut self.start)
    }

    /// Eq. (30) of the rollout under the torque `profile` (N m; motor `i`'s piece `p` at
    /// `i * pieces + p`). A profile of the wrong length or with NaN, or a rollout that produces NaN or
    /// infinity, costs `+inf`, so it never wins.
    pub fn cost(&self, profile: &[f64]) -> f64 {
        if profile.len() != self.dim() || profile.iter().any(|v| v.is_nan()) {
            return f64::INFINITY;
        }
        let cost =
            self.with_scratch(|s| self.rollout(s, profile, self.config.horizon_s, |_, _| {}));
        if cost.is_nan() {
            f64::INFINITY
        } else {
            cost
        }
    }

    /// The state (layout: [`vsj_dynamics::StateLayout`]) after `duration` s (at most the horizon; rounded
    /// down to whole RK4 steps) under `profile`, with `visit(t, y)` called after every RK4 step (`t` in s
    /// from the start). A profile of the wrong length gives `None`.
    pub fn simulate(
        &self,
        profile: &[f64],
        duration: f64,
        visit: impl FnMut(f64, &[f64]),
    ) -> Option<Vec<f64>> {
        if profile.len() != self.dim() {
            return None;
        }
        Some(self.with_scratch(|s| {
            self.rollout(s, profile, duration, visit);
            s.y.clone()
        }))
    }

    fn with_scratch<R>(&self, f: impl FnOnce(&mut Scratch) -> R) -> R {
        let mut scratch = self
            .pool
            .lock()
            .map(|mut pool| pool.pop())
            .ok()
            .flatten()
            .unwrap_or_else(|| Scratch::new(&self.model));
        let result = f(&mut scratch);
        if let Ok(mut pool) = self.pool.lock() {
            pool.push(scratch);
        }
        result
    }

    /// Integrates from the start state for the whole RK4 steps within `duration` (at most `substeps`),
    /// returning eq. (30) aggregated over the steps taken.
    fn rollout(
        &self,
        s: &mut Scratch,
        profile: &[f64],
        duration: f64,
        mut visit: impl FnMut(f64, &[f64]),
    ) -> f64 {
        let lay = self.model.layout;
        let n = lay.n;
        let pieces = self.config.pieces as usize;
        let per_piece = self.config.steps_per_piece();
        let h = self.config.horizon_s / f64::from(self.config.substeps);
        let steps = ((duration / h + 1e-9).floor() as u32).min(self.config.substeps);
        let weights = &self.config.weights;
        let nq = lay.nq();
        s.y.copy_from_slice(&self.start);
        s.drive.motor_modes.fill(MotorMode::Free);
        let (mut total, mut sample) = (0.0, 0.0);
        for step in 0..steps {
            if step % per_piece == 0 {
                let piece = (step / per_piece) as usize;
                for i in 0..n {
                    s.drive.tau_r[i] =
                        self.model.adjust_motors[i].saturate(profile[i * pieces + piece]);
                }
            }
            // The stop rule at the step's start: a motor on a stop pushed outward stays there at rest.
            self.model.settle_motors(&mut s.y, &mut s.drive, |_, _| {});
            let mut system = HeldDrive {
                model: &self.model,
                ws: &mut s.ws,
                drive: &s.drive,
            };
            s.rk4.step(&mut system, f64::from(step) * h, &mut s.y, h);
            self.model.settle_motors(&mut s.y, &mut s.drive, |_, _| {});
            // eq. (30): eta_0 |omega_0| + sum_i eta_i |qd_i|
            sample = weights[0] * s.y[nq + 2].abs();
            for i in 0..n {
                sample += weights[i + 1] * s.y[lay.qd(i)].abs();
            }
            total += sample;
            visit(f64::from(step + 1) * h, &s.y);
        }
        match self.config.cost {
            CostAggregate::Terminal => sample,
            CostAggregate::Mean => total / f64::from(steps.max(1)),
        }
    }
}
