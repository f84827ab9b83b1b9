//! Scenario files (TOML, SPEC.md §5). Unknown keys are errors, reported with their line.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::num::NonZeroU64;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub experiment: Experiment,
    pub fmu: FmuSection,
    #[serde(default)]
    pub parameters: BTreeMap<String, ParameterValue>,
    #[serde(default)]
    pub controller: ControllerSection,
    #[serde(default)]
    pub connections: Connections,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// s
    #[serde(default)]
    pub start: f64,
    /// s
    pub stop: f64,
    /// communication step, s
    pub step: f64,
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_seed() -> u64 {
    1
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuSection {
    /// relative paths are relative to the current directory
    pub path: PathBuf,
}

/// A start-value override: Real, Integer or Boolean.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ParameterValue {
    Boolean(bool),
    Integer(i64),
    Real(f64),
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// "soft-grasp" or "fixed"
    #[serde(default = "default_policy")]
    pub policy: String,
    /// per-request reply timeout, ms
    #[serde(default = "default_timeout")]
    pub timeout_ms: u64,
    /// how long to wait for the controller's liveliness token, ms
    #[serde(default = "default_wait")]
    pub wait_ms: u64,
    /// "bincode" or "json"
    #[serde(default = "default_encoding")]
    pub encoding: String,
    /// what a controller failure does to the run
    #[serde(default)]
    pub on_failure: OnFailure,
    /// with `resume`: steps between FMU checkpoints
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: NonZeroU64,
    /// with `resume`: how long to wait for a controller to return after a failure, ms
    #[serde(default = "default_resume_wait")]
    pub resume_wait_ms: u64,
    /// with `resume`: resumes allowed in one run; the next failure aborts it
    #[serde(default = "default_max_resumes")]
    pub max_resumes: u32,
    /// settings handed to the controller (optimiser, policy), as a TOML table
    #[serde(default)]
    pub settings: toml::Table,
}

/// What the orchestrator does when the controller fails: it goes away, times out, refuses a
/// request, or sends a reply that is invalid or answers another seq.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OnFailure {
    /// stop with a clear error, keeping the trajectory so far
    #[default]
    Abort,
    /// wait for a controller, roll the FMU back to its last checkpoint, rebuild the controller's
    /// run by replaying the recorded requests, and continue
    Resume,
}

impl std::str::FromStr for OnFailure {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "abort" => Ok(Self::Abort),
            "resume" => Ok(Self::Resume),
            other => Err(format!(
                "unknown failure policy {other:?}: use \"abort\" or \"resume\""
            )),
        }
    }
}

impl<'de> Deserialize<'de> for OnFailure {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Name;
        impl serde::de::Visitor<'_> for Name {
            type Value = OnFailure;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("on_failure = \"abort\" or \"resume\"")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<OnFailure, E> {
                v.parse().map_err(E::custom)
            }
        }
        deserializer.deserialize_str(Name)
    }
}

impl std::fmt::Display for OnFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Abort => "abort",
            Self::Resume => "resume",
        })
    }
}

fn default_policy() -> String {
    "soft-grasp".into()
}
fn default_timeout() -> u64 {
    2000
}
fn default_wait() -> u64 {
    10_000
}
fn default_encoding() -> String {
    "bincode".into()
}
fn default_checkpoint_every() -> NonZeroU64 {
    NonZeroU64::new(50).expect("50 is not zero")
}
fn default_resume_wait() -> u64 {
    10_000
}
fn default_max_resumes() -> u32 {
    3
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            policy: default_policy(),
            timeout_ms: default_timeout(),
            wait_ms: default_wait(),
            encoding: default_encoding(),
            on_failure: OnFailure::default(),
            checkpoint_every: default_checkpoint_every(),
            resume_wait_ms: default_resume_wait(),
            max_resumes: default_max_resumes(),
            settings: toml::Table::new(),
        }
    }
}

/// Which FMU variables feed which message fields. `{i}` in a name expands to the 1-based
/// joint index. An empty name leaves the field unconnected (0 in the state; not applied as a
/// command). The defaults are this project's plant.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Connections {
    pub joints: usize,
    /// message state field -> FMU output
    pub state: BTreeMap<String, String>,
    /// message command field -> FMU input
    pub command: BTreeMap<String, String>,
    /// the FMU output that says the impact acts
    pub contact: String,
}

/// Most communication steps a scenario may have: far beyond any run, and small enough that
/// [`Scenario::steps`] is exact.
pub const MAX_STEPS: u64 = 1_000_000_000;

