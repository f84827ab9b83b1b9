//! Encodings: JSON when the Zenoh encoding is `application/json`, otherwise bincode 2 (standard
//! config, fixed-int, little-endian). Decoding validates version, lengths and finiteness.

use crate::messages::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Zenoh encoding string of JSON payloads.
pub const JSON_MIME: &str = "application/json";
/// Zenoh encoding string of bincode payloads.
pub const BINCODE_MIME: &str = "application/octet-stream";
/// Largest payload decoded, bytes.
pub const MAX_PAYLOAD: usize = 1 << 20;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Bincode,
    Json,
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
    pub code: ErrorCode,
    pub message: String,
}

impl WireError {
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

const BINCODE: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
    bincode::config::Limit<MAX_PAYLOAD>,
> = bincode::config::standard()
    .with_fixed_int_encoding()
    .with_little_endian()
    .with_limit::<MAX_PAYLOAD>();

/// Checks every floating-point field.
pub trait Finite {
    /// The name of the first non-finite field.
    fn first_non_finite(&self) -> Option<String>;
}

fn first_bad(fields: impl IntoIterator<Item = (String, f64)>) -> Option<String> {
    fields
        .into_iter()
        .find(|(_, v)| !v.is_finite())
        .map(|(n, _)| n)
}

fn indexed<'a>(name: &'a str, v: &'a [f64]) -> impl Iterator<Item = (String, f64)> + 'a {
    v.iter()
        .enumerate()
        .map(move |(i, x)| (format!("{name}[{i}]"), *x))
}

impl Finite for PlantState {
    fn first_non_finite(&self) -> Option<String> {
        let scalars = self
            .scalars()
            .into_iter()
            .map(|(n, v)| (format!("state.{n}"), v));
        let vectors = self.vectors().into_iter().flat_map(|(n, v)| {
            indexed(n, v)
                .map(|(n, v)| (format!("state.{n}"), v))
                .collect::<Vec<_>>()
        });
        first_bad(scalars.chain(vectors))
    }
}

impl Finite for StepRequest {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("t".to_string(), self.t), ("dt".to_string(), self.dt)])
            .or_else(|| self.state.first_non_finite())
    }
}

impl Finite for OptimizerStats {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("stats.fitness".to_string(), self.fitness)])
    }
}

impl Finite for StepReply {
    fn first_non_finite(&self) -> Option<String> {
        first_bad(
            indexed("tau_d", &self.tau_d)
                .chain(indexed("tau_r", &self.tau_r))
                .chain(indexed("k_cmd", &self.k_cmd))
                .chain(indexed("k_desired", &self.k_desired))
                .chain(indexed("theta_r_desired", &self.theta_r_desired)),
        )
        .or_else(|| self.stats.and_then(|s| s.first_non_finite()))
    }
}

impl Finite for StiffnessSample {
    fn first_non_finite(&self) -> Option<String> {
        first_bad(
            std::iter::once(("t".to_string(), self.t))
                .chain(indexed("k_actual", &self.k_actual))
                .chain(indexed("k_desired", &self.k_desired)),
        )
    }
}

impl Finite for Telemetry {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([("t".to_string(), self.t)])
            .or_else(|| self.state.first_non_finite())
            .or_else(|| self.command.first_non_finite())
    }
}

impl Finite for OptimizerSample {
    fn first_non_finite(&self) -> Option<String> {
        first_bad([
            ("t".to_string(), self.t),
            ("best_fitness".to_string(), self.best_fitness),
        ])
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
            let (m, used) = bincode::serde::decode_from_slice(payload, BINCODE)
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
    let n = joints.unwrap_or(request.state.q.len());
    if n == 0 {
        return Err(WireError::new(ErrorCode::Length, "the state has no joints"));
    }
    for (name, v) in request.state.vectors() {
        check_len(name, v.len(), n)?;
    }
    if !(request.dt > 0.0) {
        return Err(WireError::new(
            ErrorCode::Decode,
            format!("dt must be > 0, got {}", request.dt),
        ));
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
    for (name, len) in [
        ("tau_d", reply.tau_d.len()),
        ("brake", reply.brake.len()),
        ("tau_r", reply.tau_r.len()),
        ("k_cmd", reply.k_cmd.len()),
        ("k_desired", reply.k_desired.len()),
        ("theta_r_desired", reply.theta_r_desired.len()),
    ] {
        check_len(name, len, joints)?;
    }
    Ok(reply)
}
