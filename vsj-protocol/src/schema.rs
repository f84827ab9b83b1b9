//! The one description of the plant state and of the command on the wire: [`PlantState`] and
//! [`STATE_FIELDS`] are generated together from a single list, so that the field order (the
//! bincode order), the wire names, the plant's FMU output names, the shape (a scalar or one value
//! per joint) and the units are written once. Everything else derives from the tables: the
//! scenario's default connections and their checks, the orchestrator's wiring of FMU outputs to
//! the request, and the finiteness and length checks of the codec and the controller.
//!
//! [`COMMAND_FIELDS`] does the same for the per-joint fields of [`StepReply`].

use crate::messages::StepReply;
use serde::{Deserialize, Serialize};

/// How a state field reads and writes its values in a [`PlantState`].
#[derive(Clone, Copy, Debug)]
pub enum Access {
    /// one number
    Scalar {
        /// reads it
        get: fn(&PlantState) -> f64,
        /// gives it to write
        set: fn(&mut PlantState) -> &mut f64,
    },
    /// one number per joint
    PerJoint {
        /// reads them
        get: fn(&PlantState) -> &[f64],
        /// gives them to write
        set: fn(&mut PlantState) -> &mut Vec<f64>,
    },
}

/// One field of [`PlantState`].
#[derive(Clone, Copy, Debug)]
pub struct StateField {
    /// its name on the wire (JSON key, Rust field)
    pub wire: &'static str,
    /// the output of this project's plant FMU that fills it; `{i}` is the 1-based joint
    pub fmu: &'static str,
    /// the unit of its values
    pub unit: &'static str,
    /// scalar or per joint, and how to reach it
    pub access: Access,
    /// whether a sensor measures it (a primitive: encoder, rate sensor, attitude, stiffness
    /// readout), or the robot's software computes it from the primitives on its model
    /// (deflection, spring torque, tip kinematics, momentum, energy)
    pub role: Role,
}

/// Whether a state field is measured or computed from the measured ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// a sensor's reading
    Measured,
    /// computed from the measured fields on the robot's model of itself
    Derived,
}

impl StateField {
    /// Whether the field holds one value per joint.
    pub fn per_joint(&self) -> bool {
        matches!(self.access, Access::PerJoint { .. })
    }

    /// The plant FMU's variable for 0-based joint `i` (`i` is ignored for a scalar).
    pub fn fmu_name(&self, i: usize) -> String {
        self.fmu.replace("{i}", &(i + 1).to_string())
    }
}

/// The wire's field named `wire`, if any.
pub fn state_field(wire: &str) -> Option<&'static StateField> {
    STATE_FIELDS.iter().find(|f| f.wire == wire)
}

macro_rules! plant_state {
    ($( $doc:literal $name:ident : $shape:ident $role:ident = $fmu:literal, $unit:literal; )*) => {
        /// The plant's outputs as the controller sees them (SPEC.md §3), filled from the FMU
        /// outputs of the same names (`base.x` becomes `base_x`, `q[i]` becomes `q[i-1]`). Every
        /// per-joint vector has one entry per joint. The field order is the bincode order.
        #[allow(non_snake_case)]
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        pub struct PlantState {
            $(
                #[doc = concat!($doc, ", ", $unit, " (FMU output `", $fmu, "`)")]
                #[serde(deserialize_with = "crate::bounded::field")]
                pub $name: plant_state!(@type $shape),
            )*
        }

        /// Every field of [`PlantState`], in order.
        pub const STATE_FIELDS: [StateField; plant_state!(@count $($name)*)] = [
            $( StateField {
                wire: stringify!($name),
                fmu: $fmu,
                unit: $unit,
                access: plant_state!(@access $shape $name),
                role: plant_state!(@role $role),
            }, )*
        ];
    };
    (@role measured) => { Role::Measured };
    (@role derived) => { Role::Derived };
    (@type scalar) => { f64 };
    (@type joints) => { Vec<f64> };
    (@access scalar $name:ident) => {
        Access::Scalar { get: |s| s.$name, set: |s| &mut s.$name }
    };
    (@access joints $name:ident) => {
        Access::PerJoint { get: |s| &s.$name, set: |s| &mut s.$name }
    };
    (@count) => { 0 };
    (@count $head:ident $($rest:ident)*) => { 1 + plant_state!(@count $($rest)*) };
}

