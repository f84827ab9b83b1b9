//! The FMU's variables, derived from the wire schema (`vsj_protocol::schema`) rather than listed
//! again: an input for every [`STATE_FIELDS`] entry under the plant FMU's output name (`base.omega`,
//! `q[1]`, ...) and `contact`, an output for every [`COMMAND_FIELDS`] entry (`tau_d[1]`, ...,
//! `theta_r_desired[2]`), and the parameters of the policy and the transport. Value references are
//! the rows' indices, so a lookup is an index.

use fmu_kit::model::{Causality, Type, Value, Variability, Variable};
use std::sync::LazyLock;
use vsj_protocol::{ValueKind, COMMAND_FIELDS, STATE_FIELDS};

/// The joints of the plant this FMU controls: the plant FMU's (`vsj_space_manipulator` has n = 2).
pub const JOINTS: usize = 2;

/// The parameters, in table order (value references 0 to 8).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// `transport`: `embedded` or `zenoh`
    Transport,
    /// `policy`: a `vsj_protocol::PolicyKind` name
    Policy,
    /// `settings`: the controller's TOML settings (`[soft_grasp]`, `[fixed]`, ...)
    Settings,
    /// `step`: the communication step the commands are computed for, s
    Step,
    /// `zenoh.endpoint`: where the controller listens
    Endpoint,
    /// `zenoh.run`: the `{run}` of the keys
    Run,
    /// `zenoh.encoding`: `bincode` or `json`
    Encoding,
    /// `zenoh.timeout_ms`: the wait for each reply
    TimeoutMs,
    /// `zenoh.wait_ms`: the wait for the controller's liveliness token at initialization
    WaitMs,
}

/// What a value reference stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// a parameter
    Param(Param),
    /// the input of [`STATE_FIELDS`]`[field]` for 0-based `joint` (0 for a scalar)
    State {
        /// the index into [`STATE_FIELDS`]
        field: usize,
        /// the 0-based joint (0 for a scalar field)
        joint: usize,
    },
    /// the `contact` input
    Contact,
    /// the output of [`COMMAND_FIELDS`]`[field]` for 0-based `joint`
    Command {
        /// the index into [`COMMAND_FIELDS`]
        field: usize,
        /// the 0-based joint
        joint: usize,
    },
}

/// The default endpoint: the one `orchestrator run --controller external` listens on.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";
/// The default communication step: the paper's scenario.
pub const DEFAULT_STEP: f64 = 0.01;
/// The default `zenoh.timeout_ms`: the wait for each reply, ms.
pub const DEFAULT_TIMEOUT_MS: i32 = 2000;
/// The default `zenoh.wait_ms`: the wait for the controller at initialization, ms.
pub const DEFAULT_WAIT_MS: i32 = 10000;

/// Every variable and what it stands for, by value reference.
pub struct Table {
    /// the variables, in model order: the row index is the value reference
    pub variables: Vec<Variable>,
    /// what each row stands for (`slots[vr]` goes with `variables[vr]`)
    pub slots: Vec<Slot>,
}

fn leak(text: String) -> &'static str {
    // the table is built once per process and lives as long as it
    text.leak()
}

fn parameter(name: &'static str, ty: Type, start: Value, description: &'static str) -> Variable {
    Variable {
        name,
        vr: 0,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        ty,
        start: Some(start),
        description,
        declared_type: None,
    }
}

