//! `motor-plan`: the adjustment motors planned, not the stiffness. Every step after the contact, CDEOLOC
//! (as soft-grasp uses it: the population persists between steps) searches the motors' piecewise-constant
//! torque profile over the horizon, `pieces` levels per motor in `[-tau_max, tau_max]`, on the eq. (30)
//! fitness of a rollout with the motors' dynamics and stops ([`TorqueRollout`]). As in any receding-horizon
//! plan, only the first piece is used:
//! - `tracking = "torque"` (the default): it is sent as `tau_r`, ABSMC out of the loop;
//! - `tracking = "absmc"`: the planned motor angle at the end of the first piece becomes ABSMC's target.
//!
//! The command's `k_desired` / `theta_r_desired` are the planned stiffness and angle at the end of the first
//! piece.

use std::time::Instant;

use cdeoloc::{Bounds, Cdeoloc};
use vsj_protocol::{OptimizerStats, PlantState};

use super::{require_motor_mode, MotorConfig, PlanConfig, TorqueRollout, Tracking};
use crate::policy::{Actuation, Command, ConfigError, Policy, PolicyError, SoftGraspConfig};

/// The motor-torque planning policy.
#[derive(Debug)]
pub struct MotorPlan {
    config: SoftGraspConfig,
    plan: PlanConfig,
    actuation: Actuation,
    rollout: TorqueRollout,
    bounds: Bounds,
    solver: Cdeoloc,
    /// The previous step's best profile, N m (for the shifted anchor).
    last_plan: Option<Vec<f64>>,
}

impl MotorPlan {
    /// Checks the settings it uses (motor mode, model, PD, ABSMC, hold stiffness, `[motor]`) and builds the
    /// policy.
    pub fn new(config: SoftGraspConfig, motor: &MotorConfig) -> Result<Self, ConfigError> {
        require_motor_mode("motor-plan", &config)?;
        let actuation =
            Actuation::new(config.mode, &config.model, config.pd.clone(), &config.absmc)?;
        actuation.check_hold_stiffness(config.hold_stiffness)?;
        motor.validate(actuation.n())?;
        let plan = motor.plan.clone();
        let rollout = TorqueRollout::new(&config.model, plan.rollout.clone())?;
        let bounds = Bounds::uniform(rollout.dim(), -motor.tau_max, motor.tau_max)?;
        let solver = Cdeoloc::new(plan.optimizer.clone(), &bounds)?;
        Ok(Self {
            config,
            plan,
            actuation,
            rollout,
            bounds,
            solver,
            last_plan: None,
        })
    }

    /// The rollout the plan is scored on.
    pub fn rollout(&self) -> &TorqueRollout {
        &self.rollout
    }

    /// The candidates scored beside CDEOLOC's answer when `anchors` is on: the constant profiles
    /// `+tau_max`, `-tau_max` and 0, and the previous plan shifted by one control step of `dt` (s).
    fn anchors(&self, dt: f64) -> Vec<Vec<f64>> {
        let dim = self.rollout.dim();
        let hi = self.bounds.hi()[0];
        let mut anchors = vec![vec![hi; dim], vec![-hi; dim], vec![0.0; dim]];
        if let Some(last) = &self.last_plan {
            let cfg = self.rollout.config();
            let piece_s = cfg.horizon_s / f64::from(cfg.pieces);
            let pieces = cfg.pieces as usize;
            let shift = (dt / piece_s).floor() as usize;
            let shifted = (0..dim)
                .map(|j| {
                    let (motor, piece) = (j / pieces, j % pieces);
                    last[motor * pieces + (piece + shift).min(pieces - 1)]
                })
                .collect();
            anchors.push(shifted);
        }
        anchors
    }

    /// The best profile for the measured state, and the solve's statistics.
    fn solve(
        &mut self,
        dt: f64,
        measured: &PlantState,
    ) -> Result<(Vec<f64>, OptimizerStats), PolicyError> {
        self.rollout.set_state(measured)?;
        let started = Instant::now();
        let rollout = &self.rollout;
        let solution = self
            .solver
            .solve(&|profile: &[f64]| rollout.cost(profile), &self.bounds);
        let (mut best, mut fitness, mut evaluations) =
            (solution.best, solution.fitness, solution.evaluations);
        if self.plan.anchors {
            for anchor in self.anchors(dt) {
                let cost = self.rollout.cost(&anchor);
                evaluations += 1;
                if cost < fitness {
                    (best, fitness) = (anchor, cost);
                }
            }
        }
        let stats = OptimizerStats {
            fitness,
            generations: solution.generations,
            evaluations,
            solve_us: u32::try_from(started.elapsed().as_micros()).unwrap_or(u32::MAX),
        };
        Ok((best, stats))
    }
}

impl Policy for MotorPlan {
    fn reset(&mut self) {
        self.actuation.reset();
        self.last_plan = None;
        // A fresh solver (same seed); the settings and the box were accepted at construction.
        if let Ok(solver) = Cdeoloc::new(self.plan.optimizer.clone(), &self.bounds) {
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
        let n = self.actuation.n();
        let (tau_d, brake) = self.actuation.main_motors(contact, measured);
        let active = self.actuation.braked && (self.config.optimize_during_contact || !contact);
        if !active {
            let hold = vec![self.config.hold_stiffness; n];
            let (tau_r, k_cmd, theta_r_desired) = self.actuation.stiffness(dt, &hold, measured)?;
            return Ok(Command {
                tau_d,
                brake,
                tau_r,
                k_cmd,
                k_desired: hold,
                theta_r_desired,
                stats: None,
            });
        }
        let (best, stats) = self.solve(dt, measured)?;
        let cfg = self.rollout.config();
        let pieces = cfg.pieces as usize;
        let first_piece_s = cfg.horizon_s / f64::from(cfg.pieces);
        let end = self
            .rollout
            .simulate(&best, first_piece_s, |_, _| {})
            .expect("the profile has the rollout's length");
        let lay = self.rollout.model().layout;
        let map = &self.actuation.map;
        let theta_planned: Vec<f64> = (0..n).map(|i| end[lay.theta_r(i)]).collect();
        let k_planned: Vec<f64> = theta_planned
            .iter()
            .map(|&th| map.clamp(map.stiffness(th)))
            .collect();
        let first: Vec<f64> = (0..n).map(|i| best[i * pieces]).collect();
        self.last_plan = Some(best);
        let tau_r = match self.plan.tracking {
            Tracking::Torque => first,
            Tracking::Absmc => self.actuation.stiffness(dt, &k_planned, measured)?.0,
        };
        Ok(Command {
            tau_d,
            brake,
            tau_r,
            k_cmd: k_planned.clone(),
            k_desired: k_planned,
            theta_r_desired: theta_planned,
            stats: Some(stats),
        })
    }
}
