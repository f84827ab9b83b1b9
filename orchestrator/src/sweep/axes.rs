//! The axes of a sweep: `NAME=LO:HI:STEP` or `NAME=v1,v2,...`, for an FMU start value or a
//! controller-model mismatch factor, and the plan of points (a Cartesian grid, or seeded Monte
//! Carlo draws).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use thiserror::Error;
use vsj_protocol::PolicyKind;

/// The controller-model mismatch names: scale factors on the plant's base mass, base inertia, and
/// every link's mass and inertia.
pub const MISMATCH_NAMES: [&str; 4] = ["base.m", "base.J", "link.m", "link.J"];

/// The values one axis takes.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// `LO:HI:STEP`, both ends included
    Range { lo: f64, hi: f64, step: f64 },
    /// `v1,v2,...`
    List(Vec<f64>),
}

/// What an axis varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisKind {
    /// an FMU start value, by variable name
    Plant,
    /// a scale factor on the controller's model (one of [`MISMATCH_NAMES`])
    Mismatch,
}

/// One swept quantity.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub kind: AxisKind,
    pub values: Values,
}

#[derive(Debug, Error, PartialEq)]
pub enum SweepError {
    #[error("{spec:?}: expected NAME=LO:HI:STEP or NAME=v1,v2,...")]
    Syntax { spec: String },
    #[error("{spec:?}: {value:?} is not a finite number")]
    Number { spec: String, value: String },
    #[error("{spec:?}: a range needs LO <= HI and STEP > 0")]
    Range { spec: String },
    #[error("{spec:?}: the range has more than 10000 points")]
    TooMany { spec: String },
    #[error("unknown mismatch {name:?}: use one of base.m, base.J, link.m, link.J")]
    Mismatch { name: String },
    #[error("{name} is swept twice")]
    Duplicate { name: String },
    #[error("nothing to sweep: give at least one --param or --mismatch")]
    Empty,
    #[error("--policy must be a comma-separated list of fixed, switching, cdeoloc-held and soft-grasp, or both, or all; got {0:?}")]
    Policy(String),
}

fn number(spec: &str, text: &str) -> Result<f64, SweepError> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| SweepError::Number {
            spec: spec.into(),
            value: text.into(),
        })
}

impl Axis {
    /// Parses `NAME=LO:HI:STEP` or `NAME=v1,v2,...`.
    pub fn parse(spec: &str, kind: AxisKind) -> Result<Self, SweepError> {
        let syntax = || SweepError::Syntax { spec: spec.into() };
        let (name, rest) = spec.split_once('=').ok_or_else(syntax)?;
        let name = name.trim();
        if name.is_empty() || rest.trim().is_empty() {
            return Err(syntax());
        }
        if kind == AxisKind::Mismatch && !MISMATCH_NAMES.contains(&name) {
            return Err(SweepError::Mismatch { name: name.into() });
        }
        let values = if rest.contains(':') {
            let parts: Vec<&str> = rest.split(':').collect();
            let [lo, hi, step] = parts[..] else {
                return Err(syntax());
            };
            let (lo, hi, step) = (number(spec, lo)?, number(spec, hi)?, number(spec, step)?);
            if !(lo <= hi && step > 0.0) {
                return Err(SweepError::Range { spec: spec.into() });
            }
            if (hi - lo) / step > 10_000.0 {
                return Err(SweepError::TooMany { spec: spec.into() });
            }
            Values::Range { lo, hi, step }
        } else {
            Values::List(
                rest.split(',')
                    .map(|v| number(spec, v))
                    .collect::<Result<_, _>>()?,
            )
        };
        Ok(Self {
            name: name.into(),
            kind,
            values,
        })
    }

    /// The grid points: `lo + i step` up to `hi` (within a 1e-9 step tolerance), or the list.
    pub fn grid(&self) -> Vec<f64> {
        match &self.values {
            Values::List(v) => v.clone(),
            Values::Range { lo, hi, step } => {
                let n = ((hi - lo) / step + 1e-9).floor() as usize;
                (0..=n).map(|i| lo + i as f64 * step).collect()
            }
        }
    }

    /// One Monte Carlo draw: uniform on [lo, hi], or uniform among the list.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        match &self.values {
            Values::List(v) => v[rng.random_range(0..v.len())],
            Values::Range { lo, hi, .. } => {
                if lo == hi {
                    *lo
                } else {
                    rng.random_range(*lo..=*hi)
                }
            }
        }
    }

    /// The CSV column: the FMU name, or `mismatch.<name>`.
    pub fn column(&self) -> String {
        match self.kind {
            AxisKind::Plant => self.name.clone(),
            AxisKind::Mismatch => format!("mismatch.{}", self.name),
        }
    }

    /// The axis for `sweep.json`.
    pub fn describe(&self) -> serde_json::Value {
        let values = match &self.values {
            Values::Range { lo, hi, step } => json!({"lo": lo, "hi": hi, "step": step}),
            Values::List(v) => json!({ "values": v }),
        };
        json!({"name": self.name, "kind": match self.kind { AxisKind::Plant => "parameter", AxisKind::Mismatch => "mismatch" }, "range": values})
    }
}

