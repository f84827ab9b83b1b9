//! `motor-bang-bang`: the semi-active switching law put on the adjustment-motor torque. After the contact,
//! each motor gets `tau_r = +tau_max` (towards k_max) while its spring is being loaded (`s s_dot > 0`, with
//! `s = q - theta_d / N` and, braked, `s_dot = qd`) and `-tau_max` (towards k_min) while it unloads.
//!
//! The motor lags the law: its angle, hence k, follows the torque through `J_r s^2 + phi_r s` (time
//! constant J_r / phi_r = 0.21 s), so at twice a joint's oscillation frequency the stiffness changes
//! nearly half a cycle late. The phase-aware variant (`[motor.bang_bang] lead_s > 0`) takes the sign on the
//! state the controller's model predicts `lead_s` ahead ([`TorqueRollout::simulate`], the motors' torque
//! held at the last command), so that the switch leads the oscillation by that much; `invert = true` swaps
//! the two torques, a lead of half a cycle of `s s_dot` (see [`super::BangBangConfig::invert`]).

use vsj_protocol::{PlantState, StateError};

use super::{require_motor_mode, MotorConfig, TorqueRollout, TorqueRolloutConfig};
use crate::policy::{Actuation, Command, ConfigError, Policy, PolicyError, SoftGraspConfig};

/// RK4 steps per prediction (the predictor's step is `lead_s / 8`).
const PREDICTION_STEPS: u32 = 8;

/// The bang-bang motor-torque policy.
#[derive(Debug)]
pub struct MotorBangBang {
    config: SoftGraspConfig,
    /// The law's torque on a loading spring, N m (`-tau_max` when inverted).
    tau_loading: f64,
    actuation: Actuation,
    /// The model that predicts the state `lead_s` ahead (`None` without a lead).
    predictor: Option<TorqueRollout>,
    /// The torque commanded last step, N m (what the motors have while the prediction runs).
    last_tau: Vec<f64>,
}

impl MotorBangBang {
    /// Checks the settings it uses (motor mode, model, PD, ABSMC, hold stiffness, `[motor]`) and builds the
    /// policy.
    pub fn new(config: SoftGraspConfig, motor: &MotorConfig) -> Result<Self, ConfigError> {
        require_motor_mode("motor-bang-bang", &config)?;
        let actuation =
            Actuation::new(config.mode, &config.model, config.pd.clone(), &config.absmc)?;
        actuation.check_hold_stiffness(config.hold_stiffness)?;
        motor.validate(actuation.n())?;
        let lead = motor.bang_bang.lead_s;
        let predictor = if lead > 0.0 {
            let prediction = TorqueRolloutConfig {
                horizon_s: lead,
                substeps: PREDICTION_STEPS,
                pieces: 1,
                ..TorqueRolloutConfig::default()
            };
            Some(TorqueRollout::new(&config.model, prediction)?)
        } else {
            None
        };
        let n = actuation.n();
        Ok(Self {
            config,
            tau_loading: if motor.bang_bang.invert {
                -motor.tau_max
            } else {
                motor.tau_max
            },
            actuation,
            predictor,
            last_tau: vec![0.0; n],
        })
    }

    /// The law's torque for each joint (N m) from the deflection `s` (rad) and its rate `s_dot` (rad/s).
    pub fn law(&self, s: &[f64], s_dot: &[f64]) -> Vec<f64> {
        s.iter()
            .zip(s_dot)
            .map(|(s, s_dot)| {
                if s * s_dot > 0.0 {
                    self.tau_loading
                } else {
                    -self.tau_loading
                }
            })
            .collect()
    }

    /// `(s, s_dot)` of each joint, measured or (with a lead) predicted `lead_s` ahead.
    fn deflections(&mut self, measured: &PlantState) -> Result<(Vec<f64>, Vec<f64>), PolicyError> {
        let n = self.actuation.n();
        let reduction = &self.actuation.reduction;
        match &mut self.predictor {
            None => Ok((0..n)
                .map(|i| {
                    let s = measured.q[i] - measured.theta_d[i] / reduction[i];
                    (s, measured.qd[i] - measured.theta_d_dot[i] / reduction[i])
                })
                .unzip()),
            Some(predictor) => {
                predictor.set_state(measured)?;
                let horizon = predictor.config().horizon_s;
                let y = predictor
                    .simulate(&self.last_tau, horizon, |_, _| {})
                    .expect("one piece per motor");
                let model = predictor.model();
                let lay = model.layout;
                // Braked in the prediction: theta_d is constant, so s_dot = qd.
                Ok((0..n)
                    .map(|i| (model.deflection(&y, i), y[lay.qd(i)]))
                    .unzip())
            }
        }
    }
}

impl Policy for MotorBangBang {
    fn reset(&mut self) {
        self.actuation.reset();
        self.last_tau.fill(0.0);
    }

    fn step(
        &mut self,
        t: f64,
        dt: f64,
        contact: bool,
        measured: &PlantState,
    ) -> Result<Command, PolicyError> {
        self.actuation.check_step(t, dt, measured)?;
        if let Some(i) = measured.qd.iter().position(|v| !v.is_finite()) {
            return Err(StateError::NonFinite(format!("qd[{i}]")).into());
        }
        let n = self.actuation.n();
        let (tau_d, brake) = self.actuation.main_motors(contact, measured);
        let active = self.actuation.braked && (self.config.optimize_during_contact || !contact);
        let hold = vec![self.config.hold_stiffness; n];
        let (tau_r, k_cmd, theta_r_desired, k_desired) = if active {
            let (s, s_dot) = self.deflections(measured)?;
            let tau_r = self.law(&s, &s_dot);
            // What the law drives towards: each motor's stop.
            let map = &self.actuation.map;
            let k_desired: Vec<f64> = tau_r
                .iter()
                .map(|tau| if *tau > 0.0 { map.k_max() } else { map.k_min() })
                .collect();
            let theta: Vec<f64> = k_desired
                .iter()
                .map(|&k| map.theta_for_stiffness(k))
                .collect();
            (tau_r, k_desired.clone(), theta, k_desired)
        } else {
            let (tau_r, k_cmd, theta) = self.actuation.stiffness(dt, &hold, measured)?;
            (tau_r, k_cmd, theta, hold)
        };
        self.last_tau.clone_from(&tau_r);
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
