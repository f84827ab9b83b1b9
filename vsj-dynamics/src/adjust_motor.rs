//! The stiffness-adjustment motor of one joint (SPEC.md §1): a rotor on the ball screw that moves
//! the lever pivot, `J_r thdd_r + phi_r thd_r = tau_r - tau_R`, between inelastic hard stops at
//! `theta_r = 0` (k_min) and `theta_r = theta_r_max` (k_max), with its torque saturated at its
//! peak.
//!
//! Each motor is in a discrete [`MotorMode`]: free, or resting on one of its stops. The mode
//! changes only at instants (SPEC.md §2 "stops"): the motor *arrives* when its angle reaches a stop
//! (it is put on the stop at rest, and its rotor's kinetic energy `0.5 J_r thd^2` is lost), and
//! *departs* when the net torque at rest turns inward. The plant locates these instants as events
//! of its integrator ([`AdjustMotor::event_functions`]); a fixed-step user (the controller's ABSMC
//! rig) applies [`AdjustMotor::settle`] after each step.
//!
//! This is the one model of the motor: the plant ([`crate::Model::derivatives`] and
//! [`crate::Plant`]), the controller's rollout and its ABSMC test rig all call it.

use crate::params::JointParams;
use crate::stiffness::StiffnessMap;
use serde::{Deserialize, Serialize};

/// The discrete state of one adjustment motor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum MotorMode {
    /// Between the stops: the equation of motion holds.
    #[default]
    Free,
    /// At rest on the lower stop, `theta_r = 0` (k_min), pushed outward.
    OnLowStop,
    /// At rest on the upper stop, `theta_r = theta_r_max` (k_max), pushed outward.
    OnHighStop,
}

/// What [`AdjustMotor::settle`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transition {
    /// The motor reached a stop and was put on it at rest; `theta_dot` is its speed just before,
    /// rad/s (the rotor's kinetic energy `0.5 J_r theta_dot^2` is lost).
    Arrival {
        /// The stop it reached.
        mode: MotorMode,
        /// Its speed just before, rad/s.
        theta_dot: f64,
    },
    /// The net torque at rest turned inward: the motor leaves the stop it rested on.
    Departure {
        /// The stop it left.
        mode: MotorMode,
    },
}

/// One adjustment motor: its rotor, its damping, its peak torque and the travel between its stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdjustMotor {
    /// Rotor inertia J_r, kg m^2.
    pub jr: f64,
    /// Viscous damping phi_r, N m s/rad.
    pub phir: f64,
    /// Peak torque: the commanded torque is saturated at +- this, N m.
    pub tau_max: f64,
    /// The upper stop's angle (the lower stop is 0), rad.
    pub theta_max: f64,
}

impl AdjustMotor {
    /// The motor of `joint` on the screw of `map`.
    pub fn new(joint: &JointParams, map: &StiffnessMap) -> Self {
        Self {
            jr: joint.jr,
            phir: joint.phir,
            tau_max: joint.tau_r_max,
            theta_max: map.theta_r_max(),
        }
    }

    /// The torque the motor delivers for the command `tau` (N m): `tau` saturated at the peak.
    pub fn saturate(&self, tau: f64) -> f64 {
        tau.clamp(-self.tau_max, self.tau_max)
    }

    /// Net torque on the rotor, `tau - tau_R - phi_r thd`, N m, for the motor torque `tau` (N m),
    /// the resistance torque `tau_resist` (N m) and the speed `theta_dot` (rad/s).
    pub fn net_torque(&self, theta_dot: f64, tau: f64, tau_resist: f64) -> f64 {
        tau - tau_resist - self.phir * theta_dot
    }

    /// The angle of the stop `mode` rests on (rad); `None` when free.
    pub fn stop_angle(&self, mode: MotorMode) -> Option<f64> {
        match mode {
            MotorMode::Free => None,
            MotorMode::OnLowStop => Some(0.0),
            MotorMode::OnHighStop => Some(self.theta_max),
        }
    }