pub const STATE_SCALARS: [(&str, &str); 14] = [
    ("base_x", "base.x"),
    ("base_y", "base.y"),
    ("base_theta", "base.theta"),
    ("base_vx", "base.vx"),
    ("base_vy", "base.vy"),
    ("base_omega", "base.omega"),
    ("ee_x", "ee.x"),
    ("ee_y", "ee.y"),
    ("ee_vx", "ee.vx"),
    ("ee_vy", "ee.vy"),
    ("momentum_px", "momentum.Px"),
    ("momentum_py", "momentum.Py"),
    ("momentum_l", "momentum.L"),
    ("energy", "energy"),
];

pub const STATE_VECTORS: [&str; 10] = [
    "q",
    "qd",
    "theta_d",
    "theta_d_dot",
    "theta_r",
    "theta_r_dot",
    "k",
    "deflection",
    "tau_spring",
    "tau_R",
];

pub const COMMAND_FIELDS: [&str; 4] = ["tau_d", "brake", "tau_r", "k_cmd"];

impl Default for Connections {
    fn default() -> Self {
        let mut state: BTreeMap<String, String> = STATE_SCALARS
            .iter()
            .map(|(f, v)| (f.to_string(), v.to_string()))
            .collect();
        state.extend(
            STATE_VECTORS
                .iter()
                .map(|f| (f.to_string(), format!("{f}[{{i}}]"))),
        );
        let command = COMMAND_FIELDS
            .iter()
            .map(|f| (f.to_string(), format!("{f}[{{i}}]")))
            .collect();
        Self {
            joints: 2,
            state,
            command,
            contact: "contact".into(),
        }
    }
}

impl Connections {
    /// The FMU variable of `field` for 0-based joint `i` (None when unconnected).
    pub fn variable(pattern: &str, i: usize) -> Option<String> {
        (!pattern.is_empty()).then(|| pattern.replace("{i}", &(i + 1).to_string()))
    }
}

