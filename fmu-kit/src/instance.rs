//! One FMU instance, in safe Rust and in either FMI version: the state machine's effects, the
//! checks of every get and set against the model's variable table, the time, the cutting of each
//! communication step into internal steps, and the saved states. The exported functions
//! (`fmi2`, `fmi3`) only convert C arguments and call in here.

use crate::logger::{Logger, Severity};
use crate::machine::State;
use crate::model::{variable, Causality, FmiVersion, Model, Type, Value, Variability, Variable};

/// A refused call: its status and the message naming the problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    /// the status the call returns (Discard or Error)
    pub severity: Severity,
    /// what was wrong, logged with the function's name
    pub message: String,
}

impl Refusal {
    /// A refusal with status Error: the instance is left Failed.
    pub fn error(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Error,
            message: message.into(),
        }
    }

    /// A refusal with status Discard: the instance stays usable.
    pub fn discard(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Discard,
            message: message.into(),
        }
    }
}

/// What a call on the instance gives: its result, or why it was refused.
pub type Outcome<T = ()> = Result<T, Refusal>;

/// Tells live instances from stale or foreign pointers (best effort; the list of saved states is
/// what makes state pointers safe).
pub const INSTANCE_MAGIC: u64 = 0x5445_5354_464d_5531;

/// What a saved FMU state holds.
#[derive(Clone)]
pub struct Snapshot<M> {
    model: M,
    time: f64,
    state: State,
}

/// One instance of the model `M`, as the exported functions see it behind the C pointer.
pub struct Instance<M: Model> {
    /// [`INSTANCE_MAGIC`] while the instance lives; 0 once freed
    pub magic: u64,
    /// where the instance is in the state machine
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
    /// The texts the last fmi2GetString handed out: they stay valid until the next call (FMI 2.0
    /// §2.1.7).
    pub returned_strings: Vec<std::ffi::CString>,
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
        (_, Type::String) => "String",
    }
}

fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