plant_state! {
    "Base COM position x, inertial frame" base_x: scalar measured = "base.x", "m";
    "Base COM position y, inertial frame" base_y: scalar measured = "base.y", "m";
    "Absolute base angle" base_theta: scalar measured = "base.theta", "rad";
    "Base COM velocity x, inertial frame" base_vx: scalar measured = "base.vx", "m/s";
    "Base COM velocity y, inertial frame" base_vy: scalar measured = "base.vy", "m/s";
    "Base angular velocity omega0" base_omega: scalar measured = "base.omega", "rad/s";
    "Joint (link-side) angles q" q: joints measured = "q[{i}]", "rad";
    "Joint rates" qd: joints measured = "qd[{i}]", "rad/s";
    "Main-motor rotor angles" theta_d: joints measured = "theta_d[{i}]", "rad";
    "Main-motor rotor rates" theta_d_dot: joints measured = "theta_d_dot[{i}]", "rad/s";
    "Adjustment-motor angles" theta_r: joints measured = "theta_r[{i}]", "rad";
    "Adjustment-motor rates" theta_r_dot: joints measured = "theta_r_dot[{i}]", "rad/s";
    "Joint stiffness" k: joints measured = "k[{i}]", "N m/rad";
    "Spring deflection s = q - theta_d / N" deflection: joints derived = "deflection[{i}]", "rad";
    "Spring torque on the link, -k s" tau_spring: joints derived = "tau_spring[{i}]", "N m";
    "Resistance torque on the adjustment motor, 0.5 s^2 dk/dtheta_r" tau_R: joints derived = "tau_R[{i}]", "N m";
    "Tip position x, inertial frame" ee_x: scalar derived = "ee.x", "m";
    "Tip position y, inertial frame" ee_y: scalar derived = "ee.y", "m";
    "Tip velocity x, inertial frame" ee_vx: scalar derived = "ee.vx", "m/s";
    "Tip velocity y, inertial frame" ee_vy: scalar derived = "ee.vy", "m/s";
    "Linear momentum x of the bodies" momentum_px: scalar derived = "momentum.Px", "N s";
    "Linear momentum y of the bodies" momentum_py: scalar derived = "momentum.Py", "N s";
    "Angular momentum of the bodies about the system COM (rotor spin excluded)" momentum_l: scalar derived = "momentum.L", "N m s";
    "Total mechanical energy, rotor spin included" energy: scalar derived = "energy", "J";
}

/// A plant state that cannot be used, with the SPEC §3 error code it maps to.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StateError {
    /// A per-joint vector has the wrong length (`length`).
    #[error("state.{field} has {actual} entries, expected {expected} (one per joint)")]
    Length {
        /// the wire name
        field: &'static str,
        /// the joint count
        expected: usize,
        /// the entries given
        actual: usize,
    },
    /// The state has no joints (`length`).
    #[error("the state has no joints")]
    NoJoints,
    /// A value is NaN or infinite (`non_finite`); the name carries the 0-based joint.
    #[error("state.{0} is not finite")]
    NonFinite(String),
}

impl StateError {
    /// The SPEC §3 error code of this refusal.
    pub fn code(&self) -> crate::ErrorCode {
        match self {
            StateError::Length { .. } | StateError::NoJoints => crate::ErrorCode::Length,
            StateError::NonFinite(_) => crate::ErrorCode::NonFinite,
        }
    }
}

impl PlantState {
    /// A state of `n` joints, all zero.
    pub fn zeros(n: usize) -> Self {
        let mut state = Self::default();
        for field in &STATE_FIELDS {
            if let Access::PerJoint { set, .. } = field.access {
                *set(&mut state) = vec![0.0; n];
            }
        }
        state
    }

    /// The joint count (the length of `q`).
    pub fn joints(&self) -> usize {
        self.q.len()
    }

    /// Checks that every per-joint vector has `joints` entries (`None`: as many as `q`, and at
    /// least one) and that every value is finite.
    pub fn validate(&self, joints: Option<usize>) -> Result<(), StateError> {
        self.check_lengths(joints)?;
        match self.first_non_finite() {
            Some(name) => Err(StateError::NonFinite(name)),
            None => Ok(()),
        }
    }

