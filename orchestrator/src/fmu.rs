//! The FMU side of the co-simulation, through the `fmi` crate: any FMI 2.0 CS FMU.

use crate::scenario::ParameterValue;
use anyhow::{anyhow, bail, Context, Result};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, FmuState, InstanceCS};
use fmi::fmi2::schema::{Causality, ScalarVariableElement};
use fmi::traits::{FmiImport, FmiInstance, FmiStatus};
use std::collections::BTreeMap;
use std::path::Path;

/// FMI base types the orchestrator moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
}

/// One FMU variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub kind: VarType,
}

/// A loaded, initialized FMU.
pub struct Slave {
    _import: Fmi2Import,
    instance: InstanceCS,
    variables: Vec<Var>,
    outputs: Vec<Var>,
    real_output_vrs: Vec<u32>,
    real_output_slots: Vec<usize>,
    bool_output_vrs: Vec<u32>,
    bool_output_slots: Vec<usize>,
    bool_buffer: Vec<i32>,
    real_buffer: Vec<f64>,
    can_get_and_set_state: bool,
}

/// A saved FMU state. One handle is taken from the FMU once and then overwritten in place by
/// [`Slave::save_state`], since every fresh `fmi2GetFMUstate` handle lives until the instance drops.
/// It belongs to the [`Slave`] that saved it.
#[derive(Default)]
pub struct Checkpoint {
    state: Option<FmuState>,
}

impl Checkpoint {
    pub fn is_saved(&self) -> bool {
        self.state.is_some()
    }
}

fn kind_of(elem: &ScalarVariableElement) -> Option<VarType> {
    match elem {
        ScalarVariableElement::Real(_) => Some(VarType::Real),
        ScalarVariableElement::Integer(_) | ScalarVariableElement::Enumeration => {
            Some(VarType::Integer)
        }
        ScalarVariableElement::Boolean(_) => Some(VarType::Boolean),
        ScalarVariableElement::String => None,
    }
}

/// The variables of an FMU, for `orchestrator info`.
pub fn describe(path: &Path) -> Result<Vec<(String, u32, String, String, String)>> {
    let import: Fmi2Import =
        fmi::import::from_path(path).with_context(|| format!("loading {}", path.display()))?;
    let md = import.model_description();
    Ok(md
        .get_model_variables()
        .map(|v| {
            let kind = match &v.elem {
                ScalarVariableElement::Real(_) => "Real",
                ScalarVariableElement::Integer(_) => "Integer",
                ScalarVariableElement::Boolean(_) => "Boolean",
                ScalarVariableElement::String => "String",
                ScalarVariableElement::Enumeration => "Enumeration",
            };
            (
                v.name.clone(),
                v.value_reference,
                kind.to_string(),
                format!("{:?}", v.causality).to_lowercase(),
                v.description.clone().unwrap_or_default(),
            )
        })
        .collect())
}

impl Slave {
    /// Loads the FMU, applies start-value overrides by name, and initializes it.
    pub fn open(
        path: &Path,
        instance_name: &str,
        overrides: &BTreeMap<String, ParameterValue>,
        start: f64,
        stop: f64,
    ) -> Result<Self> {
        let import: Fmi2Import = fmi::import::from_path(path)
            .with_context(|| format!("loading the FMU {}", path.display()))?;
        let md = import.model_description();
        let can_get_and_set_state = md
            .co_simulation
            .as_ref()
            .and_then(|cs| cs.can_get_and_set_fmu_state)
            .unwrap_or(false);
        let variables: Vec<Var> = md
            .get_model_variables()
            .filter_map(|v| kind_of(&v.elem).map(|kind| (v, kind)))
            .map(|(v, kind)| Var {
                name: v.name.clone(),
                vr: v.value_reference,
                kind,
            })
            .collect();
        let outputs: Vec<Var> = md
            .get_model_variables()
            .filter(|v| v.causality == Causality::Output)
            .filter_map(|v| {
                kind_of(&v.elem).map(|kind| Var {
                    name: v.name.clone(),
                    vr: v.value_reference,
                    kind,
                })
            })
            .collect();
        let mut instance = import
            .instantiate_cs(instance_name, false, true)
            .map_err(|e| anyhow!("instantiating the FMU: {e}"))?;
        for (name, value) in overrides {
            let var = variables
                .iter()
                .find(|v| &v.name == name)
                .ok_or_else(|| anyhow!("the FMU has no variable {name:?}"))?;
            let status = match (var.kind, value) {
                (VarType::Real, ParameterValue::Real(x)) => instance.set_real(&[var.vr], &[*x]),
                (VarType::Real, ParameterValue::Integer(x)) => {
                    instance.set_real(&[var.vr], &[*x as f64])
                }
                (VarType::Integer, ParameterValue::Integer(x)) => {
                    let x = i32::try_from(*x)
                        .map_err(|_| anyhow!("{name} = {x} does not fit an Integer"))?;
                    instance.set_integer(&[var.vr], &[x])
                }
                (VarType::Boolean, ParameterValue::Boolean(x)) => {
                    instance.set_boolean(&[var.vr], &[*x as i32])
                }
                (kind, value) => bail!("{name} is {kind:?}, but the scenario gives {value:?}"),
            };
            status
                .map_err(|e| anyhow!("setting {name} = {value:?} was refused by the FMU: {e}"))?;
        }
        FmiInstance::enter_initialization_mode(&mut instance, None, start, Some(stop))
            .map_err(|e| anyhow!("entering initialization mode: {e}"))?;
        FmiInstance::exit_initialization_mode(&mut instance)
            .map_err(|e| anyhow!("exiting initialization mode (are the parameters valid?): {e}"))?;
        let mut slave = Self {
            _import: import,
            instance,
            real_output_vrs: vec![],
            real_output_slots: vec![],
            bool_output_vrs: vec![],
            bool_output_slots: vec![],
            bool_buffer: vec![],
            real_buffer: vec![],
            variables,
            outputs,
            can_get_and_set_state,
        };
        for (slot, v) in slave.outputs.iter().enumerate() {
            match v.kind {
                VarType::Boolean => {
                    slave.bool_output_vrs.push(v.vr);
                    slave.bool_output_slots.push(slot);
                }
                _ => {
                    slave.real_output_vrs.push(v.vr);
                    slave.real_output_slots.push(slot);
                }
            }
        }
        slave.bool_buffer = vec![0; slave.bool_output_vrs.len()];
        slave.real_buffer = vec![0.0; slave.real_output_vrs.len()];
        Ok(slave)
    }

