//! The controller as a plain-Rust model for `fmu-kit`: its parameters, its inputs (a wire
//! [`PlantState`] and `contact`), its outputs (the last [`StepReply`]) and when a command is
//! computed.
//!
//! One command per communication point `t_k = start + k step`, the very request the orchestrator
//! would send there (`seq = k`, `t_k`, `dt = step`):
//! - it is computed from the inputs of that point, the first time an output is read after an input
//!   was set there (direct feedthrough), or at `doStep` if no output was read;
//! - until an input is set at a point, the outputs hold the previous point's command: a master that
//!   steps every FMU and then passes values (Jacobi) thus applies each command one step late,
//!   rather than a command computed from stale inputs;
//! - an input changed after the point's command was computed is refused, since the command (and the
//!   policy's state, or the remote controller's) cannot be taken back;
//! - `doStep(t_k, h)` needs `h = step`, and commits the command.

use crate::runtime::{self, Runtime, ZenohParams};
use crate::variables::{self, Param, Slot, JOINTS, TABLE};
use fmu_kit::model::{FmiVersion, Info, Model, Value, Variable};
use std::time::Duration;
use vsj_protocol::{
    Access, CommandValues, Encoding, PlantState, PolicyKind, StepReply, StepRequest,
    COMMAND_FIELDS, STATE_FIELDS, VERSION,
};

/// The model's GUID (FMI 2.0 `guid`).
pub const GUID: &str = "{6c0e3a52-3f7e-4d1b-9a55-0b7a1c2d9e41}";

/// Which transport a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// `embedded`: the policy runs inside the FMU
    Embedded,
    /// `zenoh`: each communication point is one request to a running controller
    Zenoh,
}

impl std::str::FromStr for Transport {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "embedded" => Ok(Transport::Embedded),
            "zenoh" => Ok(Transport::Zenoh),
            other => Err(format!(
                "unknown transport {other:?}: use \"embedded\" or \"zenoh\""
            )),
        }
    }
}

/// The parameters, with the String ones as given.
#[derive(Clone, Debug, PartialEq)]
struct Params {
    transport: Transport,
    policy: PolicyKind,
    settings: String,
    /// s
    step: f64,
    endpoint: String,
    run: String,
    encoding: Encoding,
    timeout_ms: i32,
    wait_ms: i32,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            transport: Transport::Embedded,
            policy: PolicyKind::default(),
            settings: String::new(),
            step: variables::DEFAULT_STEP,
            endpoint: variables::DEFAULT_ENDPOINT.into(),
            run: "default".into(),
            encoding: Encoding::Bincode,
            timeout_ms: variables::DEFAULT_TIMEOUT_MS,
            wait_ms: variables::DEFAULT_WAIT_MS,
        }
    }
}

/// The controller FMU's model: its parameters, the request of the current communication point
/// (whose plant state and contact are the inputs) and the command computed for it (the outputs).
pub struct ControllerModel {
    params: Params,
    /// the request of the current point: its state and contact are the inputs
    request: StepRequest,
    /// s
    start: f64,
    /// the index of the current communication point
    k: u64,
    /// the outputs: the command of the current point, or the previous point's (held)
    command: Option<StepReply>,
    /// whether `command` was computed at the current point
    computed_here: bool,
    /// whether an input was set at the current point
    inputs_set_here: bool,
    /// the policy or the controller link; built at initialization, never copied
    runtime: Option<Runtime>,
}

impl Clone for ControllerModel {
    /// A copy without the runtime: for the Initialization Mode preview (FMU states are not
    /// offered, since a policy cannot be copied).
    fn clone(&self) -> Self {
        Self {
            params: self.params.clone(),
            request: self.request.clone(),
            start: self.start,
            k: self.k,
            command: self.command.clone(),
            computed_here: self.computed_here,
            inputs_set_here: self.inputs_set_here,
            runtime: None,
        }
    }
}

fn positive_ms(name: &str, ms: i32) -> Result<Duration, String> {
    if ms > 0 {
        Ok(Duration::from_millis(ms as u64))
    } else {
        Err(format!("{name} must be > 0 ms, got {ms}"))
    }
}

impl ControllerModel {
    /// s: the time of point `k`, as the orchestrator computes it.
    fn time_of(&self, k: u64) -> f64 {
        self.start + k as f64 * self.params.step
    }

