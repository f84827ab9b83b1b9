//! `modelDescription.xml` of a model, written from its [`Info`] and variable table, in the
//! model's FMI version. It declares only what the FMI layer implements, and avoids what the `fmi`
//! 0.8 parsers refuse although the standard allows it (`canHandleMultipleSetPerTimeInstant`,
//! annotations in a variable, and `unit` on an FMI 3.0 variable).
//!
//! The outputs' dependencies in ModelStructure follow [`Model::DIRECT_FEEDTHROUGH`]: none, or
//! every input.

use crate::model::{Causality, FmiVersion, Info, Model, Type, Value, Variability, Variable};
use std::fmt::Write;

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn number(x: f64) -> String {
    // Debug is the shortest text that reads back as the same f64 (and is a valid xs:double).
    format!("{x:?}")
}

fn value_text(value: Value) -> String {
    match value {
        Value::Float64(x) => number(x),
        Value::Int32(i) => i.to_string(),
        Value::UInt64(u) => u.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::Enumeration(i) => i.to_string(),
        Value::String(text) => escape(text),
    }
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Independent => "independent",
    }
}

fn variability(v: Variability) -> &'static str {
    match v {
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// The common attributes of a variable element: name, value reference, description, causality,
/// variability, `declaredType` on enumerations and `initial="exact"` on parameters.
fn attributes(v: &Variable) -> String {
    let mut a = format!(
        "name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"",
        escape(v.name),
        v.vr,
        escape(v.description),
        causality(v.causality),
        variability(v.variability)
    );
    if let Some(declared) = v.declared_type {
        let _ = write!(a, " declaredType=\"{}\"", escape(declared));
    }
    if v.causality == Causality::Parameter {
        a.push_str(" initial=\"exact\"");
    }
    a
}

/// `<TypeDefinitions>` with the enumeration types (FMI 3.0).
fn type_definitions(out: &mut String, info: &Info) {
    if info.enumerations.is_empty() {
        return;
    }
    let _ = writeln!(out, "  <TypeDefinitions>");
    for e in info.enumerations {
        let _ = writeln!(out, "    <EnumerationType name=\"{}\">", escape(e.name));
        for (item, value) in e.items {
            let _ = writeln!(
                out,
                "      <Item name=\"{}\" value=\"{value}\"/>",
                escape(item)
            );
        }
        let _ = writeln!(out, "    </EnumerationType>");
    }
    let _ = writeln!(out, "  </TypeDefinitions>");
}

fn header(out: &mut String, info: &Info) {
    let (start, stop, step) = info.default_experiment;
    let _ = writeln!(out, "  <LogCategories>");
    let _ = writeln!(
        out,
        "    <Category name=\"logEvents\" description=\"Steps and state changes\"/>"
    );
    let _ = writeln!(
        out,
        "    <Category name=\"logStatusError\" description=\"Refused calls and values\"/>"
    );
    let _ = writeln!(out, "  </LogCategories>");
    let _ = writeln!(
        out,
        "  <DefaultExperiment startTime=\"{}\" stopTime=\"{}\" stepSize=\"{}\"/>",
        number(start),
        number(stop),
        number(step)
    );
}

fn state_capability(info: &Info, attribute: &str) -> String {
    match info.can_get_and_set_state {
        None => String::new(),
        Some(flag) => format!("\n    {attribute}=\"{flag}\""),
    }
}

fn fmi2<M: Model>() -> String {
    let (info, vars) = (&M::INFO, M::variables());
    let mut out = String::new();
    let _ = write!(
        out,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription\n  fmiVersion=\"2.0\"\n  \
         modelName=\"{id}\"\n  guid=\"{token}\"\n  description=\"{description}\"\n  \
         generationTool=\"vsj-cosim fmu-kit\"\n  variableNamingConvention=\"structured\"\n  \
         numberOfEventIndicators=\"0\">\n  <CoSimulation\n    modelIdentifier=\"{id}\"\n    \
         canHandleVariableCommunicationStepSize=\"{variable_step}\"\n    \
         canNotUseMemoryManagementFunctions=\"true\"{state}/>\n",
        variable_step = M::VARIABLE_COMMUNICATION_STEP,
        id = info.identifier,
        token = info.token,
        description = escape(info.description),
        state = state_capability(info, "canGetAndSetFMUstate"),
    );
    header(&mut out, info);
    let _ = writeln!(out, "  <ModelVariables>");
    for (i, v) in vars.iter().enumerate() {
        let element = match v.ty {
            Type::Float64 => "Real",
            Type::Int32 => "Integer",
            Type::Boolean => "Boolean",
            Type::String => "String",
            Type::UInt64 | Type::Enumeration => {
                unreachable!("FMI 2.0 models have no UInt64 or Enumeration (the table test checks)")
            }
        };
        let start = v
            .start
            .map(|s| format!(" start=\"{}\"", value_text(s)))
            .unwrap_or_default();
        let _ = writeln!(out, "    <!-- index {} -->", i + 1);
        let _ = writeln!(out, "    <ScalarVariable {}>", attributes(v));
        let _ = writeln!(out, "      <{element}{start}/>");
        let _ = writeln!(out, "    </ScalarVariable>");
    }
    let _ = writeln!(out, "  </ModelVariables>");
    let outputs: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect();
    // Without direct feedthrough the outputs are functions of the state, so they depend on no
    // input; with it, each output depends on every input of the same communication point.
    let dependencies = if M::DIRECT_FEEDTHROUGH {
        let inputs: Vec<String> = vars
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Input)
            .map(|(i, _)| (i + 1).to_string())
            .collect();
        inputs.join(" ")
    } else {
        String::new()
    };
    let _ = writeln!(out, "  <ModelStructure>");
    let _ = writeln!(out, "    <Outputs>");
    for i in &outputs {
        let _ = writeln!(
            out,
            "      <Unknown index=\"{i}\" dependencies=\"{dependencies}\"/>"
        );
    }
    let _ = writeln!(out, "    </Outputs>");
    let _ = writeln!(out, "    <InitialUnknowns>");
    for i in &outputs {
        // dependencies left out: on every known (the parameters, and the inputs if any reach it)
        let _ = writeln!(out, "      <Unknown index=\"{i}\"/>");
    }
    let _ = writeln!(out, "    </InitialUnknowns>");
    let _ = writeln!(out, "  </ModelStructure>");
    let _ = writeln!(out, "</fmiModelDescription>");
    out
}

