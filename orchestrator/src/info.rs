//! `orchestrator info`: an FMU's model description as text. A header (FMI version, model, GUID or
//! instantiationToken, the interfaces with their modelIdentifier and every capability flag, the
//! default experiment), then one line per variable. Labels are the XML's attribute names.

use crate::fmu::{Causality, Description};
use std::fmt::Write;

fn number(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |x| x.to_string())
}

/// The text `orchestrator info` prints.
pub fn render(d: &Description) -> String {
    let mut out = String::new();
    let mut field = |label: &str, value: &str| {
        let _ = writeln!(out, "{label:<20}{value}");
    };
    field("fmiVersion", &d.fmi_version);
    field("modelName", &d.model_name);
    if let Some(text) = &d.description {
        field("description", text);
    }
    if let Some(tool) = &d.generation_tool {
        field("generationTool", tool);
    }
    field(d.token_name(), &d.token);
    let kinds: Vec<String> = d.interfaces.iter().map(|i| i.kind.to_string()).collect();
    field(
        "interfaces",
        &if kinds.is_empty() {
            "none".to_string()
        } else {
            kinds.join(", ")
        },
    );
    if let Some(e) = &d.default_experiment {
        field(
            "defaultExperiment",
            &format!(
                "startTime {}, stopTime {}, stepSize {}, tolerance {}",
                number(e.start),
                number(e.stop),
                number(e.step),
                number(e.tolerance)
            ),
        );
    }
    for i in &d.interfaces {
        let _ = writeln!(out, "{:<20}modelIdentifier {}", i.kind, i.model_identifier);
        let width = i
            .capabilities
            .iter()
            .map(|c| c.name.len())
            .max()
            .unwrap_or(0);
        for c in &i.capabilities {
            let value = match &c.declared {
                Some(v) => v.clone(),
                None => format!("{} (not declared)", c.default),
            };
            let _ = writeln!(out, "  {:<width$}  {value}", c.name);
        }
    }
    let count = |c: Causality, what: &str| {
        let n = d.variables.iter().filter(|v| v.causality == c).count();
        format!("{n} {what}{}", if n == 1 { "" } else { "s" })
    };
    let _ = writeln!(
        out,
        "{:<20}{} ({}, {}, {})",
        "variables",
        d.variables.len(),
        count(Causality::Output, "output"),
        count(Causality::Input, "input"),
        count(Causality::Parameter, "parameter")
    );
    let name_width = d
        .variables
        .iter()
        .map(|v| v.name.len())
        .max()
        .unwrap_or(0)
        .max(4);
    let type_width = d
        .variables
        .iter()
        .map(|v| v.type_text().len())
        .max()
        .unwrap_or(0)
        .max(4);
    let _ = writeln!(
        out,
        "{:>6}  {:<19} {:<11} {:<type_width$} {:<name_width$} description",
        "vr", "causality", "variability", "type", "name"
    );
    for v in &d.variables {
        let line = format!(
            "{:>6}  {:<19} {:<11} {:<type_width$} {:<name_width$} {}",
            v.vr,
            v.causality,
            v.variability,
            v.type_text(),
            v.name,
            v.description
        );
        let _ = writeln!(out, "{}", line.trim_end());
    }
    out
}
