//! Message types. Field order is the bincode order; JSON uses the same names.

use serde::{Deserialize, Serialize};

pub use crate::schema::PlantState;

/// The protocol version every message carries.
pub const VERSION: u32 = 1;

/// One control request per doStep; `seq == 0` starts or resets the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRequest {
    /// [`VERSION`]
    pub version: u32,
    /// the run id, equal to the key's `{run}`
    pub run: String,
    /// the step's index in the run, from 0
    pub seq: u64,
    /// the communication point, s
    pub t: f64,
    /// the communication step that follows, s
    pub dt: f64,
    /// whether the impact acts at `t` (the plant's `contact` output, or a sensor's)
    pub contact: bool,
    /// the plant outputs at `t`
    pub state: PlantState,
}

/// Solver statistics of one control step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimizerStats {
    /// best eq. (30) fitness found, rad/s
    pub fitness: f64,
    /// generations run
    pub generations: u32,
    /// objective evaluations (rollouts)
    pub evaluations: u32,
    /// wall time of the solve, us
    pub solve_us: u32,
}

/// The controller's command for one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepReply {
    /// [`VERSION`]
    pub version: u32,
    /// the request's seq
    pub seq: u64,
    /// main-motor torque per joint, N m
    #[serde(deserialize_with = "crate::bounded::field")]
    pub tau_d: Vec<f64>,
    /// main-motor brake per joint
    #[serde(deserialize_with = "crate::bounded::field")]
    pub brake: Vec<bool>,
    /// adjustment-motor torque per joint, N m
    #[serde(deserialize_with = "crate::bounded::field")]
    pub tau_r: Vec<f64>,
    /// stiffness command per joint (direct mode), N m/rad
    #[serde(deserialize_with = "crate::bounded::field")]
    pub k_cmd: Vec<f64>,
    /// the stiffness the controller wants, per joint, N m/rad
    #[serde(deserialize_with = "crate::bounded::field")]
    pub k_desired: Vec<f64>,
    /// the adjustment-motor angle of `k_desired`, rad
    #[serde(deserialize_with = "crate::bounded::field")]
    pub theta_r_desired: Vec<f64>,
    /// the optimiser's statistics, when it ran this step
    pub stats: Option<OptimizerStats>,
}

/// Published on `vsj/{run}/stiffness` every step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StiffnessSample {
    /// [`VERSION`]
    pub version: u32,
    /// the run id
    pub run: String,
    /// the seq of the step it belongs to
    pub seq: u64,
    /// the step's time, s
    pub t: f64,
    /// the measured stiffness per joint, N m/rad
    #[serde(deserialize_with = "crate::bounded::field")]
    pub k_actual: Vec<f64>,
    /// the desired stiffness per joint, N m/rad
    #[serde(deserialize_with = "crate::bounded::field")]
    pub k_desired: Vec<f64>,
}

/// Published on `vsj/{run}/telemetry` every step: the state and the command.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// [`VERSION`]
    pub version: u32,
    /// the run id
    pub run: String,
    /// the seq of the step
    pub seq: u64,
    /// the step's time, s
    pub t: f64,
    /// the state the request carried
    pub state: PlantState,
    /// the command sent back
    pub command: StepReply,
    /// requests of this run refused so far (kept across `seq == 0` resets, until the run's state is
    /// freed); appended last so that readers of the earlier fields are unaffected
    #[serde(default)]
    pub refusals: u64,
}

/// Published on `vsj/{run}/estimate` every step (additive to SPEC §3, docs/wire-format.md): the
/// state the controller's policy ran on, its spread, what the estimator learned, and the
/// passivity guard's state. Per-joint vectors have one entry per joint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimateSample {
    /// [`VERSION`]
    pub version: u32,
    /// the run id
    pub run: String,
    /// the seq of the step it belongs to
    pub seq: u64,
    /// the step's time, s
    pub t: f64,
    /// what the policy ran on: `"ekf"` (the filter's estimate), `"raw"` (the measurement as it
    /// came), or `"fallback"` (the raw measurement after the filter diverged)
    pub source: String,
    /// joint angles, rad
    #[serde(deserialize_with = "crate::bounded::field")]
    pub q: Vec<f64>,
    /// joint rates, rad/s
    #[serde(deserialize_with = "crate::bounded::field")]
    pub qd: Vec<f64>,
    /// spring deflections, rad
    #[serde(deserialize_with = "crate::bounded::field")]
    pub deflection: Vec<f64>,
    /// base angular rate, rad/s
    pub base_omega: f64,
    /// the variances of the four above (0 for a raw measurement), rad^2, (rad/s)^2, rad^2
    #[serde(deserialize_with = "crate::bounded::field")]
    pub var_q: Vec<f64>,
    /// see `var_q`
    #[serde(deserialize_with = "crate::bounded::field")]
    pub var_qd: Vec<f64>,
    /// see `var_q`
    #[serde(deserialize_with = "crate::bounded::field")]
    pub var_deflection: Vec<f64>,
    /// (rad/s)^2
    pub var_base_omega: f64,
    /// the link encoders' calibration offsets as estimated, rad (0 without a filter)
    #[serde(deserialize_with = "crate::bounded::field")]
    pub offset_q: Vec<f64>,
    /// their variances, rad^2
    #[serde(deserialize_with = "crate::bounded::field")]
    pub var_offset_q: Vec<f64>,
    /// the gyro's bias as estimated, rad/s
    pub gyro_bias: f64,
    /// the step's mean normalised innovation squared (1 is consistent; 0 without a filter)
    pub nis: f64,
    /// the contact flag the policy was given
    pub contact: bool,
    /// the tip force the momentum observer estimates, N, (x, y); empty without one
    #[serde(deserialize_with = "crate::bounded::field")]
    pub tip_force: Vec<f64>,
    /// the arm's oscillation energy on the policy's state, J
    pub energy: f64,
    /// whether the guard is armed (from the end of the first contact)
    pub guard_armed: bool,
    /// the energy the guard lets the policy reach, J (0 until armed)
    pub energy_cap: f64,
    /// whether the guard has tripped (the stiffness then held, moving only to the safe one)
    pub guard_tripped: bool,
    /// trips so far in the run
    pub guard_trips: u32,
    /// stiffening commands the guard refused so far in the run
    pub guard_vetoes: u32,
    /// filter divergences so far in the run (each one falls back to the raw measurement)
    pub fallbacks: u32,
}

