//! `[sensing]` and `[actuation]`: what the controller receives of the plant and what reaches the
//! FMU of its commands. Every key is optional and off by default; off is an ideal channel, the
//! behaviour without the tables. The orchestrator applies them (`orchestrator::channel`).

use serde::Deserialize;
use std::collections::BTreeMap;

use crate::{invalid, Invalid};
use vsj_protocol::state_field;

/// Where the controller's contact flag comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactSource {
    /// the FMU's own contact output (its impact schedule)
    #[default]
    Schedule,
    /// the tip force sensor: |(ee.Fx, ee.Fy)| above `force_threshold`
    Force,
}

/// `[sensing]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensing {
    /// Gaussian noise on the state the controller receives: standard deviation per wire field of
    /// `PlantState` (`q`, `qd`, `base_omega`, ...), in the field's SI unit; each joint drawn apart.
    pub noise: BTreeMap<String, f64>,
    /// where the contact flag comes from
    pub contact: ContactSource,
    /// N: with `contact = "force"`, the flag is |F| > this at the tip force sensor
    pub force_threshold: f64,
    /// steps between the contact (as its source has it) and the flag the controller receives
    pub contact_delay_steps: u32,
}

impl Default for Sensing {
    fn default() -> Self {
        Self {
            noise: BTreeMap::new(),
            contact: ContactSource::Schedule,
            force_threshold: 1.0,
            contact_delay_steps: 0,
        }
    }
}

/// `[actuation]`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Actuation {
    /// steps between a command and the step it is applied to the FMU (0 = the next doStep)
    pub command_delay_steps: u32,
    /// N m/rad per s: the largest rate of change of `k_cmd` reaching the FMU (direct mode); 0 = off
    pub k_rate_limit: f64,
}

/// The largest delay accepted, in steps.
pub const MAX_DELAY_STEPS: u32 = 10_000;

impl Sensing {
    /// Whether the controller receives the state exactly as the FMU gives it.
    pub fn is_ideal(&self) -> bool {
        self.noise.values().all(|std| *std == 0.0)
            && self.contact == ContactSource::Schedule
            && self.contact_delay_steps == 0
    }

    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        for (field, std) in &self.noise {
            if state_field(field).is_none() {
                return Err(invalid(
                    &["sensing", "noise", field],
                    format!("sensing.noise has no state field {field:?} (use the wire names: q, qd, base_omega, ...)"),
                ));
            }
            if !(std.is_finite() && *std >= 0.0) {
                return Err(invalid(
                    &["sensing", "noise", field],
                    format!(
                        "sensing.noise.{field} = {std} must be a finite standard deviation >= 0"
                    ),
                ));
            }
        }
        if !(self.force_threshold.is_finite() && self.force_threshold > 0.0) {
            return Err(invalid(
                &["sensing", "force_threshold"],
                format!(
                    "sensing.force_threshold = {} must be finite and > 0 (N)",
                    self.force_threshold
                ),
            ));
        }
        if self.contact_delay_steps > MAX_DELAY_STEPS {
            return Err(invalid(
                &["sensing", "contact_delay_steps"],
                format!("sensing.contact_delay_steps must be at most {MAX_DELAY_STEPS}"),
            ));
        }
        Ok(())
    }
}

impl Actuation {
    /// Whether every command reaches the FMU as sent, at the next step.
    pub fn is_ideal(&self) -> bool {
        self.command_delay_steps == 0 && self.k_rate_limit == 0.0
    }

    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        if !(self.k_rate_limit.is_finite() && self.k_rate_limit >= 0.0) {
            return Err(invalid(
                &["actuation", "k_rate_limit"],
                format!(
                    "actuation.k_rate_limit = {} must be finite and >= 0 (N m/rad per s; 0 = off)",
                    self.k_rate_limit
                ),
            ));
        }
        if self.command_delay_steps > MAX_DELAY_STEPS {
            return Err(invalid(
                &["actuation", "command_delay_steps"],
                format!("actuation.command_delay_steps must be at most {MAX_DELAY_STEPS}"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::Scenario;
    use std::path::Path;

    const BASE: &str = "[experiment]\nstop = 1.0\nstep = 0.01\n[fmu]\npath = \"x.fmu\"\n";

    #[test]
    fn the_tables_parse_and_default_to_off() {
        let s = Scenario::parse(BASE, Path::new("x.toml")).unwrap();
        assert!(s.sensing.is_ideal() && s.actuation.is_ideal());
        let text = format!(
            "{BASE}[sensing]\nnoise = {{ q = 1e-3, qd = 1e-2, base_omega = 1e-3 }}\ncontact = \"force\"\n\
             force_threshold = 2.0\ncontact_delay_steps = 1\n[actuation]\ncommand_delay_steps = 1\n\
             k_rate_limit = 5000.0\n"
        );
        let s = Scenario::parse(&text, Path::new("x.toml")).unwrap();
        assert_eq!(s.sensing.noise["qd"], 1e-2);
        assert_eq!(s.sensing.contact, super::ContactSource::Force);
        assert_eq!(
            (s.sensing.force_threshold, s.sensing.contact_delay_steps),
            (2.0, 1)
        );
        assert_eq!(
            (s.actuation.command_delay_steps, s.actuation.k_rate_limit),
            (1, 5000.0)
        );
        assert!(!s.sensing.is_ideal() && !s.actuation.is_ideal());
    }

    #[test]
    fn bad_values_name_their_key_and_line() {
        for (table, needle) in [
            (
                "[sensing]\nnoise = { omega = 1.0 }",
                "line 7 (`noise = { omega = 1.0 }`): sensing.noise has no state field \"omega\"",
            ),
            (
                "[sensing]\nnoise = { q = -1.0 }",
                "line 7 (`noise = { q = -1.0 }`): sensing.noise.q = -1",
            ),
            (
                "[sensing]\nforce_threshold = 0.0",
                "line 7 (`force_threshold = 0.0`): sensing.force_threshold = 0",
            ),
            (
                "[sensing]\ncontact_delay_steps = 20000",
                "line 7 (`contact_delay_steps = 20000`)",
            ),
            ("[sensing]\ncontact = \"vision\"", "line 7, column 11"),
            ("[sensing]\ncontact_delay_steps = -1", "contact_delay_steps"),
            (
                "[actuation]\nk_rate_limit = -5.0",
                "line 7 (`k_rate_limit = -5.0`): actuation.k_rate_limit = -5",
            ),
            (
                "[actuation]\ncommand_delay_steps = 1.5",
                "command_delay_steps",
            ),
            ("[actuation]\nlag = 1", "lag"),
        ] {
            let err = Scenario::parse(&format!("{BASE}{table}\n"), Path::new("x.toml"))
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "{table}: {err}");
        }
    }
}
