//! Message types. Field order is the bincode order; JSON uses the same names.

use serde::{Deserialize, Serialize};

/// The protocol version every message carries.
pub const VERSION: u32 = 1;

/// The plant's outputs as the controller sees them (FMU outputs of the same names).
#[allow(non_snake_case)]
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantState {
    pub base_x: f64,
    pub base_y: f64,
    pub base_theta: f64,
    pub base_vx: f64,
    pub base_vy: f64,
    pub base_omega: f64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub theta_d: Vec<f64>,
    pub theta_d_dot: Vec<f64>,
    pub theta_r: Vec<f64>,
    pub theta_r_dot: Vec<f64>,
    pub k: Vec<f64>,
    pub deflection: Vec<f64>,
    pub tau_spring: Vec<f64>,
    pub tau_R: Vec<f64>,
    pub ee_x: f64,
    pub ee_y: f64,
    pub ee_vx: f64,
    pub ee_vy: f64,
    pub momentum_px: f64,
    pub momentum_py: f64,
    pub momentum_l: f64,
    pub energy: f64,
}

/// One control request per doStep; `seq == 0` starts or resets the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRequest {
    pub version: u32,
    pub run: String,
    pub seq: u64,
    /// s
    pub t: f64,
    /// s
    pub dt: f64,
    pub contact: bool,
    pub state: PlantState,
}

/// Solver statistics of one control step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimizerStats {
    pub fitness: f64,
    pub generations: u32,
    pub evaluations: u32,
    pub solve_us: u32,
}

/// The controller's command for one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepReply {
    pub version: u32,
    pub seq: u64,
    /// N m
    pub tau_d: Vec<f64>,
    pub brake: Vec<bool>,
    /// N m
    pub tau_r: Vec<f64>,
    /// N m/rad
    pub k_cmd: Vec<f64>,
    /// N m/rad
    pub k_desired: Vec<f64>,
    /// rad
    pub theta_r_desired: Vec<f64>,
    pub stats: Option<OptimizerStats>,
}

/// Published on `vsj/{run}/stiffness` every step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StiffnessSample {
    pub version: u32,
    pub run: String,
    pub seq: u64,
    pub t: f64,
    pub k_actual: Vec<f64>,
    pub k_desired: Vec<f64>,
}

/// Published on `vsj/{run}/telemetry` every step: the state and the command.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    pub version: u32,
    pub run: String,
    pub seq: u64,
    pub t: f64,
    pub state: PlantState,
    pub command: StepReply,
    /// requests of this run refused so far (kept across `seq == 0` resets, until the run's state is
    /// freed); appended last so that readers of the earlier fields are unaffected
    #[serde(default)]
    pub refusals: u64,
}

/// Published on `vsj/{run}/optimizer` every solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimizerSample {
    pub t: f64,
    pub best_fitness: f64,
    pub generations: u32,
    pub evaluations: u32,
    pub solve_us: u32,
}

/// Where a case stands in an orchestrator's announcement on `vsj/{run}/orchestrator/case`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CasePhase {
    /// published before the case's first request (`seq == 0`)
    Start,
    /// published after the case reached its stop time
    Finished,
    /// published when the case stopped early (the controller failed, the FMU refused)
    Failed,
}

/// The lengths a drawing of the manipulator needs, from the FMU's parameters (SPEC §1), m.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// joint 1's offset along the base x axis (`base.l0`)
    pub base_l0: f64,
    /// joint -> COM of each link (`link[i].a`)
    pub link_a: Vec<f64>,
    /// COM -> next joint (or tip) of each link (`link[i].b`)
    pub link_b: Vec<f64>,
    /// the stiffness stops (`vsj.k_min`, `vsj.k_max`), N m/rad, when the FMU has them
    pub k_min: Option<f64>,
    pub k_max: Option<f64>,
}

