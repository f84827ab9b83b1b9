//! Names shared by the per-run settings (the additive `vsj/{run}/controller/settings` key,
//! docs/wire-format.md), the scenario files and the command lines: which control policy a run gets.
//! The settings themselves (optimiser, rollout, motor limits) are the controller's business: they
//! travel as TOML text that only the controller parses.

use serde::{Deserialize, Serialize};

/// The control policies this project's controller offers.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// the paper's self-learning soft grasp: CDEOLOC on the eq. (30) rollout fitness
    #[default]
    SoftGrasp,
    /// the fixed-stiffness baseline (k = 3000, brakes on contact)
    Fixed,
}

impl PolicyKind {
    /// Every policy, in the order `compare` runs them.
    pub const ALL: [PolicyKind; 2] = [PolicyKind::Fixed, PolicyKind::SoftGrasp];

    /// The policy's name in scenarios, settings and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::SoftGrasp => "soft-grasp",
            PolicyKind::Fixed => "fixed",
        }
    }
}

impl std::fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PolicyKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        PolicyKind::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<String> = PolicyKind::ALL
                    .iter()
                    .map(|p| format!("{:?}", p.name()))
                    .collect();
                format!("unknown policy {s:?}: use one of {}", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_in_every_form() {
        for policy in PolicyKind::ALL {
            assert_eq!(policy.name().parse::<PolicyKind>(), Ok(policy));
            let json = serde_json::to_string(&policy).unwrap();
            assert_eq!(json, format!("\"{}\"", policy.name()));
            assert_eq!(serde_json::from_str::<PolicyKind>(&json).unwrap(), policy);
        }
        let err = "magic".parse::<PolicyKind>().unwrap_err();
        assert!(err.contains("magic") && err.contains("soft-grasp"), "{err}");
    }
}
