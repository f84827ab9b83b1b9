//! The models of the test FMUs under `tests/fmus`: small systems with known behaviour that differ
//! from our plant in every way the orchestrator must handle (other names, Integer and Boolean
//! outputs, no FMU state, FMI 3.0, an FMU that ends its own simulation).
//!
//! Each model is plain Rust, as a Reference-FMUs `model.c` is: a struct with its start values, a
//! getter and a setter by value reference, `initialize` and one fixed internal step `advance`. Its
//! variables are listed once, in its [`Model::variables`] table; the FMI layer (`fmu-kit`, which
//! also defines the [`Model`] trait) and `modelDescription.xml` ([`description::model_description`])
//! both follow from that table. Nothing here knows FMI's C API, and nothing here is our plant.

#![deny(missing_docs)]

pub mod bouncing_ball;
pub mod dahlquist;
pub mod oscillator;
pub mod stair;

pub use bouncing_ball::BouncingBall;
pub use dahlquist::Dahlquist;
pub use oscillator::Oscillator;
pub use stair::{Stair2, Stair3};

pub use fmu_kit::description;
pub use fmu_kit::model::*;

/// One test FMU: what `cargo xtask test-fmus` packages.
#[derive(Clone, Copy, Debug)]
pub struct Packaged {
    /// what the FMU declares about itself (its identifier names the shared library)
    pub info: Info,
    /// its variable table
    pub variables: fn() -> &'static [Variable],
    /// its modelDescription.xml
    pub model_description: fn() -> String,
}

/// Every test FMU.
pub const CATALOG: [Packaged; 5] = [
    Packaged {
        info: Oscillator::INFO,
        variables: Oscillator::variables,
        model_description: description::model_description::<Oscillator>,
    },
    Packaged {
        info: BouncingBall::INFO,
        variables: BouncingBall::variables,
        model_description: description::model_description::<BouncingBall>,
    },
    Packaged {
        info: Dahlquist::INFO,
        variables: Dahlquist::variables,
        model_description: description::model_description::<Dahlquist>,
    },
    Packaged {
        info: Stair2::INFO,
        variables: Stair2::variables,
        model_description: description::model_description::<Stair2>,
    },
    Packaged {
        info: Stair3::INFO,
        variables: Stair3::variables,
        model_description: description::model_description::<Stair3>,
    },
];

#[cfg(test)]
mod description_tests {
    use crate::{FmiVersion, CATALOG};

    #[test]
    fn every_description_is_well_formed_and_lists_the_table() {
        for fmu in CATALOG {
            let xml = (fmu.model_description)();
            let doc = roxmltree::Document::parse(&xml).unwrap_or_else(|e| panic!("{e}\n{xml}"));
            let root = doc.root_element();
            let version = root.attribute("fmiVersion").unwrap();
            let token = match fmu.info.version {
                FmiVersion::V2 => (version == "2.0").then(|| root.attribute("guid")),
                FmiVersion::V3 => (version == "3.0").then(|| root.attribute("instantiationToken")),
            };
            assert_eq!(token.flatten(), Some(fmu.info.token));
            let names: Vec<&str> = root
                .descendants()
                .filter(|n| n.attribute("valueReference").is_some() && n.has_attribute("name"))
                .map(|n| n.attribute("name").unwrap())
                .collect();
            let table: Vec<&str> = (fmu.variables)().iter().map(|v| v.name).collect();
            assert_eq!(names, table, "in model order");
            let cs = root
                .children()
                .find(|n| n.has_tag_name("CoSimulation"))
                .unwrap();
            assert_eq!(cs.attribute("modelIdentifier"), Some(fmu.info.identifier));
            let flag = cs
                .attribute("canGetAndSetFMUstate")
                .or(cs.attribute("canGetAndSetFMUState"));
            assert_eq!(
                flag.map(|f| f == "true"),
                fmu.info.can_get_and_set_state,
                "{}",
                fmu.info.identifier
            );
        }
    }

    #[test]
    fn descriptions_escape_their_text() {
        let xml = crate::description::model_description::<crate::Dahlquist>();
        assert!(xml.contains("|x| &lt;= tolerance |x0|"));
    }
}

#[cfg(test)]
pub(crate) mod table_checks {
    use super::*;

    /// The invariants the FMI layer and the XML writer rely on.
    pub fn check<M: Model>() {
        fmu_kit::model::check_table::<M>();
    }

    /// Runs `M` from its start values for `steps` communication steps of `h`, returning the
    /// Float64 output `vr` at every communication point.
    pub fn trajectory<M: Model>(mut model: M, vr: u32, h: f64, steps: usize) -> Vec<f64> {
        model.initialize().unwrap();
        let dt = M::INFO.internal_step;
        let n = (h / dt).round() as usize;
        assert!(
            (n as f64 * dt - h).abs() < 1e-12,
            "a whole number of internal steps"
        );
        let mut out = vec![];
        for k in 0..=steps {
            let Some(Value::Float64(x)) = model.get(vr) else {
                panic!("vr {vr} is not Float64")
            };
            out.push(x);
            if k < steps {
                for _ in 0..n {
                    model.advance(dt);
                }
            }
        }
        out
    }
}
