//! FMI 2.0 Co-Simulation through the `fmi` crate.

use super::{
    Access, Capability, Causality, DefaultExperiment, Description, FmiVersion, Group, Interface,
    InterfaceKind, VariableInfo,
};
use anyhow::{anyhow, Result};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, FmuState, InstanceCS};
use fmi::fmi2::schema::{self, ScalarVariableElement};
use fmi::fmi2::Fmi2Error;
use fmi::traits::{FmiImport, FmiInstance, FmiStatus};

fn causality(c: &schema::Causality) -> Causality {
    match c {
        schema::Causality::Parameter => Causality::Parameter,
        schema::Causality::CalculatedParameter => Causality::CalculatedParameter,
        schema::Causality::Input => Causality::Input,
        schema::Causality::Output => Causality::Output,
        schema::Causality::Local => Causality::Local,
        schema::Causality::Independent => Causality::Independent,
    }
}

fn variable(v: &schema::ScalarVariable) -> VariableInfo {
    let (fmi_type, access) = match &v.elem {
        ScalarVariableElement::Real(_) => ("Real", Some(Access::Float64)),
        ScalarVariableElement::Integer(_) => ("Integer", Some(Access::Int32)),
        ScalarVariableElement::Enumeration => ("Enumeration", Some(Access::Int32)),
        ScalarVariableElement::Boolean(_) => ("Boolean", Some(Access::Boolean)),
        ScalarVariableElement::String => ("String", None),
    };
    // FMI 2.0 §2.2.7: variability defaults to continuous
    let variability = v
        .variability
        .as_ref()
        .map_or("continuous".to_string(), |x| x.to_string());
    VariableInfo {
        name: v.name.clone(),
        vr: v.value_reference,
        fmi_type: fmi_type.to_string(),
        kind: access.map(Access::kind),
        causality: causality(&v.causality),
        variability,
        description: v.description.clone().unwrap_or_default(),
        dimensions: vec![],
        access,
    }
}

fn number<T: ToString>(x: Option<T>) -> Option<String> {
    x.map(|x| x.to_string())
}