    /// The length part of [`PlantState::validate`].
    pub fn check_lengths(&self, joints: Option<usize>) -> Result<(), StateError> {
        let n = joints.unwrap_or(self.q.len());
        if n == 0 {
            return Err(StateError::NoJoints);
        }
        for field in &STATE_FIELDS {
            if let Access::PerJoint { get, .. } = field.access {
                let actual = get(self).len();
                if actual != n {
                    return Err(StateError::Length {
                        field: field.wire,
                        expected: n,
                        actual,
                    });
                }
            }
        }
        Ok(())
    }

    /// The wire name of the first non-finite value (`q[1]` for the second joint's angle).
    pub fn first_non_finite(&self) -> Option<String> {
        STATE_FIELDS.iter().find_map(|field| match field.access {
            Access::Scalar { get, .. } => (!get(self).is_finite()).then(|| field.wire.to_string()),
            Access::PerJoint { get, .. } => get(self)
                .iter()
                .position(|v| !v.is_finite())
                .map(|i| format!("{}[{i}]", field.wire)),
        })
    }
}

/// The values of one per-joint field of a [`StepReply`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CommandValues<'a> {
    /// real numbers
    Real(&'a [f64]),
    /// Booleans
    Boolean(&'a [bool]),
}

impl CommandValues<'_> {
    /// How many entries (one per joint in a valid reply).
    pub fn len(&self) -> usize {
        match self {
            CommandValues::Real(v) => v.len(),
            CommandValues::Boolean(v) => v.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The type of a command field's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueKind {
    /// real numbers (an FMU Real)
    Real,
    /// Booleans (an FMU Boolean)
    Boolean,
}

/// One per-joint field of [`StepReply`].
#[derive(Clone, Copy, Debug)]
pub struct CommandField {
    /// its name on the wire
    pub wire: &'static str,
    /// the type of its values
    pub kind: ValueKind,
    /// the input of this project's plant FMU it drives (`{i}` is the 1-based joint); None for
    /// the fields that are only reported (`k_desired`, `theta_r_desired`)
    pub fmu: Option<&'static str>,
    /// the unit of its values ("" for the brake)
    pub unit: &'static str,
    /// reads it from a reply
    pub values: fn(&StepReply) -> CommandValues<'_>,
}

/// The per-joint fields of [`StepReply`], in order.
pub const COMMAND_FIELDS: [CommandField; 6] = [
    CommandField {
        wire: "tau_d",
        kind: ValueKind::Real,
        fmu: Some("tau_d[{i}]"),
        unit: "N m",
        values: |r| CommandValues::Real(&r.tau_d),
    },
    CommandField {
        wire: "brake",
        kind: ValueKind::Boolean,
        fmu: Some("brake[{i}]"),
        unit: "",
        values: |r| CommandValues::Boolean(&r.brake),
    },
    CommandField {
        wire: "tau_r",
        kind: ValueKind::Real,
        fmu: Some("tau_r[{i}]"),
        unit: "N m",
        values: |r| CommandValues::Real(&r.tau_r),
    },
    CommandField {
        wire: "k_cmd",
        kind: ValueKind::Real,
        fmu: Some("k_cmd[{i}]"),
        unit: "N m/rad",
        values: |r| CommandValues::Real(&r.k_cmd),
    },
    CommandField {
        wire: "k_desired",
        kind: ValueKind::Real,
        fmu: None,
        unit: "N m/rad",
        values: |r| CommandValues::Real(&r.k_desired),
    },
    CommandField {
        wire: "theta_r_desired",
        kind: ValueKind::Real,
        fmu: None,
        unit: "rad",
        values: |r| CommandValues::Real(&r.theta_r_desired),
    },
];

/// The command field named `wire`, if any.
pub fn command_field(wire: &str) -> Option<&'static CommandField> {
    COMMAND_FIELDS.iter().find(|f| f.wire == wire)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_reaches_every_field_in_the_serde_order() {
        let mut state = PlantState::zeros(2);
        let mut value = 1.0;
        for field in &STATE_FIELDS {
            match field.access {
                Access::Scalar { set, .. } => *set(&mut state) = value,
                Access::PerJoint { set, .. } => *set(&mut state) = vec![value, value + 0.5],
            }
            value += 1.0;
        }
        // bincode writes the struct in declaration order (SPEC §3's layout: f64 as 8 LE bytes, a
        // Vec as a u64 LE length and its items): walking the bytes in the table's order must
        // give back every value written through the table.
        let bytes = crate::codec::encode(&state, crate::Encoding::Bincode).unwrap();
        let mut at = 0;
        let mut next = |size: usize| {
            let chunk: [u8; 8] = bytes[at..at + size].try_into().unwrap();
            at += size;
            chunk
        };
        for (i, field) in STATE_FIELDS.iter().enumerate() {
            let v = (i + 1) as f64;
            if field.per_joint() {
                assert_eq!(u64::from_le_bytes(next(8)), 2, "{}", field.wire);
                assert_eq!(f64::from_le_bytes(next(8)), v, "{}", field.wire);
                assert_eq!(f64::from_le_bytes(next(8)), v + 0.5, "{}", field.wire);
            } else {
                assert_eq!(f64::from_le_bytes(next(8)), v, "{}", field.wire);
            }
        }
        assert_eq!(at, bytes.len());
        // JSON uses the wire names.
        let json = serde_json::to_value(&state).unwrap();
        let object = json.as_object().unwrap();
        assert_eq!(object.len(), STATE_FIELDS.len());
        for (i, field) in STATE_FIELDS.iter().enumerate() {
            let v = (i + 1) as f64;
            match field.access {
                Access::Scalar { get, .. } => {
                    assert_eq!(get(&state), v);
                    assert_eq!(object[field.wire], v);
                }
                Access::PerJoint { get, .. } => {
                    assert_eq!(get(&state), [v, v + 0.5]);
                    assert_eq!(object[field.wire], serde_json::json!([v, v + 0.5]));
                }
            }
        }
        assert_eq!(state.base_x, 1.0);
        assert_eq!(state.tau_R, vec![16.0, 16.5]);
        assert_eq!(state.energy, 24.0);
    }

    #[test]
    fn fmu_names_follow_the_spec() {
        assert_eq!(state_field("base_omega").unwrap().fmu_name(0), "base.omega");
        assert_eq!(state_field("q").unwrap().fmu_name(1), "q[2]");
        assert_eq!(state_field("tau_R").unwrap().fmu_name(0), "tau_R[1]");
        assert_eq!(state_field("momentum_l").unwrap().fmu_name(0), "momentum.L");
        assert_eq!(STATE_FIELDS.iter().filter(|f| f.per_joint()).count(), 10);
        assert!(state_field("contact").is_none());
        let fmu_inputs: Vec<&str> = COMMAND_FIELDS.iter().filter_map(|f| f.fmu).collect();
        // Each field's kind is the type its values have in a reply.
        let reply = StepReply {
            version: 1,
            seq: 0,
            tau_d: vec![],
            brake: vec![],
            tau_r: vec![],
            k_cmd: vec![],
            k_desired: vec![],
            theta_r_desired: vec![],
            stats: None,
        };
        for field in &COMMAND_FIELDS {
            let boolean = matches!((field.values)(&reply), CommandValues::Boolean(_));
            assert_eq!(boolean, field.kind == ValueKind::Boolean, "{}", field.wire);
        }
        assert_eq!(
            fmu_inputs,
            ["tau_d[{i}]", "brake[{i}]", "tau_r[{i}]", "k_cmd[{i}]"]
        );
    }

    #[test]
    fn validation_names_the_field_and_its_code() {
        let good = PlantState::zeros(2);
        assert_eq!(good.validate(None), Ok(()));
        assert_eq!(good.validate(Some(2)), Ok(()));
        let err = good.validate(Some(3)).unwrap_err();
        assert_eq!(
            err,
            StateError::Length {
                field: "q",
                expected: 3,
                actual: 2
            }
        );
        assert_eq!(err.code(), crate::ErrorCode::Length);
        let mut short = good.clone();
        short.tau_R.pop();
        assert!(matches!(
            short.validate(None),
            Err(StateError::Length { field: "tau_R", .. })
        ));
        let mut nan = good.clone();
        nan.qd[1] = f64::NAN;
        let err = nan.validate(None).unwrap_err();
        assert_eq!(err, StateError::NonFinite("qd[1]".into()));
        assert_eq!(err.code(), crate::ErrorCode::NonFinite);
        let mut inf = good.clone();
        inf.energy = f64::INFINITY;
        assert_eq!(inf.first_non_finite().as_deref(), Some("energy"));
        assert_eq!(
            PlantState::zeros(0).validate(None),
            Err(StateError::NoJoints)
        );
    }
}
