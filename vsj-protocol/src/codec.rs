//! Encodings: JSON when the Zenoh encoding is `application/json`, otherwise bincode 2 (standard
//! config, fixed-int, little-endian). Decoding validates version, lengths and finiteness.

use crate::messages::*;
use crate::schema::{CommandValues, COMMAND_FIELDS};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Zenoh encoding string of JSON payloads.
pub const JSON_MIME: &str = "application/json";
/// Zenoh encoding string of bincode payloads.
pub const BINCODE_MIME: &str = "application/octet-stream";
/// Largest payload decoded, bytes.
pub const MAX_PAYLOAD: usize = 1 << 20;

/// The two encodings of SPEC §3; in scenario files and settings, `"bincode"` or `"json"`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// bincode 2, standard config, fixed-int, little-endian (`application/octet-stream`)
    #[default]
    Bincode,
    /// JSON with the SPEC's field names (`application/json`)
    Json,
}

impl std::str::FromStr for Encoding {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "bincode" => Ok(Encoding::Bincode),
            "json" => Ok(Encoding::Json),
            other => Err(format!(
                "unknown encoding {other:?}: use \"bincode\" or \"json\""
            )),
        }
    }
}

impl std::fmt::Display for Encoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Encoding::Bincode => "bincode",
            Encoding::Json => "json",
        })
    }
}

impl Encoding {
    /// JSON for `application/json` (with or without parameters), bincode for anything else.
    pub fn from_mime(mime: &str) -> Self {
        if mime == JSON_MIME || mime.starts_with("application/json;") {
            Encoding::Json
        } else {
            Encoding::Bincode
        }
    }

    /// The Zenoh encoding string of this encoding's payloads.
    pub fn mime(self) -> &'static str {
        match self {
            Encoding::Json => JSON_MIME,
            Encoding::Bincode => BINCODE_MIME,
        }
    }
}

/// A message that cannot be encoded or accepted, with its SPEC error code.
#[derive(Clone, Debug, PartialEq, Error)]
#[error("{}: {message}", code.as_str())]
pub struct WireError {
    /// the SPEC code
    pub code: ErrorCode,
    /// what is wrong
    pub message: String,
}

impl WireError {
    /// An error with `code` and `message`.
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
        }
    }

    /// The ErrorReply for this error.
    pub fn reply(&self, seq: u64) -> ErrorReply {
        ErrorReply {
            version: VERSION,
            seq,
            code: self.code.as_str().into(),
            message: self.message.clone(),
        }
    }
}

/// The wire's bincode configuration, with a limit of `N` bytes on what a message may claim.
const fn bincode_config<const N: usize>() -> bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
    bincode::config::Limit<N>,
> {
    bincode::config::standard()
        .with_fixed_int_encoding()
        .with_little_endian()
        .with_limit::<N>()
}

const BINCODE: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
    bincode::config::Limit<MAX_PAYLOAD>,
> = bincode_config::<MAX_PAYLOAD>();

/// Decodes a bincode payload (at most [`MAX_PAYLOAD`] bytes). No field can claim more bytes than
/// the payload holds, so the limit is the smallest of a few sizes at or above the payload's: a
/// length prefix beyond it is refused before bincode allocates that much. With the limit at
/// [`MAX_PAYLOAD`], a 30-byte payload whose run id claimed a megabyte had bincode allocate and
/// zero a megabyte first (most of the `wire_bincode` fuzzer's time, docs/fuzzing.md).
fn decode_bincode<T: DeserializeOwned>(
    payload: &[u8],
) -> Result<(T, usize), bincode::error::DecodeError> {
    use bincode::serde::decode_from_slice as from;
    match payload.len() {
        0..=256 => from(payload, bincode_config::<256>()),
        257..=4096 => from(payload, bincode_config::<4096>()),
        4097..=65536 => from(payload, bincode_config::<65536>()),
        _ => from(payload, BINCODE),
    }
}

/// Checks every floating-point field.
pub trait Finite {
    /// The name of the first non-finite field.
    fn first_non_finite(&self) -> Option<String>;
}

// The checks run on every message both ways, so a field's name is formatted only once it is
// known to be the bad one (formatting every name made the client's codec 4.1-5.0 us in
// `orchestrator bench`, against 3.0-4.5 us without).

/// The name of the first non-finite value among named scalars.
fn first_bad<'a>(fields: impl IntoIterator<Item = (&'a str, f64)>) -> Option<String> {
    fields
        .into_iter()
        .find(|(_, v)| !v.is_finite())
        .map(|(name, _)| name.to_string())
}