    /// Every output, in model order (the trajectory's columns).
    pub fn outputs(&self) -> &[Var] {
        &self.outputs
    }

    pub fn variable(&self, name: &str) -> Option<&Var> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The current value of the Real variable `name`; None if the FMU has no such Real or refuses.
    pub fn real_value(&mut self, name: &str) -> Option<f64> {
        let var = self.variable(name)?;
        if var.kind != VarType::Real {
            return None;
        }
        let vr = var.vr;
        let mut value = [0.0];
        self.instance.get_real(&[vr], &mut value).ok()?;
        Some(value[0])
    }

    /// Reads every output into `values` (Booleans as 0/1), one call per type.
    pub fn read_outputs(&mut self, values: &mut [f64]) -> Result<()> {
        if !self.real_output_vrs.is_empty() {
            self.instance
                .get_real(&self.real_output_vrs, &mut self.real_buffer)
                .map_err(|e| anyhow!("fmi2GetReal failed: {e}"))?;
        }
        if !self.bool_output_vrs.is_empty() {
            self.instance
                .get_boolean(&self.bool_output_vrs, &mut self.bool_buffer)
                .map_err(|e| anyhow!("fmi2GetBoolean failed: {e}"))?;
        }
        for (slot, v) in self.real_output_slots.iter().zip(&self.real_buffer) {
            values[*slot] = *v;
        }
        for (slot, v) in self.bool_output_slots.iter().zip(&self.bool_buffer) {
            values[*slot] = if *v != 0 { 1.0 } else { 0.0 };
        }
        Ok(())
    }

    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        if vrs.is_empty() {
            return Ok(());
        }
        self.instance
            .set_real(vrs, values)
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2SetReal refused the command: {e}"))
    }

    pub fn set_booleans(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        if vrs.is_empty() {
            return Ok(());
        }
        let ints: Vec<i32> = values.iter().map(|&b| b as i32).collect();
        self.instance
            .set_boolean(vrs, &ints)
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2SetBoolean refused the command: {e}"))
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        self.instance
            .do_step(t, h, true)
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2DoStep({t}, {h}) failed: {e}"))
    }

    /// Whether the modelDescription declares `canGetAndSetFMUstate`.
    pub fn can_get_and_set_state(&self) -> bool {
        self.can_get_and_set_state
    }

    /// Saves the FMU's current state into `checkpoint`, reusing its handle.
    pub fn save_state(&mut self, checkpoint: &mut Checkpoint) -> Result<()> {
        match &checkpoint.state {
            Some(state) => self
                .instance
                .update_fmu_state(state)
                .ok()
                .map(|_| ())
                .map_err(|e| anyhow!("fmi2GetFMUstate (checkpoint) failed: {e}")),
            None => {
                let state = self
                    .instance
                    .get_fmu_state()
                    .map_err(|e| anyhow!("fmi2GetFMUstate (checkpoint) failed: {e}"))?;
                checkpoint.state = Some(state);
                Ok(())
            }
        }
    }

    /// Rolls the FMU back to `checkpoint`.
    pub fn restore_state(&mut self, checkpoint: &Checkpoint) -> Result<()> {
        let state = checkpoint
            .state
            .as_ref()
            .ok_or_else(|| anyhow!("no FMU checkpoint has been saved"))?;
        self.instance
            .set_fmu_state(state)
            .ok()
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2SetFMUstate (rollback) failed: {e}"))
    }

    pub fn terminate(&mut self) {
        let _ = Common::terminate(&mut self.instance);
    }
}
