//! Adaptive backstepping sliding-mode control (ABSMC) of the stiffness-adjustment motor (the paper's
//! section IV, eqs. 31-50, in SPEC.md §4's corrected form), with a third-order reference prefilter that
//! turns a step target `theta_r,desired` into a smooth `theta_rd` with consistent first and second
//! derivatives.
//!
//! The plant this controls is `J_r thdd_r + phi_r thd_r = tau - tau_R` (SPEC.md §1); the controller
//! knows only the estimates `J^` and `phi^`, and lumps the mismatch and `tau_R` into the bounded
//! uncertainty `rho` of eq. (34), whose bound it estimates online (eq. 46).

use serde::{Deserialize, Serialize};
use thiserror::Error;
/// The reference prefilter lives with the motor model, so that the master can rebuild the
/// reference ABSMC tracked (fig. 9) without depending on this crate.
pub use vsj_dynamics::reference_filter::{Reference, ReferenceFilter, DEFAULT_BANDWIDTH};

/// ABSMC gains and options. Defaults are the paper's section V.B values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AbsmcConfig {
    /// c1 of eq. (40), 1/s
    pub c1: f64,
    /// k1 of eq. (42), 1/s
    pub k1: f64,
    /// beta of eq. (45), 1/s
    pub beta: f64,
    /// lambda of eq. (46), adaptation rate of the uncertainty bound rho^ (N m s^2 per rad of |sigma| s)
    pub lambda: f64,
    /// J^, estimate of the adjustment-motor inertia, kg m^2 (paper: 0.8 J_r = 0.0848)
    pub j_hat: f64,
    /// phi^, estimate of the adjustment-motor damping, N m s/rad (paper: 0.8 phi_r = 0.4)
    pub phi_hat: f64,
    /// Boundary-layer width Phi of `sat(sigma / Phi)`, rad/s. 0 gives the paper's `sgn(sigma)`.
    ///
    /// Default 0.05 rad/s (what `Default` gives; the README's ABSMC table and the analysis here
    /// are for 0.5 rad/s, which `examples/absmc_figures.rs` sets). With the torque held over a 10 ms step, `sgn` chatters and the estimate rho^ (which
    /// only grows outside the layer, eq. 46) winds up without bound: each step's switching torque `rho^` changes
    /// the rate by `rho^ dt / J_r`, so sigma never settles. With `Phi = 0.5` the switching term's gain
    /// `rho^ / Phi` stays below the discrete-time limit `2 J_r / dt` for rho^ up to about 10 N m, well above the
    /// 4-5 N m it reaches in the tests. `sgn` is fine at a 1 ms control rate (see `examples/absmc_figures.rs`).
    pub boundary_layer: f64,
    /// Initial value of the uncertainty-bound estimate rho^, N m.
    pub rho_initial: f64,
    /// Optional cap on rho^, N m (None: the estimate may grow without bound, as in eq. 46).
    pub rho_max: Option<f64>,
    /// Optional symmetric torque saturation |tau| <= tau_max, N m (None: unsaturated).
    pub tau_max: Option<f64>,
    /// Natural frequency of the triple-pole reference prefilter, rad/s (see [`ReferenceFilter`];
    /// default [`DEFAULT_BANDWIDTH`]).
    pub reference_bandwidth: f64,
}

/// J_r of the paper's section V.B, kg m^2.
pub const PAPER_J_R: f64 = 0.106;
/// phi_r of the paper's section V.B, N m s/rad.
pub const PAPER_PHI_R: f64 = 0.5;

impl Default for AbsmcConfig {
    fn default() -> Self {
        Self {
            c1: 3.0,
            k1: 2.0,
            beta: 3.0,
            lambda: 0.5,
            j_hat: 0.8 * PAPER_J_R,
            phi_hat: 0.8 * PAPER_PHI_R,
            boundary_layer: 0.05,
            rho_initial: 0.0,
            rho_max: None,
            tau_max: None,
            reference_bandwidth: DEFAULT_BANDWIDTH,
        }
    }
}

