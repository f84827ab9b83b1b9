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
    /// the semi-active switching law alone: k_max while a spring loads (s s_dot > 0), k_min while it
    /// unloads, decided from the measured state at each step
    Switching,
    /// the paper as written: CDEOLOC on the eq. (30) fitness with the candidate held over the rollout
    CdeolocHeld,
    /// motor mode's "just soften" reference: after the contact, ABSMC drives every adjustment motor to
    /// k_min and holds it there
    Softest,
    /// motor mode's bang-bang reference: tau_r = +-tau_max by the sign of deflection x joint rate
    /// (optionally predicted ahead by the controller's model, to lead the motor's lag)
    MotorBangBang,
    /// motor mode: CDEOLOC plans a piecewise-constant adjustment-motor torque profile over the
    /// horizon, on the eq. (30) fitness of a rollout with the motors' dynamics
    MotorPlan,
}

impl PolicyKind {
    /// Every policy, in the order `compare` runs them.
    pub const ALL: [PolicyKind; 4] = [
        PolicyKind::Fixed,
        PolicyKind::Switching,
        PolicyKind::CdeolocHeld,
        PolicyKind::SoftGrasp,
    ];

    /// The motor-mode reference set (issue 12 item 5), in the order `compare` runs them: every
    /// ratio of docs/motor-policies.md is between two of these. Not in [`PolicyKind::ALL`], the
    /// direct-mode ablation that `benchmark` and `compare` default to.
    pub const MOTOR: [PolicyKind; 5] = [
        PolicyKind::Fixed,
        PolicyKind::Softest,
        PolicyKind::MotorBangBang,
        PolicyKind::SoftGrasp,
        PolicyKind::MotorPlan,
    ];

    /// Every policy there is, [`PolicyKind::ALL`] first (so that an index into this list is
    /// stable for the ablation set), then the motor-mode ones.
    pub const KNOWN: [PolicyKind; 7] = [
        PolicyKind::Fixed,
        PolicyKind::Switching,
        PolicyKind::CdeolocHeld,
        PolicyKind::SoftGrasp,
        PolicyKind::Softest,
        PolicyKind::MotorBangBang,
        PolicyKind::MotorPlan,
    ];

    /// Whether the policy commands the adjustment motors itself, so that it runs in motor mode
    /// only (`softest`, `motor-bang-bang`, `motor-plan`).
    pub fn motor_only(self) -> bool {
        matches!(
            self,
            PolicyKind::Softest | PolicyKind::MotorBangBang | PolicyKind::MotorPlan
        )
    }

    /// The policy's name in scenarios, settings and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::SoftGrasp => "soft-grasp",
            PolicyKind::Fixed => "fixed",
            PolicyKind::Switching => "switching",
            PolicyKind::CdeolocHeld => "cdeoloc-held",
            PolicyKind::Softest => "softest",
            PolicyKind::MotorBangBang => "motor-bang-bang",
            PolicyKind::MotorPlan => "motor-plan",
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
        PolicyKind::KNOWN
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<String> = PolicyKind::KNOWN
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
        for policy in PolicyKind::KNOWN {
            assert_eq!(policy.name().parse::<PolicyKind>(), Ok(policy));
            let json = serde_json::to_string(&policy).unwrap();
            assert_eq!(json, format!("\"{}\"", policy.name()));
            assert_eq!(serde_json::from_str::<PolicyKind>(&json).unwrap(), policy);
        }
        let names: Vec<&str> = PolicyKind::ALL.iter().map(|p| p.name()).collect();
        assert_eq!(names, ["fixed", "switching", "cdeoloc-held", "soft-grasp"]);
        let err = "magic".parse::<PolicyKind>().unwrap_err();
        assert!(err.contains("magic") && err.contains("soft-grasp"), "{err}");
        assert!(err.contains("motor-plan"), "{err}");
        // KNOWN is ALL then the motor-mode ones, each once; MOTOR is fixed plus motor-mode policies.
        assert_eq!(PolicyKind::KNOWN[..4], PolicyKind::ALL);
        for (i, p) in PolicyKind::KNOWN.iter().enumerate() {
            assert!(!PolicyKind::KNOWN[..i].contains(p));
            assert_eq!(p.motor_only(), !PolicyKind::ALL.contains(p));
        }
        assert!(PolicyKind::MOTOR
            .iter()
            .all(|p| PolicyKind::KNOWN.contains(p)));
        let motor: Vec<&str> = PolicyKind::MOTOR.iter().map(|p| p.name()).collect();
        assert_eq!(
            motor,
            [
                "fixed",
                "softest",
                "motor-bang-bang",
                "soft-grasp",
                "motor-plan"
            ]
        );
    }
}