/// The points of the study, one value per axis each: the Cartesian product of the grids (first axis
/// slowest), or `samples` seeded draws.
pub fn plan(axes: &[Axis], samples: Option<usize>, seed: u64) -> Vec<Vec<f64>> {
    match samples {
        Some(n) => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..n)
                .map(|_| axes.iter().map(|a| a.sample(&mut rng)).collect())
                .collect()
        }
        None => axes.iter().fold(vec![vec![]], |points, axis| {
            let grid = axis.grid();
            points
                .iter()
                .flat_map(|p| {
                    grid.iter().map(move |v| {
                        let mut q = p.clone();
                        q.push(*v);
                        q
                    })
                })
                .collect()
        }),
    }
}

/// The policies of `--policy`: a comma-separated list of names, `both` (fixed and soft-grasp) or
/// `all` (the direct-mode ablation, in [`PolicyKind::ALL`]'s order) or `motor` (the motor-mode
/// reference set, [`PolicyKind::MOTOR`]). A name given twice is refused.
pub fn policies(arg: &str) -> Result<Vec<PolicyKind>, SweepError> {
    match arg {
        "both" => Ok(vec![PolicyKind::Fixed, PolicyKind::SoftGrasp]),
        "all" => Ok(PolicyKind::ALL.to_vec()),
        "motor" => Ok(PolicyKind::MOTOR.to_vec()),
        list => {
            let mut chosen: Vec<PolicyKind> = vec![];
            for name in list.split(',').map(str::trim) {
                let policy: PolicyKind =
                    name.parse().map_err(|_| SweepError::Policy(name.into()))?;
                if chosen.contains(&policy) {
                    return Err(SweepError::Policy(format!("{name} (given twice)")));
                }
                chosen.push(policy);
            }
            Ok(chosen)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_ranges_and_lists() {
        let a = Axis::parse("impact.Fx=20:40:5", AxisKind::Plant).unwrap();
        assert_eq!(a.grid(), vec![20.0, 25.0, 30.0, 35.0, 40.0]);
        let a = Axis::parse("link.m=0.8:1.2:0.1", AxisKind::Mismatch).unwrap();
        assert_eq!(a.grid().len(), 5);
        assert!((a.grid()[4] - 1.2).abs() < 1e-12);
        let a = Axis::parse("impact.Fy=1,2.5", AxisKind::Plant).unwrap();
        assert_eq!(a.grid(), vec![1.0, 2.5]);
        assert_eq!(a.column(), "impact.Fy");
        assert_eq!(
            Axis::parse("link.a=1:2:1", AxisKind::Mismatch),
            Err(SweepError::Mismatch {
                name: "link.a".into()
            })
        );
        for bad in [
            "x",
            "x=",
            "=1",
            "x=1:2",
            "x=2:1:1",
            "x=1:2:0",
            "x=a,b",
            "x=1:nan:1",
        ] {
            assert!(Axis::parse(bad, AxisKind::Plant).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_grid_is_the_cartesian_product_and_samples_are_seeded() {
        let axes = [
            Axis::parse("a=1,2", AxisKind::Plant).unwrap(),
            Axis::parse("b=10:30:10", AxisKind::Plant).unwrap(),
        ];
        let grid = plan(&axes, None, 0);
        assert_eq!(grid.len(), 6);
        assert_eq!(grid[0], vec![1.0, 10.0]);
        assert_eq!(grid[5], vec![2.0, 30.0]);
        let s1 = plan(&axes, Some(50), 7);
        assert_eq!(s1, plan(&axes, Some(50), 7));
        assert_ne!(s1, plan(&axes, Some(50), 8));
        assert!(s1
            .iter()
            .all(|p| (p[0] == 1.0 || p[0] == 2.0) && (10.0..=30.0).contains(&p[1])));
    }

    #[test]
    fn the_policy_argument_names_a_list_both_or_all() {
        assert_eq!(
            policies("both").unwrap(),
            [PolicyKind::Fixed, PolicyKind::SoftGrasp]
        );
        assert_eq!(policies("all").unwrap(), PolicyKind::ALL);
        assert_eq!(policies("motor").unwrap(), PolicyKind::MOTOR);
        assert_eq!(
            policies("fixed,motor-plan,softest").unwrap(),
            [
                PolicyKind::Fixed,
                PolicyKind::MotorPlan,
                PolicyKind::Softest
            ]
        );
        assert_eq!(policies("fixed").unwrap(), [PolicyKind::Fixed]);
        assert_eq!(
            policies("switching,cdeoloc-held").unwrap(),
            [PolicyKind::Switching, PolicyKind::CdeolocHeld]
        );
        assert!(policies("fixed,fixed").is_err());
        assert!(policies("fixed,").is_err());
        assert_eq!(policies("magic"), Err(SweepError::Policy("magic".into())));
    }
}