/// `name[i]` for the first non-finite entry `i` of `values`.
fn first_bad_in(name: &str, values: &[f64]) -> Option<String> {
    values
        .iter()
        .position(|v| !v.is_finite())
        .map(|i| format!("{name}[{i}]"))
}

impl Finite for PlantState {
    fn first_non_finite(&self) -> Option<String> {
        PlantState::first_non_finite(self).map(|name| format!("state.{name}"))
    }
}

impl Finite for StepRequest {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("t", self.t), ("dt", self.dt)]).or_else(|| self.state.first_non_finite())
    }
}

impl Finite for OptimizerStats {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("stats.fitness", self.fitness)])
    }
}

impl Finite for StepReply {
    fn first_non_finite(&self) -> Option<String> {
        COMMAND_FIELDS
            .iter()
            .find_map(|field| match (field.values)(self) {
                CommandValues::Real(values) => first_bad_in(field.wire, values),
                CommandValues::Boolean(_) => None,
            })
            .or_else(|| self.stats.and_then(|s| s.first_non_finite()))
    }
}

impl Finite for StiffnessSample {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("t", self.t)])
            .or_else(|| first_bad_in("k_actual", &self.k_actual))
            .or_else(|| first_bad_in("k_desired", &self.k_desired))
    }
}

impl Finite for Telemetry {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("t", self.t)])
            .or_else(|| self.state.first_non_finite())
            .or_else(|| self.command.first_non_finite())
    }
}

impl Finite for EstimateSample {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([
            ("t", self.t),
            ("base_omega", self.base_omega),
            ("var_base_omega", self.var_base_omega),
            ("gyro_bias", self.gyro_bias),
            ("nis", self.nis),
            ("energy", self.energy),
            ("energy_cap", self.energy_cap),
        ])
        .or_else(|| {
            [
                ("q", &self.q),
                ("qd", &self.qd),
                ("deflection", &self.deflection),
                ("var_q", &self.var_q),
                ("var_qd", &self.var_qd),
                ("var_deflection", &self.var_deflection),
                ("offset_q", &self.offset_q),
                ("var_offset_q", &self.var_offset_q),
                ("tip_force", &self.tip_force),
            ]
            .into_iter()
            .find_map(|(name, values)| first_bad_in(name, values))
        })
    }
}

impl Finite for TruthSample {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("t", self.t)]).or_else(|| self.state.first_non_finite())
    }
}

impl Finite for OptimizerSample {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("t", self.t), ("best_fitness", self.best_fitness)])
    }
}

impl Finite for CaseAnnouncement {
    fn first_non_finite(&self) -> Option<String> {
        let grid = first_bad(
            [
                ("start", self.start),
                ("stop", self.stop),
                ("step", self.step),
            ]
            .into_iter()
            .chain(self.final_t.map(|t| ("final_t", t))),
        );
        let geometry = || {
            self.geometry.as_ref().and_then(|g| {
                first_bad([("geometry.base_l0", g.base_l0)])
                    .or_else(|| first_bad_in("geometry.link_a", &g.link_a))
                    .or_else(|| first_bad_in("geometry.link_b", &g.link_b))
                    .or_else(|| {
                        first_bad(
                            g.k_min
                                .map(|k| ("geometry.k_min", k))
                                .into_iter()
                                .chain(g.k_max.map(|k| ("geometry.k_max", k))),
                        )
                    })
            })
        };
        let impact = || {
            self.impact.as_ref().and_then(|i| {
                first_bad([
                    ("impact.t0", i.t0),
                    ("impact.duration", i.duration),
                    ("impact.fx", i.fx),
                    ("impact.fy", i.fy),
                ])
            })
        };
        grid.or_else(geometry)
            .or_else(impact)
            .or_else(|| self.final_state.as_ref().and_then(|s| s.first_non_finite()))
    }
}

impl Finite for ErrorReply {
    fn first_non_finite(&self) -> Option<String> {
        None
    }
}

/// Encodes a message; refuses non-finite numbers (JSON cannot carry them, and they are invalid).
pub fn encode<T: Serialize + Finite>(
    message: &T,
    encoding: Encoding,
) -> Result<Vec<u8>, WireError> {
    if let Some(field) = message.first_non_finite() {
        return Err(WireError::new(
            ErrorCode::NonFinite,
            format!("{field} is not finite"),
        ));
    }
    match encoding {
        Encoding::Json => serde_json::to_vec(message)
            .map_err(|e| WireError::new(ErrorCode::Internal, e.to_string())),
        Encoding::Bincode => bincode::serde::encode_to_vec(message, BINCODE)
            .map_err(|e| WireError::new(ErrorCode::Internal, e.to_string())),
    }
}