pub(super) fn describe(import: &Fmi2Import) -> Description {
    let md = import.model_description();
    let mut interfaces = vec![];
    if let Some(cs) = &md.co_simulation {
        interfaces.push(Interface {
            kind: InterfaceKind::CoSimulation,
            model_identifier: cs.model_identifier.clone(),
            capabilities: vec![
                Capability::flag("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state),
                Capability::flag("canSerializeFMUstate", cs.can_serialize_fmu_state),
                Capability::flag(
                    "canHandleVariableCommunicationStepSize",
                    cs.can_handle_variable_communication_step_size,
                ),
                Capability::flag("canInterpolateInputs", cs.can_interpolate_inputs),
                Capability::number(
                    "maxOutputDerivativeOrder",
                    number(cs.max_output_derivative_order),
                    "0",
                ),
                Capability::flag("canRunAsynchronuously", cs.can_run_asynchronuously),
                Capability::flag("needsExecutionTool", cs.needs_execution_tool),
                Capability::flag(
                    "canBeInstantiatedOnlyOncePerProcess",
                    cs.can_be_instantiated_only_once_per_process,
                ),
                Capability::flag(
                    "canNotUseMemoryManagementFunctions",
                    cs.can_not_use_memory_management_functions,
                ),
                Capability::flag(
                    "providesDirectionalDerivative",
                    cs.provides_directional_derivative,
                ),
            ],
        });
    }
    if let Some(me) = &md.model_exchange {
        interfaces.push(Interface {
            kind: InterfaceKind::ModelExchange,
            model_identifier: me.model_identifier.clone(),
            capabilities: vec![
                Capability::flag("canGetAndSetFMUstate", me.can_get_and_set_fmu_state),
                Capability::flag("canSerializeFMUstate", me.can_serialize_fmu_state),
                Capability::flag(
                    "completedIntegratorStepNotNeeded",
                    me.completed_integrator_step_not_needed,
                ),
                Capability::flag("needsExecutionTool", me.needs_execution_tool),
                Capability::flag(
                    "canBeInstantiatedOnlyOncePerProcess",
                    me.can_be_instantiated_only_once_per_process,
                ),
                Capability::flag(
                    "canNotUseMemoryManagementFunctions",
                    me.can_not_use_memory_management_functions,
                ),
                Capability::flag(
                    "providesDirectionalDerivative",
                    me.provides_directional_derivative,
                ),
            ],
        });
    }
    Description {
        version: FmiVersion::V2,
        fmi_version: md.fmi_version.clone(),
        model_name: md.model_name.clone(),
        description: md.description.clone(),
        generation_tool: md.generation_tool.clone(),
        token: md.guid.clone(),
        interfaces,
        default_experiment: md.default_experiment.as_ref().map(|d| DefaultExperiment {
            start: d.start_time,
            stop: d.stop_time,
            tolerance: d.tolerance,
            step: d.step_size,
        }),
        variables: md.get_model_variables().map(variable).collect(),
    }
}

/// An FMI 2.0 Co-Simulation instance, with the buffers that read its outputs.
pub(super) struct Instance {
    instance: InstanceCS,
    reals: Vec<f64>,
    ints: Vec<i32>,
}

impl Instance {
    pub fn new(import: &Fmi2Import, instance_name: &str) -> Result<Self> {
        let instance = import
            .instantiate_cs(instance_name, false, true)
            .map_err(|e| anyhow!("instantiating the FMU: {e}"))?;
        Ok(Self {
            instance,
            reals: vec![],
            ints: vec![],
        })
    }

    pub fn initialize(&mut self, start: f64, stop: f64) -> Result<()> {
        FmiInstance::enter_initialization_mode(&mut self.instance, None, start, Some(stop))
            .map_err(|e| anyhow!("entering initialization mode: {e}"))?;
        FmiInstance::exit_initialization_mode(&mut self.instance)
            .map_err(|e| anyhow!("exiting initialization mode (are the parameters valid?): {e}"))?;
        Ok(())
    }

    pub fn read(&mut self, groups: &[Group], values: &mut [f64]) -> Result<()> {
        for g in groups {
            let n = g.vrs.len();
            match g.access {
                Access::Float64 => {
                    self.reals.resize(n, 0.0);
                    self.instance
                        .get_real(&g.vrs, &mut self.reals)
                        .map_err(|e| anyhow!("fmi2GetReal failed: {e}"))?;
                    for (slot, x) in g.slots.iter().zip(&self.reals) {
                        values[*slot] = *x;
                    }
                }
                Access::Int32 | Access::Boolean => {
                    self.ints.resize(n, 0);
                    let got = if g.access == Access::Boolean {
                        self.instance.get_boolean(&g.vrs, &mut self.ints)
                    } else {
                        self.instance.get_integer(&g.vrs, &mut self.ints)
                    };
                    got.map_err(|e| anyhow!("fmi2Get{:?} failed: {e}", g.access))?;
                    for (slot, i) in g.slots.iter().zip(&self.ints) {
                        values[*slot] = if g.access == Access::Boolean {
                            f64::from(u8::from(*i != 0))
                        } else {
                            f64::from(*i)
                        };
                    }
                }
                other => unreachable!("FMI 2.0 has no {other:?} variables"),
            }
        }
        Ok(())
    }

    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.instance
            .set_real(vrs, values)
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2SetReal failed: {e}"))
    }

    pub fn set_integers(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        self.instance
            .set_integer(vrs, values)
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2SetInteger failed: {e}"))
    }

    pub fn set_booleans(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        let ints: Vec<i32> = values.iter().map(|&b| i32::from(b)).collect();
        self.instance
            .set_boolean(vrs, &ints)
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2SetBoolean failed: {e}"))
    }

    /// fmi2DoStep; `Some(time)` when the FMU asked to end the simulation at that time.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Option<f64>> {
        // noSetFMUStatePriorToCurrentPoint is false: a resumed run rolls back to a checkpoint.
        match self.instance.do_step(t, h, false) {
            Ok(_) => Ok(None),
            // FMI 2.0 §4.2.3: Discard with fmi2Terminated true is the FMU asking to end the run
            Err(Fmi2Error::Discard) if self.instance.terminated().unwrap_or(false) => {
                let last = self.instance.last_successful_time().map_err(|e| {
                    anyhow!(
                        "the FMU asked to end the simulation in fmi2DoStep({t}, {h}), but \
                             fmi2GetRealStatus(fmi2LastSuccessfulTime) failed: {e}"
                    )
                })?;
                Ok(Some(last))
            }
            Err(e) => Err(anyhow!("fmi2DoStep({t}, {h}) failed: {e}")),
        }
    }

    pub fn save_state(&mut self) -> Result<FmuState> {
        self.instance
            .get_fmu_state()
            .map_err(|e| anyhow!("fmi2GetFMUstate (checkpoint) failed: {e}"))
    }

    pub fn update_state(&mut self, state: &FmuState) -> Result<()> {
        self.instance
            .update_fmu_state(state)
            .ok()
            .map(|_| ())
            .map_err(|e| anyhow!("fmi2GetFMUstate (checkpoint) failed: {e}"))
    }

    pub fn restore_state(&mut self, state: &FmuState) -> Result<()> {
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
