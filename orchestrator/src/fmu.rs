//! The FMU side of the co-simulation: any FMI 2.0 or FMI 3.0 Co-Simulation FMU, behind one
//! interface that does not say which.
//!
//! [`describe`] reads an FMU's `modelDescription.xml` (the version decides the parser) into a
//! [`Description`]: header, interfaces with their capability flags, variables. [`Slave`] loads and
//! initializes one instance and then offers what the lockstep loop needs: the outputs in model
//! order, read as `f64` (Real, Float32/64, every integer type and Enumeration as numbers, Booleans
//! as 0/1), the setting of Real and Boolean inputs, `doStep`, FMU state save and restore where the
//! FMU declares it, and terminate. FMI 2.0 goes through the `fmi` crate (`fmu/v2.rs`); FMI 3.0 uses
//! the `fmi` crate's import and its raw binding (`fmu/v3.rs`), since `fmi` 0.8 has no FMI 3.0
//! FMU-state API.
//!
//! Not supported: Model Exchange (the orchestrator steps Co-Simulation FMUs only), FMI 3.0 event
//! mode, clocks and array variables (array outputs are not recorded, with a warning), String and
//! Binary variables (listed by `describe`, never recorded or set).

mod v2;
mod v3;

use crate::scenario::ParameterValue;
use anyhow::{anyhow, bail, Context, Result};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Which FMI standard a model description follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl fmt::Display for FmiVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(match self {
            FmiVersion::V2 => "2.0",
            FmiVersion::V3 => "3.0",
        })
    }
}

/// What the orchestrator moves a variable as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
}

/// The C type a variable is read and written through: FMI 2.0 uses Float64 (Real), Int32
/// (Integer, Enumeration) and Boolean; FMI 3.0 any of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Access {
    Float64,
    Float32,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
}

impl Access {
    fn kind(self) -> VarType {
        match self {
            Access::Float64 | Access::Float32 => VarType::Real,
            Access::Boolean => VarType::Boolean,
            _ => VarType::Integer,
        }
    }
}

/// One FMU variable the orchestrator can read or set.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub kind: VarType,
    pub(crate) access: Access,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    StructuralParameter,
    Input,
    Output,
    Local,
    Independent,
    Dependent,
}

impl fmt::Display for Causality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::StructuralParameter => "structuralParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
            Causality::Dependent => "dependent",
        })
    }
}

/// A variable as `modelDescription.xml` declares it.
#[derive(Clone, Debug, PartialEq)]
pub struct VariableInfo {
    pub name: String,
    pub vr: u32,
    /// the type as the XML spells it: Real, Integer, Boolean, String, Enumeration (2.0); Float64,
    /// Int32, ..., Binary, Clock (3.0)
    pub fmi_type: String,
    /// how the orchestrator moves it (`None`: it cannot, e.g. a String or an array)
    pub kind: Option<VarType>,
    pub causality: Causality,
    /// constant, fixed, tunable, discrete, continuous (the standard's default when not declared)
    pub variability: String,
    pub description: String,
    /// FMI 3.0 array dimensions, as declared (a size, or the value reference that holds it)
    pub dimensions: Vec<String>,
    pub(crate) access: Option<Access>,
}

impl VariableInfo {
    /// "Real", "Integer" or "Boolean" when the orchestrator can move it, else the FMI type.
    pub fn kind_name(&self) -> String {
        match self.kind {
            Some(kind) => format!("{kind:?}"),
            None => self.fmi_type.clone(),
        }
    }

    /// The type with its dimensions, as `info` prints it: `Float64[3]`.
    pub fn type_text(&self) -> String {
        let dims: String = self.dimensions.iter().map(|d| format!("[{d}]")).collect();
        format!("{}{dims}", self.fmi_type)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InterfaceKind {
    CoSimulation,
    ModelExchange,
    ScheduledExecution,
}

impl fmt::Display for InterfaceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(match self {
            InterfaceKind::CoSimulation => "Co-Simulation",
            InterfaceKind::ModelExchange => "Model Exchange",
            InterfaceKind::ScheduledExecution => "Scheduled Execution",
        })
    }
}

/// A capability attribute of an interface element.
#[derive(Clone, Debug, PartialEq)]
pub struct Capability {
    /// the attribute's name, as in the XML (`canGetAndSetFMUstate` in 2.0, `...FMUState` in 3.0)
    pub name: &'static str,
    /// its value as declared, `None` when the attribute is absent
    pub declared: Option<String>,
    /// what an absent attribute means
    pub default: &'static str,
}

impl Capability {
    fn flag(name: &'static str, value: Option<bool>) -> Self {
        Self {
            name,
            declared: value.map(|v| v.to_string()),
            default: "false",
        }
    }

    fn number(name: &'static str, value: Option<String>, default: &'static str) -> Self {
        Self {
            name,
            declared: value,
            default,
        }
    }

    /// The value in force: declared, or the default.
    pub fn value(&self) -> &str {
        self.declared.as_deref().unwrap_or(self.default)
    }
}