impl<M: Model> Instance<M> {
    /// A fresh instance of `M` at its start values, logging events only when `logging_on`.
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
            returned_strings: vec![],
        }
    }

    /// Logs `message`: Discard and Error always (under `logStatusError`), the rest under
    /// `logEvents` when debug logging is on.
    pub fn log(&self, severity: Severity, message: &str) {
        if severity >= Severity::Discard {
            self.logger.log(severity, "logStatusError", message);
        } else if self.log_events {
            self.logger.log(severity, "logEvents", message);
        }
    }

    /// fmi2SetDebugLogging, fmi3SetDebugLogging: switches the events on or off (for every
    /// category when `categories` is empty, else when it names `logEvents`); errors are always
    /// logged. An unknown category is refused.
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
        self.model.setup_experiment(start, stop);
        Ok(())
    }

    /// Enters Initialization Mode.
    pub fn enter_initialization_mode(&mut self) -> Outcome {
        self.state = State::InitializationMode;
        Ok(())
    }

    /// Leaves Initialization Mode: the model checks its parameters and computes its initial
    /// state ([`Model::initialize`]), and the instance starts stepping at the start time.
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

    /// The variable of `vr`, which must have type `ty`.
    fn typed(vr: u32, ty: Type) -> Outcome<&'static Variable> {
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
        Ok(var)
    }

    /// Reads `read` from the model as it is now: in Initialization Mode a preview whose
    /// calculated values follow from the parameters and inputs set so far; while stepping, the
    /// model brought up to date with its inputs first when its outputs feed through from them
    /// (`var` is an output). In the other states, the values as they were left.
    fn reading<T>(&mut self, var: &Variable, read: impl Fn(&M) -> Option<T>) -> Outcome<T> {
        let evaluate = M::DIRECT_FEEDTHROUGH && var.causality == Causality::Output;
        let value = if self.state == State::InitializationMode {
            let mut preview = self
                .model
                .preview()
                .map_err(|e| Refusal::error(format!("invalid parameters: {e}")))?;
            if evaluate {
                preview.evaluate().map_err(Refusal::error)?;
            }
            read(&preview)
        } else {
            if evaluate && self.state == State::Stepping {
                self.model.evaluate().map_err(Refusal::error)?;
            }
            read(&self.model)
        };
        value.ok_or_else(|| Refusal::error(format!("{} has no value", var.name)))
    }

    /// The value of `vr`, which must have type `ty` (not String: see [`Instance::get_string`]).
    pub fn get(&mut self, vr: u32, ty: Type) -> Outcome<Value> {
        let var = Self::typed(vr, ty)?;
        if var.causality == Causality::Independent {
            return Ok(Value::Float64(self.time));
        }
        self.reading(var, |model| model.get(vr))
    }

    /// The value of the String variable `vr`.
    pub fn get_string(&mut self, vr: u32) -> Outcome<String> {
        let var = Self::typed(vr, Type::String)?;
        self.reading(var, |model| model.get_string(vr))
    }

    /// Refuses to set `var` unless its causality and variability allow it in the current state.
    fn check_settable(&self, var: &Variable) -> Outcome {
        let settable = match (var.causality, var.variability) {
            (Causality::Input, _) => true,
            (Causality::Parameter, Variability::Tunable) => true,
            (Causality::Parameter, _) => self.state != State::Stepping,
            _ => false,
        };
        if settable {
            return Ok(());
        }
        let why = match var.causality {
            Causality::Parameter => {
                "a fixed parameter: it can only be set before initialization ends"
            }
            Causality::Output => "an output",
            Causality::Independent => "the independent variable",
            Causality::Input => unreachable!(),
        };
        Err(Refusal::error(format!(
            "{} cannot be set now: it is {why}",
            var.name
        )))
    }

    /// Sets the String variable `vr` to `value`, if its causality and variability allow it now.
    pub fn set_string(&mut self, vr: u32, value: &str) -> Outcome {
        let var = Self::typed(vr, Type::String)?;
        self.check_settable(var)?;
        self.model
            .set_string(vr, value)
            .map_err(|e| Refusal::error(format!("{} = {value:?} is refused: {e}", var.name)))
    }

    /// Sets `vr` to `value`, if its causality and variability allow it in the current state.
    pub fn set(&mut self, vr: u32, value: Value) -> Outcome {
        let var = Self::typed(vr, value.type_of())?;
        if let Value::Float64(x) = value {
            if x.is_nan() {
                return Err(Refusal::error(format!("{} = NaN is refused", var.name)));
            }
        }
        self.check_settable(var)?;
        self.model
            .set(vr, value)
            .map_err(|e| Refusal::error(format!("{} = {value:?} is refused: {e}", var.name)))
    }

    /// Advances from `t` by `h` ([`Model::do_step`]). `Some(time)` when the model asked to end the
    /// simulation ([`Model::end_requested`]): the instance then stays at that time, and a further
    /// step is refused.
    pub fn do_step(&mut self, t: f64, h: f64) -> Outcome<Option<f64>> {
        if let Some(at) = self.model.end_requested() {
            return Err(Refusal::error(format!(
                "the model asked to end the simulation at t = {at}: no step follows it (call \
                 Terminate)"
            )));
        }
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
        self.model.do_step(t, h).map_err(Refusal::error)?;
        match self.model.end_requested() {
            None => {
                self.time = t + h;
                Ok(None)
            }
            Some(at) => {
                // within the step; the end of a step is its end even a few ulps off t + h
                self.time = if is_close(at, t + h) {
                    at
                } else {
                    at.clamp(t, t + h)
                };
                Ok(Some(self.time))
            }
        }
    }

    /// The time (s) at which the model asked to end the simulation, if it has
    /// ([`Model::end_requested`]).
    pub fn end_requested(&self) -> Option<f64> {
        self.model.end_requested()
    }

    /// s: the current communication point.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Ends the simulation ([`State::Terminated`]).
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

    /// The state a saved FMU state holds: the model, the time and the state-machine state.
    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.model.clone(),
            time: self.time,
            state: self.state,
        }
    }

    /// Back to the state of `snapshot`.
    pub fn restore(&mut self, snapshot: &Snapshot<M>) {
        self.model = snapshot.model.clone();
        self.time = snapshot.time;
        self.state = snapshot.state;
    }

    /// s: the stop time the master declared, if any.
    pub fn stop_time(&self) -> Option<f64> {
        self.stop_time
    }
}
