//! modelDescription.xml and the Rust value-reference table must be the same thing.

use roxmltree::Document;
use vsj_dynamics::plant::Inputs;
use vsj_dynamics::Params;
use vsj_space_manipulator::variables::{
    Causality, Kind, Slot, Variability, Variable, GUID, VARIABLES,
};

fn xml() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../modelDescription/modelDescription.xml"
    ))
    .unwrap()
}

#[test]
fn header_and_capabilities() {
    let text = xml();
    let doc = Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("fmiVersion"), Some("2.0"));
    assert_eq!(root.attribute("guid"), Some(GUID));
    assert_eq!(
        root.attribute("variableNamingConvention"),
        Some("structured")
    );
    let cs = root
        .children()
        .find(|n| n.has_tag_name("CoSimulation"))
        .expect("CoSimulation element");
    assert_eq!(
        cs.attribute("modelIdentifier"),
        Some("vsj_space_manipulator")
    );
    for flag in [
        "canHandleVariableCommunicationStepSize",
        "canGetAndSetFMUstate",
        "canSerializeFMUstate",
    ] {
        assert_eq!(cs.attribute(flag), Some("true"), "{flag}");
    }
    // The fmi crate's parser refuses these although FMI 2.0 allows them.
    assert!(!text.contains("canHandleMultipleSetPerTimeInstant"));
    assert!(!text.contains("<Annotations"));
}

#[test]
fn variables_match_the_rust_table() {
    let text = xml();
    let doc = Document::parse(&text).unwrap();
    let units: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("Unit"))
        .filter_map(|n| n.attribute("name"))
        .collect();
    let vars: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("ScalarVariable"))
        .collect();
    assert_eq!(vars.len(), VARIABLES.len(), "variable count");
    let params = Params::default();
    let inputs = Inputs::start(2);
    for (node, row) in vars.iter().zip(VARIABLES) {
        let name = node.attribute("name").unwrap();
        assert_eq!(name, row.name);
        assert_eq!(
            node.attribute("valueReference")
                .unwrap()
                .parse::<u32>()
                .unwrap(),
            row.vr,
            "{name}"
        );
        let causality = match row.causality {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        };
        assert_eq!(node.attribute("causality"), Some(causality), "{name}");
        let variability = match row.variability {
            Variability::Fixed => "fixed",
            Variability::Continuous => "continuous",
            Variability::Discrete => "discrete",
        };
        assert_eq!(node.attribute("variability"), Some(variability), "{name}");
        assert!(
            node.attribute("description").is_some_and(|d| !d.is_empty()),
            "{name} needs a description"
        );
        let typed = node.children().find(|n| n.is_element()).unwrap();
        let kind = match typed.tag_name().name() {
            "Real" => Kind::Real,
            "Integer" => Kind::Integer,
            "Boolean" => Kind::Boolean,
            other => panic!("{name}: unexpected type {other}"),
        };
        assert_eq!(kind, row.kind, "{name}");
        assert_eq!(typed.attribute("unit"), row.unit, "{name}");
        if let Some(unit) = row.unit {
            assert!(units.contains(&unit), "{name}: unit {unit} is not defined");
        }
        let start = typed.attribute("start");
        match (row.causality, row.slot) {
            (Causality::Output, _) => {
                assert_eq!(start, None, "{name}: calculated outputs have no start")
            }
            (_, Slot::Param(p)) => {
                let expected = match row.kind {
                    Kind::Real => p.real(&params).unwrap(),
                    Kind::Integer => p.integer(&params).unwrap() as f64,
                    Kind::Boolean => unreachable!(),
                };
                let got: f64 = start.expect("parameters need a start").parse().unwrap();
                assert_eq!(
                    got, expected,
                    "{name}: start value differs from Params::default()"
                );
                assert_eq!(node.attribute("initial"), Some("exact"), "{name}");
            }
            (_, Slot::Input(i)) => {
                let start = start.expect("inputs need a start");
                match row.kind {
                    Kind::Real => assert_eq!(
                        start.parse::<f64>().unwrap(),
                        i.real(&inputs).unwrap(),
                        "{name}"
                    ),
                    Kind::Boolean => assert_eq!(
                        start == "true",
                        *i.boolean_mut(&mut inputs.clone()).unwrap(),
                        "{name}"
                    ),
                    Kind::Integer => unreachable!(),
                }
            }
            _ => unreachable!(),
        }
    }
}

#[test]
fn model_structure_lists_every_output_without_feedthrough() {
    let text = xml();
    let doc = Document::parse(&text).unwrap();
    // The 1-based position in ModelVariables (value references may leave gaps).
    let index_of = |name: &str| VARIABLES.iter().position(|v| v.name == name).unwrap() + 1;
    let output_rows: Vec<&Variable> = VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    let outputs: Vec<usize> = output_rows.iter().map(|v| index_of(v.name)).collect();
    // Direct feedthrough: only the tip force sensor, which reads the F_ext input.
    let feedthrough = |name: &str| match name {
        "ee.Fx" => index_of("F_ext[1]").to_string(),
        "ee.Fy" => index_of("F_ext[2]").to_string(),
        _ => String::new(),
    };
    let section = |tag: &str| -> Vec<(usize, String)> {
        let node = doc.descendants().find(|n| n.has_tag_name(tag)).unwrap();
        node.children()
            .filter(|n| n.has_tag_name("Unknown"))
            .map(|n| {
                (
                    n.attribute("index").unwrap().parse().unwrap(),
                    n.attribute("dependencies").unwrap_or("*").to_string(),
                )
            })
            .collect()
    };
    let listed = section("Outputs");
    assert_eq!(listed.iter().map(|(i, _)| *i).collect::<Vec<_>>(), outputs);
    for ((index, deps), row) in listed.iter().zip(&output_rows) {
        assert_eq!(
            *deps,
            feedthrough(row.name),
            "output {index} ({}): its input dependencies",
            row.name
        );
    }
    let initial = section("InitialUnknowns");
    assert_eq!(initial.iter().map(|(i, _)| *i).collect::<Vec<_>>(), outputs);
    for (index, deps) in &initial {
        for d in deps.split_whitespace() {
            let d: usize = d.parse().unwrap();
            let row = &VARIABLES[d - 1];
            let sensor_input = feedthrough(VARIABLES[index - 1].name) == d.to_string();
            assert!(
                row.causality == Causality::Parameter || sensor_input,
                "initial unknown {index} depends on {}: not a parameter",
                row.name
            );
        }
    }
}