/// The scheduled impact (SPEC §1), from the FMU's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Impact {
    /// s
    pub t0: f64,
    /// s
    pub duration: f64,
    /// N, inertial frame
    pub fx: f64,
    /// N, inertial frame
    pub fy: f64,
}

/// Published by the orchestrator on `vsj/{run}/orchestrator/case` (additive to SPEC §3, see
/// docs/wire-format.md): a case's start, before its first request, and its end. Under one run id a
/// `compare` runs its cases one after another with `seq` restarting at 0; this is what tells them
/// apart, and what gives a viewer the geometry and the final state that the step messages lack.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseAnnouncement {
    pub version: u32,
    pub run: String,
    /// the case's name: the policy (`fixed`, `soft-grasp`), or `none`
    pub case: String,
    pub phase: CasePhase,
    /// joints of the plant (the length of every per-joint vector)
    pub joints: u32,
    /// s
    pub start: f64,
    /// s
    pub stop: f64,
    /// communication step, s
    pub step: f64,
    /// requests the case sends when it completes (seq 0 .. steps - 1)
    pub steps: u64,
    /// None when the FMU lacks the parameters
    pub geometry: Option<Geometry>,
    /// None when the FMU lacks the parameters
    pub impact: Option<Impact>,
    /// `Finished`: the plant at `stop`, the trajectory's last row, which no request carries;
    /// `Failed`: the last state read, if any
    pub final_state: Option<PlantState>,
    /// s, the time of `final_state`
    pub final_t: Option<f64>,
    /// `Failed`: why
    pub error: Option<String>,
}

/// Sent with `reply_err` for a request the controller cannot answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorReply {
    pub version: u32,
    pub seq: u64,
    pub code: String,
    pub message: String,
}

/// The SPEC's error codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorCode {
    Decode,
    Version,
    Run,
    Length,
    NonFinite,
    Sequence,
    Internal,
}

impl ErrorCode {
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorCode::Decode => "decode",
            ErrorCode::Version => "version",
            ErrorCode::Run => "run",
            ErrorCode::Length => "length",
            ErrorCode::NonFinite => "non_finite",
            ErrorCode::Sequence => "sequence",
            ErrorCode::Internal => "internal",
        }
    }
}

impl PlantState {
    /// The per-joint vectors, by their wire names.
    pub fn vectors(&self) -> [(&'static str, &Vec<f64>); 10] {
        [
            ("q", &self.q),
            ("qd", &self.qd),
            ("theta_d", &self.theta_d),
            ("theta_d_dot", &self.theta_d_dot),
            ("theta_r", &self.theta_r),
            ("theta_r_dot", &self.theta_r_dot),
            ("k", &self.k),
            ("deflection", &self.deflection),
            ("tau_spring", &self.tau_spring),
            ("tau_R", &self.tau_R),
        ]
    }

    /// The scalars, by their wire names.
    pub fn scalars(&self) -> [(&'static str, f64); 14] {
        [
            ("base_x", self.base_x),
            ("base_y", self.base_y),
            ("base_theta", self.base_theta),
            ("base_vx", self.base_vx),
            ("base_vy", self.base_vy),
            ("base_omega", self.base_omega),
            ("ee_x", self.ee_x),
            ("ee_y", self.ee_y),
            ("ee_vx", self.ee_vx),
            ("ee_vy", self.ee_vy),
            ("momentum_px", self.momentum_px),
            ("momentum_py", self.momentum_py),
            ("momentum_l", self.momentum_l),
            ("energy", self.energy),
        ]
    }

    /// A state of `n` joints, all zero.
    pub fn zeros(n: usize) -> Self {
        let z = vec![0.0; n];
        Self {
            q: z.clone(),
            qd: z.clone(),
            theta_d: z.clone(),
            theta_d_dot: z.clone(),
            theta_r: z.clone(),
            theta_r_dot: z.clone(),
            k: z.clone(),
            deflection: z.clone(),
            tau_spring: z.clone(),
            tau_R: z,
            ..Self::default()
        }
    }
}
