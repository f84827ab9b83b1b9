//! A counter that climbs one stair every `period` and then asks to end the simulation at
//! `end_time`, as the Reference FMU `Stair` does (FMI 2.0 as `stair`, FMI 3.0 as `stair3`).
//!
//! It is the test FMU of an FMU that ends its own simulation: after the internal step that reaches
//! `end_time` the model's [`Model::end_requested`] says so, and the FMI layer ends the
//! communication step there (FMI 2.0: Discard with `fmi2Terminated` true; FMI 3.0:
//! `terminateSimulation`), with `lastSuccessfulTime` = `end_time`. Time is counted in whole
//! internal steps of 1 ms, so the stairs and the end fall exactly on them.

use crate::{Causality::*, FmiVersion, Info, Model, Type, Value, Variability::*, Variable};

/// Value reference of `time`, the independent variable (FMI 3.0 only): the simulation time, s.
pub const TIME: u32 = 0;
/// Value reference of the parameter `period`: the time between stairs, s, a whole number of
/// internal steps (Float64).
pub const PERIOD: u32 = 1;
/// Value reference of the parameter `end_time`: the time at which the model asks to end the
/// simulation, s, after the start time and a whole number of internal steps from it (Float64).
pub const END_TIME: u32 = 2;
/// Value reference of the output `counter`: 1 at the start, one more at each period (Integer /
/// Int32).
pub const COUNTER: u32 = 3;
/// Value reference of the output `elapsed`: the time since the start, s (Float64).
pub const ELAPSED: u32 = 4;

/// s: the internal step
const DT: f64 = 1e-3;

/// The counter's parameters and state; `V3` chooses the FMI version of its FMU.
#[derive(Clone, Debug)]
pub struct Stair<const V3: bool> {
    /// s
    period: f64,
    /// s
    end_time: f64,
    /// s, from fmi2SetupExperiment or fmi3EnterInitializationMode
    start: f64,
    /// internal steps taken
    ticks: u64,
    /// of an internal step, from steps shorter than one
    partial: f64,
    /// internal steps per stair, set by `initialize`
    period_ticks: u64,
    /// internal steps from the start to `end_time`, set by `initialize`
    end_ticks: u64,
}

/// The FMI 2.0 FMU `stair`.
pub type Stair2 = Stair<false>;
/// The FMI 3.0 FMU `stair3`.
pub type Stair3 = Stair<true>;

/// The FMI 3.0 table; FMI 2.0's is the same without its first row, the independent variable.
const TABLE: [Variable; 5] = [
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
        name: "period",
        vr: PERIOD,
        causality: Parameter,
        variability: Fixed,
        ty: Type::Float64,
        start: Some(Value::Float64(1.0)),
        description: "Time between stairs (s), > 0, a whole number of 1 ms steps",
        declared_type: None,
    },
    Variable {
        name: "end_time",
        vr: END_TIME,
        causality: Parameter,
        variability: Fixed,
        ty: Type::Float64,
        start: Some(Value::Float64(9.0)),
        description: "Time at which the model asks to end the simulation (s), after the start, a \
                      whole number of 1 ms steps from it",
        declared_type: None,
    },
    Variable {
        name: "counter",
        vr: COUNTER,
        causality: Output,
        variability: Discrete,
        ty: Type::Int32,
        start: None,
        description: "1 at the start, one more at each period",
        declared_type: None,
    },
    Variable {
        name: "elapsed",
        vr: ELAPSED,
        causality: Output,
        variability: Continuous,
        ty: Type::Float64,
        start: None,
        description: "Time since the start (s)",
        declared_type: None,
    },
];

/// The number of internal steps `x` (s) is, if it is a whole number of them.
fn whole_steps(x: f64) -> Option<u64> {
    let n = (x / DT).round();
    ((n * DT - x).abs() <= 1e-9 * x.abs().max(1.0) && n >= 0.0).then_some(n as u64)
}

impl<const V3: bool> Model for Stair<V3> {
    const INFO: Info = Info {
        identifier: if V3 { "stair3" } else { "stair" },
        description: "A counter that climbs one stair per period and asks to end the simulation \
                      at end_time",
        version: if V3 { FmiVersion::V3 } else { FmiVersion::V2 },
        token: if V3 {
            "{6a0f3c52-9d41-4b7e-8e25-c1b9d07a4f63}"
        } else {
            "{2e7d9a14-3b86-4f0c-a5d2-8c4e61f9b07a}"
        },
        can_get_and_set_state: Some(true),
        internal_step: DT,
        enumerations: &[],
        default_experiment: (0.0, 10.0, 0.2),
    };

