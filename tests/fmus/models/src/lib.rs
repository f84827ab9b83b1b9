//! The models of the test FMUs under `tests/fmus`: small systems with known behaviour that differ
//! from our plant in every way the orchestrator must handle (other names, Integer and Boolean
//! outputs, no FMU state, FMI 3.0).
//!
//! Each model is plain Rust, as a Reference-FMUs `model.c` is: a struct with its start values, a
//! getter and a setter by value reference, `initialize` and one fixed internal step `advance`. Its
//! variables are listed once, in its [`Model::VARIABLES`] table; the FMI layer (`test-fmu-kit`)
//! and `modelDescription.xml` ([`description::model_description`]) both follow from that table.
//! Nothing here knows FMI's C API, and nothing here is our plant.

pub mod bouncing_ball;
pub mod dahlquist;
pub mod description;
pub mod oscillator;

pub use bouncing_ball::BouncingBall;
pub use dahlquist::Dahlquist;
pub use oscillator::Oscillator;

/// Which FMI standard an FMU of the model follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

/// The value types the models use. In FMI 2.0 they are Real, Integer and Boolean (the FMI 2.0
/// models use no UInt64 and no Enumeration); in FMI 3.0, Float64, Int32, UInt64, Boolean and
/// Enumeration (which FMI 3.0 accesses as Int64).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    Float64,
    Int32,
    UInt64,
    Boolean,
    Enumeration,
}

/// A value of one of the [`Type`]s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Float64(f64),
    Int32(i32),
    UInt64(u64),
    Boolean(bool),
    /// an item's value
    Enumeration(i64),
}

impl Value {
    pub fn type_of(self) -> Type {
        match self {
            Value::Float64(_) => Type::Float64,
            Value::Int32(_) => Type::Int32,
            Value::UInt64(_) => Type::UInt64,
            Value::Boolean(_) => Type::Boolean,
            Value::Enumeration(_) => Type::Enumeration,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    /// the model's time (FMI 3.0 requires exactly one)
    Independent,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// One row of a model's variable table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    pub name: &'static str,
    pub vr: u32,
    pub causality: Causality,
    pub variability: Variability,
    pub ty: Type,
    /// Parameters and inputs have one (FMI requires it); outputs are calculated.
    pub start: Option<Value>,
    /// with its unit, since the FMI 3.0 XML parser of `fmi` 0.8 refuses `unit` on a variable
    pub description: &'static str,
    /// an [`Info::enumerations`] name, for Enumeration variables
    pub declared_type: Option<&'static str>,
}

/// An enumeration type: its name and items (name, value).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnumerationType {
    pub name: &'static str,
    pub items: &'static [(&'static str, i64)],
}

/// What an FMU of the model declares about itself.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Info {
    /// modelName, modelIdentifier and the shared library's name
    pub identifier: &'static str,
    pub description: &'static str,
    pub version: FmiVersion,
    /// the GUID (2.0) or instantiationToken (3.0)
    pub token: &'static str,
    /// `canGetAndSetFMUstate`: `None` leaves the attribute out (which means false)
    pub can_get_and_set_state: Option<bool>,
    /// s: every doStep is cut into internal steps of this size (the last one shorter when the
    /// communication step is not a whole multiple), so that a step of h and one of h plus a few
    /// ulps give the same result.
    pub internal_step: f64,
    /// DefaultExperiment: start, stop, step (s)
    pub default_experiment: (f64, f64, f64),
    /// the enumeration types the variables declare
    pub enumerations: &'static [EnumerationType],
}

/// A model the FMI layer can serve.
pub trait Model: Clone + Send + 'static {
    const INFO: Info;
    const VARIABLES: &'static [Variable];

    /// Every variable at its start value, before initialization.
    fn new() -> Self;

    /// The value of `vr` (`None`: no variable, or the independent one, which the FMI layer keeps).
    fn get(&self, vr: u32) -> Option<Value>;

    /// Sets a parameter or an input. The FMI layer has checked that `vr` exists, that the value has
    /// its type and is not NaN, and that the variable may be set now; the model refuses values
    /// outside its domain here or in [`Model::initialize`].
    fn set(&mut self, vr: u32, value: Value) -> Result<(), String>;

    /// Leaves initialization: checks the parameters (finite, since `set` refuses anything else)
    /// and computes the initial state and outputs.
    fn initialize(&mut self) -> Result<(), String>;

    /// Advances the model by `dt` (0 < dt <= [`Info::internal_step`]), with the inputs held.
    fn advance(&mut self, dt: f64);
}