#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("scenario {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("scenario {path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.into(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and validates; errors name the line and column.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| {
            let location = e
                .span()
                .map(|span| {
                    let before = &text[..span.start.min(text.len())];
                    let line = before.matches('\n').count() + 1;
                    let line_start = before.rfind('\n').map_or(0, |p| p + 1);
                    let column = before.len() - line_start + 1;
                    // The line's text names the key even when the message names only the value.
                    let source = text[line_start..].lines().next().unwrap_or("").trim();
                    format!("line {line}, column {column} (`{source}`): ")
                })
                .unwrap_or_default();
            ScenarioError::Parse {
                path: path.into(),
                message: format!("{location}{}", e.message()),
            }
        })?;
        scenario
            .validate()
            .map_err(|message| ScenarioError::Invalid {
                path: path.into(),
                message,
            })?;
        Ok(scenario)
    }

    fn validate(&self) -> Result<(), String> {
        let e = &self.experiment;
        if !(e.start.is_finite() && e.stop.is_finite() && e.step.is_finite()) {
            return Err("experiment start, stop and step must be finite".into());
        }
        if !(e.step > 0.0) || e.stop <= e.start {
            return Err(format!(
                "experiment needs step > 0 and stop > start (start {}, stop {}, step {})",
                e.start, e.stop, e.step
            ));
        }
        let steps = (e.stop - e.start) / e.step;
        // A NaN from an infinite quotient would pass the whole-number test below.
        if steps.is_nan() || steps > MAX_STEPS as f64 {
            return Err(format!(
                "(stop - start) / step = {steps} exceeds the limit of {MAX_STEPS} steps"
            ));
        }
        if (steps - steps.round()).abs() > 1e-6 {
            return Err(format!(
                "(stop - start) / step = {steps} must be a whole number of steps"
            ));
        }
        if !["soft-grasp", "fixed"].contains(&self.controller.policy.as_str()) {
            return Err(format!(
                "controller.policy must be \"soft-grasp\" or \"fixed\", got {:?}",
                self.controller.policy
            ));
        }
        if !["bincode", "json"].contains(&self.controller.encoding.as_str()) {
            return Err(format!(
                "controller.encoding must be \"bincode\" or \"json\", got {:?}",
                self.controller.encoding
            ));
        }
        if self.controller.timeout_ms == 0 {
            return Err("controller.timeout_ms must be > 0".into());
        }
        for (name, value) in &self.parameters {
            if let ParameterValue::Real(v) = value {
                if !v.is_finite() {
                    return Err(format!("parameter {name:?} = {v} is not finite"));
                }
            }
        }
        let c = &self.connections;
        if c.joints == 0 {
            return Err("connections.joints must be >= 1".into());
        }
        for field in c.state.keys() {
            if !STATE_SCALARS.iter().any(|(f, _)| f == field)
                && !STATE_VECTORS.contains(&field.as_str())
            {
                return Err(format!("connections.state has no field {field:?}"));
            }
        }
        for field in c.command.keys() {
            if !COMMAND_FIELDS.contains(&field.as_str()) {
                return Err(format!("connections.command has no field {field:?}"));
            }
        }
        Ok(())
    }

    /// Number of communication steps.
    pub fn steps(&self) -> usize {
        ((self.experiment.stop - self.experiment.start) / self.experiment.step).round() as usize
    }

    /// The scenario's name: its file stem.
    pub fn name(path: &Path) -> String {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[experiment]
start = 0.0
stop = 5.0
step = 0.01
seed = 1

[fmu]
path = "target/fmu/vsj_space_manipulator.fmu"

[parameters]
"impact.Fx" = 30.0
"stiffness_mode" = 1

[controller]
policy = "soft-grasp"
"#;

    #[test]
    fn parses_the_spec_example() {
        let s = Scenario::parse(GOOD, Path::new("paper.toml")).unwrap();
        assert_eq!(s.steps(), 500);
        assert_eq!(s.parameters["impact.Fx"], ParameterValue::Real(30.0));
        assert_eq!(s.parameters["stiffness_mode"], ParameterValue::Integer(1));
        assert_eq!(s.connections, Connections::default());
    }

    #[test]
    fn unknown_keys_are_reported_with_their_line() {
        let bad = GOOD.replace("seed = 1", "seed = 1\nsede = 2");
        let err = Scenario::parse(&bad, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 7") && err.contains("sede"), "{err}");
        let bad = GOOD.replace(
            "policy = \"soft-grasp\"",
            "policy = \"soft-grasp\"\nturbo = true",
        );
        let err = Scenario::parse(&bad, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 17") && err.contains("turbo"), "{err}");
    }

    #[test]
    fn the_failure_policy_defaults_to_abort_and_parses() {
        let s = Scenario::parse(GOOD, Path::new("x.toml")).unwrap();
        assert_eq!(s.controller.on_failure, OnFailure::Abort);
        assert_eq!(s.controller.checkpoint_every.get(), 50);
        let text = GOOD.replace(
            "policy = \"soft-grasp\"",
            "policy = \"soft-grasp\"\non_failure = \"resume\"\ncheckpoint_every = 7\nresume_wait_ms = 1500\nmax_resumes = 0",
        );
        let c = Scenario::parse(&text, Path::new("x.toml"))
            .unwrap()
            .controller;
        assert_eq!(c.on_failure, OnFailure::Resume);
        assert_eq!(
            (c.checkpoint_every.get(), c.resume_wait_ms, c.max_resumes),
            (7, 1500, 0)
        );
        assert_eq!("resume".parse::<OnFailure>(), Ok(OnFailure::Resume));
        assert!("retry".parse::<OnFailure>().unwrap_err().contains("retry"));
    }

    #[test]
    fn bad_failure_policy_values_are_reported_with_their_line() {
        for (line, needle) in [
            ("on_failure = \"retry\"", "retry"),
            ("on_failure = true", "on_failure"),
            (
                "checkpoint_every = 0",
                "`checkpoint_every = 0`): invalid value: integer `0`, expected a nonzero",
            ),
            ("checkpoint_every = -5", "checkpoint_every"),
            ("resume_wait_ms = 1.5", "resume_wait_ms"),
            ("max_resumes = -1", "max_resumes"),
            ("resumes = 3", "resumes"),
        ] {
            let bad = GOOD.replace(
                "policy = \"soft-grasp\"",
                &format!("policy = \"soft-grasp\"\n{line}"),
            );
            let err = Scenario::parse(&bad, Path::new("x.toml"))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("line 17") && err.contains(needle),
                "{line}: {err}"
            );
        }
    }

    #[test]
    fn bad_values_are_refused() {
        for (from, to) in [
            ("step = 0.01", "step = -0.01"),
            ("stop = 5.0", "stop = 0.0"),
            ("step = 0.01", "step = 0.003"),
            ("policy = \"soft-grasp\"", "policy = \"magic\""),
            ("\"impact.Fx\" = 30.0", "\"impact.Fx\" = nan"),
        ] {
            let bad = GOOD.replace(from, to);
            assert!(Scenario::parse(&bad, Path::new("x.toml")).is_err(), "{to}");
        }
    }
}