    fn variables() -> &'static [Variable] {
        if V3 {
            &TABLE
        } else {
            &TABLE[1..]
        }
    }

    fn new() -> Self {
        Self {
            period: 1.0,
            end_time: 9.0,
            start: 0.0,
            ticks: 0,
            partial: 0.0,
            period_ticks: 1000,
            end_ticks: 9000,
        }
    }

    fn get(&self, vr: u32) -> Option<Value> {
        Some(match vr {
            PERIOD => Value::Float64(self.period),
            END_TIME => Value::Float64(self.end_time),
            COUNTER => {
                let stairs = self.ticks / self.period_ticks.max(1);
                Value::Int32(i32::try_from(stairs + 1).unwrap_or(i32::MAX))
            }
            ELAPSED => Value::Float64(self.ticks as f64 * DT),
            _ => return None,
        })
    }

    fn set(&mut self, vr: u32, value: Value) -> Result<(), String> {
        let Value::Float64(x) = value else {
            return Err(format!("vr {vr} takes a Float64"));
        };
        match vr {
            PERIOD => self.period = x,
            END_TIME => self.end_time = x,
            _ => return Err(format!("vr {vr} cannot be set")),
        }
        Ok(())
    }

    fn setup_experiment(&mut self, start: f64, _stop: Option<f64>) {
        self.start = start;
    }

    fn initialize(&mut self) -> Result<(), String> {
        self.period_ticks = match whole_steps(self.period) {
            Some(n) if n > 0 => n,
            _ => {
                return Err(format!(
                    "period must be > 0 and a whole number of {DT} s steps, got {}",
                    self.period
                ))
            }
        };
        self.end_ticks = match whole_steps(self.end_time - self.start) {
            Some(n) if n > 0 => n,
            _ => {
                return Err(format!(
                    "end_time must lie after the start time {} by a whole number of {DT} s \
                     steps, got {}",
                    self.start, self.end_time
                ))
            }
        };
        self.ticks = 0;
        self.partial = 0.0;
        Ok(())
    }

    fn advance(&mut self, dt: f64) {
        self.partial += dt / DT;
        if self.partial >= 1.0 - 1e-9 {
            self.ticks += 1;
            self.partial = (self.partial - 1.0).max(0.0);
        }
    }

    fn end_requested(&self) -> Option<f64> {
        (self.ticks >= self.end_ticks).then_some(self.end_time)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table_checks;

    #[test]
    fn the_tables_are_consistent() {
        table_checks::check::<Stair2>();
        table_checks::check::<Stair3>();
    }

    #[test]
    fn the_counter_climbs_once_a_period_and_the_model_asks_to_end_at_end_time() {
        let mut m = Stair2::new();
        m.initialize().unwrap();
        for k in 0..9000u64 {
            assert_eq!(m.end_requested(), None, "step {k}");
            assert_eq!(m.get(COUNTER), Some(Value::Int32(1 + (k / 1000) as i32)));
            m.advance(DT);
        }
        assert_eq!(m.get(COUNTER), Some(Value::Int32(10)));
        assert_eq!(m.end_requested(), Some(9.0));
    }

    #[test]
    fn the_default_step_stops_at_the_end_inside_a_communication_step() {
        let mut m = Stair3::new();
        m.set(END_TIME, Value::Float64(0.25)).unwrap();
        m.initialize().unwrap();
        m.do_step(0.0, 0.2).unwrap();
        assert_eq!(m.end_requested(), None);
        m.do_step(0.2, 0.2).unwrap();
        assert_eq!(m.end_requested(), Some(0.25));
        assert_eq!(m.get(ELAPSED), Some(Value::Float64(250.0 * DT)));
    }

    #[test]
    fn bad_parameters_are_refused_at_initialization() {
        for (vr, x) in [
            (PERIOD, 0.0),
            (PERIOD, 0.0015),
            (END_TIME, 0.0),
            (END_TIME, -1.0),
            (END_TIME, 1.0005),
        ] {
            let mut m = Stair2::new();
            m.set(vr, Value::Float64(x)).unwrap();
            assert!(m.initialize().is_err(), "vr {vr} = {x}");
        }
    }
}