/// Decodes any message type, without semantic checks beyond finiteness.
pub fn decode<T: DeserializeOwned + Finite>(
    payload: &[u8],
    encoding: Encoding,
) -> Result<T, WireError> {
    let message: T = match encoding {
        Encoding::Json => serde_json::from_slice(payload)
            .map_err(|e| WireError::new(ErrorCode::Decode, format!("invalid JSON: {e}")))?,
        Encoding::Bincode => {
            if payload.len() > MAX_PAYLOAD {
                return Err(WireError::new(
                    ErrorCode::Decode,
                    format!("payload of {} bytes exceeds {MAX_PAYLOAD}", payload.len()),
                ));
            }
            let (m, used) = decode_bincode(payload)
                .map_err(|e| WireError::new(ErrorCode::Decode, format!("invalid bincode: {e}")))?;
            if used != payload.len() {
                return Err(WireError::new(
                    ErrorCode::Decode,
                    format!("{} trailing bytes after the message", payload.len() - used),
                ));
            }
            m
        }
    };
    if let Some(field) = message.first_non_finite() {
        return Err(WireError::new(
            ErrorCode::NonFinite,
            format!("{field} is not finite"),
        ));
    }
    Ok(message)
}

fn check_version(version: u32) -> Result<(), WireError> {
    if version != VERSION {
        return Err(WireError::new(
            ErrorCode::Version,
            format!("protocol version {version} is not supported (expected {VERSION})"),
        ));
    }
    Ok(())
}

fn check_len(name: &str, len: usize, n: usize) -> Result<(), WireError> {
    if len != n {
        return Err(WireError::new(
            ErrorCode::Length,
            format!("{name} has {len} entries, expected {n} (one per joint)"),
        ));
    }
    Ok(())
}

/// Decodes and validates a request. `joints` is the expected joint count, if known; otherwise
/// every vector must match `state.q`. Returns the request, or an error with the seq if known.
pub fn decode_request(
    payload: &[u8],
    encoding: Encoding,
    joints: Option<usize>,
) -> Result<StepRequest, (u64, WireError)> {
    let request: StepRequest = decode(payload, encoding).map_err(|e| (0, e))?;
    validate_request(&request, joints).map_err(|e| (request.seq, e))?;
    Ok(request)
}

/// The checks of [`decode_request`] after decoding: version, one entry per joint in every vector
/// (`joints`, or `state.q`'s length when None), and `dt > 0`.
pub fn validate_request(request: &StepRequest, joints: Option<usize>) -> Result<(), WireError> {
    check_version(request.version)?;
    request
        .state
        .check_lengths(joints)
        .map_err(|e| WireError::new(e.code(), e.to_string()))?;
    // `dt > 0` is false for NaN too.
    if request.dt.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(WireError::new(
            ErrorCode::Decode,
            format!("dt must be > 0, got {}", request.dt),
        ));
    }
    Ok(())
}

/// The joint count a published message must match: `joints`, or the length of `first` (which
/// must not be 0).
fn joint_count(joints: Option<usize>, first: usize) -> Result<usize, WireError> {
    let n = joints.unwrap_or(first);
    if n == 0 {
        return Err(WireError::new(
            ErrorCode::Length,
            "the message has no joints",
        ));
    }
    Ok(n)
}

/// The checks a viewer of `vsj/{run}/telemetry` makes after [`decode`]: version 1, and one entry
/// per joint (`joints`, or `state.q`'s length) in every state and command vector.
pub fn validate_telemetry(telemetry: &Telemetry, joints: Option<usize>) -> Result<(), WireError> {
    check_version(telemetry.version)?;
    check_version(telemetry.command.version)?;
    let n = joint_count(joints, telemetry.state.q.len())?;
    telemetry
        .state
        .check_lengths(Some(n))
        .map_err(|e| WireError::new(e.code(), e.to_string()))?;
    for field in &COMMAND_FIELDS {
        check_len(
            &format!("command.{}", field.wire),
            (field.values)(&telemetry.command).len(),
            n,
        )?;
    }
    Ok(())
}

/// The checks a viewer of `vsj/{run}/stiffness` makes after [`decode`]: version 1, and one entry
/// per joint (`joints`, or `k_actual`'s length) in both vectors.
pub fn validate_stiffness(
    sample: &StiffnessSample,
    joints: Option<usize>,
) -> Result<(), WireError> {
    check_version(sample.version)?;
    let n = joint_count(joints, sample.k_actual.len())?;
    check_len("k_actual", sample.k_actual.len(), n)?;
    check_len("k_desired", sample.k_desired.len(), n)
}

