//! A ball dropped onto the ground, `h'' = -g`, bouncing with `v+ = -e v-` (FMI 2.0,
//! `canGetAndSetFMUstate="false"`, no inputs).
//!
//! The flight between impacts is integrated exactly, and each impact is an event located exactly
//! inside the internal step (the root of the flight parabola), so heights and bounce times are the
//! closed-form ones. An impact slower than `min_bounce_speed` ends the bouncing: the ball rests.

use crate::{Causality::*, FmiVersion, Info, Model, Type, Value, Variability::*, Variable};

/// Value reference of the parameter `gravity`: the gravitational acceleration g, m/s^2 (Real).
pub const GRAVITY: u32 = 0;
/// Value reference of the parameter `restitution`: the coefficient of restitution e, in [0, 1)
/// (Real).
pub const RESTITUTION: u32 = 1;
/// Value reference of the parameter `h0`: the drop height, m (Real).
pub const H0: u32 = 2;
/// Value reference of the parameter `min_bounce_speed`: the rebound speed below which the ball
/// rests, m/s (Real).
pub const MIN_BOUNCE_SPEED: u32 = 3;
/// Value reference of the output `height`: the height above the ground, m (Real).
pub const HEIGHT: u32 = 4;
/// Value reference of the output `velocity`: the vertical velocity, up positive, m/s (Real).
pub const VELOCITY: u32 = 5;
/// Value reference of the output `bounces`: the impacts so far (Integer).
pub const BOUNCES: u32 = 6;
/// Value reference of the output `resting`: whether the ball has stopped bouncing (Boolean).
pub const RESTING: u32 = 7;

/// The bouncing ball's parameters and state.
#[derive(Clone, Debug)]
pub struct BouncingBall {
    /// m/s^2
    gravity: f64,
    restitution: f64,
    /// m
    h0: f64,
    /// m/s
    min_bounce_speed: f64,
    /// m
    h: f64,
    /// m/s
    v: f64,
    bounces: i32,
    resting: bool,
}

impl BouncingBall {
    /// Time until the flight parabola h + v t - g t^2 / 2 reaches the ground (its positive root).
    fn time_to_impact(&self) -> f64 {
        let g = self.gravity;
        // the root (v + sqrt(v^2 + 2 g h)) / g, written without cancellation for v < 0
        let root = (self.v * self.v + 2.0 * g * self.h).sqrt();
        if self.v >= 0.0 {
            (self.v + root) / g
        } else {
            2.0 * self.h / (root - self.v)
        }
    }
}

impl Model for BouncingBall {
    const INFO: Info = Info {
        identifier: "bouncing_ball",
        description: "Ball dropped from h0 under gravity, bouncing with restitution e; exact \
                      flights and impact events at internal steps of 1 ms",
        version: FmiVersion::V2,
        token: "{8d2e4c1a-6b3f-4e9d-a7c0-2f5e9b1a4d36}",
        can_get_and_set_state: Some(false),
        internal_step: 1e-3,
        enumerations: &[],
        default_experiment: (0.0, 3.0, 0.01),
    };

