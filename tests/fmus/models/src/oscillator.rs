//! A damped mass-spring oscillator, `m x'' + c x' + k x = F` (FMI 2.0, no FMU state).
//!
//! Each internal step applies the exact propagator of the linear system with the force held, so
//! the state at every internal point is the closed-form solution up to rounding. It counts the zero
//! crossings of the position (an Integer output) and says whether the position is above a
//! threshold (a Boolean output), both at the internal points.

use crate::{Causality::*, FmiVersion, Info, Model, Type, Value, Variability::*, Variable};

/// Value reference of the parameter `mass`: m, kg (Real).
pub const MASS: u32 = 0;
/// Value reference of the parameter `damping`: the viscous damping c, N s/m (Real).
pub const DAMPING: u32 = 1;
/// Value reference of the parameter `stiffness`: the spring stiffness k, N/m (Real).
pub const STIFFNESS: u32 = 2;
/// Value reference of the parameter `x0`: the initial position, m (Real).
pub const X0: u32 = 3;
/// Value reference of the parameter `v0`: the initial velocity, m/s (Real).
pub const V0: u32 = 4;
/// Value reference of the parameter `threshold`: the position above which `above` is true, m
/// (Real).
pub const THRESHOLD: u32 = 5;
/// Value reference of the input `force`: the external force F, held over each step, N (Real).
pub const FORCE: u32 = 6;
/// Value reference of the output `position`: x, m (Real).
pub const POSITION: u32 = 7;
/// Value reference of the output `velocity`: x', m/s (Real).
pub const VELOCITY: u32 = 8;
/// Value reference of the output `crossings`: the sign changes of x since the start, seen at the
/// internal steps (Integer).
pub const CROSSINGS: u32 = 9;
/// Value reference of the output `above`: whether x > threshold (Boolean).
pub const ABOVE: u32 = 10;

/// The oscillator's parameters, input and state.
#[derive(Clone, Debug)]
pub struct Oscillator {
    /// kg
    mass: f64,
    /// N s/m
    damping: f64,
    /// N/m
    stiffness: f64,
    /// m
    x0: f64,
    /// m/s
    v0: f64,
    /// m
    threshold: f64,
    /// N
    force: f64,
    /// m
    x: f64,
    /// m/s
    v: f64,
    crossings: i32,
    /// sign of the last nonzero position (0 before there was one)
    last_sign: f64,
    /// the propagator over one full internal step, set by `initialize`
    full_step: Option<Propagator>,
}

/// `exp(A dt)` of `z' = A z`, `z = (x - F/k, v)`, `A = [[0, 1], [-k/m, -c/m]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Propagator {
    dt: f64,
    phi: [[f64; 2]; 2],
}

impl Propagator {
    /// Cayley-Hamilton for a 2x2 matrix: exp(A t) = exp(s t) (C I + S (A - s I)), with
    /// s = tr(A)/2 and q^2 = s^2 - det(A); C, S are cosh(q t), sinh(q t)/q (or cos, sin/|q|, or
    /// 1, t when q = 0).
    fn new(mass: f64, damping: f64, stiffness: f64, dt: f64) -> Self {
        let s = -damping / (2.0 * mass);
        let w2 = stiffness / mass;
        let q2 = s * s - w2;
        let (c, sn) = if q2 > 0.0 {
            let q = q2.sqrt();
            ((q * dt).cosh(), (q * dt).sinh() / q)
        } else if q2 < 0.0 {
            let w = (-q2).sqrt();
            ((w * dt).cos(), (w * dt).sin() / w)
        } else {
            (1.0, dt)
        };
        let e = (s * dt).exp();
        // A - s I = [[-s, 1], [-w2, s]] since -c/m - s = s
        Self {
            dt,
            phi: [[e * (c - s * sn), e * sn], [-e * w2 * sn, e * (c + s * sn)]],
        }
    }
}

impl Oscillator {
    fn note_sign(&mut self) {
        let sign = if self.x > 0.0 {
            1.0
        } else if self.x < 0.0 {
            -1.0
        } else {
            return;
        };
        if self.last_sign != 0.0 && sign != self.last_sign {
            self.crossings = self.crossings.saturating_add(1);
        }
        self.last_sign = sign;
    }
}

impl Model for Oscillator {
    const INFO: Info = Info {
        identifier: "damped_oscillator",
        description: "Damped mass-spring oscillator m x'' + c x' + k x = F, exact propagator at \
                      internal steps of 1 ms; counts the zero crossings of x",
        version: FmiVersion::V2,
        token: "{3f6b2a9e-1c47-4d8a-9e25-7a0c5b1d8e43}",
        can_get_and_set_state: None,
        internal_step: 1e-3,
        enumerations: &[],
        default_experiment: (0.0, 10.0, 0.01),
    };

