//! `controller-fmu/modelDescription.xml`, which `cargo xtask fmu` packages, is the one
//! `fmu_kit::description` writes from the variable table; and what it declares is what a master
//! needs: every plant output the controller reads as an input, every command as an output that
//! depends on every input (direct feedthrough), and a fixed communication step.
//! `VSJ_BLESS=1 cargo test -p controller-fmu --test model_description` rewrites the file.

use fmu_kit::model::{Causality, Model};
use vsj_controller::variables::{JOINTS, TABLE};
use vsj_controller::ControllerModel;
use vsj_protocol::STATE_FIELDS;

const PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/modelDescription.xml");

#[test]
fn the_committed_description_is_the_tables() {
    let written = fmu_kit::description::model_description::<ControllerModel>();
    if std::env::var_os("VSJ_BLESS").is_some() {
        std::fs::write(PATH, &written).unwrap();
    }
    let committed = std::fs::read_to_string(PATH).unwrap();
    assert!(
        committed == written,
        "{PATH} is out of date: rerun with VSJ_BLESS=1 and commit it"
    );
}

#[test]
fn the_description_declares_feedthrough_and_the_plant_names() {
    let xml = std::fs::read_to_string(PATH).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("fmiVersion"), Some("2.0"));
    assert_eq!(root.attribute("guid"), Some(ControllerModel::INFO.token));
    let cs = root
        .children()
        .find(|n| n.has_tag_name("CoSimulation"))
        .unwrap();
    assert_eq!(cs.attribute("modelIdentifier"), Some("vsj_controller"));
    assert_eq!(
        cs.attribute("canHandleVariableCommunicationStepSize"),
        Some("false")
    );
    let variables: Vec<_> = root
        .descendants()
        .filter(|n| n.has_tag_name("ScalarVariable"))
        .collect();
    assert_eq!(variables.len(), TABLE.variables.len());
    let index_of = |name: &str| {
        variables
            .iter()
            .position(|v| v.attribute("name") == Some(name))
            .unwrap_or_else(|| panic!("{name} is declared"))
            + 1
    };
    let inputs: Vec<usize> = variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.attribute("causality") == Some("input"))
        .map(|(i, _)| i + 1)
        .collect();
    for field in &STATE_FIELDS {
        let joints = if field.per_joint() { JOINTS } else { 1 };
        for joint in 0..joints {
            assert!(inputs.contains(&index_of(&field.fmu_name(joint))));
        }
    }
    assert!(inputs.contains(&index_of("contact")));
    let expected: Vec<String> = inputs.iter().map(|i| i.to_string()).collect();
    let outputs = root
        .descendants()
        .find(|n| n.has_tag_name("Outputs"))
        .unwrap();
    let unknowns: Vec<_> = outputs
        .children()
        .filter(|n| n.has_tag_name("Unknown"))
        .collect();
    let declared_outputs = TABLE
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .count();
    assert_eq!(unknowns.len(), declared_outputs);
    for unknown in unknowns {
        let dependencies: Vec<&str> = unknown
            .attribute("dependencies")
            .unwrap()
            .split_whitespace()
            .collect();
        assert_eq!(
            dependencies, expected,
            "every output depends on every input"
        );
    }
}