fn fmi3<M: Model>() -> String {
    let (info, vars) = (&M::INFO, M::variables());
    let mut out = String::new();
    let _ = write!(
        out,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription\n  fmiVersion=\"3.0\"\n  \
         modelName=\"{id}\"\n  instantiationToken=\"{token}\"\n  description=\"{description}\"\n  \
         generationTool=\"vsj-cosim fmu-kit\"\n  variableNamingConvention=\"structured\">\n  \
         <CoSimulation\n    modelIdentifier=\"{id}\"\n    \
         canHandleVariableCommunicationStepSize=\"true\"\n    \
         fixedInternalStepSize=\"{dt}\"\n    hasEventMode=\"false\"{state}/>\n",
        id = info.identifier,
        token = info.token,
        description = escape(info.description),
        dt = number(info.internal_step),
        state = state_capability(info, "canGetAndSetFMUState"),
    );
    type_definitions(&mut out, info);
    header(&mut out, info);
    let _ = writeln!(out, "  <ModelVariables>");
    for v in vars {
        let element = match v.ty {
            Type::Float64 => "Float64",
            Type::Int32 => "Int32",
            Type::UInt64 => "UInt64",
            Type::Boolean => "Boolean",
            Type::Enumeration => "Enumeration",
            Type::String => unreachable!("the FMI 3.0 layer has no String (the table test checks)"),
        };
        let start = v
            .start
            .map(|s| format!(" start=\"{}\"", value_text(s)))
            .unwrap_or_default();
        let _ = writeln!(out, "    <{element} {}{start}/>", attributes(v));
    }
    let _ = writeln!(out, "  </ModelVariables>");
    let _ = writeln!(out, "  <ModelStructure>");
    let outputs = vars.iter().filter(|v| v.causality == Causality::Output);
    let dependencies = if M::DIRECT_FEEDTHROUGH {
        let inputs: Vec<String> = vars
            .iter()
            .filter(|v| v.causality == Causality::Input)
            .map(|v| v.vr.to_string())
            .collect();
        inputs.join(" ")
    } else {
        String::new()
    };
    for v in outputs.clone() {
        let _ = writeln!(
            out,
            "    <Output valueReference=\"{}\" dependencies=\"{dependencies}\"/>",
            v.vr
        );
    }
    for v in outputs {
        let _ = writeln!(out, "    <InitialUnknown valueReference=\"{}\"/>", v.vr);
    }
    let _ = writeln!(out, "  </ModelStructure>");
    let _ = writeln!(out, "</fmiModelDescription>");
    out
}

/// The `modelDescription.xml` of `M`.
pub fn model_description<M: Model>() -> String {
    match M::INFO.version {
        FmiVersion::V2 => fmi2::<M>(),
        FmiVersion::V3 => fmi3::<M>(),
    }
}