    /// The motor's equation of motion in `mode`: `(dtheta/dt, dtheta_dot/dt)` in (rad/s, rad/s^2)
    /// at the speed `theta_dot` (rad/s) under the torque `tau` and the resistance `tau_resist`
    /// (N m); at rest on a stop.
    pub fn derivative(
        &self,
        mode: MotorMode,
        theta_dot: f64,
        tau: f64,
        tau_resist: f64,
    ) -> (f64, f64) {
        match mode {
            MotorMode::Free => (
                theta_dot,
                self.net_torque(theta_dot, tau, tau_resist) / self.jr,
            ),
            MotorMode::OnLowStop | MotorMode::OnHighStop => (0.0, 0.0),
        }
    }

    /// The two event functions of the motor in `mode`, each >= 0 while the mode holds; the first
    /// watches the lower stop, the second the upper one. Free: the distances to the stops, rad.
    /// On a stop: the net torque at rest pushing outward, N m (`rest_torque` is `tau - tau_R` at
    /// that stop), and the other function a constant 1.
    pub fn event_functions(&self, mode: MotorMode, theta: f64, rest_torque: f64) -> [f64; 2] {
        match mode {
            MotorMode::Free => [theta, self.theta_max - theta],
            MotorMode::OnLowStop => [-rest_torque, 1.0],
            MotorMode::OnHighStop => [1.0, rest_torque],
        }
    }

    /// The rule at an instant (an event, or the start or end of a step): a free motor that
    /// reached a stop (on or past it, not moving inward) is put on it at rest; a motor on a stop
    /// leaves it when the net torque at rest turns inward (`rest_torque(theta)` gives
    /// `tau - tau_R`, N m, at the angle `theta`). Returns the transitions made, at most an
    /// arrival and then a departure (when the torque pushes inward at the arrival).
    pub fn settle(
        &self,
        mode: &mut MotorMode,
        theta: &mut f64,
        theta_dot: &mut f64,
        rest_torque: impl Fn(f64) -> f64,
    ) -> [Option<Transition>; 2] {
        let mut done = [None, None];
        if *mode == MotorMode::Free {
            let arrived = if *theta < 0.0 || (*theta == 0.0 && *theta_dot <= 0.0) {
                Some(MotorMode::OnLowStop)
            } else if *theta > self.theta_max || (*theta == self.theta_max && *theta_dot >= 0.0) {
                Some(MotorMode::OnHighStop)
            } else {
                None
            };
            if let Some(stop) = arrived {
                done[0] = (*theta_dot != 0.0 || self.stop_angle(stop) != Some(*theta)).then_some(
                    Transition::Arrival {
                        mode: stop,
                        theta_dot: *theta_dot,
                    },
                );
                *mode = stop;
                *theta = self.stop_angle(stop).expect("a stop");
                *theta_dot = 0.0;
            }
        }
        let inward = match *mode {
            MotorMode::Free => false,
            MotorMode::OnLowStop => rest_torque(0.0) > 0.0,
            MotorMode::OnHighStop => rest_torque(self.theta_max) < 0.0,
        };
        if inward {
            // A motor that arrived and leaves at once was not resting: report the arrival only
            // when it really moved onto the stop.
            done[1] = done[0]
                .is_none()
                .then_some(Transition::Departure { mode: *mode });
            *mode = MotorMode::Free;
        }
        done
    }

