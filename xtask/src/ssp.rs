//! `cargo xtask ssp`: `ssp/vsj_system.ssp`, an SSP 1.0 archive that connects the plant FMU and
//! the controller FMU for SSP masters (libcosim, Ecos, OMSimulator, ...). It holds
//! `SystemStructure.ssd` and both FMUs under `resources/`.
//!
//! Everything in the SSD is derived, never listed by hand:
//! - the connections from the two modelDescription.xml files: each controller input reads the plant
//!   output of its name, each controller output that names a plant input drives it;
//! - a parameter set per case (`soft-grasp`, `fixed`) from `scenarios/paper.toml`: the plant's `[parameters]`, and the
//!   controller's `policy`, `step` and `settings` (`[controller.settings]` as TOML text);
//! - the experiment from its `[experiment]`, with the OSP fixed-step annotation (libcosim needs a
//!   step size, and crashes without one).

use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The parameter sets, one per case of `orchestrator compare`: the same plant parameters, the
/// controller's `policy` set to the case (ecospy applies a binding only when its set is named at
/// `init`; libcosim applies them all in order, so the last is its default).
pub const PARAMETER_SETS: [&str; 2] = ["soft-grasp", "fixed"];

struct Variable {
    name: String,
    causality: String,
    /// `Real`, `Integer`, `Boolean` or `String`
    ty: String,
}

fn variables(model_description: &Path) -> Result<Vec<Variable>> {
    let xml = std::fs::read_to_string(model_description)
        .with_context(|| format!("reading {}", model_description.display()))?;
    let doc = roxmltree::Document::parse(&xml)
        .with_context(|| format!("parsing {}", model_description.display()))?;
    doc.descendants()
        .filter(|n| n.has_tag_name("ScalarVariable"))
        .map(|n| {
            let ty = n
                .children()
                .find(|c| c.is_element())
                .map(|c| c.tag_name().name().to_string())
                .context("a ScalarVariable has a type element")?;
            Ok(Variable {
                name: n.attribute("name").context("a name")?.to_string(),
                causality: n.attribute("causality").unwrap_or("local").to_string(),
                ty,
            })
        })
        .collect()
}

fn escape(text: &str) -> String {
    // newlines as character references: an attribute's literal newline is read as a space
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\n', "&#10;")
}

fn number(value: &toml::Value) -> Result<String> {
    Ok(match value {
        toml::Value::Float(x) => format!("{x:?}"),
        toml::Value::Integer(i) => i.to_string(),
        other => bail!("a parameter value {other} is not a number"),
    })
}

fn parameter(name: &str, ty: &str, value: &str) -> String {
    format!(
        "              <ssv:Parameter name=\"{}\"><ssv:{ty} value=\"{}\"/></ssv:Parameter>\n",
        escape(name),
        escape(value)
    )
}

fn component(
    name: &str,
    fmu: &str,
    connectors: &[(&Variable, &str)],
    parameters: &dyn Fn(&str) -> String,
) -> String {
    let mut out = format!(
        "      <ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" \
         source=\"resources/{fmu}\">\n        <ssd:Connectors>\n"
    );
    for (variable, kind) in connectors {
        let _ = writeln!(
            out,
            "          <ssd:Connector name=\"{}\" kind=\"{kind}\"><ssc:{}/></ssd:Connector>",
            escape(&variable.name),
            variable.ty
        );
    }
    out += "        </ssd:Connectors>\n        <ssd:ParameterBindings>\n";
    for set in PARAMETER_SETS {
        let _ = write!(
            out,
            "          <ssd:ParameterBinding>\n            <ssd:ParameterValues>\n              \
             <ssv:ParameterSet version=\"1.0\" name=\"{set}\">\n              <ssv:Parameters>\n{}              \
             </ssv:Parameters>\n              </ssv:ParameterSet>\n            </ssd:ParameterValues>\n          \
             </ssd:ParameterBinding>\n",
            parameters(set)
        );
    }
    out += "        </ssd:ParameterBindings>\n      </ssd:Component>\n";
    out
}

