//! The field wiring: which FMU output fills which [`PlantState`] field, and which FMU input each
//! command field drives, resolved once against the FMU from the scenario's `[connections]` and the
//! wire schema (`vsj_protocol::schema`).

use crate::fmu::{Slave, VarType};
use crate::scenario::Connections;
use anyhow::{anyhow, Result};
use vsj_protocol::{
    Access, CommandValues, PlantState, StepReply, ValueKind, COMMAND_FIELDS, STATE_FIELDS,
};

/// Where each message field comes from, resolved once against the FMU.
pub struct Wiring {
    joints: usize,
    /// per [`STATE_FIELDS`] entry: the output slot of each joint (one for a scalar), if connected
    state: Vec<(Access, Vec<Option<usize>>)>,
    contact: Option<usize>,
    /// per [`COMMAND_FIELDS`] entry that drives the FMU: the input of each joint, if connected
    command: Vec<(usize, Vec<Option<u32>>)>,
}

/// Why a connection cannot be made, naming the table that fixes it.
fn missing(table: &str, field: &str, variable: &str, what: &str) -> anyhow::Error {
    anyhow!(
        "connection: the FMU has no {what} {variable:?} for the {field} field: map it in \
         [{table}] ({field} = \"<FMU variable>\"), or leave it unconnected with {field} = \"\""
    )
}

fn output_slot(slave: &Slave, name: &str) -> Option<usize> {
    slave.outputs().iter().position(|v| v.name == name)
}

impl Wiring {
    /// Resolves the connections against the FMU's variables. A field missing from the table is
    /// unconnected; a name the FMU does not have is an error that says what to write.
    pub fn resolve(slave: &Slave, c: &Connections) -> Result<Self> {
        let n = c.joints;
        let state = STATE_FIELDS
            .iter()
            .map(|field| {
                let pattern = c.state.get(field.wire).map_or("", String::as_str);
                let count = if field.per_joint() { n } else { 1 };
                let slots = (0..count)
                    .map(|i| {
                        Connections::variable(pattern, i)
                            .map(|name| {
                                output_slot(slave, &name).ok_or_else(|| {
                                    missing("connections.state", field.wire, &name, "output")
                                })
                            })
                            .transpose()
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok((field.access, slots))
            })
            .collect::<Result<_>>()?;
        let contact = Connections::variable(&c.contact, 0)
            .map(|name| {
                output_slot(slave, &name).ok_or_else(|| {
                    anyhow!(
                        "connection: the FMU has no output {name:?} for the contact flag: set \
                         [connections] contact = \"<FMU output>\", or contact = \"\" for none"
                    )
                })
            })
            .transpose()?;
        let command = COMMAND_FIELDS
            .iter()
            .enumerate()
            .filter(|(_, field)| field.fmu.is_some())
            .map(|(index, field)| {
                let pattern = c.command.get(field.wire).map_or("", String::as_str);
                let kind = match field.kind {
                    ValueKind::Real => VarType::Real,
                    ValueKind::Boolean => VarType::Boolean,
                };
                let inputs = (0..n)
                    .map(|i| {
                        Connections::variable(pattern, i)
                            .map(|name| {
                                let var = slave.variable(&name).ok_or_else(|| {
                                    missing("connections.command", field.wire, &name, "input")
                                })?;
                                if var.kind != kind {
                                    return Err(anyhow!(
                                        "connection: {name} is {:?}, {} needs {kind:?}",
                                        var.kind,
                                        field.wire
                                    ));
                                }
                                Ok(var.vr)
                            })
                            .transpose()
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok((index, inputs))
            })
            .collect::<Result<_>>()?;
        Ok(Self {
            joints: n,
            state,
            contact,
            command,
        })
    }

    /// The joint count of the command and of the per-joint fields.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Fills `state` from the output vector `values` (unconnected fields are 0), reusing its vectors.
    pub fn fill_state(&self, values: &[f64], state: &mut PlantState) {
        let get = |slot: &Option<usize>| slot.map_or(0.0, |i| values[i]);
        for (access, slots) in &self.state {
            match access {
                Access::Scalar { set, .. } => *set(state) = get(&slots[0]),
                Access::PerJoint { set, .. } => {
                    let v = set(state);
                    v.clear();
                    v.extend(slots.iter().map(get));
                }
            }
        }
    }

    /// The PlantState of the output vector `values`.
    pub fn state(&self, values: &[f64]) -> PlantState {
        let mut state = PlantState::default();
        self.fill_state(values, &mut state);
        state
    }

    /// Whether the contact output says the impact acts.
    pub fn contact(&self, values: &[f64]) -> bool {
        self.contact.is_some_and(|i| values[i] != 0.0)
    }

    /// Applies a command to the FMU's connected inputs.
    pub fn apply(&self, slave: &mut Slave, reply: &StepReply) -> Result<()> {
        let (mut vrs, mut values) = (vec![], vec![]);
        let (mut bool_vrs, mut bools) = (vec![], vec![]);
        for (index, inputs) in &self.command {
            match (COMMAND_FIELDS[*index].values)(reply) {
                CommandValues::Real(source) => {
                    for (vr, v) in inputs.iter().zip(source) {
                        if let Some(vr) = vr {
                            vrs.push(*vr);
                            values.push(*v);
                        }
                    }
                }
                CommandValues::Boolean(source) => {
                    for (vr, b) in inputs.iter().zip(source) {
                        if let Some(vr) = vr {
                            bool_vrs.push(*vr);
                            bools.push(*b);
                        }
                    }
                }
            }
        }
        slave.set_reals(&vrs, &values)?;
        slave.set_booleans(&bool_vrs, &bools)
    }
}