/// Why an ABSMC configuration was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum AbsmcError {
    /// A gain or estimate that must be finite and > 0 is not.
    #[error("ABSMC {name} = {value} must be finite and > 0")]
    NotPositive {
        /// The setting's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A setting that must be finite and >= 0 is not.
    #[error("ABSMC {name} = {value} must be finite and >= 0")]
    Negative {
        /// The setting's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// `beta (c1 + k1) <= 1/4`: the matrix Y of eq. (48) is not positive definite.
    #[error(
        "ABSMC gains are unstable: beta (c1 + k1) = {product} must exceed 1/4 (Y of eq. 48 positive definite)"
    )]
    Unstable {
        /// beta (c1 + k1).
        product: f64,
    },
    /// `update` got a non-finite measurement or target, or a bad time step.
    #[error("ABSMC update refused: {0}")]
    BadInput(String),
}

impl AbsmcConfig {
    /// Checks finiteness, positivity and the Lyapunov condition `beta (c1 + k1) > 1/4`.
    pub fn validate(&self) -> Result<(), AbsmcError> {
        for (name, value) in [
            ("c1", self.c1),
            ("k1", self.k1),
            ("beta", self.beta),
            ("lambda", self.lambda),
            ("j_hat", self.j_hat),
            ("reference_bandwidth", self.reference_bandwidth),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(AbsmcError::NotPositive { name, value });
            }
        }
        for (name, value) in [
            ("phi_hat", Some(self.phi_hat)),
            ("boundary_layer", Some(self.boundary_layer)),
            ("rho_initial", Some(self.rho_initial)),
            ("rho_max", self.rho_max),
        ] {
            if let Some(value) = value {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(AbsmcError::Negative { name, value });
                }
            }
        }
        if let Some(value) = self.tau_max {
            if !(value.is_finite() && value > 0.0) {
                return Err(AbsmcError::NotPositive {
                    name: "tau_max",
                    value,
                });
            }
        }
        // eqs. (48)-(50): Y > 0 needs det Y = beta (c1 + k1) - 1/4 > 0 (with beta, c1 > 0).
        let product = self.beta * (self.c1 + self.k1);
        if product <= 0.25 {
            return Err(AbsmcError::Unstable { product });
        }
        Ok(())
    }
}

/// Everything one ABSMC update computed, for logging and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AbsmcTerms {
    /// Reference after this update.
    pub reference: Reference,
    /// e = theta_r - theta_rd, rad (eq. 37)
    pub error: f64,
    /// sigma = e_dot + (k1 + c1) e, rad/s (eqs. 40, 42)
    pub sigma: f64,
    /// rho^ after this update, N m
    pub rho_hat: f64,
    /// torque commanded (after saturation, if any), N m
    pub torque: f64,
}

/// ABSMC for one adjustment motor: a discrete-time controller whose output is held over each step.
#[derive(Clone, Debug)]
pub struct Absmc {
    config: AbsmcConfig,
    filter: ReferenceFilter,
    rho_hat: f64,
    started: bool,
    last: AbsmcTerms,
}