    fn state_value(&self, field: usize, joint: usize) -> f64 {
        match STATE_FIELDS[field].access {
            Access::Scalar { get, .. } => get(&self.request.state),
            Access::PerJoint { get, .. } => get(&self.request.state)[joint],
        }
    }

    fn state_slot(&mut self, field: usize, joint: usize) -> &mut f64 {
        match STATE_FIELDS[field].access {
            Access::Scalar { set, .. } => set(&mut self.request.state),
            Access::PerJoint { set, .. } => &mut set(&mut self.request.state)[joint],
        }
    }

    /// Records that an input changes to `changed` (whether its value differs); refused once the
    /// point's command is computed.
    fn input_set(&mut self, name: &str, changed: bool) -> Result<(), String> {
        if self.computed_here && changed {
            return Err(format!(
                "{name} changed after the command at t = {} was computed from the inputs: this \
                 controller computes one command per communication point, so set every input \
                 before reading an output",
                self.time_of(self.k)
            ));
        }
        self.inputs_set_here = true;
        Ok(())
    }

    /// The command of the current point, from the inputs as they are.
    fn compute(&mut self) -> Result<(), String> {
        let k = self.k;
        self.request.seq = k;
        self.request.t = self.time_of(k);
        self.request.dt = self.params.step;
        let Some(runtime) = self.runtime.as_mut() else {
            // a zenoh-mode preview: no request before the run starts
            return Ok(());
        };
        let reply = runtime.step(&self.request, JOINTS)?;
        self.command = Some(reply);
        self.computed_here = true;
        Ok(())
    }

    fn command_value(&self, field: usize, joint: usize) -> Value {
        let Some(reply) = &self.command else {
            // before the first command: no torque, brakes released, no stiffness command
            return match COMMAND_FIELDS[field].kind {
                vsj_protocol::ValueKind::Real => Value::Float64(0.0),
                vsj_protocol::ValueKind::Boolean => Value::Boolean(false),
            };
        };
        match (COMMAND_FIELDS[field].values)(reply) {
            CommandValues::Real(values) => Value::Float64(values[joint]),
            CommandValues::Boolean(values) => Value::Boolean(values[joint]),
        }
    }

    fn zenoh_params(&self) -> Result<ZenohParams, String> {
        vsj_protocol::keys::validate_run(&self.params.run)
            .map_err(|e| format!("zenoh.run: {e}"))?;
        Ok(ZenohParams {
            endpoint: self.params.endpoint.clone(),
            run: self.params.run.clone(),
            encoding: self.params.encoding,
            timeout: positive_ms("zenoh.timeout_ms", self.params.timeout_ms)?,
            wait: positive_ms("zenoh.wait_ms", self.params.wait_ms)?,
        })
    }

    fn check_step(&self) -> Result<(), String> {
        if self.params.step.is_finite() && self.params.step > 0.0 {
            Ok(())
        } else {
            Err(format!(
                "step must be finite and > 0 s, got {}",
                self.params.step
            ))
        }
    }
}

impl Model for ControllerModel {
    const INFO: Info = Info {
        identifier: "vsj_controller",
        description: "The VSJ soft-grasp controller (SPEC section 4): the plant's outputs in, \
                      the commands out, one command per communication point",
        version: FmiVersion::V2,
        token: GUID,
        can_get_and_set_state: None,
        // not used: the model takes each communication step whole
        internal_step: variables::DEFAULT_STEP,
        default_experiment: (0.0, 5.0, variables::DEFAULT_STEP),
        enumerations: &[],
    };
    const DIRECT_FEEDTHROUGH: bool = true;
    const VARIABLE_COMMUNICATION_STEP: bool = false;

