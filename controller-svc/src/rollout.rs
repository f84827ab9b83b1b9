//! The soft-grasp fitness (eq. 30) of a candidate joint stiffness: a short rollout of the controller's own
//! copy of the plant model from the measured state.
//!
//! Model of the rollout (what the controller assumes about the next `horizon_s` seconds):
//! - the rollout is a direct-mode model (SPEC.md §1): the candidate stiffness `k = clamp(candidate, k_min,
//!   k_max)` is set at once and held for `hold_substeps` RK4 steps; after that, by default
//!   ([`RolloutTail::Switching`]), the later control steps' choices are modelled by the semi-active switching
//!   law, or ([`RolloutTail::Held`]) the candidate stays for the whole horizon. In motor mode the policy uses
//!   `Held` and restricts the candidates to what the adjustment motor can reach within the horizon; the
//!   ABSMC's tracking lag is not modelled;
//! - the main motors are braked (post-impact), so their rotors are at rest;
//! - no impact force, no external force and no base torque act;
//! - the controller's `Params` may differ from the plant's (model mismatch).
//!
//! The rollout integrates with the classic fourth-order Runge-Kutta method ([`Rk4`]) at a fixed step
//! `horizon_s / substeps`. Each evaluation reuses a preallocated scratch (state, stages, dynamics workspace)
//! taken from a small pool, so it allocates nothing once the pool holds one scratch per concurrent caller.

use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use thiserror::Error;
use vsj_dynamics::integrator::{OdeSystem, Rk4};
use vsj_dynamics::{Drive, Model, ParamError, Params, StiffnessMode, Workspace};
use vsj_protocol::{PlantState, StateError};

/// Which samples of the rollout the cost aggregates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostAggregate {
    /// Eq. (30) at the end of the horizon only.
    Terminal,
    /// Eq. (30) averaged over the `substeps` sample points `t + j h`, `j = 1..substeps`.
    ///
    /// The default. With the stiffness held over the horizon, the energy of each joint's oscillation barely
    /// depends on the candidate, but the phase at `t + H` does: the terminal value mostly rewards a stiffness
    /// whose oscillation happens to pass a velocity zero at `t + H`, which next step is undone. The mean of
    /// |rate| over the horizon measures how fast the joints move throughout, so it prefers a stiffness that
    /// decelerates a moving joint soon (high k while the spring is near relaxed) and releases a deflected spring
    /// softly (low k at large deflection): the stiffness switching that takes energy out of the oscillation.
    #[default]
    Mean,
}

/// What the rollout assumes the stiffness does after the candidate's hold (`hold_substeps`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RolloutTail {
    /// The candidate stays for the whole horizon.
    Held,
    /// The later control steps are modelled by the semi-active switching law: each joint at `k_max` while its
    /// spring is being loaded (`s_i qd_i > 0`) and at `k_min` while it unloads, re-decided at each RK4 step.
    ///
    /// Why: the policy re-chooses the stiffness every control step, so a stiffness held over the whole horizon
    /// is a poor model of the future (it cannot see that a joint stiffened now can be softened at its next
    /// turning point). With the brakes on and no damping, the joints' energy changes only when k changes, by
    /// `0.5 dk s^2`: softening at large deflection and stiffening near zero deflection takes energy out. The
    /// switching law is that rule; used as the base policy of the rollout (a one-step lookahead in the sense of
    /// rollout algorithms), it lets eq. (30)'s mean reward the candidate that sets up the most dissipation.
    /// Direct mode only: in motor mode the adjustment motor cannot switch at the oscillation's rate, and the
    /// policy rolls out with [`RolloutTail::Held`].
    #[default]
    Switching,
}

