//! One FMU instance, in safe Rust and in either FMI version: the state machine's effects, the
//! checks of every get and set against the model's variable table, the time, the cutting of each
//! communication step into internal steps, and the saved states. The exported functions
//! (`fmi2`, `fmi3`) only convert C arguments and call in here.

use crate::logger::{Logger, Severity};
use crate::machine::State;
use test_fmu_models::{variable, Causality, FmiVersion, Model, Type, Value, Variability};

/// A refused call: its status and the message naming the problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    pub severity: Severity,
    pub message: String,
}

impl Refusal {
    pub fn error(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Error,
            message: message.into(),
        }
    }

    pub fn discard(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Discard,
            message: message.into(),
        }
    }
}

pub type Outcome<T = ()> = Result<T, Refusal>;

/// Tells live instances from stale or foreign pointers (best effort; the list of saved states is
/// what makes state pointers safe).
pub const INSTANCE_MAGIC: u64 = 0x5445_5354_464d_5531;

/// Most internal steps one doStep may take: a communication step beyond this is refused rather
/// than left to run for minutes.
pub const MAX_SUBSTEPS: f64 = 1e7;

/// What a saved FMU state holds.
#[derive(Clone)]
pub struct Snapshot<M> {
    model: M,
    time: f64,
    state: State,
}

pub struct Instance<M: Model> {
    pub magic: u64,
    pub state: State,
    logger: Logger,
    log_events: bool,
    model: M,
    start_time: f64,
    stop_time: Option<f64>,
    /// s: the current communication point
    time: f64,
    /// The addresses of the saved states this instance handed out and has not freed; freeing
    /// the instance frees them (FMI 2.0 §2.1.5, FMI 3.0 §2.3.6).
    pub saved_states: Vec<usize>,
}

/// The type's name in `M`'s FMI version, for messages.
pub fn type_name<M: Model>(ty: Type) -> &'static str {
    match (M::INFO.version, ty) {
        (FmiVersion::V2, Type::Float64) => "Real",
        (FmiVersion::V2, Type::Int32) => "Integer",
        (FmiVersion::V3, Type::Float64) => "Float64",
        (FmiVersion::V3, Type::Int32) => "Int32",
        (_, Type::UInt64) => "UInt64",
        (_, Type::Boolean) => "Boolean",
        (_, Type::Enumeration) => "Enumeration",
    }
}

fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

impl<M: Model> Instance<M> {
    pub fn new(logger: Logger, logging_on: bool) -> Self {
        Self {
            magic: INSTANCE_MAGIC,
            state: State::Instantiated,
            logger,
            log_events: logging_on,
            model: M::new(),
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            saved_states: vec![],
        }
    }

    pub fn log(&self, severity: Severity, message: &str) {
        if severity >= Severity::Discard {
            self.logger.log(severity, "logStatusError", message);
        } else if self.log_events {
            self.logger.log(severity, "logEvents", message);
        }
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[Option<String>]) -> Outcome {
        for (i, c) in categories.iter().enumerate() {
            match c.as_deref() {
                Some("logEvents") | Some("logStatusError") => {}
                other => {
                    return Err(Refusal::error(format!(
                        "log category [{i}] must be logEvents or logStatusError, got {other:?}"
                    )))
                }
            }
        }
        // errors are always reported; only events can be switched
        if categories.is_empty() || categories.iter().any(|c| c.as_deref() == Some("logEvents")) {
            self.log_events = on;
        }
        Ok(())
    }

