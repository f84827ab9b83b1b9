//! What an FMU's `modelDescription.xml` says, whichever its FMI version: the header, the
//! interfaces with their capability flags, and the variables, with how the orchestrator moves
//! each.

use anyhow::{anyhow, bail, Result};
use std::fmt;

/// Which FMI standard a model description follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0 (`fmiVersion="2.0"`)
    V2,
    /// FMI 3.0 (`fmiVersion="3.0"`, its betas included)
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
    /// a floating-point number: FMI 2.0 Real, FMI 3.0 Float64 or Float32
    Real,
    /// an integer: FMI 2.0 Integer or Enumeration, FMI 3.0 any integer type or Enumeration
    Integer,
    /// a Boolean, read as 0 or 1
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
    pub(super) fn kind(self) -> VarType {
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
    /// the variable's name, as in `modelDescription.xml`
    pub name: String,
    /// its value reference
    pub vr: u32,
    /// what the orchestrator moves it as
    pub kind: VarType,
    pub(crate) access: Access,
}

/// A variable's `causality`, as FMI 2.0 and FMI 3.0 define it (FMI 2.0 has neither
/// `structuralParameter` nor `dependent`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// `parameter`: set before initialization, constant during the run
    Parameter,
    /// `calculatedParameter`: computed by the FMU from the parameters
    CalculatedParameter,
    /// `structuralParameter` (FMI 3.0): a parameter that may change array sizes
    StructuralParameter,
    /// `input`: set by the importer, here from the controller's command
    Input,
    /// `output`: read by the importer, here recorded and sent to the controller
    Output,
    /// `local`: internal to the FMU, readable only
    Local,
    /// `independent`: the independent variable, usually time
    Independent,
    /// `dependent` (FMI 3.0): a variable that depends on others but is no output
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
    /// the variable's name
    pub name: String,
    /// its value reference
    pub vr: u32,
    /// the type as the XML spells it: Real, Integer, Boolean, String, Enumeration (2.0); Float64,
    /// Int32, ..., Binary, Clock (3.0)
    pub fmi_type: String,
    /// how the orchestrator moves it (`None`: it cannot, e.g. a String or an array)
    pub kind: Option<VarType>,
    /// its causality (`local` when not declared, the standard's default)
    pub causality: Causality,
    /// constant, fixed, tunable, discrete, continuous (the standard's default when not declared)
    pub variability: String,
    /// its `description` attribute, empty when absent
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

/// An FMI interface type: the element of `modelDescription.xml` that declares it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InterfaceKind {
    /// `<CoSimulation>`: the FMU brings its own solver and is stepped with `doStep`, the only one
    /// the orchestrator runs
    CoSimulation,
    /// `<ModelExchange>`: the importer integrates the FMU's derivatives
    ModelExchange,
    /// `<ScheduledExecution>` (FMI 3.0): the importer activates the FMU's clocked partitions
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
    pub(super) fn flag(name: &'static str, value: Option<bool>) -> Self {
        Self {
            name,
            declared: value.map(|v| v.to_string()),
            default: "false",
        }
    }

    pub(super) fn number(name: &'static str, value: Option<String>, default: &'static str) -> Self {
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
    /// which interface it is
    pub kind: InterfaceKind,
    /// `modelIdentifier`: the name of the FMU's shared library, and the prefix of its functions
    /// in FMI 2.0
    pub model_identifier: String,
    /// its capability attributes, each listed whether declared or not
    pub capabilities: Vec<Capability>,
}

impl Interface {
    /// The capability attribute `name`, spelled as in the XML; None if it is not among those
    /// listed for this interface.
    pub fn capability(&self, name: &str) -> Option<&Capability> {
        self.capabilities.iter().find(|c| c.name == name)
    }
}

/// `<DefaultExperiment>`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DefaultExperiment {
    /// `startTime`, s
    pub start: Option<f64>,
    /// `stopTime`, s
    pub stop: Option<f64>,
    /// `tolerance`: the relative tolerance the FMU's solver should use
    pub tolerance: Option<f64>,
    /// `stepSize`: the suggested communication step, s
    pub step: Option<f64>,
}

/// An FMU's `modelDescription.xml`, whichever its FMI version.
#[derive(Clone, Debug, PartialEq)]
pub struct Description {
    /// the FMI version, which decided the parser
    pub version: FmiVersion,
    /// `fmiVersion` as written (for example "2.0" or "3.0")
    pub fmi_version: String,
    /// `modelName`
    pub model_name: String,
    /// the model's `description` attribute
    pub description: Option<String>,
    /// `generationTool`: what exported the FMU
    pub generation_tool: Option<String>,
    /// the GUID (2.0) or the instantiationToken (3.0)
    pub token: String,
    /// the interfaces the FMU implements: Co-Simulation, Model Exchange, Scheduled Execution, in
    /// that order
    pub interfaces: Vec<Interface>,
    /// `<DefaultExperiment>`, when declared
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

    /// The interface of `kind`, if the FMU implements it.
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
pub(super) fn version_of(fmi_version: &str) -> Result<FmiVersion> {
    let major = fmi_version.trim().split('.').next().unwrap_or("");
    match major {
        "2" => Ok(FmiVersion::V2),
        "3" => Ok(FmiVersion::V3),
        _ => bail!("fmiVersion=\"{fmi_version}\": the orchestrator reads FMI 2.0 and FMI 3.0 FMUs"),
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
}