    fn variables() -> &'static [Variable] {
        &TABLE.variables
    }

    fn new() -> Self {
        Self {
            params: Params::default(),
            request: StepRequest {
                version: VERSION,
                run: "default".into(),
                seq: 0,
                t: 0.0,
                dt: variables::DEFAULT_STEP,
                contact: false,
                state: PlantState::zeros(JOINTS),
            },
            start: 0.0,
            k: 0,
            command: None,
            computed_here: false,
            inputs_set_here: false,
            runtime: None,
        }
    }

    fn get(&self, vr: u32) -> Option<Value> {
        Some(match variables::slot(vr)? {
            Slot::Param(Param::Step) => Value::Float64(self.params.step),
            Slot::Param(Param::TimeoutMs) => Value::Int32(self.params.timeout_ms),
            Slot::Param(Param::WaitMs) => Value::Int32(self.params.wait_ms),
            Slot::Param(_) => return None,
            Slot::State { field, joint } => Value::Float64(self.state_value(field, joint)),
            Slot::Contact => Value::Boolean(self.request.contact),
            Slot::Command { field, joint } => self.command_value(field, joint),
        })
    }

    fn set(&mut self, vr: u32, value: Value) -> Result<(), String> {
        let name = TABLE.variables[vr as usize].name;
        match (variables::slot(vr), value) {
            (Some(Slot::Param(Param::Step)), Value::Float64(x)) => self.params.step = x,
            (Some(Slot::Param(Param::TimeoutMs)), Value::Int32(ms)) => self.params.timeout_ms = ms,
            (Some(Slot::Param(Param::WaitMs)), Value::Int32(ms)) => self.params.wait_ms = ms,
            (Some(Slot::State { field, joint }), Value::Float64(x)) => {
                if !x.is_finite() {
                    return Err("the value must be finite".into());
                }
                let changed = self.state_value(field, joint).to_bits() != x.to_bits();
                self.input_set(name, changed)?;
                *self.state_slot(field, joint) = x;
            }
            (Some(Slot::Contact), Value::Boolean(b)) => {
                self.input_set(name, self.request.contact != b)?;
                self.request.contact = b;
            }
            _ => return Err("not settable".into()),
        }
        Ok(())
    }

    fn get_string(&self, vr: u32) -> Option<String> {
        let p = &self.params;
        Some(match variables::slot(vr)? {
            Slot::Param(Param::Transport) => match p.transport {
                Transport::Embedded => "embedded".into(),
                Transport::Zenoh => "zenoh".into(),
            },
            Slot::Param(Param::Policy) => p.policy.name().into(),
            Slot::Param(Param::Settings) => p.settings.clone(),
            Slot::Param(Param::Endpoint) => p.endpoint.clone(),
            Slot::Param(Param::Run) => p.run.clone(),
            Slot::Param(Param::Encoding) => p.encoding.to_string(),
            _ => return None,
        })
    }

    fn set_string(&mut self, vr: u32, value: &str) -> Result<(), String> {
        let p = &mut self.params;
        match variables::slot(vr) {
            Some(Slot::Param(Param::Transport)) => p.transport = value.parse()?,
            Some(Slot::Param(Param::Policy)) => p.policy = value.parse()?,
            Some(Slot::Param(Param::Settings)) => p.settings = value.to_string(),
            Some(Slot::Param(Param::Endpoint)) => p.endpoint = value.to_string(),
            Some(Slot::Param(Param::Run)) => p.run = value.to_string(),
            Some(Slot::Param(Param::Encoding)) => p.encoding = value.parse()?,
            _ => return Err(format!("value reference {vr} is not a String variable")),
        }
        Ok(())
    }

    fn setup_experiment(&mut self, start: f64, _stop: Option<f64>) {
        self.start = start;
    }

    /// Builds the policy, or connects to the controller (and waits for it).
    fn initialize(&mut self) -> Result<(), String> {
        self.check_step()?;
        self.request.run = self.params.run.clone();
        self.runtime = Some(match self.params.transport {
            Transport::Embedded => runtime::embedded(self.params.policy, &self.params.settings)?,
            Transport::Zenoh => runtime::zenoh(&self.zenoh_params()?)?,
        });
        self.k = 0;
        self.command = None;
        self.computed_here = false;
        Ok(())
    }

    /// Initialization Mode: with the embedded transport, the command the inputs so far would get
    /// at the start (on a policy built for the preview); with zenoh, no request is sent before
    /// the run starts, so the outputs stay at their values before the first command.
    fn preview(&self) -> Result<Self, String> {
        let mut preview = self.clone();
        preview.check_step()?;
        match self.params.transport {
            Transport::Embedded => {
                preview.runtime = Some(runtime::embedded(
                    self.params.policy,
                    &self.params.settings,
                )?);
            }
            Transport::Zenoh => {
                preview.zenoh_params()?;
            }
        }
        Ok(preview)
    }

    fn evaluate(&mut self) -> Result<(), String> {
        let held = self.command.is_some() && !self.inputs_set_here;
        if self.computed_here || held {
            return Ok(());
        }
        self.compute()
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        let step = self.params.step;
        if (h - step).abs() > 1e-9 * step {
            return Err(format!(
                "doStep with h = {h} s, but this controller computes its commands for steps of \
                 step = {step} s: set the parameter step to the master's communication step"
            ));
        }
        let expected = self.time_of(self.k);
        if (t - expected).abs() > 1e-9 * step {
            return Err(format!(
                "doStep at t = {t} s, but the current communication point is t = {expected} s"
            ));
        }
        if !self.computed_here {
            self.compute()?;
        }
        self.k += 1;
        self.computed_here = false;
        self.inputs_set_here = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::vr_of;

    fn model(policy: &str) -> ControllerModel {
        let mut m = ControllerModel::new();
        m.set_string(vr_of("policy").unwrap(), policy).unwrap();
        m.set_string(
            vr_of("settings").unwrap(),
            "[soft_grasp]\nmode = \"direct\"\n[fixed]\nmode = \"direct\"\n",
        )
        .unwrap();
        m.initialize().unwrap();
        m
    }

    fn output(m: &mut ControllerModel, name: &str) -> Value {
        m.evaluate().unwrap();
        m.get(vr_of(name).unwrap()).unwrap()
    }

    #[test]
    fn the_table_holds_the_kit_invariants() {
        fmu_kit::model::check_table::<ControllerModel>();
    }

    #[test]
    fn one_command_per_point_held_until_inputs_arrive() {
        let mut m = model("fixed");
        let q1 = vr_of("q[1]").unwrap();
        let contact = vr_of("contact").unwrap();
        m.set(q1, Value::Float64(0.01)).unwrap();
        assert_eq!(output(&mut m, "brake[1]"), Value::Boolean(false));
        let first = output(&mut m, "tau_d[1]");
        // the same value again is no change; another one is refused
        m.set(q1, Value::Float64(0.01)).unwrap();
        let err = m.set(q1, Value::Float64(0.02)).unwrap_err();
        assert!(
            err.contains("q[1] changed after the command at t = 0"),
            "{err}"
        );
        m.do_step(0.0, 0.01).unwrap();
        // no input set at the new point: the outputs hold the previous command
        assert_eq!(output(&mut m, "tau_d[1]"), first);
        m.set(contact, Value::Boolean(true)).unwrap();
        assert_eq!(output(&mut m, "brake[1]"), Value::Boolean(true));
        assert_eq!(m.command.as_ref().unwrap().seq, 1);
        // a step of another size, or at another time, is refused
        assert!(m.do_step(0.01, 0.02).unwrap_err().contains("step = 0.01"));
        assert!(m.do_step(0.5, 0.01).unwrap_err().contains("t = 0.01"));
        m.do_step(0.01, 0.01).unwrap();
        // doStep without any read computes the point's command itself
        m.set(contact, Value::Boolean(false)).unwrap();
        m.do_step(0.02, 0.01).unwrap();
        assert_eq!(m.command.as_ref().unwrap().seq, 2);
        assert_eq!(
            m.get(vr_of("brake[2]").unwrap()),
            Some(Value::Boolean(true)),
            "the brakes stay latched"
        );
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let mut m = ControllerModel::new();
        let err = m.set_string(vr_of("policy").unwrap(), "magic").unwrap_err();
        assert!(err.contains("magic") && err.contains("soft-grasp"), "{err}");
        let err = m
            .set_string(vr_of("transport").unwrap(), "carrier-pigeon")
            .unwrap_err();
        assert!(err.contains("embedded"), "{err}");
        assert!(m
            .set_string(vr_of("zenoh.encoding").unwrap(), "xml")
            .is_err());
        m.set_string(vr_of("settings").unwrap(), "[soft_grasp]\nbogus = 1\n")
            .unwrap();
        let err = m.initialize().unwrap_err();
        assert!(err.contains("bogus"), "{err}");
        let mut m = ControllerModel::new();
        m.set(vr_of("step").unwrap(), Value::Float64(0.0)).unwrap();
        assert!(m.initialize().unwrap_err().contains("step must be"));
        let mut m = ControllerModel::new();
        m.set_string(vr_of("transport").unwrap(), "zenoh").unwrap();
        m.set(vr_of("zenoh.timeout_ms").unwrap(), Value::Int32(0))
            .unwrap();
        let err = m.preview().err().unwrap();
        assert!(err.contains("zenoh.timeout_ms"), "{err}");
        assert!(ControllerModel::new()
            .set(vr_of("q[1]").unwrap(), Value::Float64(f64::INFINITY))
            .is_err());
    }
}