    fn variables() -> &'static [Variable] {
        &[
            Variable {
                name: "gravity",
                vr: GRAVITY,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(9.81)),
                description: "Gravitational acceleration g (m/s2), > 0",
                declared_type: None,
            },
            Variable {
                name: "restitution",
                vr: RESTITUTION,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(0.7)),
                description: "Coefficient of restitution e, in [0, 1)",
                declared_type: None,
            },
            Variable {
                name: "h0",
                vr: H0,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(1.0)),
                description: "Drop height (m), >= 0",
                declared_type: None,
            },
            Variable {
                name: "min_bounce_speed",
                vr: MIN_BOUNCE_SPEED,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(0.1)),
                description: "Rebound speed below which the ball rests (m/s), > 0",
                declared_type: None,
            },
            Variable {
                name: "height",
                vr: HEIGHT,
                causality: Output,
                variability: Continuous,
                ty: Type::Float64,
                start: None,
                description: "Height above the ground (m)",
                declared_type: None,
            },
            Variable {
                name: "velocity",
                vr: VELOCITY,
                causality: Output,
                variability: Continuous,
                ty: Type::Float64,
                start: None,
                description: "Vertical velocity, up positive (m/s)",
                declared_type: None,
            },
            Variable {
                name: "bounces",
                vr: BOUNCES,
                causality: Output,
                variability: Discrete,
                ty: Type::Int32,
                start: None,
                description: "Impacts so far",
                declared_type: None,
            },
            Variable {
                name: "resting",
                vr: RESTING,
                causality: Output,
                variability: Discrete,
                ty: Type::Boolean,
                start: None,
                description: "The ball has stopped bouncing",
                declared_type: None,
            },
        ]
    }

    fn new() -> Self {
        Self {
            gravity: 9.81,
            restitution: 0.7,
            h0: 1.0,
            min_bounce_speed: 0.1,
            h: 1.0,
            v: 0.0,
            bounces: 0,
            resting: false,
        }
    }

    fn get(&self, vr: u32) -> Option<Value> {
        Some(match vr {
            GRAVITY => Value::Float64(self.gravity),
            RESTITUTION => Value::Float64(self.restitution),
            H0 => Value::Float64(self.h0),
            MIN_BOUNCE_SPEED => Value::Float64(self.min_bounce_speed),
            HEIGHT => Value::Float64(self.h),
            VELOCITY => Value::Float64(self.v),
            BOUNCES => Value::Int32(self.bounces),
            RESTING => Value::Boolean(self.resting),
            _ => return None,
        })
    }

    fn set(&mut self, vr: u32, value: Value) -> Result<(), String> {
        let Value::Float64(x) = value else {
            return Err(format!("vr {vr} takes a Float64"));
        };
        if !x.is_finite() {
            return Err(format!("vr {vr}: {x} is not finite"));
        }
        match vr {
            GRAVITY => self.gravity = x,
            RESTITUTION => self.restitution = x,
            H0 => self.h0 = x,
            MIN_BOUNCE_SPEED => self.min_bounce_speed = x,
            _ => return Err(format!("vr {vr} cannot be set")),
        }
        Ok(())
    }

    fn initialize(&mut self) -> Result<(), String> {
        if self.gravity <= 0.0 {
            return Err(format!("gravity must be > 0, got {}", self.gravity));
        }
        if !(0.0..1.0).contains(&self.restitution) {
            return Err(format!(
                "restitution must lie in [0, 1), got {}",
                self.restitution
            ));
        }
        if self.h0 < 0.0 {
            return Err(format!("h0 must be >= 0, got {}", self.h0));
        }
        if self.min_bounce_speed <= 0.0 {
            return Err(format!(
                "min_bounce_speed must be > 0, got {}",
                self.min_bounce_speed
            ));
        }
        self.h = self.h0;
        self.v = 0.0;
        self.bounces = 0;
        self.resting = false;
        Ok(())
    }

    fn advance(&mut self, dt: f64) {
        let g = self.gravity;
        let mut left = dt;
        while !self.resting {
            let impact = self.time_to_impact();
            if impact > left {
                self.h += (self.v - 0.5 * g * left) * left;
                self.v -= g * left;
                // rounding may dip a hair below the ground just before an impact
                self.h = self.h.max(0.0);
                return;
            }
            // the event: the ground is reached inside this step
            left -= impact;
            let v_impact = self.v - g * impact;
            self.h = 0.0;
            self.bounces = self.bounces.saturating_add(1);
            let rebound = -self.restitution * v_impact;
            if rebound < self.min_bounce_speed {
                self.v = 0.0;
                self.resting = true;
            } else {
                self.v = rebound;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table_checks;

    /// The bounce times of the closed form: t1 = sqrt(2 h0 / g), then flights of 2 e^n v1 / g.
    fn bounce_times() -> Vec<f64> {
        let (g, e, h0, v_min) = (9.81_f64, 0.7_f64, 1.0_f64, 0.1);
        let v1 = (2.0 * g * h0).sqrt();
        let mut times = vec![(2.0 * h0 / g).sqrt()];
        let mut speed = e * v1;
        while speed >= v_min {
            times.push(times.last().unwrap() + 2.0 * speed / g);
            speed *= e;
        }
        times
    }

    #[test]
    fn the_table_is_consistent() {
        table_checks::check::<BouncingBall>();
    }

    #[test]
    fn bounces_come_at_the_closed_form_times_and_then_the_ball_rests() {
        let times = bounce_times();
        assert_eq!(times.len(), 11, "e^n v1 >= 0.1 m/s for n < 11");
        let mut ball = BouncingBall::new();
        ball.initialize().unwrap();
        let dt = 1e-3;
        for k in 1..=3000 {
            ball.advance(dt);
            let t = k as f64 * dt;
            let expected = times.iter().filter(|&&b| b <= t).count() as i32;
            assert_eq!(ball.get(BOUNCES), Some(Value::Int32(expected)), "t = {t}");
            assert_eq!(
                ball.get(RESTING),
                Some(Value::Boolean(expected == 11)),
                "t = {t}"
            );
        }
    }

    #[test]
    fn the_height_follows_the_flight_parabolas() {
        let (g, e) = (9.81_f64, 0.7_f64);
        let times = bounce_times();
        let hs = table_checks::trajectory(BouncingBall::new(), HEIGHT, 0.01, 300);
        for (i, h) in hs.iter().enumerate() {
            let t = i as f64 * 0.01;
            let expected = match times.iter().rposition(|&b| b <= t) {
                None => 1.0 - 0.5 * g * t * t,
                Some(n) if n + 1 == times.len() => 0.0,
                Some(n) => {
                    let v = e.powi(n as i32 + 1) * (2.0 * g).sqrt();
                    let tau = t - times[n];
                    v * tau - 0.5 * g * tau * tau
                }
            };
            assert!((h - expected).abs() < 1e-12, "t = {t}: {h} vs {expected}");
            assert!(*h >= 0.0);
        }
    }

    #[test]
    fn energy_drops_by_e_squared_at_each_bounce() {
        let mut ball = BouncingBall::new();
        ball.initialize().unwrap();
        let energy = |b: &BouncingBall| 0.5 * b.v * b.v + b.gravity * b.h;
        let mut before = energy(&ball);
        let mut seen = 0;
        for _ in 0..3000 {
            ball.advance(1e-3);
            if ball.bounces != seen && !ball.resting {
                seen = ball.bounces;
                let after = energy(&ball);
                assert!((after / before - 0.49).abs() < 1e-9, "bounce {seen}");
                before = after;
            }
        }
    }

    #[test]
    fn bad_parameters_are_refused_at_initialization() {
        for (vr, x) in [
            (GRAVITY, 0.0),
            (RESTITUTION, 1.0),
            (H0, -1.0),
            (MIN_BOUNCE_SPEED, 0.0),
        ] {
            let mut ball = BouncingBall::new();
            ball.set(vr, Value::Float64(x)).unwrap();
            assert!(ball.initialize().is_err(), "vr {vr} = {x}");
        }
    }
}