/// The variable of `vr` in `M`'s table.
pub fn variable<M: Model>(vr: u32) -> Option<&'static Variable> {
    M::VARIABLES.iter().find(|v| v.vr == vr)
}

/// One test FMU: what `cargo xtask test-fmus` packages.
#[derive(Clone, Copy, Debug)]
pub struct Packaged {
    pub info: Info,
    pub variables: &'static [Variable],
    /// its modelDescription.xml
    pub model_description: fn() -> String,
}

/// Every test FMU.
pub const CATALOG: [Packaged; 3] = [
    Packaged {
        info: Oscillator::INFO,
        variables: Oscillator::VARIABLES,
        model_description: description::model_description::<Oscillator>,
    },
    Packaged {
        info: BouncingBall::INFO,
        variables: BouncingBall::VARIABLES,
        model_description: description::model_description::<BouncingBall>,
    },
    Packaged {
        info: Dahlquist::INFO,
        variables: Dahlquist::VARIABLES,
        model_description: description::model_description::<Dahlquist>,
    },
];

#[cfg(test)]
pub(crate) mod table_checks {
    use super::*;

    /// The invariants the FMI layer and the XML writer rely on.
    pub fn check<M: Model>() {
        let vars = M::VARIABLES;
        let fresh = M::new();
        for (i, v) in vars.iter().enumerate() {
            assert!(
                vars[..i].iter().all(|w| w.vr != v.vr && w.name != v.name),
                "{}: duplicate vr or name",
                v.name
            );
            match v.causality {
                Causality::Parameter | Causality::Input => {
                    let start = v
                        .start
                        .unwrap_or_else(|| panic!("{} needs a start", v.name));
                    assert_eq!(start.type_of(), v.ty, "{}", v.name);
                    assert_eq!(
                        fresh.get(v.vr),
                        Some(start),
                        "{}: new() is the start",
                        v.name
                    );
                }
                Causality::Output => {
                    assert!(v.start.is_none(), "{}: outputs are calculated", v.name);
                    assert_eq!(
                        fresh.get(v.vr).map(Value::type_of),
                        Some(v.ty),
                        "{}",
                        v.name
                    );
                }
                Causality::Independent => {
                    assert_eq!(v.ty, Type::Float64);
                    assert_eq!(fresh.get(v.vr), None, "the FMI layer keeps the time");
                }
            }
            if M::INFO.version == FmiVersion::V2 {
                assert_ne!(v.ty, Type::UInt64, "{}: FMI 2.0 has no UInt64", v.name);
                assert_ne!(
                    v.ty,
                    Type::Enumeration,
                    "{}: not in the FMI 2.0 layer",
                    v.name
                );
            }
            if v.ty == Type::Enumeration {
                let declared = M::INFO
                    .enumerations
                    .iter()
                    .find(|e| Some(e.name) == v.declared_type)
                    .unwrap_or_else(|| panic!("{}: declare its enumeration type", v.name));
                if let Some(Value::Enumeration(item)) = fresh.get(v.vr) {
                    assert!(declared.items.iter().any(|(_, x)| *x == item), "{}", v.name);
                }
            } else {
                assert_eq!(v.declared_type, None, "{}", v.name);
            }
            if matches!(
                v.ty,
                Type::Int32 | Type::UInt64 | Type::Boolean | Type::Enumeration
            ) {
                assert_ne!(v.variability, Variability::Continuous, "{}", v.name);
            }
        }
        let independent = vars
            .iter()
            .filter(|v| v.causality == Causality::Independent)
            .count();
        match M::INFO.version {
            FmiVersion::V3 => assert_eq!(independent, 1),
            FmiVersion::V2 => assert_eq!(independent, 0),
        }
        let (start, stop, step) = M::INFO.default_experiment;
        assert!(start < stop && step > 0.0 && M::INFO.internal_step > 0.0);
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
