//! What a model tells the FMI layer: its identity ([`Info`]), its variable table ([`Variable`]),
//! and the [`Model`] trait that the layer calls. A model implements it in plain Rust, as a
//! Reference-FMUs `model.c` implements `getReal`/`setReal`/`calculateValues`: nothing here knows
//! FMI's C API.

/// Which FMI standard an FMU of the model follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0: a `guid`, the `fmi2*` functions
    V2,
    /// FMI 3.0: an `instantiationToken`, the `fmi3*` functions
    V3,
}

/// The value types the models use. In FMI 2.0 they are Real, Integer, Boolean and String (the
/// FMI 2.0 layer has no UInt64 and no Enumeration); in FMI 3.0, Float64, Int32, UInt64, Boolean and
/// Enumeration (which FMI 3.0 accesses as Int64; the FMI 3.0 layer has no String).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    /// 64-bit floating point: FMI 2.0 Real, FMI 3.0 Float64
    Float64,
    /// 32-bit signed integer: FMI 2.0 Integer, FMI 3.0 Int32
    Int32,
    /// 64-bit unsigned integer (FMI 3.0 only)
    UInt64,
    /// true or false
    Boolean,
    /// an item of a declared [`EnumerationType`] (FMI 3.0 only)
    Enumeration,
    /// text: read and written through [`Model::get_string`] and [`Model::set_string`]
    String,
}

/// A value of one of the [`Type`]s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// a [`Type::Float64`] value
    Float64(f64),
    /// a [`Type::Int32`] value
    Int32(i32),
    /// a [`Type::UInt64`] value
    UInt64(u64),
    /// a [`Type::Boolean`] value
    Boolean(bool),
    /// an item's value
    Enumeration(i64),
    /// a String variable's start value in a table. Strings read and written at run time go
    /// through [`Model::get_string`] and [`Model::set_string`], since they are not `Copy`.
    String(&'static str),
}

impl Value {
    /// The [`Type`] this value is of.
    pub fn type_of(self) -> Type {
        match self {
            Value::Float64(_) => Type::Float64,
            Value::Int32(_) => Type::Int32,
            Value::UInt64(_) => Type::UInt64,
            Value::Boolean(_) => Type::Boolean,
            Value::Enumeration(_) => Type::Enumeration,
            Value::String(_) => Type::String,
        }
    }
}

/// A variable's `causality`: who sets it and who reads it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// set by the master before initialization ends (and between steps, if tunable)
    Parameter,
    /// set by the master at run time, read by the model
    Input,
    /// calculated by the model, read by the master
    Output,
    /// the model's time (FMI 3.0 requires exactly one)
    Independent,
}

/// A variable's `variability`: when its value may change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// never after initialization
    Fixed,
    /// when the master sets it between steps
    Tunable,
    /// only at communication points (every Integer, Boolean and Enumeration variable)
    Discrete,
    /// at any time (Float64 only)
    Continuous,
}

/// One row of a model's variable table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    /// its name in modelDescription.xml
    pub name: &'static str,
    /// its value reference, unique in the table
    pub vr: u32,
    /// who sets it and who reads it
    pub causality: Causality,
    /// when it may change
    pub variability: Variability,
    /// the type of its values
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
    /// the name that [`Variable::declared_type`] refers to
    pub name: &'static str,
    /// each item's name and value
    pub items: &'static [(&'static str, i64)],
}

/// What an FMU of the model declares about itself.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Info {
    /// modelName, modelIdentifier and the shared library's name
    pub identifier: &'static str,
    /// the model's `description` in modelDescription.xml
    pub description: &'static str,
    /// the FMI standard its FMU follows, and so which export macro serves it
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

/// Most internal steps one doStep may take in [`Model::do_step`]'s default: a communication step
/// beyond this is refused rather than left to run for minutes.
pub const MAX_SUBSTEPS: f64 = 1e7;