/// Published by the orchestrator on `vsj/{run}/truth` every step (additive to SPEC §3,
/// docs/wire-format.md) while the scenario's `[sensing]` is not ideal: the FMU's true outputs at
/// the step, before the channel turned them into what the controller receives (which telemetry
/// carries). With ideal sensing nothing is published: the telemetry is then the truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthSample {
    /// [`VERSION`]
    pub version: u32,
    /// the run id
    pub run: String,
    /// the seq of the step (the request's)
    pub seq: u64,
    /// the step's time, s
    pub t: f64,
    /// the plant outputs at `t`, as the FMU gave them
    pub state: PlantState,
}

/// Published on `vsj/{run}/optimizer` every solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimizerSample {
    /// the step's time, s
    pub t: f64,
    /// best eq. (30) fitness found, rad/s
    pub best_fitness: f64,
    /// generations run
    pub generations: u32,
    /// objective evaluations
    pub evaluations: u32,
    /// wall time of the solve, us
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
    #[serde(deserialize_with = "crate::bounded::field")]
    pub link_a: Vec<f64>,
    /// COM -> next joint (or tip) of each link (`link[i].b`)
    #[serde(deserialize_with = "crate::bounded::field")]
    pub link_b: Vec<f64>,
    /// the lower stiffness stop (`vsj.k_min`), N m/rad, when the FMU has it
    pub k_min: Option<f64>,
    /// the upper stiffness stop (`vsj.k_max`), N m/rad, when the FMU has it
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
    /// [`VERSION`]
    pub version: u32,
    /// the run id
    pub run: String,
    /// the case's name: the policy (`fixed`, `soft-grasp`), or `none`
    pub case: String,
    /// start, finished or failed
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
    /// [`VERSION`]
    pub version: u32,
    /// the request's seq, or 0 when it could not be decoded
    pub seq: u64,
    /// one of the [`ErrorCode`]s, as [`ErrorCode::as_str`] writes it
    pub code: String,
    /// what is wrong, for a person
    pub message: String,
}

/// The SPEC's error codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorCode {
    /// the payload could not be decoded
    Decode,
    /// an unsupported protocol version
    Version,
    /// the request's run differs from the key's
    Run,
    /// a vector with the wrong number of entries
    Length,
    /// a NaN or infinite number
    NonFinite,
    /// a seq or time out of order, or a run not started
    Sequence,
    /// the controller failed
    Internal,
}

impl ErrorCode {
    /// Every code.
    pub const ALL: [ErrorCode; 7] = [
        ErrorCode::Decode,
        ErrorCode::Version,
        ErrorCode::Run,
        ErrorCode::Length,
        ErrorCode::NonFinite,
        ErrorCode::Sequence,
        ErrorCode::Internal,
    ];

    /// The code of an `ErrorReply`'s `code` string, if it is one of the SPEC's.
    pub fn parse(code: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.as_str() == code)
    }

    /// Whether the refusal comes from the request itself, so that the same request would be
    /// refused again (a replay cannot get past it): `decode`, `version`, `run`, `length` and
    /// `non_finite`. `sequence` and `internal` depend on what the controller holds.
    pub fn caused_by_request(self) -> bool {
        matches!(
            self,
            ErrorCode::Decode
                | ErrorCode::Version
                | ErrorCode::Run
                | ErrorCode::Length
                | ErrorCode::NonFinite
        )
    }

    /// The code as the wire writes it.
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
