//! The axes of a sweep and the plan of points (a Cartesian grid, or seeded Monte Carlo draws).
//!
//! An axis is `[LABEL@]TARGET[+TARGET...]=VALUES`:
//! - `VALUES` is `LO:HI:STEP` (arithmetic, both ends included), `LO:HI:*R` (geometric: `LO`,
//!   `LO R`, `LO R^2`, ... up to `HI`; Monte Carlo draws are log-uniform) or `v1,v2,...`;
//! - a `TARGET` is `[KIND:]NAME[*FACTOR]`, where `KIND` is `param` (an FMU start value, by FMU
//!   variable name), `setting` (a number in the scenario's `[controller.settings]`, by dotted path)
//!   or `mismatch` (a scale factor on the controller's model: [`MISMATCH_NAMES`]); without a kind,
//!   the flag's (`--param`, `--setting`, `--mismatch`). A target gets the axis value times `FACTOR`
//!   (default 1);
//! - several targets make a *tied* axis: one swept number sets them all, e.g. a motor's peak torque
//!   `peak_torque@joint[1].tau_r_max+joint[2].tau_r_max+setting:soft_grasp.motor_limits.tau_max=10,20,40`;
//! - `LABEL` names the axis in `sweep.csv`, the charts and the frontier; without it the column is
//!   the targets' columns joined by `+`.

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
    Range {
        /// the first value
        lo: f64,
        /// the upper end: the last value when `hi - lo` is a whole number of steps, and the
        /// bound of a Monte Carlo draw
        hi: f64,
        /// the spacing, > 0
        step: f64,
    },
    /// `LO:HI:*RATIO`: `lo ratio^i` up to `hi`, both > 0, ratio > 1
    Geometric {
        /// the first value, > 0
        lo: f64,
        /// the upper end: no value exceeds it, and it bounds a Monte Carlo draw
        hi: f64,
        /// the factor from one value to the next, > 1
        ratio: f64,
    },
    /// `v1,v2,...`
    List(Vec<f64>),
}

/// What a target of an axis varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum AxisKind {
    /// an FMU start value, by variable name
    Plant,
    /// a number of the scenario's `[controller.settings]`, by dotted path
    Setting,
    /// a scale factor on the controller's model (one of [`MISMATCH_NAMES`])
    Mismatch,
}

impl AxisKind {
    /// The prefix of a target of this kind (`param:`, `setting:`, `mismatch:`), without the colon.
    pub fn prefix(self) -> &'static str {
        match self {
            AxisKind::Plant => "param",
            AxisKind::Setting => "setting",
            AxisKind::Mismatch => "mismatch",
        }
    }

    fn of_prefix(prefix: &str) -> Option<Self> {
        [AxisKind::Plant, AxisKind::Setting, AxisKind::Mismatch]
            .into_iter()
            .find(|k| k.prefix() == prefix)
    }

    /// The name of the kind in `sweep.json` (`parameter`, `setting`, `mismatch`).
    pub fn describe(self) -> &'static str {
        match self {
            AxisKind::Plant => "parameter",
            AxisKind::Setting => "setting",
            AxisKind::Mismatch => "mismatch",
        }
    }
}

/// One quantity an axis sets: `kind:name`, to the axis value times `factor`.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// what it varies
    pub kind: AxisKind,
    /// the FMU variable, the dotted settings path, or the mismatch name
    pub name: String,
    /// the target's value is the axis value times this
    pub factor: f64,
}

impl Target {
    /// The target's own column: the FMU name, `setting.<path>` or `mismatch.<name>`, with
    /// `*FACTOR` when the factor is not 1.
    pub fn column(&self) -> String {
        let name = match self.kind {
            AxisKind::Plant => self.name.clone(),
            AxisKind::Setting => format!("setting.{}", self.name),
            AxisKind::Mismatch => format!("mismatch.{}", self.name),
        };
        if self.factor == 1.0 {
            name
        } else {
            format!("{name}*{}", self.factor)
        }
    }

    /// What the target gets at axis value `value`.
    pub fn value(&self, value: f64) -> f64 {
        value * self.factor
    }
}

/// One swept quantity: its values, and the targets each value sets.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// `LABEL@`, if given
    pub label: Option<String>,
    /// at least one
    pub targets: Vec<Target>,
    /// the values the axis takes
    pub values: Values,
}

