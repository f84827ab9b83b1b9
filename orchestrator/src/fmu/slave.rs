//! A loaded, initialized FMU ([`Slave`]) and its saved states ([`Checkpoint`]), over the FMI 2.0
//! or FMI 3.0 instance behind it.

use super::{unpack, v2, v3, Access, Causality, Description, Unpacked, Var, VarType};
use crate::scenario::ParameterValue;
use anyhow::{anyhow, bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// The instance behind a [`Slave`]: one per FMI version (boxed: the bindings are large tables).
enum Instance {
    V2(Box<v2::Instance>),
    V3(Box<v3::Instance>),
}

impl Instance {
    fn set_real(&mut self, var: &Var, x: f64) -> Result<()> {
        match self {
            Instance::V2(i) => i.set_reals(&[var.vr], &[x]),
            Instance::V3(i) => i.set_number(var.access, var.vr, Number::Real(x)),
        }
    }

    fn set_integer(&mut self, var: &Var, x: i64) -> Result<()> {
        match self {
            Instance::V2(i) => {
                let x = i32::try_from(x)
                    .map_err(|_| anyhow!("{} = {x} does not fit an Integer", var.name))?;
                i.set_integers(&[var.vr], &[x])
            }
            Instance::V3(i) => i.set_number(var.access, var.vr, Number::Integer(x)),
        }
    }

    fn set_booleans(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        match self {
            Instance::V2(i) => i.set_booleans(vrs, values),
            Instance::V3(i) => i.set_booleans(vrs, values),
        }
    }
}

/// A number for a setter: FMI 3.0 converts it to the variable's type, range-checked.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Number {
    Real(f64),
    Integer(i64),
}

/// The outputs read through one C type: their value references, and where each goes in the
/// output vector.
#[derive(Clone, Debug)]
pub(crate) struct Group {
    pub access: Access,
    pub vrs: Vec<u32>,
    pub slots: Vec<usize>,
}

/// A saved FMU state.
enum Saved {
    V2(fmi::fmi2::instance::FmuState),
    V3(usize),
}

/// A saved FMU state. One handle is taken from the FMU once and then overwritten in place by
/// [`Slave::save_state`], since every fresh state handle lives until the instance drops. It
/// belongs to the [`Slave`] that saved it (another refuses it).
#[derive(Default)]
pub struct Checkpoint {
    state: Option<(u64, Saved)>,
}

impl Checkpoint {
    /// Whether a state has been saved into it.
    pub fn is_saved(&self) -> bool {
        self.state.is_some()
    }
}

static NEXT_SLAVE: AtomicU64 = AtomicU64::new(1);

/// A loaded, initialized FMU.
pub struct Slave {
    id: u64,
    instance: Instance,
    description: Description,
    variables: Vec<Var>,
    outputs: Vec<Var>,
    groups: Vec<Group>,
    /// The unpacked FMU, removed when the slave drops (after the instance: fields drop in order).
    _unpacked: Unpacked,
}

/// The variables the orchestrator can move, and warnings for the outputs it cannot record.
fn movable(description: &Description) -> (Vec<Var>, Vec<Var>) {
    let mut variables = vec![];
    let mut outputs = vec![];
    for v in &description.variables {
        let Some(access) = v.access.filter(|_| v.dimensions.is_empty()) else {
            if v.causality == Causality::Output {
                log::warn!(
                    "output {} ({}) is not recorded: the orchestrator records scalar numbers and \
                     Booleans only",
                    v.name,
                    v.type_text()
                );
            }
            continue;
        };
        let var = Var {
            name: v.name.clone(),
            vr: v.vr,
            kind: access.kind(),
            access,
        };
        if v.causality == Causality::Output {
            outputs.push(var.clone());
        }
        variables.push(var);
    }
    (variables, outputs)
}