    fn variables() -> &'static [Variable] {
        &[
            Variable {
                name: "mass",
                vr: MASS,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(1.0)),
                description: "Mass m (kg), > 0",
                declared_type: None,
            },
            Variable {
                name: "damping",
                vr: DAMPING,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(0.4)),
                description: "Viscous damping c (N s/m), >= 0",
                declared_type: None,
            },
            Variable {
                name: "stiffness",
                vr: STIFFNESS,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(4.0)),
                description: "Spring stiffness k (N/m), > 0",
                declared_type: None,
            },
            Variable {
                name: "x0",
                vr: X0,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(1.0)),
                description: "Initial position (m)",
                declared_type: None,
            },
            Variable {
                name: "v0",
                vr: V0,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(0.0)),
                description: "Initial velocity (m/s)",
                declared_type: None,
            },
            Variable {
                name: "threshold",
                vr: THRESHOLD,
                causality: Parameter,
                variability: Tunable,
                ty: Type::Float64,
                start: Some(Value::Float64(0.5)),
                description: "Position above which `above` is true (m)",
                declared_type: None,
            },
            Variable {
                name: "force",
                vr: FORCE,
                causality: Input,
                variability: Continuous,
                ty: Type::Float64,
                start: Some(Value::Float64(0.0)),
                description: "External force F, held over each step (N)",
                declared_type: None,
            },
            Variable {
                name: "position",
                vr: POSITION,
                causality: Output,
                variability: Continuous,
                ty: Type::Float64,
                start: None,
                description: "Position x (m)",
                declared_type: None,
            },
            Variable {
                name: "velocity",
                vr: VELOCITY,
                causality: Output,
                variability: Continuous,
                ty: Type::Float64,
                start: None,
                description: "Velocity x' (m/s)",
                declared_type: None,
            },
            Variable {
                name: "crossings",
                vr: CROSSINGS,
                causality: Output,
                variability: Discrete,
                ty: Type::Int32,
                start: None,
                description: "Sign changes of x since the start, seen at the internal steps",
                declared_type: None,
            },
            Variable {
                name: "above",
                vr: ABOVE,
                causality: Output,
                variability: Discrete,
                ty: Type::Boolean,
                start: None,
                description: "x > threshold",
                declared_type: None,
            },
        ]
    }

    fn new() -> Self {
        Self {
            mass: 1.0,
            damping: 0.4,
            stiffness: 4.0,
            x0: 1.0,
            v0: 0.0,
            threshold: 0.5,
            force: 0.0,
            x: 1.0,
            v: 0.0,
            crossings: 0,
            last_sign: 0.0,
            full_step: None,
        }
    }

    fn get(&self, vr: u32) -> Option<Value> {
        Some(match vr {
            MASS => Value::Float64(self.mass),
            DAMPING => Value::Float64(self.damping),
            STIFFNESS => Value::Float64(self.stiffness),
            X0 => Value::Float64(self.x0),
            V0 => Value::Float64(self.v0),
            THRESHOLD => Value::Float64(self.threshold),
            FORCE => Value::Float64(self.force),
            POSITION => Value::Float64(self.x),
            VELOCITY => Value::Float64(self.v),
            CROSSINGS => Value::Int32(self.crossings),
            ABOVE => Value::Boolean(self.x > self.threshold),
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
            MASS => self.mass = x,
            DAMPING => self.damping = x,
            STIFFNESS => self.stiffness = x,
            X0 => self.x0 = x,
            V0 => self.v0 = x,
            THRESHOLD => self.threshold = x,
            FORCE => self.force = x,
            _ => return Err(format!("vr {vr} cannot be set")),
        }
        Ok(())
    }

    fn initialize(&mut self) -> Result<(), String> {
        if self.mass <= 0.0 {
            return Err(format!("mass must be > 0, got {}", self.mass));
        }
        if self.stiffness <= 0.0 {
            return Err(format!("stiffness must be > 0, got {}", self.stiffness));
        }
        if self.damping < 0.0 {
            return Err(format!("damping must be >= 0, got {}", self.damping));
        }
        self.x = self.x0;
        self.v = self.v0;
        self.crossings = 0;
        self.last_sign = 0.0;
        self.note_sign();
        self.full_step = Some(Propagator::new(
            self.mass,
            self.damping,
            self.stiffness,
            Self::INFO.internal_step,
        ));
        Ok(())
    }

    fn advance(&mut self, dt: f64) {
        let p = match self.full_step {
            Some(p) if p.dt == dt => p,
            _ => Propagator::new(self.mass, self.damping, self.stiffness, dt),
        };
        let equilibrium = self.force / self.stiffness;
        let (z0, z1) = (self.x - equilibrium, self.v);
        self.x = equilibrium + p.phi[0][0] * z0 + p.phi[0][1] * z1;
        self.v = p.phi[1][0] * z0 + p.phi[1][1] * z1;
        self.note_sign();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table_checks;

    #[test]
    fn the_table_is_consistent() {
        table_checks::check::<Oscillator>();
    }

    /// The underdamped closed form, x(t) = exp(-z w t) (x0 cos(wd t) + (v0 + z w x0) / wd sin(wd t)).
    fn closed_form(t: f64) -> f64 {
        let (m, c, k, x0, v0) = (1.0_f64, 0.4, 4.0, 1.0, 0.0);
        let w = (k / m).sqrt();
        let zeta = c / (2.0 * (k * m).sqrt());
        let wd = w * (1.0 - zeta * zeta).sqrt();
        (-zeta * w * t).exp() * (x0 * (wd * t).cos() + (v0 + zeta * w * x0) / wd * (wd * t).sin())
    }

    #[test]
    fn the_position_is_the_closed_form_solution() {
        let xs = table_checks::trajectory(Oscillator::new(), POSITION, 0.01, 1000);
        for (i, x) in xs.iter().enumerate() {
            let t = i as f64 * 0.01;
            assert!(
                (x - closed_form(t)).abs() < 1e-12,
                "t = {t}: {x} vs {}",
                closed_form(t)
            );
        }
    }

    #[test]
    fn the_propagator_covers_all_three_damping_regimes() {
        // over-, critically and under-damped: each propagator is the flow, so composing two half
        // steps gives the full step, and for k = m = 1, c = 2 (critical) x(t) = (1 + t) exp(-t).
        for c in [5.0, 2.0, 0.5] {
            let full = Propagator::new(1.0, c, 1.0, 0.2);
            let half = Propagator::new(1.0, c, 1.0, 0.1);
            for i in 0..2 {
                for j in 0..2 {
                    let composed: f64 = (0..2).map(|l| half.phi[i][l] * half.phi[l][j]).sum();
                    assert!((composed - full.phi[i][j]).abs() < 1e-14, "c = {c}");
                }
            }
        }
        let mut model = Oscillator::new();
        for (vr, x) in [(MASS, 1.0), (DAMPING, 2.0), (STIFFNESS, 1.0)] {
            model.set(vr, Value::Float64(x)).unwrap();
        }
        let xs = table_checks::trajectory(model, POSITION, 0.01, 300);
        for (i, x) in xs.iter().enumerate() {
            let t = i as f64 * 0.01;
            assert!((x - (1.0 + t) * (-t).exp()).abs() < 1e-13, "t = {t}");
        }
    }

    #[test]
    fn a_held_force_moves_the_equilibrium() {
        let mut model = Oscillator::new();
        model.set(FORCE, Value::Float64(2.0)).unwrap();
        let xs = table_checks::trajectory(model, POSITION, 0.1, 600);
        assert!((xs.last().unwrap() - 0.5).abs() < 1e-4, "F / k = 0.5");
    }

    #[test]
    fn crossings_match_the_zeros_of_the_closed_form() {
        let mut model = Oscillator::new();
        model.initialize().unwrap();
        // zeros of exp(-s t) A cos(wd t - phi): wd t = phi + pi/2 + n pi, tan(phi) = z w / wd
        let (w, zeta) = (2.0_f64, 0.1_f64);
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let phi = (zeta * w / wd).atan();
        for k in 1..=10_000 {
            model.advance(1e-3);
            let t = k as f64 * 1e-3;
            let zeros =
                ((wd * t - phi - std::f64::consts::FRAC_PI_2) / std::f64::consts::PI).floor() + 1.0;
            let Some(Value::Int32(n)) = model.get(CROSSINGS) else {
                unreachable!()
            };
            assert_eq!(n as f64, zeros.max(0.0), "t = {t}");
            let Some(Value::Boolean(above)) = model.get(ABOVE) else {
                unreachable!()
            };
            assert_eq!(above, closed_form(t) > 0.5, "t = {t}");
        }
    }

    #[test]
    fn bad_parameters_are_refused_at_initialization() {
        for (vr, x) in [(MASS, 0.0), (STIFFNESS, -1.0), (DAMPING, -0.1)] {
            let mut model = Oscillator::new();
            model.set(vr, Value::Float64(x)).unwrap();
            assert!(model.initialize().is_err(), "vr {vr} = {x}");
        }
        assert!(Oscillator::new()
            .set(MASS, Value::Float64(f64::NAN))
            .is_err());
        assert!(Oscillator::new()
            .set(POSITION, Value::Float64(1.0))
            .is_err());
    }
}