/// Why an axis, a set of axes or a `--policy` list was refused.
#[derive(Debug, Error, PartialEq)]
pub enum SweepError {
    /// the axis is not `[LABEL@]TARGET[+TARGET...]=VALUES`
    #[error("{spec:?}: expected [LABEL@]TARGET[+TARGET...]=VALUES, VALUES being LO:HI:STEP, LO:HI:*RATIO or v1,v2,...")]
    Syntax {
        /// the axis as given
        spec: String,
    },
    /// a value, bound, step, ratio or factor is not a finite number
    #[error("{spec:?}: {value:?} is not a finite number")]
    Number {
        /// the axis as given
        spec: String,
        /// the text that is no number
        value: String,
    },
    /// an arithmetic range with `LO > HI` or `STEP <= 0`
    #[error("{spec:?}: a range needs LO <= HI and STEP > 0")]
    Range {
        /// the axis as given
        spec: String,
    },
    /// a geometric range with `LO <= 0`, `LO > HI` or `RATIO <= 1`
    #[error("{spec:?}: a geometric range LO:HI:*RATIO needs 0 < LO <= HI and RATIO > 1")]
    Geometric {
        /// the axis as given
        spec: String,
    },
    /// a range of more than 10 000 points
    #[error("{spec:?}: the range has more than 10000 points")]
    TooMany {
        /// the axis as given
        spec: String,
    },
    /// a `mismatch:` target that is not one of [`MISMATCH_NAMES`]
    #[error("unknown mismatch {name:?}: use one of base.m, base.J, link.m, link.J")]
    Mismatch {
        /// the name given
        name: String,
    },
    /// a target prefix other than `param:`, `setting:` or `mismatch:`
    #[error("{spec:?}: unknown target kind {kind:?}: use param:, setting: or mismatch:")]
    Kind {
        /// the axis as given
        spec: String,
        /// the prefix given
        kind: String,
    },
    /// a target that cannot be swept: an empty name, a factor of 0, a malformed settings path, or
    /// the controller's mismatch table as a setting
    #[error("{spec:?}: target {target:?}: {why}")]
    Target {
        /// the axis as given
        spec: String,
        /// the target as given
        target: String,
        /// what is wrong with it
        why: String,
    },
    /// a target, or an axis column, swept twice
    #[error("{name} is swept twice")]
    Duplicate {
        /// the target (`kind:name`) or the column
        name: String,
    },
    /// no axis at all
    #[error("nothing to sweep: give at least one --param, --setting or --mismatch")]
    Empty,
    /// a `--policy` list with an unknown or repeated policy (the offending word)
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

fn parse_values(spec: &str, rest: &str) -> Result<Values, SweepError> {
    let syntax = || SweepError::Syntax { spec: spec.into() };
    if !rest.contains(':') {
        return Ok(Values::List(
            rest.split(',')
                .map(|v| number(spec, v))
                .collect::<Result<_, _>>()?,
        ));
    }
    let parts: Vec<&str> = rest.split(':').collect();
    let [lo, hi, step] = parts[..] else {
        return Err(syntax());
    };
    let (lo, hi) = (number(spec, lo)?, number(spec, hi)?);
    if let Some(ratio) = step.trim().strip_prefix('*') {
        let ratio = number(spec, ratio)?;
        if !(lo > 0.0 && lo <= hi && ratio > 1.0) {
            return Err(SweepError::Geometric { spec: spec.into() });
        }
        if (hi / lo).ln() / ratio.ln() > 10_000.0 {
            return Err(SweepError::TooMany { spec: spec.into() });
        }
        return Ok(Values::Geometric { lo, hi, ratio });
    }
    let step = number(spec, step)?;
    if !(lo <= hi && step > 0.0) {
        return Err(SweepError::Range { spec: spec.into() });
    }
    if (hi - lo) / step > 10_000.0 {
        return Err(SweepError::TooMany { spec: spec.into() });
    }
    Ok(Values::Range { lo, hi, step })
}

fn parse_target(spec: &str, text: &str, default: AxisKind) -> Result<Target, SweepError> {
    let bad = |why: &str| SweepError::Target {
        spec: spec.into(),
        target: text.into(),
        why: why.into(),
    };
    let text = text.trim();
    let (kind, rest) = match text.split_once(':') {
        Some((prefix, rest)) => (
            AxisKind::of_prefix(prefix.trim()).ok_or_else(|| SweepError::Kind {
                spec: spec.into(),
                kind: prefix.into(),
            })?,
            rest.trim(),
        ),
        None => (default, text),
    };
    let (name, factor) = match rest.rsplit_once('*') {
        Some((name, factor)) => {
            let factor = number(spec, factor)?;
            if factor == 0.0 {
                return Err(bad("a factor of 0 sets nothing"));
            }
            (name.trim(), factor)
        }
        None => (rest, 1.0),
    };
    if name.is_empty() {
        return Err(bad("empty name"));
    }
    match kind {
        AxisKind::Mismatch if !MISMATCH_NAMES.contains(&name) => {
            return Err(SweepError::Mismatch { name: name.into() })
        }
        AxisKind::Setting if name.split('.').any(|s| s.trim().is_empty()) => {
            return Err(bad("a settings path is dot-separated keys, none empty"))
        }
        AxisKind::Setting
            if name.split('.').next() == Some(crate::controller_settings::MISMATCH) =>
        {
            return Err(bad(
                "the mismatch table is the orchestrator's: sweep it with mismatch:NAME",
            ))
        }
        _ => {}
    }
    Ok(Target {
        kind,
        name: name.into(),
        factor,
    })
}

impl Axis {
    /// Parses `[LABEL@]TARGET[+TARGET...]=VALUES` (see the module doc); a target without a kind
    /// prefix is of kind `kind`.
    pub fn parse(spec: &str, kind: AxisKind) -> Result<Self, SweepError> {
        let syntax = || SweepError::Syntax { spec: spec.into() };
        let (lhs, rest) = spec.split_once('=').ok_or_else(syntax)?;
        if lhs.trim().is_empty() || rest.trim().is_empty() {
            return Err(syntax());
        }
        let (label, targets) = match lhs.split_once('@') {
            Some((label, targets)) => (Some(label.trim()), targets),
            None => (None, lhs),
        };
        if label.is_some_and(|l| l.is_empty() || l.contains(['+', ':', '*'])) {
            return Err(syntax());
        }
        let targets = targets
            .split('+')
            .map(|t| parse_target(spec, t, kind))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            label: label.map(String::from),
            targets,
            values: parse_values(spec, rest)?,
        })
    }

    /// The grid points: `lo + i step` or `lo ratio^i` up to `hi` (within a 1e-9 relative
    /// tolerance), or the list.
    pub fn grid(&self) -> Vec<f64> {
        match &self.values {
            Values::List(v) => v.clone(),
            Values::Range { lo, hi, step } => {
                let n = ((hi - lo) / step + 1e-9).floor() as usize;
                (0..=n).map(|i| lo + i as f64 * step).collect()
            }
            Values::Geometric { lo, hi, ratio } => {
                let n = ((hi / lo).ln() / ratio.ln() + 1e-9).floor() as usize;
                (0..=n).map(|i| lo * ratio.powi(i as i32)).collect()
            }
        }
    }

    /// One Monte Carlo draw: uniform on [lo, hi] (log-uniform for a geometric range), or uniform
    /// among the list.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        match &self.values {
            Values::List(v) => v[rng.random_range(0..v.len())],
            Values::Range { lo, hi, .. } | Values::Geometric { lo, hi, .. } if lo == hi => *lo,
            Values::Range { lo, hi, .. } => rng.random_range(*lo..=*hi),
            Values::Geometric { lo, hi, .. } => rng.random_range(lo.ln()..=hi.ln()).exp(),
        }
    }

    /// The CSV column: the label, or the targets' columns joined by `+` (a single FMU start value
    /// is its FMU name, a mismatch `mismatch.<name>`).
    pub fn column(&self) -> String {
        match &self.label {
            Some(label) => label.clone(),
            None => self
                .targets
                .iter()
                .map(Target::column)
                .collect::<Vec<_>>()
                .join("+"),
        }
    }

    /// The axis for `sweep.json`: `column`; `name` and `kind` (a single target's name and kind,
    /// or the column and `tied`); the targets; the range.
    pub fn describe(&self) -> serde_json::Value {
        let values = match &self.values {
            Values::Range { lo, hi, step } => json!({"lo": lo, "hi": hi, "step": step}),
            Values::Geometric { lo, hi, ratio } => json!({"lo": lo, "hi": hi, "ratio": ratio}),
            Values::List(v) => json!({ "values": v }),
        };
        let (name, kind) = match (&self.label, &self.targets[..]) {
            (None, [one]) if one.factor == 1.0 => (one.name.clone(), one.kind.describe()),
            _ => (self.column(), "tied"),
        };
        let targets: Vec<_> = self
            .targets
            .iter()
            .map(|t| json!({"kind": t.kind.describe(), "name": t.name, "factor": t.factor}))
            .collect();
        json!({"name": name, "column": self.column(), "kind": kind, "targets": targets, "range": values})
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
#[path = "axes_tests.rs"]
mod tests;