    /// fmi2SetupExperiment, or the time arguments of fmi3EnterInitializationMode.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Outcome {
        if !start.is_finite() {
            return Err(Refusal::error(format!(
                "start time must be finite, got {start}"
            )));
        }
        if let Some(stop) = stop {
            if stop.is_nan() || stop < start {
                return Err(Refusal::error(format!(
                    "stop time {stop} must not lie before start time {start}"
                )));
            }
        }
        self.start_time = start;
        self.stop_time = stop;
        self.time = start;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> Outcome {
        self.state = State::InitializationMode;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> Outcome {
        self.model
            .initialize()
            .map_err(|e| Refusal::error(format!("invalid parameters: {e}")))?;
        self.time = self.start_time;
        self.state = State::Stepping;
        self.log(
            Severity::Ok,
            &format!("initialized at t = {}", self.start_time),
        );
        Ok(())
    }

    /// The value of `vr`, which must have type `ty`.
    pub fn get(&self, vr: u32, ty: Type) -> Outcome<Value> {
        let var = variable::<M>(vr).ok_or_else(|| {
            Refusal::error(format!("there is no variable with value reference {vr}"))
        })?;
        if var.ty != ty {
            return Err(Refusal::error(format!(
                "{} (value reference {vr}) is {}, not {}",
                var.name,
                type_name::<M>(var.ty),
                type_name::<M>(ty)
            )));
        }
        if var.causality == Causality::Independent {
            return Ok(Value::Float64(self.time));
        }
        let value = if self.state == State::InitializationMode {
            // the calculated values follow from the parameters set so far
            let mut preview = self.model.clone();
            preview
                .initialize()
                .map_err(|e| Refusal::error(format!("invalid parameters: {e}")))?;
            preview.get(vr)
        } else {
            self.model.get(vr)
        };
        value.ok_or_else(|| Refusal::error(format!("{} has no value", var.name)))
    }

    /// Sets `vr` to `value`, if its causality and variability allow it in the current state.
    pub fn set(&mut self, vr: u32, value: Value) -> Outcome {
        let var = variable::<M>(vr).ok_or_else(|| {
            Refusal::error(format!("there is no variable with value reference {vr}"))
        })?;
        if var.ty != value.type_of() {
            return Err(Refusal::error(format!(
                "{} (value reference {vr}) is {}, not {}",
                var.name,
                type_name::<M>(var.ty),
                type_name::<M>(value.type_of())
            )));
        }
        if let Value::Float64(x) = value {
            if x.is_nan() {
                return Err(Refusal::error(format!("{} = NaN is refused", var.name)));
            }
        }
        let settable = match (var.causality, var.variability) {
            (Causality::Input, _) => true,
            (Causality::Parameter, Variability::Tunable) => true,
            (Causality::Parameter, _) => self.state != State::Stepping,
            _ => false,
        };
        if !settable {
            let why = match var.causality {
                Causality::Parameter => {
                    "a fixed parameter: it can only be set before initialization ends"
                }
                Causality::Output => "an output",
                Causality::Independent => "the independent variable",
                Causality::Input => unreachable!(),
            };
            return Err(Refusal::error(format!(
                "{} cannot be set now: it is {why}",
                var.name
            )));
        }
        self.model
            .set(vr, value)
            .map_err(|e| Refusal::error(format!("{} = {value:?} is refused: {e}", var.name)))
    }

    /// Advances from `t` by `h`: whole internal steps of the model's size, and one shorter step
    /// for a remainder that is more than rounding.
    pub fn do_step(&mut self, t: f64, h: f64) -> Outcome {
        if !(h.is_finite() && h > 0.0) {
            return Err(Refusal::error(format!(
                "the communication step must be finite and > 0, got {h}"
            )));
        }
        if !is_close(t, self.time) {
            return Err(Refusal::error(format!(
                "doStep at t = {t}, but the FMU is at t = {}",
                self.time
            )));
        }
        let dt = M::INFO.internal_step;
        let ratio = h / dt;
        if ratio > MAX_SUBSTEPS {
            return Err(Refusal::error(format!(
                "a step of {h} s would take {ratio:.3e} internal steps of {dt} s (at most \
                 {MAX_SUBSTEPS:e})"
            )));
        }
        let whole = ratio.round();
        let (full, rest) = if whole >= 1.0 && (whole * dt - h).abs() <= 1e-9 * h {
            (whole as u64, 0.0)
        } else {
            let full = ratio.floor();
            (full as u64, h - full * dt)
        };
        for _ in 0..full {
            self.model.advance(dt);
        }
        if rest > 0.0 {
            self.model.advance(rest);
        }
        self.time = t + h;
        Ok(())
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn terminate(&mut self) -> Outcome {
        self.state = State::Terminated;
        Ok(())
    }

    /// Back to the state right after instantiation (the saved states stay valid).
    pub fn reset(&mut self) -> Outcome {
        self.model = M::new();
        self.start_time = 0.0;
        self.stop_time = None;
        self.time = 0.0;
        self.state = State::Instantiated;
        Ok(())
    }

    /// Refuses unless `M` declares `canGetAndSetFMUstate="true"`.
    pub fn check_state_capability(&self) -> Outcome {
        if M::INFO.can_get_and_set_state == Some(true) {
            Ok(())
        } else {
            Err(Refusal::error(
                "this FMU cannot get or set its state (its modelDescription.xml does not declare \
                 canGetAndSetFMUstate=\"true\")",
            ))
        }
    }

    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.model.clone(),
            time: self.time,
            state: self.state,
        }
    }

    pub fn restore(&mut self, snapshot: &Snapshot<M>) {
        self.model = snapshot.model.clone();
        self.time = snapshot.time;
        self.state = snapshot.state;
    }