/// Rollout settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RolloutConfig {
    /// Prediction horizon H, s.
    pub horizon_s: f64,
    /// Fixed RK4 steps over the horizon (also the number of cost samples for [`CostAggregate::Mean`]).
    pub substeps: u32,
    /// Weights of eq. (30): `[eta_0 (base), eta_1, ..., eta_n]`; finite, >= 0, summing to 1.
    pub weights: Vec<f64>,
    /// How the samples are aggregated.
    pub cost: CostAggregate,
    /// What the stiffness does after the candidate's hold.
    pub tail: RolloutTail,
    /// RK4 steps over which the candidate is held before the tail takes over (ignored for [`RolloutTail::Held`]).
    pub hold_substeps: u32,
}

impl Default for RolloutConfig {
    /// Tuned on the paper's scenario with the two-joint reference plant (direct mode, 10 ms steps; the variants
    /// and their measured effect are in `docs/results.md`):
    ///
    /// - `tail = Switching`, `hold_substeps = 1`: the candidate is held for the first 20 ms and the rest of the
    ///   horizon is rolled out under the switching law (see [`RolloutTail::Switching`]). With the candidate held
    ///   over the whole horizon (the previous default) the mean cost preferred a soft, slowly swinging joint 1
    ///   over one that sheds energy, and the final joint-rate RMS stayed at 0.087 of fixed stiffness; with the
    ///   switching tail it is about 0.01, and the base-rate peak-to-peak drops from 0.56 to about 0.47 of fixed;
    /// - `horizon_s = 0.08`, `substeps = 4` (h = 20 ms): the same figures as 0.12 s / 6 steps at two thirds of the
    ///   cost; 0.04 s is too short to see the tail's benefit (joint-rate RMS 0.07-0.08 of fixed), and 0.2 s or
    ///   longer did no better for more work; RK4 at `w h` of about 0.6 for the fastest joint mode ranks candidates
    ///   correctly, and 10 ms steps gave the same metrics for twice the cost;
    /// - `weights = [0.4, 0.3, 0.3]`: with the switching tail, `[0, 0.5, 0.5]` gives about the same figures; the
    ///   paper's objective weighs the base, so it keeps a base term;
    /// - `cost = Mean`: see [`CostAggregate::Mean`]; the terminal cost pumped energy into the joints (the closed
    ///   loop went unstable in the same scenario).
    fn default() -> Self {
        Self {
            horizon_s: 0.08,
            substeps: 4,
            weights: vec![0.4, 0.3, 0.3],
            cost: CostAggregate::Mean,
            tail: RolloutTail::Switching,
            hold_substeps: 1,
        }
    }
}