fn build() -> Table {
    let mut rows: Vec<(Variable, Slot)> = vec![
        (
            parameter(
                "transport",
                Type::String,
                Value::String("embedded"),
                "embedded: the policy runs inside the FMU; zenoh: each step queries a running \
                 controller (controller-svc or any SPEC section 3 controller)",
            ),
            Slot::Param(Param::Transport),
        ),
        (
            parameter(
                "policy",
                Type::String,
                Value::String("soft-grasp"),
                "the control policy (embedded): any name vsj_protocol::PolicyKind knows, such as \
                 soft-grasp or fixed",
            ),
            Slot::Param(Param::Policy),
        ),
        (
            parameter(
                "settings",
                Type::String,
                Value::String(""),
                "the controller's TOML settings (embedded), as controller-svc --config reads them: \
                 [soft_grasp], [fixed], ...; empty for the defaults",
            ),
            Slot::Param(Param::Settings),
        ),
        (
            parameter(
                "step",
                Type::Float64,
                Value::Float64(DEFAULT_STEP),
                "the communication step the commands are computed for, s: doStep must use it",
            ),
            Slot::Param(Param::Step),
        ),
        (
            parameter(
                "zenoh.endpoint",
                Type::String,
                Value::String(DEFAULT_ENDPOINT),
                "zenoh transport: the endpoint the controller listens on (this FMU connects)",
            ),
            Slot::Param(Param::Endpoint),
        ),
        (
            parameter(
                "zenoh.run",
                Type::String,
                Value::String("default"),
                "zenoh transport: the run id, the {run} of vsj/{run}/controller/step",
            ),
            Slot::Param(Param::Run),
        ),
        (
            parameter(
                "zenoh.encoding",
                Type::String,
                Value::String("bincode"),
                "zenoh transport: bincode or json",
            ),
            Slot::Param(Param::Encoding),
        ),
        (
            parameter(
                "zenoh.timeout_ms",
                Type::Int32,
                Value::Int32(DEFAULT_TIMEOUT_MS),
                "zenoh transport: how long each step waits for the reply, ms",
            ),
            Slot::Param(Param::TimeoutMs),
        ),
        (
            parameter(
                "zenoh.wait_ms",
                Type::Int32,
                Value::Int32(DEFAULT_WAIT_MS),
                "zenoh transport: how long initialization waits for the controller, ms",
            ),
            Slot::Param(Param::WaitMs),
        ),
    ];
    for (field_index, field) in STATE_FIELDS.iter().enumerate() {
        let joints = if field.per_joint() { JOINTS } else { 1 };
        for joint in 0..joints {
            let name = leak(field.fmu_name(joint));
            rows.push((
                Variable {
                    name,
                    vr: 0,
                    causality: Causality::Input,
                    variability: Variability::Continuous,
                    ty: Type::Float64,
                    start: Some(Value::Float64(0.0)),
                    description: leak(format!(
                        "the plant's output {name}, {} (state.{})",
                        field.unit, field.wire
                    )),
                    declared_type: None,
                },
                Slot::State {
                    field: field_index,
                    joint,
                },
            ));
        }
    }
    rows.push((
        Variable {
            name: "contact",
            vr: 0,
            causality: Causality::Input,
            variability: Variability::Discrete,
            ty: Type::Boolean,
            start: Some(Value::Boolean(false)),
            description: "the plant's output contact: the impact force acts",
            declared_type: None,
        },
        Slot::Contact,
    ));
    for (field_index, field) in COMMAND_FIELDS.iter().enumerate() {
        for joint in 0..JOINTS {
            let name = leak(format!("{}[{}]", field.wire, joint + 1));
            let what = match field.fmu {
                Some(input) => format!(
                    "drives the plant's input {}",
                    input.replace("{i}", &(joint + 1).to_string())
                ),
                None => "for monitoring".to_string(),
            };
            rows.push((
                Variable {
                    name,
                    vr: 0,
                    causality: Causality::Output,
                    variability: match field.kind {
                        ValueKind::Real => Variability::Continuous,
                        ValueKind::Boolean => Variability::Discrete,
                    },
                    ty: match field.kind {
                        ValueKind::Real => Type::Float64,
                        ValueKind::Boolean => Type::Boolean,
                    },
                    start: None,
                    description: leak(format!(
                        "command {}{}: {what}",
                        field.wire,
                        if field.unit.is_empty() {
                            String::new()
                        } else {
                            format!(", {}", field.unit)
                        }
                    )),
                    declared_type: None,
                },
                Slot::Command {
                    field: field_index,
                    joint,
                },
            ));
        }
    }
    let (mut variables, mut slots) = (vec![], vec![]);
    for (vr, (mut variable, slot)) in rows.into_iter().enumerate() {
        variable.vr = vr as u32;
        variables.push(variable);
        slots.push(slot);
    }
    Table { variables, slots }
}

/// The table, built on first use.
pub static TABLE: LazyLock<Table> = LazyLock::new(build);

/// What `vr` stands for.
pub fn slot(vr: u32) -> Option<Slot> {
    TABLE.slots.get(vr as usize).copied()
}

/// The value reference of the variable `name`.
pub fn vr_of(name: &str) -> Option<u32> {
    TABLE
        .variables
        .iter()
        .find(|v| v.name == name)
        .map(|v| v.vr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_field_is_an_input_under_the_plant_name_and_every_command_an_output() {
        let inputs: Vec<&str> = TABLE
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Input)
            .map(|v| v.name)
            .collect();
        let per_joint = STATE_FIELDS.iter().filter(|f| f.per_joint()).count();
        assert_eq!(
            inputs.len(),
            STATE_FIELDS.len() - per_joint + per_joint * JOINTS + 1
        );
        for name in [
            "base.omega",
            "q[1]",
            "q[2]",
            "tau_R[2]",
            "momentum.L",
            "energy",
            "contact",
        ] {
            assert!(inputs.contains(&name), "{name}");
        }
        let outputs: Vec<&str> = TABLE
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| v.name)
            .collect();
        assert_eq!(
            outputs,
            [
                "tau_d[1]",
                "tau_d[2]",
                "brake[1]",
                "brake[2]",
                "tau_r[1]",
                "tau_r[2]",
                "k_cmd[1]",
                "k_cmd[2]",
                "k_desired[1]",
                "k_desired[2]",
                "theta_r_desired[1]",
                "theta_r_desired[2]"
            ]
        );
        // the command outputs are named as the plant's inputs they drive
        for field in COMMAND_FIELDS.iter() {
            if let Some(input) = field.fmu {
                for joint in 0..JOINTS {
                    let name = input.replace("{i}", &(joint + 1).to_string());
                    assert!(outputs.contains(&name.as_str()), "{name}");
                }
            }
        }
        for (i, v) in TABLE.variables.iter().enumerate() {
            assert_eq!(v.vr as usize, i);
            assert_eq!(vr_of(v.name), Some(v.vr));
        }
        assert_eq!(
            slot(vr_of("q[2]").unwrap()),
            Some(Slot::State { field: 6, joint: 1 })
        );
        assert_eq!(slot(TABLE.variables.len() as u32), None);
    }
}
