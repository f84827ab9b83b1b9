//! One FMU instance: the safe Rust behind every exported function. Each method returns
//! `Result<_, Refusal>`; `exports` logs a refusal and applies the state-machine consequence.

use crate::fmu_state::StateRecord;
use crate::logger::{Logger, Severity};
use crate::machine::State;
use crate::variables::{lookup, Causality, Kind, Slot, Variable};
use vsj_dynamics::plant::{Inputs, Outputs, TIME_EPSILON};
use vsj_dynamics::{Params, Plant};

/// A refused call: its status and the message that names the problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    /// the status the call returns (Discard or Error)
    pub severity: Severity,
    /// what was wrong, logged with the function's name
    pub message: String,
}

impl Refusal {
    /// A refusal with status Error: the instance is left Terminated.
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

/// Tells live instances from stale or foreign pointers (best effort).
pub const INSTANCE_MAGIC: u64 = 0x5653_4a5f_494e_5354;

/// One instance of the plant FMU, as the exported functions see it behind `fmi2Component`.
pub struct Instance {
    /// [`INSTANCE_MAGIC`] while the instance lives; 0 once freed
    pub magic: u64,
    /// the instance name given to fmi2Instantiate
    pub name: String,
    /// the master's logger callback
    pub logger: Logger,
    /// where the instance is in the state machine
    pub state: State,
    /// whether `logEvents` messages are sent (fmi2SetDebugLogging switches it)
    pub log_events: bool,
    /// The FMU states this instance handed out and that are not freed yet (their addresses in
    /// `exports`): fmi2FreeInstance frees them, as FMI 2.0 asks it to free all it allocated.
    pub saved_states: Vec<usize>,
    params: Params,
    inputs: Inputs,
    plant: Option<Plant>,
    /// outputs of `plant`, or of the initial state while initializing
    outputs: Option<Outputs>,
    start_time: f64,
    stop_time: Option<f64>,
    terminate_simulation: bool,
    /// Per joint: whether the saturation of `tau_r` at `joint[i].tau_r_max` was logged (once).
    saturation_logged: Vec<bool>,
}

fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 10.0 * TIME_EPSILON * a.abs().max(b.abs()).max(1.0)
}

impl Instance {
    /// A fresh instance with the default parameters and the start inputs.
    pub fn new(name: &str, logger: Logger, logging_on: bool) -> Self {
        let params = Params::default();
        let n = params.n();
        Self {
            magic: INSTANCE_MAGIC,
            name: name.to_string(),
            logger,
            state: State::Instantiated,
            log_events: logging_on,
            saved_states: Vec::new(),
            params,
            inputs: Inputs::start(n),
            plant: None,
            outputs: None,
            start_time: 0.0,
            stop_time: None,
            terminate_simulation: false,
            saturation_logged: vec![false; n],
        }
    }

    /// Logs `message`: Discard and Error always (under `logStatusError`), Warning always (under
    /// `logStatusWarning`), the rest under `logEvents` when debug logging is on.
    pub fn log(&self, severity: Severity, message: &str) {
        if severity >= Severity::Discard {
            self.logger.log(severity, "logStatusError", message);
        } else if severity == Severity::Warning {
            self.logger.log(severity, "logStatusWarning", message);
        } else if self.log_events {
            self.logger.log(severity, "logEvents", message);
        }
    }