/// Why a rollout configuration or a measured state was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum RolloutError {
    /// The controller's model parameters are invalid.
    #[error("controller model parameters: {0}")]
    Params(#[from] ParamError),
    /// The horizon is not finite and > 0.
    #[error("rollout horizon {0} s must be finite and > 0")]
    Horizon(f64),
    /// Zero integration substeps.
    #[error("rollout substeps must be at least 1")]
    Substeps,
    /// Wrong number of eq. (30) weights.
    #[error("eq. (30) needs {expected} weights (base + one per joint), got {actual}")]
    WeightCount {
        /// n + 1
        expected: usize,
        /// given
        actual: usize,
    },
    /// A weight is negative or not finite.
    #[error("eq. (30) weight eta_{index} = {value} must be finite and >= 0")]
    Weight {
        /// 0 is the base.
        index: usize,
        /// The value given.
        value: f64,
    },
    /// The weights do not sum to 1.
    #[error("eq. (30) weights must sum to 1 (within 1e-9), they sum to {0}")]
    WeightSum(f64),
    /// The measured state is unusable.
    #[error(transparent)]
    Measurement(#[from] StateError),
}

impl RolloutConfig {
    /// Checks the settings for a plant of `n` joints.
    pub fn validate(&self, n: usize) -> Result<(), RolloutError> {
        if !(self.horizon_s.is_finite() && self.horizon_s > 0.0) {
            return Err(RolloutError::Horizon(self.horizon_s));
        }
        if self.substeps == 0 {
            return Err(RolloutError::Substeps);
        }
        validate_weights(&self.weights, n)
    }
}

/// Eq. (30)'s weights: n + 1 of them, finite, >= 0, summing to 1 within 1e-9.
pub fn validate_weights(weights: &[f64], n: usize) -> Result<(), RolloutError> {
    if weights.len() != n + 1 {
        return Err(RolloutError::WeightCount {
            expected: n + 1,
            actual: weights.len(),
        });
    }
    for (index, &value) in weights.iter().enumerate() {
        if !(value.is_finite() && value >= 0.0) {
            return Err(RolloutError::Weight { index, value });
        }
    }
    let sum: f64 = weights.iter().sum();
    if (sum - 1.0).abs() > 1e-9 {
        return Err(RolloutError::WeightSum(sum));
    }
    Ok(())
}

/// One evaluation's buffers.
#[derive(Clone, Debug)]
struct Scratch {
    ws: Workspace,
    drive: Drive,
    y: Vec<f64>,
    rk4: Rk4,
}

/// The model's equations of motion under a held drive, as the integrator sees them.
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

/// The eq. (30) fitness on the controller's model, from the latest measured state.
#[derive(Debug)]
pub struct StiffnessRollout {
    model: Model,
    config: RolloutConfig,
    start: Vec<f64>,
    pool: Mutex<Vec<Scratch>>,
}

impl StiffnessRollout {
    /// Builds the rollout model from the controller's `params` (its stiffness mode is replaced by direct mode)
    /// and checks `config`. The start state is the model's initial state until [`Self::set_state`].
    pub fn new(params: &Params, config: RolloutConfig) -> Result<Self, RolloutError> {
        let mut direct = params.clone();
        direct.stiffness_mode = StiffnessMode::Direct;
        let model = Model::new(&direct)?;
        config.validate(model.n())?;
        let start = model.initial_state(&direct);
        let pool = Mutex::new(vec![Scratch::new(&model)]);
        Ok(Self {
            model,
            config,
            start,
            pool,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &RolloutConfig {
        &self.config
    }

    /// The controller's model (direct mode).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The state the rollouts start from (layout: [`vsj_dynamics::StateLayout`]).
    pub fn start_state(&self) -> &[f64] {
        &self.start
    }

    /// Takes the rollouts' start state from a measurement (the one conversion of a wire state into the
    /// physics state), with the main-motor rotors at rest (braked). Refuses wrong lengths and non-finite
    /// values, leaving the previous start state in place.
    pub fn set_state(&mut self, measured: &PlantState) -> Result<(), StateError> {
        braked_state(&self.model, measured, &mut self.start)
    }

    /// Advances the start state by `dt` (s) with stiffness `k` (N m/rad, clamped to the mechanism's
    /// range) held and the brakes on, in RK4 steps no longer than the rollout's own: the state that a
    /// command sent now meets when the commands already sent are applied first (a predictor on the
    /// controller's model, for a known command delay). A step that produces NaN keeps the state.
    pub fn advance(&mut self, k: &[f64], dt: f64) {
        if k.len() != self.model.n() || !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let mut s = Scratch::new(&self.model);
        let map = &self.model.stiffness_map;
        for (kd, &ki) in s.drive.k_direct.iter_mut().zip(k) {
            *kd = map.clamp(ki);
        }
        s.y.copy_from_slice(&self.start);
        let h_max = self.config.horizon_s / f64::from(self.config.substeps);
        let steps = (dt / h_max).ceil().max(1.0) as u32;
        let h = dt / f64::from(steps);
        for step in 0..steps {
            let mut system = HeldDrive {
                model: &self.model,
                ws: &mut s.ws,
                drive: &s.drive,
            };
            s.rk4.step(&mut system, f64::from(step) * h, &mut s.y, h);
        }
        if s.y.iter().all(|v| v.is_finite()) {
            self.start.copy_from_slice(&s.y);
        }
    }

    /// The switching law's stiffness at the start state: `k_max` for a joint whose spring is
    /// loading (deflection x rate > 0), `k_min` otherwise.
    pub fn switching_law(&self) -> Vec<f64> {
        let lay = self.model.layout;
        let map = &self.model.stiffness_map;
        (0..lay.n)
            .map(|i| {
                if self.model.deflection(&self.start, i) * self.start[lay.qd(i)] > 0.0 {
                    map.k_max()
                } else {
                    map.k_min()
                }
            })
            .collect()
    }

    /// Eq. (30) of the rollout with joint stiffness `k` (N m/rad, one per joint; clamped to the mechanism's
    /// range) held over the horizon. A rollout that produces NaN or infinity, or a candidate with NaN, costs
    /// `+inf`, so it never wins.
    pub fn cost(&self, k: &[f64]) -> f64 {
        if k.len() != self.model.n() || k.iter().any(|v| v.is_nan()) {
            return f64::INFINITY;
        }
        let mut scratch = self
            .pool
            .lock()
            .map(|mut pool| pool.pop())
            .ok()
            .flatten()
            .unwrap_or_else(|| Scratch::new(&self.model));
        let cost = self.rollout(&mut scratch, k);
        if let Ok(mut pool) = self.pool.lock() {
            pool.push(scratch);
        }
        if cost.is_nan() {
            f64::INFINITY
        } else {
            cost
        }
    }

    fn rollout(&self, s: &mut Scratch, k: &[f64]) -> f64 {
        let lay = self.model.layout;
        let map = &self.model.stiffness_map;
        for (kd, &ki) in s.drive.k_direct.iter_mut().zip(k) {
            *kd = map.clamp(ki);
        }
        s.y.copy_from_slice(&self.start);
        let steps = self.config.substeps;
        let h = self.config.horizon_s / f64::from(steps);
        let weights = &self.config.weights;
        let nq = lay.nq();
        let mut total = 0.0;
        let mut sample = 0.0;
        let switching = self.config.tail == RolloutTail::Switching;
        for step in 0..steps {
            if switching && step >= self.config.hold_substeps {
                for i in 0..lay.n {
                    let loading = self.model.deflection(&s.y, i) * s.y[lay.qd(i)] > 0.0;
                    s.drive.k_direct[i] = if loading { map.k_max() } else { map.k_min() };
                }
            }
            let mut system = HeldDrive {
                model: &self.model,
                ws: &mut s.ws,
                drive: &s.drive,
            };
            s.rk4.step(&mut system, f64::from(step) * h, &mut s.y, h);
            // eq. (30): eta_0 |omega_0| + sum_i eta_i |qd_i|
            sample = weights[0] * s.y[nq + 2].abs();
            for i in 0..lay.n {
                sample += weights[i + 1] * s.y[lay.qd(i)].abs();
            }
            total += sample;
        }
        match self.config.cost {
            CostAggregate::Terminal => sample,
            CostAggregate::Mean => total / f64::from(steps),
        }
    }
}

/// The physics state `y` ([`vsj_dynamics::StateLayout`] of `model`) of a measurement, with the
/// main-motor rotors at rest (braked): the one conversion of a wire state into the physics state,
/// shared by every rollout. Refuses wrong lengths and non-finite values, leaving `y` as it was.
pub fn braked_state(model: &Model, measured: &PlantState, y: &mut [f64]) -> Result<(), StateError> {
    let lay = model.layout;
    let n = lay.n;
    measured.validate(Some(n))?;
    y[0] = measured.base_x;
    y[1] = measured.base_y;
    y[2] = measured.base_theta;
    let nq = lay.nq();
    y[nq] = measured.base_vx;
    y[nq + 1] = measured.base_vy;
    y[nq + 2] = measured.base_omega;
    for i in 0..n {
        y[lay.q(i)] = measured.q[i];
        y[lay.qd(i)] = measured.qd[i];
        y[lay.theta_d(i)] = measured.theta_d[i];
        y[lay.theta_d_dot(i)] = 0.0; // ideal brake
        y[lay.theta_r(i)] = measured.theta_r[i];
        y[lay.theta_r_dot(i)] = measured.theta_r_dot[i];
    }
    Ok(())
}

#[cfg(test)]
#[path = "rollout_tests.rs"]
mod tests;
