//! `softest`: the "just soften" reference of motor mode. After the contact, ABSMC drives every adjustment
//! motor to `theta_r = 0` (k_min, the softest stiffness the mechanism reaches) and holds it there; before
//! it, the joints are held at `soft_grasp.hold_stiffness` as the fixed baseline holds them.

use vsj_protocol::PlantState;

use super::require_motor_mode;
use crate::policy::{Actuation, Command, ConfigError, Policy, PolicyError, SoftGraspConfig};

/// The softest-stiffness policy.
#[derive(Clone, Debug)]
pub struct Softest {
    config: SoftGraspConfig,
    actuation: Actuation,
}

impl Softest {
    /// Checks the settings it uses (motor mode, model, PD, ABSMC, hold stiffness) and builds the policy.
    pub fn new(config: SoftGraspConfig) -> Result<Self, ConfigError> {
        require_motor_mode("softest", &config)?;
        let actuation =
            Actuation::new(config.mode, &config.model, config.pd.clone(), &config.absmc)?;
        actuation.check_hold_stiffness(config.hold_stiffness)?;
        Ok(Self { config, actuation })
    }
}

impl Policy for Softest {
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
        let active = self.actuation.braked && (self.config.optimize_during_contact || !contact);
        let k = if active {
            self.actuation.map.k_min()
        } else {
            self.config.hold_stiffness
        };
        let k_desired = vec![k; self.actuation.n()];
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
