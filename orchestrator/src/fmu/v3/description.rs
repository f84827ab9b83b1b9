//! The FMI 3.0 `modelDescription.xml` as a [`Description`]: `fmi` 0.8's parse, with the
//! `<Enumeration>` variables it skips put back from the XML.

use crate::fmu::{
    Access, Capability, Causality, DefaultExperiment, Description, FmiVersion, Interface,
    InterfaceKind, VarType, VariableInfo,
};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::schema::{self, AbstractVariableTrait, ArrayableVariableTrait, Dimension, Variable};
use fmi::traits::FmiImport;

fn causality(c: schema::Causality) -> Causality {
    match c {
        schema::Causality::Parameter => Causality::Parameter,
        schema::Causality::CalculatedParameter => Causality::CalculatedParameter,
        schema::Causality::StructuralParameter => Causality::StructuralParameter,
        schema::Causality::Input => Causality::Input,
        schema::Causality::Output => Causality::Output,
        schema::Causality::Local => Causality::Local,
        schema::Causality::Independent => Causality::Independent,
        schema::Causality::Dependent => Causality::Dependent,
    }
}

/// The element name, how the orchestrator accesses it, and its dimensions.
fn typed(v: &Variable) -> (&'static str, Option<Access>, &[Dimension]) {
    match v {
        Variable::Float64(x) => ("Float64", Some(Access::Float64), x.dimensions()),
        Variable::Float32(x) => ("Float32", Some(Access::Float32), x.dimensions()),
        Variable::Int8(x) => ("Int8", Some(Access::Int8), x.dimensions()),
        Variable::UInt8(x) => ("UInt8", Some(Access::UInt8), x.dimensions()),
        Variable::Int16(x) => ("Int16", Some(Access::Int16), x.dimensions()),
        Variable::UInt16(x) => ("UInt16", Some(Access::UInt16), x.dimensions()),
        Variable::Int32(x) => ("Int32", Some(Access::Int32), x.dimensions()),
        Variable::UInt32(x) => ("UInt32", Some(Access::UInt32), x.dimensions()),
        Variable::Int64(x) => ("Int64", Some(Access::Int64), x.dimensions()),
        Variable::UInt64(x) => ("UInt64", Some(Access::UInt64), x.dimensions()),
        Variable::Boolean(x) => ("Boolean", Some(Access::Boolean), x.dimensions()),
        Variable::String(x) => ("String", None, x.dimensions()),
        Variable::Binary(x) => ("Binary", None, x.dimensions()),
        Variable::Clock(_) => ("Clock", None, &[]),
    }
}

fn variable(v: &Variable) -> VariableInfo {
    let (fmi_type, access, dims) = typed(v);
    let a: &dyn AbstractVariableTrait = match v {
        Variable::Float64(x) => x,
        Variable::Float32(x) => x,
        Variable::Int8(x) => x,
        Variable::UInt8(x) => x,
        Variable::Int16(x) => x,
        Variable::UInt16(x) => x,
        Variable::Int32(x) => x,
        Variable::UInt32(x) => x,
        Variable::Int64(x) => x,
        Variable::UInt64(x) => x,
        Variable::Boolean(x) => x,
        Variable::String(x) => x,
        Variable::Binary(x) => x,
        Variable::Clock(x) => x,
    };
    let dimensions: Vec<String> = dims
        .iter()
        .map(|d| match d {
            Dimension::Fixed(n) => n.to_string(),
            Dimension::Variable(vr) => format!("vr {vr}"),
        })
        .collect();
    VariableInfo {
        name: a.name().to_string(),
        vr: a.value_reference(),
        fmi_type: fmi_type.to_string(),
        kind: access.filter(|_| dimensions.is_empty()).map(Access::kind),
        causality: causality(a.causality()),
        variability: a.variability().to_string(),
        description: a.description().unwrap_or_default().to_string(),
        dimensions,
        access,
    }
}

fn number<T: ToString>(x: Option<T>) -> Option<String> {
    x.map(|x| x.to_string())
}