impl Absmc {
    /// Checks `config` (see [`AbsmcConfig::validate`]) and builds a controller at rest.
    pub fn new(config: AbsmcConfig) -> Result<Self, AbsmcError> {
        config.validate()?;
        Ok(Self {
            filter: ReferenceFilter::new(config.reference_bandwidth, 0.0),
            rho_hat: config.rho_initial,
            started: false,
            last: AbsmcTerms::default(),
            config,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &AbsmcConfig {
        &self.config
    }

    /// Forgets the reference and the adaptive estimate; the next update starts the reference at the measured angle.
    pub fn reset(&mut self) {
        self.rho_hat = self.config.rho_initial;
        self.started = false;
        self.last = AbsmcTerms::default();
    }

    /// The current uncertainty-bound estimate rho^, N m.
    pub fn rho_hat(&self) -> f64 {
        self.rho_hat
    }

    /// The terms of the latest update.
    pub fn last_terms(&self) -> AbsmcTerms {
        self.last
    }

    /// One control update: advances the reference by `dt` (s) towards `target` (rad), then computes the torque
    /// (N m) to hold over the next `dt` from the measured `theta_r` (rad) and `theta_r_dot` (rad/s), and
    /// integrates rho^ over `dt`.
    ///
    /// The first update after construction or [`Absmc::reset`] starts the reference at rest at the measured
    /// angle, so that switching the controller on causes no jump.
    pub fn update(
        &mut self,
        dt: f64,
        theta_r: f64,
        theta_r_dot: f64,
        target: f64,
    ) -> Result<f64, AbsmcError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(AbsmcError::BadInput(format!(
                "time step {dt} s must be finite and > 0"
            )));
        }
        for (name, value) in [
            ("theta_r", theta_r),
            ("theta_r_dot", theta_r_dot),
            ("target", target),
        ] {
            if !value.is_finite() {
                return Err(AbsmcError::BadInput(format!(
                    "{name} = {value} is not finite"
                )));
            }
        }
        if !self.started {
            self.filter.reset(theta_r);
            self.started = true;
        }
        let c = &self.config;
        let reference = self.filter.advance(dt, target);
        let gain = c.k1 + c.c1;
        let e = theta_r - reference.theta; // eq. (37)
        let e_dot = theta_r_dot - reference.rate; // eq. (38)
        let sigma = e_dot + gain * e; // eqs. (40), (42): k1 e + eta
        let switching = if c.boundary_layer > 0.0 {
            (sigma / c.boundary_layer).clamp(-1.0, 1.0)
        } else {
            // sgn with sgn(0) = 0
            if sigma == 0.0 {
                0.0
            } else {
                sigma.signum()
            }
        };
        // eq. (45), corrected (SPEC.md §4).
        let mut torque = c.j_hat * (-gain * e_dot + reference.accel - c.beta * sigma)
            + c.phi_hat * theta_r_dot
            - self.rho_hat * switching;
        if let Some(limit) = c.tau_max {
            torque = torque.clamp(-limit, limit);
        }
        // eq. (46): rho^_dot = lambda |sigma| / J^, frozen inside the boundary layer.
        if sigma.abs() >= c.boundary_layer {
            self.rho_hat += dt * c.lambda * sigma.abs() / c.j_hat;
            if let Some(cap) = c.rho_max {
                self.rho_hat = self.rho_hat.min(cap);
            }
        }
        self.last = AbsmcTerms {
            reference,
            error: e,
            sigma,
            rho_hat: self.rho_hat,
            torque,
        };
        Ok(torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_gains_are_the_default_and_valid() {
        let c = AbsmcConfig::default();
        assert_eq!((c.c1, c.k1, c.beta, c.lambda), (3.0, 2.0, 3.0, 0.5));
        assert!((c.j_hat - 0.0848).abs() < 1e-12 && (c.phi_hat - 0.4).abs() < 1e-12);
        assert!(Absmc::new(c).is_ok());
    }

    #[test]
    fn refuses_unstable_and_non_finite_gains() {
        let base = AbsmcConfig::default();
        let unstable = AbsmcConfig {
            beta: 0.04,
            c1: 3.0,
            k1: 2.0,
            ..base.clone()
        };
        assert_eq!(
            Absmc::new(unstable).unwrap_err(),
            AbsmcError::Unstable { product: 0.2 }
        );
        // Exactly 1/4 is not enough.
        let edge = AbsmcConfig {
            beta: 0.05,
            ..base.clone()
        };
        assert!(matches!(Absmc::new(edge), Err(AbsmcError::Unstable { .. })));
        for bad in [
            AbsmcConfig {
                c1: f64::NAN,
                ..base.clone()
            },
            AbsmcConfig {
                k1: -1.0,
                ..base.clone()
            },
            AbsmcConfig {
                j_hat: 0.0,
                ..base.clone()
            },
            AbsmcConfig {
                lambda: f64::INFINITY,
                ..base.clone()
            },
            AbsmcConfig {
                reference_bandwidth: 0.0,
                ..base.clone()
            },
            AbsmcConfig {
                tau_max: Some(0.0),
                ..base.clone()
            },
        ] {
            assert!(matches!(
                Absmc::new(bad),
                Err(AbsmcError::NotPositive { .. })
            ));
        }
        for bad in [
            AbsmcConfig {
                boundary_layer: -0.1,
                ..base.clone()
            },
            AbsmcConfig {
                phi_hat: f64::NAN,
                ..base.clone()
            },
            AbsmcConfig {
                rho_max: Some(-1.0),
                ..base.clone()
            },
        ] {
            assert!(matches!(Absmc::new(bad), Err(AbsmcError::Negative { .. })));
        }
        // A refusal leaves nothing behind: the default still builds.
        assert!(Absmc::new(base).is_ok());
    }

    #[test]
    fn serde_refuses_unknown_fields() {
        let c: AbsmcConfig = serde_json::from_str(r#"{"boundary_layer": 0.0}"#).unwrap();
        assert_eq!(c.boundary_layer, 0.0);
        assert_eq!(c.beta, 3.0);
        assert!(serde_json::from_str::<AbsmcConfig>(r#"{"betta": 3.0}"#).is_err());
    }

    #[test]
    fn update_refuses_bad_input_and_keeps_working() {
        let mut absmc = Absmc::new(AbsmcConfig::default()).unwrap();
        assert!(absmc.update(0.0, 0.0, 0.0, 1.0).is_err());
        assert!(absmc.update(0.01, f64::NAN, 0.0, 1.0).is_err());
        assert!(absmc.update(0.01, 0.0, 0.0, f64::INFINITY).is_err());
        assert!(absmc.update(0.01, 0.0, 0.0, 1.0).unwrap().is_finite());
    }

    #[test]
    fn sat_with_zero_width_is_sgn_and_rho_freezes_inside_the_layer() {
        let sgn = AbsmcConfig {
            boundary_layer: 0.0,
            rho_initial: 1.0,
            ..AbsmcConfig::default()
        };
        let mut absmc = Absmc::new(sgn).unwrap();
        absmc.update(0.01, 0.1, 0.0, 0.1).unwrap();
        // Target = measurement on the first step: sigma = 0, sgn(0) = 0, rho^ unchanged.
        assert_eq!(absmc.last_terms().sigma, 0.0);
        assert_eq!(absmc.rho_hat(), 1.0);
        let mut sat = Absmc::new(AbsmcConfig {
            boundary_layer: 1.0,
            ..AbsmcConfig::default()
        })
        .unwrap();
        sat.update(0.01, 0.0, 0.0, 0.0).unwrap();
        sat.update(0.01, 0.1, 0.0, 0.0).unwrap(); // sigma = 0.5 < Phi
        assert_eq!(sat.rho_hat(), 0.0);
        sat.update(0.01, 1.0, 0.0, 0.0).unwrap(); // sigma = 5 > Phi
        assert!((sat.rho_hat() - 0.01 * 0.5 * 5.0 / 0.0848).abs() < 1e-12);
    }

    #[test]
    fn torque_saturation_is_honoured() {
        let mut absmc = Absmc::new(AbsmcConfig {
            tau_max: Some(0.5),
            ..AbsmcConfig::default()
        })
        .unwrap();
        absmc.update(0.01, 0.0, 0.0, 0.0).unwrap();
        let tau = absmc.update(0.01, 20.0, -50.0, 0.0).unwrap();
        assert_eq!(tau, -0.5);
    }
}