    /// The event `which` (0: lower stop, 1: upper stop) of [`Self::event_functions`] fired:
    /// applies the transition it stands for (an arrival puts the motor on that stop at rest, a
    /// departure frees it) and then [`Self::settle`].
    pub fn on_event(
        &self,
        which: usize,
        mode: &mut MotorMode,
        theta: &mut f64,
        theta_dot: &mut f64,
        rest_torque: impl Fn(f64) -> f64,
    ) -> [Option<Transition>; 2] {
        if *mode == MotorMode::Free {
            let stop = if which == 0 {
                MotorMode::OnLowStop
            } else {
                MotorMode::OnHighStop
            };
            let before = *theta_dot;
            *theta = self.stop_angle(stop).expect("a stop");
            *theta_dot = 0.0;
            *mode = stop;
            // Arrived against an inward torque, it stops (inelastic) and leaves at once.
            self.settle(mode, theta, theta_dot, rest_torque);
            [
                Some(Transition::Arrival {
                    mode: stop,
                    theta_dot: before,
                }),
                None,
            ]
        } else {
            let left = *mode;
            *mode = MotorMode::Free;
            [Some(Transition::Departure { mode: left }), None]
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
    fn free_motion_is_the_torque_balance_and_a_stop_holds_at_rest() {
        let m = motor();
        let (dtheta, dspeed) = m.derivative(MotorMode::Free, 2.0, 3.0, 0.4);
        assert_eq!(dtheta, 2.0);
        assert_eq!(dspeed, (3.0 - 0.4 - m.phir * 2.0) / m.jr);
        assert_eq!(
            m.derivative(MotorMode::OnLowStop, 0.0, -5.0, 0.4),
            (0.0, 0.0)
        );
        assert_eq!(
            m.derivative(MotorMode::OnHighStop, 0.0, 5.0, 0.4),
            (0.0, 0.0)
        );
    }

    #[test]
    fn torque_is_saturated_at_the_peak() {
        let m = AdjustMotor {
            tau_max: 20.0,
            ..motor()
        };
        assert_eq!(m.saturate(35.0), 20.0);
        assert_eq!(m.saturate(-35.0), -20.0);
        assert_eq!(m.saturate(7.5), 7.5);
    }

    #[test]
    fn arrival_is_inelastic_and_departure_follows_the_net_torque() {
        let m = motor();
        // Arriving at the lower stop while pushed outward: on the stop at rest.
        let (mut mode, mut th, mut thd) = (MotorMode::Free, -1e-3, -2.0);
        let done = m.settle(&mut mode, &mut th, &mut thd, |_| -0.5);
        assert_eq!((mode, th, thd), (MotorMode::OnLowStop, 0.0, 0.0));
        assert_eq!(
            done[0],
            Some(Transition::Arrival {
                mode: MotorMode::OnLowStop,
                theta_dot: -2.0
            })
        );
        // Held while the net torque at rest pushes outward (or is zero)...
        assert_eq!(
            m.settle(&mut mode, &mut th, &mut thd, |_| 0.0),
            [None, None]
        );
        assert_eq!(mode, MotorMode::OnLowStop);
        // ...and free once it turns inward.
        let done = m.settle(&mut mode, &mut th, &mut thd, |_| 0.1);
        assert_eq!((mode, th, thd), (MotorMode::Free, 0.0, 0.0));
        assert_eq!(
            done[1],
            Some(Transition::Departure {
                mode: MotorMode::OnLowStop
            })
        );
        // The upper stop, the other way round.
        let (mut mode, mut th, mut thd) = (MotorMode::Free, m.theta_max, 1.5);
        m.settle(&mut mode, &mut th, &mut thd, |_| 2.0);
        assert_eq!((mode, th, thd), (MotorMode::OnHighStop, m.theta_max, 0.0));
        m.settle(&mut mode, &mut th, &mut thd, |_| -2.0);
        assert_eq!(mode, MotorMode::Free);
        // A free motor between the stops is left alone.
        let (mut mode, mut th, mut thd) = (MotorMode::Free, 3.0, -1.0);
        assert_eq!(
            m.settle(&mut mode, &mut th, &mut thd, |_| -9.0),
            [None, None]
        );
        assert_eq!((mode, th, thd), (MotorMode::Free, 3.0, -1.0));
    }

    #[test]
    fn event_functions_are_positive_while_the_mode_holds() {
        let m = motor();
        assert_eq!(
            m.event_functions(MotorMode::Free, 2.0, 0.0),
            [2.0, m.theta_max - 2.0]
        );
        assert_eq!(
            m.event_functions(MotorMode::OnLowStop, 0.0, -0.3),
            [0.3, 1.0]
        );
        assert_eq!(
            m.event_functions(MotorMode::OnHighStop, m.theta_max, 0.3),
            [1.0, 0.3]
        );
        // The event frees a resting motor, or stops a free one.
        let (mut mode, mut th, mut thd) = (MotorMode::Free, 1e-4, -1.0);
        let done = m.on_event(0, &mut mode, &mut th, &mut thd, |_| -1.0);
        assert_eq!((mode, th, thd), (MotorMode::OnLowStop, 0.0, 0.0));
        assert!(matches!(done[0], Some(Transition::Arrival { .. })));
        let done = m.on_event(0, &mut mode, &mut th, &mut thd, |_| 1.0);
        assert_eq!(mode, MotorMode::Free);
        assert!(matches!(done[0], Some(Transition::Departure { .. })));
    }
}