/// The outputs grouped by C type, in the order of their first appearance.
fn groups_of(outputs: &[Var]) -> Vec<Group> {
    let mut groups: Vec<Group> = vec![];
    for (slot, v) in outputs.iter().enumerate() {
        match groups.iter_mut().find(|g| g.access == v.access) {
            Some(g) => {
                g.vrs.push(v.vr);
                g.slots.push(slot);
            }
            None => groups.push(Group {
                access: v.access,
                vrs: vec![v.vr],
                slots: vec![slot],
            }),
        }
    }
    groups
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
        let (unpacked, description) = unpack(path)?;
        let cs = description.co_simulation()?;
        let (variables, outputs) = movable(&description);
        let mut instance = match &unpacked {
            Unpacked::V2(import) => {
                Instance::V2(Box::new(v2::Instance::new(import, instance_name)?))
            }
            Unpacked::V3(import) => Instance::V3(Box::new(v3::Instance::new(
                import,
                &cs.model_identifier,
                &description.token,
                instance_name,
                description.can_get_and_set_state(),
            )?)),
        };
        for (name, value) in overrides {
            let var =
                variables.iter().find(|v| &v.name == name).ok_or_else(|| {
                    match description.variables.iter().find(|v| &v.name == name) {
                        Some(v) => anyhow!(
                            "{name} is {}: only numbers and Booleans can be set",
                            v.type_text()
                        ),
                        None => anyhow!("the FMU has no variable {name:?}"),
                    }
                })?;
            let set = match (var.kind, value) {
                (VarType::Real, ParameterValue::Real(x)) => instance.set_real(var, *x),
                (VarType::Real, ParameterValue::Integer(x)) => instance.set_real(var, *x as f64),
                (VarType::Integer, ParameterValue::Integer(x)) => instance.set_integer(var, *x),
                (VarType::Boolean, ParameterValue::Boolean(x)) => {
                    instance.set_booleans(&[var.vr], &[*x])
                }
                (kind, value) => bail!("{name} is {kind:?}, but the scenario gives {value:?}"),
            };
            set.with_context(|| format!("setting {name} = {value:?} was refused by the FMU"))?;
        }
        match &mut instance {
            Instance::V2(i) => i.initialize(start, stop)?,
            Instance::V3(i) => i.initialize(start, stop)?,
        }
        let groups = groups_of(&outputs);
        Ok(Self {
            id: NEXT_SLAVE.fetch_add(1, Ordering::Relaxed),
            instance,
            description,
            variables,
            outputs,
            groups,
            _unpacked: unpacked,
        })
    }

    /// The model description the slave was loaded from.
    pub fn description(&self) -> &Description {
        &self.description
    }

    /// Every output the orchestrator records, in model order (the trajectory's columns).
    pub fn outputs(&self) -> &[Var] {
        &self.outputs
    }

    /// The variable `name`, if the orchestrator can move it (a scalar number or Boolean).
    pub fn variable(&self, name: &str) -> Option<&Var> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The current value of the variable `name` as a number (a Real, an integer, or a Boolean as
    /// 0/1); None if the FMU has no such variable or refuses to give it.
    pub fn real_value(&mut self, name: &str) -> Option<f64> {
        let var = self.variable(name)?;
        let group = Group {
            access: var.access,
            vrs: vec![var.vr],
            slots: vec![0],
        };
        let mut value = [0.0];
        match &mut self.instance {
            Instance::V2(i) => i.read(std::slice::from_ref(&group), &mut value),
            Instance::V3(i) => i.read(std::slice::from_ref(&group), &mut value),
        }
        .ok()?;
        Some(value[0])
    }

    /// Reads every output into `values` (integers as numbers, Booleans as 0/1), one call per C
    /// type.
    pub fn read_outputs(&mut self, values: &mut [f64]) -> Result<()> {
        match &mut self.instance {
            Instance::V2(i) => i.read(&self.groups, values),
            Instance::V3(i) => i.read(&self.groups, values),
        }
    }

    /// Sets Real inputs (FMI 3.0: Float64 or Float32).
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        if vrs.is_empty() {
            return Ok(());
        }
        match &mut self.instance {
            Instance::V2(i) => i.set_reals(vrs, values),
            Instance::V3(i) => {
                // FMI 3.0 value references are unique across types
                let access = |vr: u32| {
                    self.variables
                        .iter()
                        .find(|v| v.vr == vr)
                        .map_or(Access::Float64, |v| v.access)
                };
                if vrs.iter().all(|vr| access(*vr) == Access::Float64) {
                    i.set_float64s(vrs, values)
                } else {
                    vrs.iter()
                        .zip(values)
                        .try_for_each(|(vr, x)| i.set_number(access(*vr), *vr, Number::Real(*x)))
                }
            }
        }
        .context("the FMU refused the command")
    }

    /// Sets Boolean inputs.
    pub fn set_booleans(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        if vrs.is_empty() {
            return Ok(());
        }
        self.instance
            .set_booleans(vrs, values)
            .context("the FMU refused the command")
    }

    /// Advances the FMU over one communication step from `t` by `h`, both s. `Some(time)` when the
    /// FMU asked to end the simulation (FMI 2.0: Discard with `fmi2Terminated`; FMI 3.0:
    /// `terminateSimulation`), at the time it reached (`lastSuccessfulTime`): a normal end, after
    /// which only its outputs may be read. Returning early (FMI 3.0) is an error, since the
    /// orchestrator does not allow it.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Option<f64>> {
        match &mut self.instance {
            Instance::V2(i) => i.do_step(t, h),
            Instance::V3(i) => i.do_step(t, h),
        }
    }

    /// Whether the modelDescription declares `canGetAndSetFMUstate` (`...FMUState` in FMI 3.0).
    pub fn can_get_and_set_state(&self) -> bool {
        self.description.can_get_and_set_state()
    }

    /// Saves the FMU's current state into `checkpoint`, reusing its handle.
    pub fn save_state(&mut self, checkpoint: &mut Checkpoint) -> Result<()> {
        if !self.can_get_and_set_state() {
            bail!("the FMU does not declare canGetAndSetFMUstate: its state cannot be saved");
        }
        match (&mut self.instance, &checkpoint.state) {
            (Instance::V2(i), Some((id, Saved::V2(state)))) if *id == self.id => {
                i.update_state(state)
            }
            (Instance::V3(i), Some((id, Saved::V3(state)))) if *id == self.id => {
                i.update_state(*state)
            }
            (_, Some(_)) => bail!("the checkpoint was saved by another FMU instance"),
            (Instance::V2(i), None) => {
                checkpoint.state = Some((self.id, Saved::V2(i.save_state()?)));
                Ok(())
            }
            (Instance::V3(i), None) => {
                checkpoint.state = Some((self.id, Saved::V3(i.save_state()?)));
                Ok(())
            }
        }
    }

    /// Rolls the FMU back to `checkpoint`.
    pub fn restore_state(&mut self, checkpoint: &Checkpoint) -> Result<()> {
        match (&mut self.instance, &checkpoint.state) {
            (_, None) => bail!("no FMU checkpoint has been saved"),
            (Instance::V2(i), Some((id, Saved::V2(state)))) if *id == self.id => {
                i.restore_state(state)
            }
            (Instance::V3(i), Some((id, Saved::V3(state)))) if *id == self.id => {
                i.restore_state(*state)
            }
            _ => bail!("the checkpoint was saved by another FMU instance"),
        }
    }

    /// Ends the simulation (`fmi2Terminate`, `fmi3Terminate`), ignoring the status the FMU returns:
    /// the instance is freed when the slave drops either way.
    pub fn terminate(&mut self) {
        match &mut self.instance {
            Instance::V2(i) => i.terminate(),
            Instance::V3(i) => i.terminate(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_grouped_by_c_type_keeping_their_slots() {
        let var = |name: &str, vr, access: Access| Var {
            name: name.into(),
            vr,
            kind: access.kind(),
            access,
        };
        let outputs = [
            var("a", 1, Access::Float64),
            var("b", 7, Access::Boolean),
            var("c", 2, Access::Float64),
            var("d", 9, Access::UInt64),
        ];
        let groups = groups_of(&outputs);
        assert_eq!(groups.len(), 3);
        assert_eq!(
            (groups[0].vrs.clone(), groups[0].slots.clone()),
            (vec![1, 2], vec![0, 2])
        );
        assert_eq!(
            (groups[1].access, groups[1].slots.clone()),
            (Access::Boolean, vec![1])
        );
        assert_eq!(
            (groups[2].access, groups[2].slots.clone()),
            (Access::UInt64, vec![3])
        );
        assert_eq!(outputs[3].kind, VarType::Integer);
    }
}