    pub fn stop_time(&self) -> Option<f64> {
        self.stop_time
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use test_fmu_models::{dahlquist, oscillator, Dahlquist, Oscillator};

    fn silent() -> Logger {
        Logger::Fmi3 {
            callback: None,
            environment: std::ptr::null_mut(),
        }
    }

    fn stepping<M: Model>() -> Instance<M> {
        let mut inst = Instance::<M>::new(silent(), false);
        inst.setup_experiment(0.0, Some(10.0)).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst
    }

    #[test]
    fn a_step_and_the_same_step_plus_an_ulp_give_the_same_state() {
        let mut a = stepping::<Dahlquist>();
        let mut b = stepping::<Dahlquist>();
        let h = 0.1;
        a.do_step(0.0, h).unwrap();
        b.do_step(0.0, f64::from_bits(h.to_bits() + 1)).unwrap();
        assert_eq!(
            a.get(dahlquist::X, Type::Float64),
            b.get(dahlquist::X, Type::Float64)
        );
        assert_eq!(
            a.get(dahlquist::STEPS, Type::UInt64),
            Ok(Value::UInt64(100))
        );
    }

    #[test]
    fn a_step_that_is_not_a_multiple_ends_with_a_short_internal_step() {
        let mut inst = stepping::<Dahlquist>();
        inst.do_step(0.0, 0.0105).unwrap();
        assert_eq!(
            inst.get(dahlquist::STEPS, Type::UInt64),
            Ok(Value::UInt64(11))
        );
        let Ok(Value::Float64(x)) = inst.get(dahlquist::X, Type::Float64) else {
            unreachable!()
        };
        assert!((x - (-0.0105f64).exp()).abs() < 1e-15);
        assert_eq!(
            inst.get(dahlquist::TIME, Type::Float64),
            Ok(Value::Float64(0.0105))
        );
    }

    #[test]
    fn refusals_name_the_problem() {
        let mut inst = stepping::<Oscillator>();
        let e = inst.set(oscillator::MASS, Value::Float64(2.0)).unwrap_err();
        assert!(e.message.contains("fixed parameter"), "{}", e.message);
        let e = inst
            .set(oscillator::POSITION, Value::Float64(2.0))
            .unwrap_err();
        assert!(e.message.contains("an output"), "{}", e.message);
        let e = inst
            .set(oscillator::FORCE, Value::Float64(f64::NAN))
            .unwrap_err();
        assert!(e.message.contains("NaN"), "{}", e.message);
        let e = inst.get(oscillator::CROSSINGS, Type::Float64).unwrap_err();
        assert!(e.message.contains("is Integer, not Real"), "{}", e.message);
        assert!(inst.get(99, Type::Float64).is_err());
        assert!(inst.do_step(0.5, 0.01).is_err(), "not at the FMU's time");
        assert!(inst.do_step(0.0, -0.01).is_err());
        assert!(inst.do_step(0.0, 1e9).is_err(), "too many internal steps");
        // tunable parameters and inputs may change while stepping
        inst.set(oscillator::THRESHOLD, Value::Float64(2.0))
            .unwrap();
        assert_eq!(
            inst.get(oscillator::ABOVE, Type::Boolean),
            Ok(Value::Boolean(false))
        );
        inst.set(oscillator::FORCE, Value::Float64(1.0)).unwrap();
        inst.do_step(0.0, 0.01).unwrap();
    }

    #[test]
    fn outputs_in_initialization_mode_follow_the_parameters() {
        let mut inst = Instance::<Oscillator>::new(silent(), false);
        inst.setup_experiment(0.0, None).unwrap();
        inst.set(oscillator::X0, Value::Float64(0.25)).unwrap();
        inst.enter_initialization_mode().unwrap();
        assert_eq!(
            inst.get(oscillator::POSITION, Type::Float64),
            Ok(Value::Float64(0.25))
        );
    }

    #[test]
    fn a_restored_snapshot_repeats_the_steps_exactly() {
        let mut inst = stepping::<Dahlquist>();
        inst.do_step(0.0, 0.1).unwrap();
        let saved = inst.snapshot();
        inst.do_step(0.1, 0.1).unwrap();
        let first = inst.get(dahlquist::X, Type::Float64);
        inst.restore(&saved);
        inst.do_step(0.1, 0.1).unwrap();
        assert_eq!(inst.get(dahlquist::X, Type::Float64), first);
        assert!(stepping::<Oscillator>().check_state_capability().is_err());
        assert!(inst.check_state_capability().is_ok());
    }
}