/// The SSD text for the plant and controller described by these files and the scenario.
pub fn system_structure(plant_md: &Path, controller_md: &Path, scenario: &Path) -> Result<String> {
    let plant = variables(plant_md)?;
    let controller = variables(controller_md)?;
    let text = std::fs::read_to_string(scenario)
        .with_context(|| format!("reading {}", scenario.display()))?;
    let scenario: toml::Table =
        toml::from_str(&text).with_context(|| format!("parsing {}", scenario.display()))?;
    let experiment = scenario
        .get("experiment")
        .and_then(|e| e.as_table())
        .context("the scenario has an [experiment]")?;
    let get = |key: &str| -> Result<f64> {
        match experiment.get(key) {
            Some(toml::Value::Float(x)) => Ok(*x),
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            _ => bail!("experiment.{key} is missing"),
        }
    };
    let (start, stop, step) = (get("start").unwrap_or(0.0), get("stop")?, get("step")?);
    let find = |set: &[Variable], name: &str| set.iter().position(|v| v.name == name);

    let mut connections = vec![];
    let (mut plant_connectors, mut controller_connectors) = (vec![], vec![]);
    for input in controller.iter().filter(|v| v.causality == "input") {
        let Some(i) = find(&plant, &input.name).filter(|&i| plant[i].causality == "output") else {
            bail!(
                "the plant has no output {:?} for the controller",
                input.name
            );
        };
        plant_connectors.push((&plant[i], "output"));
        controller_connectors.push((input, "input"));
        connections.push(("plant", &input.name, "controller", &input.name));
    }
    for output in controller.iter().filter(|v| v.causality == "output") {
        controller_connectors.push((output, "output"));
        if let Some(i) = find(&plant, &output.name).filter(|&i| plant[i].causality == "input") {
            plant_connectors.push((&plant[i], "input"));
            connections.push(("controller", &output.name, "plant", &output.name));
        }
    }

    let mut plant_parameters = String::new();
    if let Some(parameters) = scenario.get("parameters").and_then(|p| p.as_table()) {
        for (name, value) in parameters {
            let Some(i) = find(&plant, name) else {
                bail!("the plant has no parameter {name:?}");
            };
            plant_parameters += &parameter(name, &plant[i].ty, &number(value)?);
        }
    }
    let settings = scenario
        .get("controller")
        .and_then(|c| c.as_table())
        .cloned()
        .unwrap_or_default();
    let settings_text = match settings.get("settings") {
        Some(toml::Value::Table(t)) => toml::to_string(t)?,
        _ => String::new(),
    };
    let controller_parameters = |policy: &str| {
        parameter("policy", "String", policy)
            + &parameter("step", "Real", &format!("{step:?}"))
            + &parameter("settings", "String", &settings_text)
    };

    let mut ssd = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <ssd:SystemStructureDescription xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\" \
         xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" \
         xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" \
         xmlns:osp=\"http://opensimulationplatform.com/SSP/OSPAnnotations\" \
         version=\"1.0\" name=\"vsj_system\" generationTool=\"cargo xtask ssp\">\n  \
         <ssd:System name=\"vsj_system\" description=\"the VSJ space manipulator (plant) closed by the \
         soft-grasp controller, scenarios/paper.toml\">\n    <ssd:Elements>\n",
    );
    ssd += &component(
        "plant",
        "vsj_space_manipulator.fmu",
        &plant_connectors,
        &|_| plant_parameters.clone(),
    );
    ssd += &component(
        "controller",
        "vsj_controller.fmu",
        &controller_connectors,
        &controller_parameters,
    );
    ssd += "    </ssd:Elements>\n    <ssd:Connections>\n";
    for (from, from_connector, to, to_connector) in connections {
        let _ = writeln!(
            ssd,
            "      <ssd:Connection startElement=\"{from}\" startConnector=\"{}\" endElement=\"{to}\" \
             endConnector=\"{}\"/>",
            escape(from_connector),
            escape(to_connector)
        );
    }
    let _ = write!(
        ssd,
        "    </ssd:Connections>\n  </ssd:System>\n  <ssd:DefaultExperiment startTime=\"{start:?}\" \
         stopTime=\"{stop:?}\">\n    <ssd:Annotations>\n      <ssc:Annotation \
         type=\"com.opensimulationplatform\">\n        <osp:Algorithm><osp:FixedStepAlgorithm \
         baseStepSize=\"{step:?}\"/></osp:Algorithm>\n      </ssc:Annotation>\n    \
         </ssd:Annotations>\n  </ssd:DefaultExperiment>\n</ssd:SystemStructureDescription>\n"
    );
    Ok(ssd)
}

/// Writes `ssp/vsj_system.ssp` from the FMUs `cargo xtask fmu` packaged.
pub fn archive(root: &Path) -> Result<PathBuf> {
    let fmu_dir = root.join("target").join("fmu");
    let ssd = system_structure(
        &root.join("modelDescription/modelDescription.xml"),
        &root.join("controller-fmu/modelDescription.xml"),
        &root.join("scenarios/paper.toml"),
    )?;
    let mut entries = vec![("SystemStructure.ssd".to_string(), ssd.into_bytes())];
    for fmu in ["vsj_space_manipulator.fmu", "vsj_controller.fmu"] {
        let path = fmu_dir.join(fmu);
        let bytes = std::fs::read(&path).with_context(|| {
            format!(
                "reading {} (build the FMUs first: cargo xtask fmu)",
                path.display()
            )
        })?;
        entries.push((format!("resources/{fmu}"), bytes));
    }
    let out = root.join("ssp").join("vsj_system.ssp");
    crate::package(&out, &entries)?;
    Ok(out)
}
