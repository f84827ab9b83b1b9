//! The stiffness-adjustment motor of one joint (SPEC.md §1): a rotor on the ball screw that moves
//! the lever pivot, `J_r thdd_r + phi_r thd_r = tau_r - tau_R`, between inelastic hard stops at
//! `theta_r = 0` (k_min) and `theta_r = theta_r_max` (k_max).
//!
//! This is the one model of the motor: the plant ([`crate::Model::derivatives`] and
//! [`crate::Model::apply_stops`]), the controller's rollout and its ABSMC test rig all call it.

use crate::params::JointParams;
use crate::stiffness::StiffnessMap;

/// One adjustment motor: its rotor, its damping and the travel between its stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdjustMotor {
    /// Rotor inertia J_r, kg m^2.
    pub jr: f64,
    /// Viscous damping phi_r, N m s/rad.
    pub phir: f64,
    /// The upper stop's angle (the lower stop is 0), rad.
    pub theta_max: f64,
}

impl AdjustMotor {
    /// The motor of `joint` on the screw of `map`.
    pub fn new(joint: &JointParams, map: &StiffnessMap) -> Self {
        Self {
            jr: joint.jr,
            phir: joint.phir,
            theta_max: map.theta_r_max(),
        }
    }

    /// Net torque on the rotor, `tau - tau_R - phi_r thd`, N m, for the motor torque `tau` (N m),
    /// the resistance torque `tau_resist` (N m) and the speed `theta_dot` (rad/s).
    pub fn net_torque(&self, theta_dot: f64, tau: f64, tau_resist: f64) -> f64 {
        tau - tau_resist - self.phir * theta_dot
    }

    /// Whether a stop holds the motor: it is on (or past) a stop, not moving away from it, and the
    /// net torque `net` (N m) pushes it outward (SPEC.md §2 "stops").
    pub fn held_by_stop(&self, theta: f64, theta_dot: f64, net: f64) -> bool {
        let on_low = theta <= 0.0 && theta_dot <= 0.0 && net <= 0.0;
        let on_high = theta >= self.theta_max && theta_dot >= 0.0 && net >= 0.0;
        on_low || on_high
    }

    /// The motor's equation of motion: `(dtheta/dt, dtheta_dot/dt)` in (rad/s, rad/s^2) at angle
    /// `theta` (rad) and speed `theta_dot` (rad/s) under the torque `tau` and the resistance
    /// `tau_resist` (N m); at rest while a stop holds it.
    pub fn derivative(&self, theta: f64, theta_dot: f64, tau: f64, tau_resist: f64) -> (f64, f64) {
        let net = self.net_torque(theta_dot, tau, tau_resist);
        if self.held_by_stop(theta, theta_dot, net) {
            (0.0, 0.0)
        } else {
            (theta_dot, net / self.jr)
        }
    }

    /// The inelastic stop: a motor past a stop, or on it and moving outward, is put on the stop
    /// at rest (its rotor's kinetic energy `0.5 J_r theta_dot^2` is lost). Returns true when it
    /// changed `theta` (rad) or `theta_dot` (rad/s).
    pub fn apply_stop(&self, theta: &mut f64, theta_dot: &mut f64) -> bool {
        if *theta < 0.0 || (*theta == 0.0 && *theta_dot < 0.0) {
            (*theta, *theta_dot) = (0.0, 0.0);
            true
        } else if *theta > self.theta_max || (*theta == self.theta_max && *theta_dot > 0.0) {
            (*theta, *theta_dot) = (self.theta_max, 0.0);
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn motor() -> AdjustMotor {
        let params = Params::default();
        AdjustMotor::new(&params.joints[0], &StiffnessMap::new(&params.vsj))
    }

    #[test]
    fn free_motion_is_the_torque_balance() {
        let m = motor();
        let (dtheta, dspeed) = m.derivative(5.0, 2.0, 3.0, 0.4);
        assert_eq!(dtheta, 2.0);
        assert_eq!(dspeed, (3.0 - 0.4 - m.phir * 2.0) / m.jr);
    }

    #[test]
    fn a_stop_holds_while_pushed_outward_and_releases_when_pushed_inward() {
        let m = motor();
        assert_eq!(m.derivative(0.0, 0.0, -1.0, 0.2), (0.0, 0.0));
        assert_eq!(m.derivative(0.0, 0.0, 1.0, 0.2), (0.0, 0.8 / m.jr));
        assert_eq!(m.derivative(m.theta_max, 0.0, 2.0, 0.5), (0.0, 0.0));
        assert!(m.derivative(m.theta_max, 0.0, -2.0, 0.5).1 < 0.0);
    }

    #[test]
    fn the_stop_is_inelastic() {
        let m = motor();
        for (theta, speed, expected) in [
            (-0.01, -2.0, (0.0, 0.0)),
            (-0.01, 0.5, (0.0, 0.0)),
            (0.0, -1.0, (0.0, 0.0)),
            (m.theta_max + 0.1, 3.0, (m.theta_max, 0.0)),
            (m.theta_max, 1.0, (m.theta_max, 0.0)),
        ] {
            let (mut th, mut thd) = (theta, speed);
            assert!(m.apply_stop(&mut th, &mut thd));
            assert_eq!((th, thd), expected, "from ({theta}, {speed})");
        }
        let (mut th, mut thd) = (0.0, 1.0);
        assert!(!m.apply_stop(&mut th, &mut thd), "leaving the stop is free");
        assert_eq!((th, thd), (0.0, 1.0));
    }
}