    /// fmi2SetDebugLogging: switches the events on or off (for every category when `categories` is
    /// empty, else when it names `logEvents`); errors and warnings are always logged. A null or
    /// unknown category is refused.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[Option<String>]) -> Outcome {
        for (i, c) in categories.iter().enumerate() {
            match c.as_deref() {
                None => {
                    return Err(Refusal::error(format!(
                        "log category [{i}] must not be NULL"
                    )))
                }
                Some("logEvents") | Some("logStatusError") | Some("logStatusWarning") => {}
                Some(other) => {
                    return Err(Refusal::error(format!(
                        "log category [{i}] must be logEvents, logStatusError or \
                         logStatusWarning, got {other:?}"
                    )))
                }
            }
        }
        // Errors are always reported; only events can be switched.
        if categories.is_empty() || categories.iter().any(|c| c.as_deref() == Some("logEvents")) {
            self.log_events = on;
        }
        Ok(())
    }

    /// fmi2SetupExperiment: the start time and the optional stop time (s).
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
        Ok(())
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Outcome {
        self.state = State::InitializationMode;
        self.outputs = None;
        Ok(())
    }

    /// fmi2ExitInitializationMode: builds the plant from the parameters (refused when they are
    /// invalid) at the start time.
    pub fn exit_initialization_mode(&mut self) -> Outcome {
        let mut plant = Plant::new(self.params.clone(), self.start_time)
            .map_err(|e| Refusal::error(format!("invalid parameters: {e}")))?;
        self.outputs = Some(plant.outputs());
        self.plant = Some(plant);
        self.state = State::StepComplete;
        self.log(
            Severity::Ok,
            &format!("initialized at t = {}", self.start_time),
        );
        Ok(())
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Outcome {
        self.state = State::Terminated;
        Ok(())
    }

    /// fmi2Reset: back to a fresh instance with the same name, logger and logging switch; the
    /// saved states it handed out stay valid.
    pub fn reset(&mut self) -> Outcome {
        let logger = std::mem::replace(
            &mut self.logger,
            Logger::new(None, std::ptr::null_mut(), ""),
        );
        let mut fresh = Instance::new(&self.name, logger, self.log_events);
        fresh.saved_states = std::mem::take(&mut self.saved_states);
        *self = fresh;
        Ok(())
    }

    fn variable(vr: u32, kind: Kind) -> Outcome<&'static Variable> {
        let v =
            lookup(vr).ok_or_else(|| Refusal::error(format!("unknown value reference {vr}")))?;
        if v.kind != kind {
            return Err(Refusal::error(format!(
                "value reference {vr} ({}) is a {:?} variable, not {kind:?}",
                v.name, v.kind
            )));
        }
        Ok(v)
    }

    /// Current outputs; while initializing, the initial state of the current parameters.
    fn outputs(&mut self) -> Outcome<&Outputs> {
        if self.outputs.is_none() {
            let plant = match &self.plant {
                Some(p) => p.clone(),
                None => Plant::new(self.params.clone(), self.start_time).map_err(|e| {
                    Refusal::error(format!("outputs are undefined for invalid parameters: {e}"))
                })?,
            };
            let mut plant = plant;
            self.outputs = Some(plant.outputs());
        }
        Ok(self.outputs.as_ref().expect("just filled"))
    }

    /// fmi2GetReal: `vrs[i]` into `values[i]`.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Outcome {
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            let v = Self::variable(*vr, Kind::Real)?;
            *value = match v.slot {
                Slot::Param(p) => p.real(&self.params),
                Slot::Input(i) => i.real(&self.inputs),
                Slot::Output(o) => o.real(self.outputs()?),
            }
            .ok_or_else(|| Refusal::error(format!("{} has no Real value", v.name)))?;
        }
        Ok(())
    }

    /// fmi2GetInteger: `vrs[i]` into `values[i]`.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Outcome {
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            let v = Self::variable(*vr, Kind::Integer)?;
            *value = match v.slot {
                Slot::Param(p) => p.integer(&self.params),
                _ => None,
            }
            .ok_or_else(|| Refusal::error(format!("{} has no Integer value", v.name)))?;
        }
        Ok(())
    }

    /// fmi2GetBoolean: `vrs[i]` into `values[i]`.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Outcome {
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            let v = Self::variable(*vr, Kind::Boolean)?;
            *value = match v.slot {
                Slot::Input(i) => i.boolean_mut(&mut self.inputs).map(|b| *b),
                Slot::Output(o) => o.boolean(self.outputs()?),
                Slot::Param(_) => None,
            }
            .ok_or_else(|| Refusal::error(format!("{} has no Boolean value", v.name)))?;
        }
        Ok(())
    }

    /// Checks that `v` may be written now.
    fn writable(&self, v: &Variable) -> Outcome {
        match v.causality {
            Causality::Output => Err(Refusal::error(format!(
                "{} is an output and cannot be set",
                v.name
            ))),
            Causality::Parameter
                if !matches!(self.state, State::Instantiated | State::InitializationMode) =>
            {
                Err(Refusal::error(format!(
                    "parameter {} has variability fixed and cannot be set after initialization",
                    v.name
                )))
            }
            _ => Ok(()),
        }
    }

    /// Sets Real variables. All values are checked before any is applied.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Outcome {
        for (vr, value) in vrs.iter().zip(values) {
            let v = Self::variable(*vr, Kind::Real)?;
            self.writable(v)?;
            if !value.is_finite() {
                return Err(Refusal::error(format!(
                    "non-finite value {value} for {} refused",
                    v.name
                )));
            }
        }
        for (vr, value) in vrs.iter().zip(values) {
            let v = Self::variable(*vr, Kind::Real)?;
            let slot = match v.slot {
                Slot::Param(p) => {
                    self.outputs = None;
                    p.real_mut(&mut self.params)
                }
                Slot::Input(i) => i.real_mut(&mut self.inputs),
                Slot::Output(_) => None,
            };
            *slot.ok_or_else(|| Refusal::error(format!("{} has no Real value", v.name)))? = *value;
        }
        Ok(())
    }

    /// fmi2SetInteger: sets `vrs[i]` to `values[i]`, all or none.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Outcome {
        let mut params = self.params.clone();
        for (vr, value) in vrs.iter().zip(values) {
            let v = Self::variable(*vr, Kind::Integer)?;
            self.writable(v)?;
            match v.slot {
                Slot::Param(p) => p
                    .set_integer(&mut params, *value)
                    .map_err(|e| Refusal::error(format!("{} {e}", v.name)))?,
                _ => return Err(Refusal::error(format!("{} has no Integer value", v.name))),
            }
        }
        self.params = params;
        self.outputs = None;
        Ok(())
    }

    /// fmi2SetBoolean: sets `vrs[i]` to `values[i]`, all or none.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Outcome {
        let mut inputs = self.inputs.clone();
        for (vr, value) in vrs.iter().zip(values) {
            let v = Self::variable(*vr, Kind::Boolean)?;
            self.writable(v)?;
            match v.slot {
                Slot::Input(i) => {
                    *i.boolean_mut(&mut inputs).ok_or_else(|| {
                        Refusal::error(format!("{} has no Boolean value", v.name))
                    })? = *value
                }
                _ => return Err(Refusal::error(format!("{} has no Boolean value", v.name))),
            }
        }
        self.inputs = inputs;
        Ok(())
    }

    /// fmi2DoStep: advances the plant from the communication point `t` by `h` (s), with the inputs
    /// set so far; a step past the stop time is refused.
    pub fn do_step(&mut self, t: f64, h: f64) -> Outcome {
        let plant = self
            .plant
            .as_mut()
            .ok_or_else(|| Refusal::error("not initialized"))?;
        if !(h > 0.0 && h.is_finite()) {
            return Err(Refusal::error(format!(
                "communication step size must be > 0, got {h}"
            )));
        }
        if !t.is_finite() || !is_close(t, plant.time()) {
            return Err(Refusal::error(format!(
                "expected currentCommunicationPoint = {:.17} but got {t:.17}",
                plant.time()
            )));
        }
        if let Some(stop) = self.stop_time {
            if t + h > stop && !is_close(t + h, stop) {
                return Err(Refusal::error(format!(
                    "a step of {h} from {t} passes the stop time {stop}"
                )));
            }
        }
        for (i, (tau, joint)) in self
            .inputs
            .tau_r
            .iter()
            .zip(&self.params.joints)
            .enumerate()
        {
            if tau.abs() > joint.tau_r_max && !self.saturation_logged[i] {
                self.saturation_logged[i] = true;
                self.logger.log(
                    Severity::Warning,
                    "logStatusWarning",
                    &format!(
                        "tau_r[{}] = {tau} N.m exceeds joint[{}].tau_r_max = {} N.m: the motor \
                         torque is saturated at the limit (logged once per joint)",
                        i + 1,
                        i + 1,
                        joint.tau_r_max
                    ),
                );
            }
        }
        plant.inputs_mut().clone_from(&self.inputs);
        plant.set_time(t);
        plant.advance(h).map_err(|e| {
            Refusal::error(format!("the step from t = {t} with h = {h} failed: {e}"))
        })?;
        let outputs = self.outputs.get_or_insert_with(Outputs::default);
        plant.outputs_into(outputs);
        Ok(())
    }

    /// s: the plant's time (the start time before initialization), for fmi2LastSuccessfulTime.
    pub fn last_successful_time(&self) -> f64 {
        self.plant.as_ref().map_or(self.start_time, |p| p.time())
    }

    /// Whether the plant asks the master to end the simulation (fmi2Terminated).
    pub fn terminate_simulation(&self) -> bool {
        self.terminate_simulation
    }

    /// The record for fmi2GetFMUstate.
    pub fn record(&self) -> StateRecord {
        StateRecord {
            machine: self.state,
            params: self.params.clone(),
            inputs: self.inputs.clone(),
            plant: self.plant.as_ref().map(Plant::snapshot),
            start_time: self.start_time,
            stop_time: self.stop_time,
            terminate_simulation: self.terminate_simulation,
        }
    }

    /// fmi2SetFMUstate: validates the record completely before touching the instance.
    pub fn restore(&mut self, record: &StateRecord) -> Outcome {
        record
            .params
            .validate()
            .map_err(|e| Refusal::error(format!("saved state has invalid parameters: {e}")))?;
        if record.inputs.first_non_finite().is_some()
            || record.inputs.tau_d.len() != record.params.n()
        {
            return Err(Refusal::error("saved state has invalid inputs"));
        }
        if record.params.n() != self.params.n() {
            return Err(Refusal::error(
                "saved state has a different number of joints",
            ));
        }
        if matches!(record.machine, State::StartAndEnd | State::StepInProgress) {
            return Err(Refusal::error(format!(
                "saved state is in state {:?}, which cannot be restored",
                record.machine
            )));
        }
        let plant = match &record.plant {
            Some(s) => Some(
                Plant::restore(s.clone())
                    .map_err(|e| Refusal::error(format!("saved plant state is invalid: {e}")))?,
            ),
            None => None,
        };
        if plant.is_none()
            && !matches!(
                record.machine,
                State::Instantiated | State::InitializationMode | State::Terminated
            )
        {
            return Err(Refusal::error(
                "saved state lacks the plant state its machine state needs",
            ));
        }
        self.state = record.machine;
        self.params = record.params.clone();
        self.inputs = record.inputs.clone();
        self.start_time = record.start_time;
        self.stop_time = record.stop_time;
        self.terminate_simulation = record.terminate_simulation;
        self.plant = plant;
        self.outputs = None;
        if let Some(p) = self.plant.as_mut() {
            self.outputs = Some(p.outputs());
        }
        Ok(())
    }
}
