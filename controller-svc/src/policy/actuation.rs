//! What every policy shares: the pre-impact PD hold of the main motors, the contact latch that
//! brakes them, and the stiffness actuation (direct, or ABSMC on the adjustment motors).

use vsj_dynamics::{Params, StiffnessMap, StiffnessMode};
use vsj_protocol::{PlantState, StateError};

use super::{ConfigError, PdGains, PolicyError};
use crate::absmc::{Absmc, AbsmcConfig};

/// What every policy shares: the pre-impact hold, the contact latch and the stiffness actuation.
#[derive(Clone, Debug)]
pub(crate) struct Actuation {
    pub(crate) mode: StiffnessMode,
    pub(crate) map: StiffnessMap,
    pub(crate) reduction: Vec<f64>,
    pd: PdGains,
    absmc: Vec<Absmc>,
    q_hold: Option<Vec<f64>>,
    pub(crate) braked: bool,
}

impl Actuation {
    pub(crate) fn new(
        mode: StiffnessMode,
        model: &Params,
        pd: PdGains,
        absmc: &AbsmcConfig,
    ) -> Result<Self, ConfigError> {
        model.validate()?;
        pd.validate()?;
        let controller = Absmc::new(absmc.clone())?;
        Ok(Self {
            mode,
            map: StiffnessMap::new(&model.vsj),
            reduction: model.joints.iter().map(|j| j.n).collect(),
            pd,
            absmc: vec![controller; model.n()],
            q_hold: None,
            braked: false,
        })
    }

    pub(crate) fn n(&self) -> usize {
        self.reduction.len()
    }

    pub(crate) fn check_hold_stiffness(&self, k: f64) -> Result<(), ConfigError> {
        if k.is_finite() && k >= self.map.k_min() && k <= self.map.k_max() {
            Ok(())
        } else {
            Err(ConfigError::HoldStiffness {
                value: k,
                k_min: self.map.k_min(),
                k_max: self.map.k_max(),
            })
        }
    }

    pub(crate) fn reset(&mut self) {
        self.q_hold = None;
        self.braked = false;
        for controller in &mut self.absmc {
            controller.reset();
        }
    }

    pub(crate) fn check_step(
        &self,
        t: f64,
        dt: f64,
        measured: &PlantState,
    ) -> Result<(), PolicyError> {
        if !(t.is_finite() && dt.is_finite() && dt > 0.0) {
            return Err(PolicyError::Time { t, dt });
        }
        measured.check_lengths(Some(self.n()))?;
        // What the main motors and ABSMC read; the rollout checks the whole state it converts.
        for (name, values) in [
            ("q", &measured.q),
            ("theta_d", &measured.theta_d),
            ("theta_d_dot", &measured.theta_d_dot),
            ("theta_r", &measured.theta_r),
            ("theta_r_dot", &measured.theta_r_dot),
        ] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(StateError::NonFinite(format!("{name}[{i}]")).into());
            }
        }
        Ok(())
    }

    /// Main-motor commands: the PD hold before the first contact, brakes from then on (latched).
    pub(crate) fn main_motors(
        &mut self,
        contact: bool,
        measured: &PlantState,
    ) -> (Vec<f64>, Vec<bool>) {
        self.braked |= contact;
        let n = self.n();
        if self.braked {
            return (vec![0.0; n], vec![true; n]);
        }
        let q_hold = self.q_hold.get_or_insert_with(|| measured.q.clone());
        let tau_d = (0..n)
            .map(|i| {
                self.pd.kp * (self.reduction[i] * q_hold[i] - measured.theta_d[i])
                    - self.pd.kd * measured.theta_d_dot[i]
            })
            .collect();
        (tau_d, vec![false; n])
    }

    /// The desired stiffness as plant inputs: `(tau_r, k_cmd, theta_r_desired)`.
    #[allow(clippy::type_complexity)]
    pub(crate) fn stiffness(
        &mut self,
        dt: f64,
        k_desired: &[f64],
        measured: &PlantState,
    ) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>), PolicyError> {
        let n = self.n();
        let theta_r_desired: Vec<f64> = k_desired
            .iter()
            .map(|&k| self.map.theta_for_stiffness(k))
            .collect();
        let mut tau_r = vec![0.0; n];
        if self.mode == StiffnessMode::Motor {
            for i in 0..n {
                tau_r[i] = self.absmc[i].update(
                    dt,
                    measured.theta_r[i],
                    measured.theta_r_dot[i],
                    theta_r_desired[i],
                )?;
            }
        }
        Ok((tau_r, k_desired.to_vec(), theta_r_desired))
    }
}
