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

mod description;
mod slave;
mod v2;
mod v3;

use description::version_of;
pub(crate) use description::Access;
pub use description::{
    Capability, Causality, DefaultExperiment, Description, FmiVersion, Interface, InterfaceKind,
    Var, VarType, VariableInfo,
};
pub use slave::{Checkpoint, Slave};
pub(crate) use slave::{Group, Number};

use anyhow::{Context, Result};
use std::path::Path;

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
