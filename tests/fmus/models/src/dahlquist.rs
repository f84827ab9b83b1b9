//! Dahlquist's test equation `x' = lambda x` (FMI 3.0 Co-Simulation, with FMU state).
//!
//! Each internal step multiplies by `exp(lambda dt)`, the exact flow. Besides `x` (Float64) it
//! outputs the internal steps taken (UInt64), how many times |x| has halved since the start (Int32,
//! `floor(-lambda t / ln 2)` for lambda < 0), whether |x| has fallen to `tolerance |x0|`
//! (Boolean), and the regime the sign of lambda gives (Enumeration), so that the FMI 3.0 types
//! the orchestrator reads as numbers are exercised.

use crate::{
    Causality::*, EnumerationType, FmiVersion, Info, Model, Type, Value, Variability::*, Variable,
};

/// Value reference of `time`, the independent variable: the simulation time, s (Float64).
pub const TIME: u32 = 0;
/// Value reference of the output `x`: the state (Float64).
pub const X: u32 = 1;
/// Value reference of the parameter `lambda`: the rate, 1/s (Float64).
pub const LAMBDA: u32 = 2;
/// Value reference of the parameter `x0`: the initial state (Float64).
pub const X0: u32 = 3;
/// Value reference of the parameter `tolerance`: `settled` once |x| <= tolerance |x0|, in (0, 1)
/// (Float64).
pub const TOLERANCE: u32 = 4;
/// Value reference of the output `steps`: the internal steps taken (UInt64).
pub const STEPS: u32 = 5;
/// Value reference of the output `halvings`: the times |x| has halved since the start (Int32).
pub const HALVINGS: u32 = 6;
/// Value reference of the output `settled`: whether |x| <= tolerance |x0| (Boolean).
pub const SETTLED: u32 = 7;
/// Value reference of the output `regime`: the sign of lambda, as a `Regime` item (Enumeration).
pub const REGIME: u32 = 8;

/// The `Regime` item `decaying`: lambda < 0.
pub const DECAYING: i64 = 1;
/// The `Regime` item `constant`: lambda = 0.
pub const CONSTANT: i64 = 2;
/// The `Regime` item `growing`: lambda > 0.
pub const GROWING: i64 = 3;

/// The test equation's parameters and state.
#[derive(Clone, Debug)]
pub struct Dahlquist {
    /// 1/s
    lambda: f64,
    x0: f64,
    tolerance: f64,
    x: f64,
    steps: u64,
    halvings: i32,
    /// exp(lambda dt) of a full internal step, set by `initialize`
    factor: f64,
}

impl Dahlquist {
    fn update_halvings(&mut self) {
        // |x| <= |x0| / 2^(n+1) for each further halving
        while self.halvings < i32::MAX
            && self.x.abs() * 2f64.powi(self.halvings + 1) <= self.x0.abs()
            && self.x0 != 0.0
        {
            self.halvings += 1;
        }
    }
}

impl Model for Dahlquist {
    const INFO: Info = Info {
        identifier: "dahlquist",
        description: "Dahlquist test equation x' = lambda x, exact flow at internal steps of 1 ms",
        version: FmiVersion::V3,
        token: "{b4c81f27-5e93-4a6d-8f0b-3d7e2a9c6b15}",
        can_get_and_set_state: Some(true),
        internal_step: 1e-3,
        enumerations: &[EnumerationType {
            name: "Regime",
            items: &[
                ("decaying", DECAYING),
                ("constant", CONSTANT),
                ("growing", GROWING),
            ],
        }],
        default_experiment: (0.0, 10.0, 0.1),
    };