/// A model the FMI layer can serve.
///
/// The required methods describe a model that advances in fixed internal steps and whose outputs
/// are functions of its state. The provided ones let a model do otherwise: take a whole
/// communication step itself ([`Model::do_step`]), compute its outputs from its inputs at the same
/// communication point ([`Model::DIRECT_FEEDTHROUGH`], [`Model::evaluate`]), or have String
/// variables.
pub trait Model: Clone + Send + 'static {
    /// What the model's FMU declares about itself.
    const INFO: Info;

    /// Whether the outputs depend on the inputs of the same communication point (declared in
    /// ModelStructure). The FMI layer calls [`Model::evaluate`] before reading them.
    const DIRECT_FEEDTHROUGH: bool = false;

    /// Whether a master may change the communication step size from step to step
    /// (`canHandleVariableCommunicationStepSize`).
    const VARIABLE_COMMUNICATION_STEP: bool = true;

    /// The variables, in model order (the order of modelDescription.xml); each model lists them
    /// once, and the FMI layer and the XML follow from this table.
    fn variables() -> &'static [Variable];

    /// Every variable at its start value, before initialization.
    fn new() -> Self;

    /// The value of `vr` (`None`: no variable, the independent one, which the FMI layer keeps, or
    /// a String, which [`Model::get_string`] reads).
    fn get(&self, vr: u32) -> Option<Value>;

    /// Sets a parameter or an input. The FMI layer has checked that `vr` exists, that the value has
    /// its type and is not NaN, and that the variable may be set now; the model refuses values
    /// outside its domain here or in [`Model::initialize`].
    fn set(&mut self, vr: u32, value: Value) -> Result<(), String>;

    /// The value of the String variable `vr`.
    fn get_string(&self, _vr: u32) -> Option<String> {
        None
    }

    /// Sets the String parameter or input `vr`, with the same checks done as for [`Model::set`].
    fn set_string(&mut self, vr: u32, _value: &str) -> Result<(), String> {
        Err(format!("value reference {vr} is not a String variable"))
    }

    /// fmi2SetupExperiment (or the time arguments of fmi3EnterInitializationMode): the start time
    /// (s), for a model that keeps its own time grid.
    fn setup_experiment(&mut self, _start: f64, _stop: Option<f64>) {}

    /// Leaves initialization: checks the parameters (finite, since `set` refuses anything else)
    /// and computes the initial state and outputs.
    fn initialize(&mut self) -> Result<(), String>;

    /// The model as Initialization Mode shows it: the calculated values follow from the parameters
    /// set so far. By default, a copy initialized.
    fn preview(&self) -> Result<Self, String> {
        let mut preview = self.clone();
        preview.initialize()?;
        Ok(preview)
    }

    /// Brings the calculated values up to date with the inputs set so far, before the FMI layer
    /// reads any of them; a model with [`Model::DIRECT_FEEDTHROUGH`] computes its outputs here. An
    /// error refuses the read.
    fn evaluate(&mut self) -> Result<(), String> {
        Ok(())
    }

    /// Advances from the communication point `t` by `h` (s; `h` finite and > 0, `t` the FMU's
    /// time). By default: whole internal steps of [`Info::internal_step`] with [`Model::advance`],
    /// and one shorter step for a remainder that is more than rounding, so that a step of `h` and
    /// one of `h` plus a few ulps give the same result.
    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), String> {
        let dt = Self::INFO.internal_step;
        let ratio = h / dt;
        if ratio > MAX_SUBSTEPS {
            return Err(format!(
                "a step of {h} s would take {ratio:.3e} internal steps of {dt} s (at most \
                 {MAX_SUBSTEPS:e})"
            ));
        }
        let whole = ratio.round();
        let (full, rest) = if whole >= 1.0 && (whole * dt - h).abs() <= 1e-9 * h {
            (whole as u64, 0.0)
        } else {
            let full = ratio.floor();
            (full as u64, h - full * dt)
        };
        for _ in 0..full {
            self.advance(dt);
            if self.end_requested().is_some() {
                return Ok(());
            }
        }
        if rest > 0.0 {
            self.advance(rest);
        }
        Ok(())
    }

    /// The time (s) at which the model asks to end the simulation, once its state has reached it
    /// (the Reference FMUs' `terminateSimulation`); `None` while it runs on. [`Model::do_step`]'s
    /// default stops its internal steps there. The FMI layer ends the communication step at this
    /// time: FMI 2.0's fmi2DoStep returns Discard with `fmi2Terminated` true, FMI 3.0's fmi3DoStep
    /// sets `terminateSimulation`, `lastSuccessfulTime` is this time, and no step follows.
    fn end_requested(&self) -> Option<f64> {
        None
    }

    /// Advances the model by `dt` (0 < dt <= [`Info::internal_step`]), with the inputs held: the
    /// internal step of [`Model::do_step`]'s default. A model that overrides `do_step` need not
    /// implement it.
    fn advance(&mut self, _dt: f64) {
        unimplemented!(
            "{} implements neither do_step nor advance",
            Self::INFO.identifier
        )
    }
}

/// The variable of `vr` in `M`'s table.
pub fn variable<M: Model>(vr: u32) -> Option<&'static Variable> {
    M::variables().iter().find(|v| v.vr == vr)
}

/// Panics unless `M`'s table holds the invariants the FMI layer and the XML writer rely on: unique
/// names and value references, a start of the variable's type on every parameter and input equal
/// to what [`Model::new`] holds, none on outputs, the types each FMI version's layer serves, and
/// one independent variable in FMI 3.0. For the tests of every model.
pub fn check_table<M: Model>() {
    let vars = M::variables();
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
                match start {
                    Value::String(text) => assert_eq!(
                        fresh.get_string(v.vr).as_deref(),
                        Some(text),
                        "{}: new() is the start",
                        v.name
                    ),
                    _ => assert_eq!(
                        fresh.get(v.vr),
                        Some(start),
                        "{}: new() is the start",
                        v.name
                    ),
                }
            }
            Causality::Output => {
                assert!(v.start.is_none(), "{}: outputs are calculated", v.name);
                if v.ty != Type::String {
                    assert_eq!(
                        fresh.get(v.vr).map(Value::type_of),
                        Some(v.ty),
                        "{}",
                        v.name
                    );
                }
            }
            Causality::Independent => {
                assert_eq!(v.ty, Type::Float64);
                assert_eq!(fresh.get(v.vr), None, "the FMI layer keeps the time");
            }
        }
        if M::INFO.version == FmiVersion::V3 {
            assert_ne!(v.ty, Type::String, "{}: not in the FMI 3.0 layer", v.name);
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