/// An interface the FMU implements (`<CoSimulation>`, `<ModelExchange>`, ...).
#[derive(Clone, Debug, PartialEq)]
pub struct Interface {
    pub kind: InterfaceKind,
    pub model_identifier: String,
    pub capabilities: Vec<Capability>,
}

impl Interface {
    pub fn capability(&self, name: &str) -> Option<&Capability> {
        self.capabilities.iter().find(|c| c.name == name)
    }
}

/// `<DefaultExperiment>`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DefaultExperiment {
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub tolerance: Option<f64>,
    pub step: Option<f64>,
}

/// An FMU's `modelDescription.xml`, whichever its FMI version.
#[derive(Clone, Debug, PartialEq)]
pub struct Description {
    pub version: FmiVersion,
    /// `fmiVersion` as written (for example "2.0" or "3.0")
    pub fmi_version: String,
    pub model_name: String,
    pub description: Option<String>,
    pub generation_tool: Option<String>,
    /// the GUID (2.0) or the instantiationToken (3.0)
    pub token: String,
    pub interfaces: Vec<Interface>,
    pub default_experiment: Option<DefaultExperiment>,
    /// in model order
    pub variables: Vec<VariableInfo>,
}

impl Description {
    /// "GUID" or "instantiationToken".
    pub fn token_name(&self) -> &'static str {
        match self.version {
            FmiVersion::V2 => "GUID",
            FmiVersion::V3 => "instantiationToken",
        }
    }

    pub fn interface(&self, kind: InterfaceKind) -> Option<&Interface> {
        self.interfaces.iter().find(|i| i.kind == kind)
    }

    /// The Co-Simulation interface, or an error saying what the FMU offers instead.
    pub fn co_simulation(&self) -> Result<&Interface> {
        self.interface(InterfaceKind::CoSimulation).ok_or_else(|| {
            let offered: Vec<String> = self.interfaces.iter().map(|i| i.kind.to_string()).collect();
            anyhow!(
                "the FMU implements {} only: the orchestrator steps Co-Simulation FMUs",
                if offered.is_empty() {
                    "no interface".to_string()
                } else {
                    offered.join(" and ")
                }
            )
        })
    }

    /// Whether the Co-Simulation interface declares `canGetAndSetFMUstate` (2.0) or
    /// `canGetAndSetFMUState` (3.0) true.
    pub fn can_get_and_set_state(&self) -> bool {
        self.co_simulation().is_ok_and(|cs| {
            cs.capabilities
                .iter()
                .any(|c| c.name.eq_ignore_ascii_case("canGetAndSetFMUstate") && c.value() == "true")
        })
    }
}

/// The FMI version `fmiVersion` names: "2.0" and "3.0" and their minor or beta versions.
fn version_of(fmi_version: &str) -> Result<FmiVersion> {
    let major = fmi_version.trim().split('.').next().unwrap_or("");
    match major {
        "2" => Ok(FmiVersion::V2),
        "3" => Ok(FmiVersion::V3),
        _ => bail!("fmiVersion=\"{fmi_version}\": the orchestrator reads FMI 2.0 and FMI 3.0 FMUs"),
    }
}

/// An unpacked FMU of either version.
enum Unpacked {
    V2(fmi::fmi2::import::Fmi2Import),
    V3(fmi::fmi3::import::Fmi3Import),
}

/// Unpacks `path` with the parser of its FMI version.
fn unpack(path: &Path) -> Result<(Unpacked, Description)> {
    let peek = fmi::import::peek_descr_path(path)
        .with_context(|| format!("reading the modelDescription.xml of {}", path.display()))?;
    let version =
        version_of(&peek.fmi_version).with_context(|| format!("loading {}", path.display()))?;
    let context = || format!("loading the FMI {version} FMU {}", path.display());
    Ok(match version {
        FmiVersion::V2 => {
            let import = fmi::import::from_path(path).with_context(context)?;
            let description = v2::describe(&import);
            (Unpacked::V2(import), description)
        }
        FmiVersion::V3 => {
            let import = fmi::import::from_path(path).with_context(context)?;
            let description = v3::describe(&import);
            (Unpacked::V3(import), description)
        }
    })
}

/// The model description of the FMU at `path`, for `orchestrator info` and for checks before a
/// run.
pub fn describe(path: &Path) -> Result<Description> {
    Ok(unpack(path)?.1)
}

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

    pub fn set_booleans(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        if vrs.is_empty() {
            return Ok(());
        }
        self.instance
            .set_booleans(vrs, values)
            .context("the FMU refused the command")
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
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
    fn the_version_comes_from_the_major_number() {
        assert_eq!(version_of("2.0").unwrap(), FmiVersion::V2);
        assert_eq!(version_of("3.0").unwrap(), FmiVersion::V3);
        assert_eq!(version_of("3.0-beta.2").unwrap(), FmiVersion::V3);
        let e = version_of("1.0").unwrap_err().to_string();
        assert!(e.contains("FMI 2.0 and FMI 3.0"), "{e}");
        assert!(version_of("4.0").is_err() && version_of("").is_err());
    }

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