pub(in crate::fmu) fn describe(import: &Fmi3Import) -> Description {
    let md = import.model_description();
    let mut interfaces = vec![];
    if let Some(cs) = &md.co_simulation {
        interfaces.push(Interface {
            kind: InterfaceKind::CoSimulation,
            model_identifier: cs.model_identifier.clone(),
            capabilities: vec![
                Capability::flag("canGetAndSetFMUState", cs.can_get_and_set_fmu_state),
                Capability::flag("canSerializeFMUState", cs.can_serialize_fmu_state),
                Capability::flag(
                    "canHandleVariableCommunicationStepSize",
                    cs.can_handle_variable_communication_step_size,
                ),
                Capability::number(
                    "fixedInternalStepSize",
                    number(cs.fixed_internal_step_size),
                    "-",
                ),
                Capability::number(
                    "maxOutputDerivativeOrder",
                    number(cs.max_output_derivative_order),
                    "0",
                ),
                Capability::number(
                    "recommendedIntermediateInputSmoothness",
                    number(cs.recommended_intermediate_input_smoothness),
                    "0",
                ),
                Capability::flag("hasEventMode", cs.has_event_mode),
                Capability::flag(
                    "providesIntermediateUpdate",
                    cs.provides_intermediate_update,
                ),
                Capability::flag(
                    "mightReturnEarlyFromDoStep",
                    cs.might_return_early_from_do_step,
                ),
                Capability::flag(
                    "canReturnEarlyAfterIntermediateUpdate",
                    cs.can_return_early_after_intermediate_update,
                ),
                Capability::flag(
                    "providesEvaluateDiscreteStates",
                    cs.provides_evaluate_discrete_states,
                ),
                Capability::flag("needsExecutionTool", cs.needs_execution_tool),
                Capability::flag(
                    "canBeInstantiatedOnlyOncePerProcess",
                    cs.can_be_instantiated_only_once_per_process,
                ),
                Capability::flag(
                    "providesDirectionalDerivatives",
                    cs.provides_directional_derivatives,
                ),
                Capability::flag(
                    "providesAdjointDerivatives",
                    cs.provides_adjoint_derivatives,
                ),
                Capability::flag(
                    "providesPerElementDependencies",
                    cs.provides_per_element_dependencies,
                ),
            ],
        });
    }
    if let Some(me) = &md.model_exchange {
        interfaces.push(Interface {
            kind: InterfaceKind::ModelExchange,
            model_identifier: me.model_identifier.clone(),
            capabilities: vec![
                Capability::flag("canGetAndSetFMUState", me.can_get_and_set_fmu_state),
                Capability::flag("canSerializeFMUState", me.can_serialize_fmu_state),
                Capability::flag(
                    "needsCompletedIntegratorStep",
                    me.needs_completed_integrator_step,
                ),
                Capability::flag(
                    "providesEvaluateDiscreteStates",
                    me.provides_evaluate_discrete_states,
                ),
                Capability::flag("needsExecutionTool", me.needs_execution_tool),
                Capability::flag(
                    "canBeInstantiatedOnlyOncePerProcess",
                    me.can_be_instantiated_only_once_per_process,
                ),
                Capability::flag(
                    "providesDirectionalDerivatives",
                    me.provides_directional_derivatives,
                ),
            ],
        });
    }
    if let Some(se) = &md.scheduled_execution {
        interfaces.push(Interface {
            kind: InterfaceKind::ScheduledExecution,
            model_identifier: se.model_identifier.clone(),
            capabilities: vec![
                Capability::flag("canGetAndSetFMUState", se.can_get_and_set_fmu_state),
                Capability::flag("canSerializeFMUState", se.can_serialize_fmu_state),
                Capability::flag("needsExecutionTool", se.needs_execution_tool),
            ],
        });
    }
    Description {
        version: FmiVersion::V3,
        fmi_version: md.fmi_version.clone(),
        model_name: md.model_name.clone(),
        description: md.description.clone(),
        generation_tool: md.generation_tool.clone(),
        token: md.instantiation_token.clone(),
        interfaces,
        default_experiment: md.default_experiment.as_ref().map(|d| DefaultExperiment {
            start: d.start_time,
            stop: d.stop_time,
            tolerance: d.tolerance,
            step: d.step_size,
        }),
        variables: with_enumerations(import, md.model_variables.variables.iter().map(variable)),
    }
}

/// The variables in model order, with the `<Enumeration>` ones that `fmi` 0.8's parser skips
/// without a word put back in their places from the XML itself. FMI 3.0 reads and writes
/// enumerations as Int64.
fn with_enumerations(
    import: &Fmi3Import,
    parsed: impl Iterator<Item = VariableInfo>,
) -> Vec<VariableInfo> {
    let mut parsed = parsed.peekable();
    let xml = std::fs::read_to_string(import.archive_path().join("modelDescription.xml"));
    let Ok(xml) = xml else {
        return parsed.collect();
    };
    let Ok(doc) = roxmltree::Document::parse(&xml) else {
        return parsed.collect();
    };
    let Some(list) = doc
        .root_element()
        .children()
        .find(|n| n.has_tag_name("ModelVariables"))
    else {
        return parsed.collect();
    };
    let mut variables = vec![];
    for element in list.children().filter(|n| n.is_element()) {
        if !element.has_tag_name("Enumeration") {
            if let Some(v) = parsed.next_if(|v| Some(v.name.as_str()) == element.attribute("name"))
            {
                variables.push(v);
            }
            continue;
        }
        let (Some(name), Some(Ok(vr))) = (
            element.attribute("name"),
            element.attribute("valueReference").map(str::parse::<u32>),
        ) else {
            continue;
        };
        let dimensions: Vec<String> = element
            .children()
            .filter(|n| n.has_tag_name("Dimension"))
            .map(|d| {
                d.attribute("start")
                    .map(str::to_string)
                    .or_else(|| d.attribute("valueReference").map(|vr| format!("vr {vr}")))
                    .unwrap_or_default()
            })
            .collect();
        let declared = element
            .attribute("causality")
            .and_then(|c| c.parse::<schema::Causality>().ok())
            .unwrap_or_default();
        variables.push(VariableInfo {
            name: name.to_string(),
            vr,
            fmi_type: "Enumeration".to_string(),
            kind: dimensions.is_empty().then_some(VarType::Integer),
            causality: causality(declared),
            variability: element
                .attribute("variability")
                .unwrap_or("discrete")
                .to_string(),
            description: element
                .attribute("description")
                .unwrap_or_default()
                .to_string(),
            dimensions,
            access: Some(Access::Int64),
        });
    }
    // anything the walk above did not place (it should be nothing) goes at the end
    variables.extend(parsed);
    variables
}
