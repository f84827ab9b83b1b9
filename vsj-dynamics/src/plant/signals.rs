//! The plant's signals: the inputs a master sets and holds over a step, and the outputs it reads
//! at a communication point.

use serde::{Deserialize, Serialize};

/// Inputs as the master sets them; sampled at the start of each step and held over it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// N m
    pub tau_d: Vec<f64>,
    /// N m
    pub tau_r: Vec<f64>,
    /// N m/rad, used in direct mode
    pub k_cmd: Vec<f64>,
    /// Main-motor brake per joint (true: engaged).
    pub brake: Vec<bool>,
    /// N, inertial frame, at the tip
    pub f_ext: [f64; 2],
    /// N m
    pub tau_base: f64,
}

impl Inputs {
    /// SPEC start values: zero torques and force, `k_cmd = 3000`, brakes released.
    pub fn start(n: usize) -> Self {
        Self {
            tau_d: vec![0.0; n],
            tau_r: vec![0.0; n],
            k_cmd: vec![3000.0; n],
            brake: vec![false; n],
            f_ext: [0.0; 2],
            tau_base: 0.0,
        }
    }

    /// The first non-finite input, by its FMU-style name.
    pub fn first_non_finite(&self) -> Option<String> {
        let vectors = [
            ("tau_d", &self.tau_d),
            ("tau_r", &self.tau_r),
            ("k_cmd", &self.k_cmd),
        ];
        for (name, values) in vectors {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Some(format!("{name}[{}]", i + 1));
            }
        }
        for (i, v) in self.f_ext.iter().enumerate() {
            if !v.is_finite() {
                return Some(format!("F_ext[{}]", i + 1));
            }
        }
        (!self.tau_base.is_finite()).then(|| "tau_base".to_string())
    }
}

/// Everything a user sees of the plant at one communication point (SPEC.md §2 outputs).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
///
/// Per-joint vectors have one entry per joint, joint 1 first; everything is in the inertial frame.
#[allow(non_snake_case)] // tau_R: the paper's, the FMU's and the wire's name
pub struct Outputs {
    /// Base COM x, m.
    pub base_x: f64,
    /// Base COM y, m.
    pub base_y: f64,
    /// Absolute base angle, rad.
    pub base_theta: f64,
    /// Base COM velocity x, m/s.
    pub base_vx: f64,
    /// Base COM velocity y, m/s.
    pub base_vy: f64,
    /// Base angular rate, rad/s.
    pub base_omega: f64,
    /// Joint angles, rad.
    pub q: Vec<f64>,
    /// Joint rates, rad/s.
    pub qd: Vec<f64>,
    /// Main-motor rotor angles, rad.
    pub theta_d: Vec<f64>,
    /// Main-motor rotor speeds, rad/s.
    pub theta_d_dot: Vec<f64>,
    /// Adjustment-motor angles, rad.
    pub theta_r: Vec<f64>,
    /// Adjustment-motor speeds, rad/s.
    pub theta_r_dot: Vec<f64>,
    /// Joint stiffness, N m/rad.
    pub k: Vec<f64>,
    /// Spring deflection `q - theta_d / N`, rad.
    pub deflection: Vec<f64>,
    /// Spring torque on the link, `-k s`, N m.
    pub tau_spring: Vec<f64>,
    /// Resistance torque on the adjustment motor, `0.5 s^2 dk/dtheta_r`, N m (FMU and wire
    /// `tau_R`, the name it has in the paper).
    pub tau_R: Vec<f64>,
    /// Tip x, m.
    pub ee_x: f64,
    /// Tip y, m.
    pub ee_y: f64,
    /// Tip velocity x, m/s.
    pub ee_vx: f64,
    /// Tip velocity y, m/s.
    pub ee_vy: f64,
    /// The tip force sensor, N, inertial frame: the external force on the tip, that is the
    /// scheduled impact while it acts (as `contact`) plus `F_ext`.
    pub ee_fx: f64,
    /// See `ee_fx`.
    pub ee_fy: f64,
    /// Linear momentum x of the bodies, N s.
    pub momentum_px: f64,
    /// Linear momentum y of the bodies, N s.
    pub momentum_py: f64,
    /// Angular momentum of the bodies about the system COM, N m s (rotor spin excluded).
    pub momentum_l: f64,
    /// Mechanical energy (bodies, rotors, springs), J.
    pub energy: f64,
    /// Whether the scheduled impact force acts at this time.
    pub contact: bool,
}