    fn variables() -> &'static [Variable] {
        &[
            Variable {
                name: "time",
                vr: TIME,
                causality: Independent,
                variability: Continuous,
                ty: Type::Float64,
                start: None,
                description: "Simulation time (s)",
                declared_type: None,
            },
            Variable {
                name: "x",
                vr: X,
                causality: Output,
                variability: Continuous,
                ty: Type::Float64,
                start: None,
                description: "The state",
                declared_type: None,
            },
            Variable {
                name: "lambda",
                vr: LAMBDA,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(-1.0)),
                description: "Rate lambda (1/s)",
                declared_type: None,
            },
            Variable {
                name: "x0",
                vr: X0,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(1.0)),
                description: "Initial state",
                declared_type: None,
            },
            Variable {
                name: "tolerance",
                vr: TOLERANCE,
                causality: Parameter,
                variability: Fixed,
                ty: Type::Float64,
                start: Some(Value::Float64(1e-3)),
                description: "Settled when |x| <= tolerance |x0|; in (0, 1)",
                declared_type: None,
            },
            Variable {
                name: "steps",
                vr: STEPS,
                causality: Output,
                variability: Discrete,
                ty: Type::UInt64,
                start: None,
                description: "Internal steps taken",
                declared_type: None,
            },
            Variable {
                name: "halvings",
                vr: HALVINGS,
                causality: Output,
                variability: Discrete,
                ty: Type::Int32,
                start: None,
                description: "Times |x| has halved since the start",
                declared_type: None,
            },
            Variable {
                name: "settled",
                vr: SETTLED,
                causality: Output,
                variability: Discrete,
                ty: Type::Boolean,
                start: None,
                description: "|x| <= tolerance |x0|",
                declared_type: None,
            },
            Variable {
                name: "regime",
                vr: REGIME,
                causality: Output,
                variability: Discrete,
                ty: Type::Enumeration,
                start: None,
                description: "decaying (lambda < 0), constant (lambda = 0) or growing (lambda > 0)",
                declared_type: Some("Regime"),
            },
        ]
    }

    fn new() -> Self {
        Self {
            lambda: -1.0,
            x0: 1.0,
            tolerance: 1e-3,
            x: 1.0,
            steps: 0,
            halvings: 0,
            factor: 1.0,
        }
    }

    fn get(&self, vr: u32) -> Option<Value> {
        Some(match vr {
            X => Value::Float64(self.x),
            LAMBDA => Value::Float64(self.lambda),
            X0 => Value::Float64(self.x0),
            TOLERANCE => Value::Float64(self.tolerance),
            STEPS => Value::UInt64(self.steps),
            HALVINGS => Value::Int32(self.halvings),
            SETTLED => Value::Boolean(self.x.abs() <= self.tolerance * self.x0.abs()),
            REGIME => Value::Enumeration(match self.lambda {
                l if l < 0.0 => DECAYING,
                l if l > 0.0 => GROWING,
                _ => CONSTANT,
            }),
            _ => return None,
        })
    }

    fn set(&mut self, vr: u32, value: Value) -> Result<(), String> {
        let Value::Float64(v) = value else {
            return Err(format!("vr {vr} takes a Float64"));
        };
        if !v.is_finite() {
            return Err(format!("vr {vr}: {v} is not finite"));
        }
        match vr {
            LAMBDA => self.lambda = v,
            X0 => self.x0 = v,
            TOLERANCE => self.tolerance = v,
            _ => return Err(format!("vr {vr} cannot be set")),
        }
        Ok(())
    }

    fn initialize(&mut self) -> Result<(), String> {
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(format!(
                "tolerance must lie in (0, 1), got {}",
                self.tolerance
            ));
        }
        self.x = self.x0;
        self.steps = 0;
        self.halvings = 0;
        self.factor = (self.lambda * Self::INFO.internal_step).exp();
        Ok(())
    }

    fn advance(&mut self, dt: f64) {
        let factor = if dt == Self::INFO.internal_step {
            self.factor
        } else {
            (self.lambda * dt).exp()
        };
        self.x *= factor;
        self.steps = self.steps.saturating_add(1);
        self.update_halvings();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table_checks;

    #[test]
    fn the_table_is_consistent() {
        table_checks::check::<Dahlquist>();
    }

    #[test]
    fn x_is_the_exponential_and_the_counters_count() {
        let xs = table_checks::trajectory(Dahlquist::new(), X, 0.1, 100);
        for (i, x) in xs.iter().enumerate() {
            let t = i as f64 * 0.1;
            // 10^4 roundings of 0.5 ulp at most
            assert!((x / (-t).exp() - 1.0).abs() < 2e-12, "t = {t}");
        }
        let mut model = Dahlquist::new();
        model.initialize().unwrap();
        for k in 1..=10_000u64 {
            model.advance(1e-3);
            let t = k as f64 * 1e-3;
            assert_eq!(model.get(STEPS), Some(Value::UInt64(k)));
            // away from the grid points where t ln 2 multiples fall (rounding decides there)
            let n = t / std::f64::consts::LN_2;
            if (n - n.round()).abs() > 1e-6 {
                assert_eq!(
                    model.get(HALVINGS),
                    Some(Value::Int32(n.floor() as i32)),
                    "t = {t}"
                );
            }
            let settled = t >= 1000f64.ln();
            if (t - 1000f64.ln()).abs() > 1e-6 {
                assert_eq!(model.get(SETTLED), Some(Value::Boolean(settled)), "t = {t}");
            }
        }
    }

    #[test]
    fn a_growing_solution_never_halves() {
        let mut model = Dahlquist::new();
        model.set(LAMBDA, Value::Float64(0.5)).unwrap();
        let xs = table_checks::trajectory(model.clone(), X, 0.1, 20);
        assert!((xs[20] / 1f64.exp() - 1.0).abs() < 1e-12);
        model.initialize().unwrap();
        for _ in 0..2000 {
            model.advance(1e-3);
        }
        assert_eq!(model.get(HALVINGS), Some(Value::Int32(0)));
        assert_eq!(model.get(SETTLED), Some(Value::Boolean(false)));
        assert_eq!(model.get(REGIME), Some(Value::Enumeration(GROWING)));
        assert_eq!(
            Dahlquist::new().get(REGIME),
            Some(Value::Enumeration(DECAYING))
        );
    }

    #[test]
    fn a_bad_tolerance_is_refused() {
        let mut model = Dahlquist::new();
        model.set(TOLERANCE, Value::Float64(1.5)).unwrap();
        assert!(model.initialize().is_err());
    }
}