/// The checks a viewer of `vsj/{run}/estimate` makes after [`decode`]: version 1, one entry per
/// joint (`joints`, or `q`'s length) in every per-joint vector, and `tip_force` empty or (x, y).
pub fn validate_estimate(sample: &EstimateSample, joints: Option<usize>) -> Result<(), WireError> {
    check_version(sample.version)?;
    let n = joint_count(joints, sample.q.len())?;
    for (name, values) in [
        ("q", &sample.q),
        ("qd", &sample.qd),
        ("deflection", &sample.deflection),
        ("var_q", &sample.var_q),
        ("var_qd", &sample.var_qd),
        ("var_deflection", &sample.var_deflection),
        ("offset_q", &sample.offset_q),
        ("var_offset_q", &sample.var_offset_q),
    ] {
        check_len(name, values.len(), n)?;
    }
    if !sample.tip_force.is_empty() {
        check_len("tip_force", sample.tip_force.len(), 2)?;
    }
    Ok(())
}

/// The checks a viewer of `vsj/{run}/truth` makes after [`decode`]: version 1, and one entry per
/// joint (`joints`, or `state.q`'s length) in every state vector.
pub fn validate_truth(sample: &TruthSample, joints: Option<usize>) -> Result<(), WireError> {
    check_version(sample.version)?;
    let n = joint_count(joints, sample.state.q.len())?;
    sample
        .state
        .check_lengths(Some(n))
        .map_err(|e| WireError::new(e.code(), e.to_string()))
}

/// The checks of a [`CaseAnnouncement`] after [`decode`]: version 1, joints > 0, a time grid with
/// `step > 0` and `stop >= start`, and one entry per joint in the geometry and the final state.
pub fn validate_case(case: &CaseAnnouncement) -> Result<(), WireError> {
    check_version(case.version)?;
    let n = joint_count(Some(case.joints as usize), 0)?;
    // decode has refused NaN, so the comparisons are total
    if case.step <= 0.0 || case.stop < case.start {
        return Err(WireError::new(
            ErrorCode::Decode,
            format!(
                "the time grid start {} stop {} step {} is not one",
                case.start, case.stop, case.step
            ),
        ));
    }
    if let Some(g) = &case.geometry {
        check_len("geometry.link_a", g.link_a.len(), n)?;
        check_len("geometry.link_b", g.link_b.len(), n)?;
    }
    if let Some(state) = &case.final_state {
        state
            .check_lengths(Some(n))
            .map_err(|e| WireError::new(e.code(), format!("final_{e}")))?;
    }
    Ok(())
}

/// A reply as JSON may carry it: `k_desired`, `theta_r_desired` and `stats` may be omitted.
#[derive(Deserialize)]
struct JsonReply {
    version: u32,
    seq: u64,
    tau_d: Vec<f64>,
    brake: Vec<bool>,
    tau_r: Vec<f64>,
    k_cmd: Vec<f64>,
    #[serde(default)]
    k_desired: Option<Vec<f64>>,
    #[serde(default)]
    theta_r_desired: Option<Vec<f64>>,
    #[serde(default)]
    stats: Option<OptimizerStats>,
}

/// Decodes and validates a reply for a plant of `joints` joints. In JSON, an omitted
/// `k_desired` defaults to `k_cmd`, and an omitted `theta_r_desired` to `current_theta_r`.
pub fn decode_reply(
    payload: &[u8],
    encoding: Encoding,
    joints: usize,
    current_theta_r: &[f64],
) -> Result<StepReply, WireError> {
    let reply = match encoding {
        Encoding::Bincode => decode::<StepReply>(payload, encoding)?,
        Encoding::Json => {
            let r: JsonReply = serde_json::from_slice(payload)
                .map_err(|e| WireError::new(ErrorCode::Decode, format!("invalid JSON: {e}")))?;
            let reply = StepReply {
                version: r.version,
                seq: r.seq,
                k_desired: r.k_desired.unwrap_or_else(|| r.k_cmd.clone()),
                theta_r_desired: r
                    .theta_r_desired
                    .unwrap_or_else(|| current_theta_r.to_vec()),
                tau_d: r.tau_d,
                brake: r.brake,
                tau_r: r.tau_r,
                k_cmd: r.k_cmd,
                stats: r.stats,
            };
            if let Some(field) = reply.first_non_finite() {
                return Err(WireError::new(
                    ErrorCode::NonFinite,
                    format!("{field} is not finite"),
                ));
            }
            reply
        }
    };
    check_version(reply.version)?;
    for field in &COMMAND_FIELDS {
        check_len(field.wire, (field.values)(&reply).len(), joints)?;
    }
    Ok(reply)
}
