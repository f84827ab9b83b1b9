//! An FMI call-sequence fuzzer: arbitrary orders and arguments through the exported C ABI.
//!
//! Alongside the FMU, the harness keeps its own model of the FMI 2.0 state machine (the table in
//! `machine.rs`, and the Reference-FMUs' rule that an error leaves the instance Terminated) and
//! checks after every call:
//! - every call returns a status: OK, Discard or Error (this FMU never warns nor is pending);
//! - a call that the table forbids in the current state returns Error;
//! - the instance's state is the model's, so after an Error only what Terminated allows succeeds;
//! - every Error on a live instance logs a message;
//! - NaN or inf for a Real, a null array with a non-zero count, an unknown value reference, a
//!   wrong serialized size and a flipped byte in a serialized state are refused;
//! - after a successful doStep the clock is at t + h exactly.
//!
//! The sequence always ends by freeing the saved states and the instance (unless the input asks
//! to leave the states to fmi2FreeInstance), so that LeakSanitizer sees every allocation.

use crate::fmi::{self, DISCARD, ERROR, OK};
use arbitrary::Arbitrary;
use fmi_sys::fmi2::*;
use std::ffi::CString;
use std::ptr::{null, null_mut};
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::machine::{Call, State};
use vsj_space_manipulator::variables::{lookup, Causality, Kind, VARIABLES};

/// A Real argument: the interesting values by name, or any bit pattern.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Real {
    Zero,
    NegZero,
    Nan,
    Inf,
    NegInf,
    Huge,
    NegHuge,
    Tiny,
    Small(u8),
    Negative(u16),
    Bits(u64),
}

impl Real {
    pub fn value(self) -> f64 {
        match self {
            Real::Zero => 0.0,
            Real::NegZero => -0.0,
            Real::Nan => f64::NAN,
            Real::Inf => f64::INFINITY,
            Real::NegInf => f64::NEG_INFINITY,
            Real::Huge => 1e300,
            Real::NegHuge => -1e300,
            Real::Tiny => 5e-324,
            Real::Small(k) => k as f64 * 0.005,
            Real::Negative(k) => -(k as f64) * 0.5,
            Real::Bits(b) => f64::from_bits(b),
        }
    }
}

/// A value reference: one of the table's, or any number (mostly unknown ones).
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Vr {
    Known(u8),
    Any(u32),
}

impl Vr {
    pub fn value(self) -> u32 {
        match self {
            Vr::Known(i) => VARIABLES[i as usize % VARIABLES.len()].vr,
            Vr::Any(v) => v,
        }
    }
}

/// Where a call's array argument points.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Array {
    Valid,
    /// a null pointer with the real count (refused when the count is not 0)
    Null,
}

/// A step's time argument.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum StepTime {
    /// the current communication point, as fmi2GetRealStatus reports it
    Current,
    /// the current point plus a perturbation
    Off(Real),
    Any(Real),
}

#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Category {
    Events,
    StatusError,
    Unknown,
    Null,
}

#[derive(Arbitrary, Debug)]
pub enum Op {
    SetDebugLogging {
        on: bool,
        categories: Vec<Category>,
        array: Array,
    },
    SetupExperiment {
        tolerance_defined: bool,
        tolerance: Real,
        start: Real,
        stop_defined: bool,
        stop: Real,
    },
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal(Vec<Vr>, Array, Array),
    GetInteger(Vec<Vr>, Array, Array),
    GetBoolean(Vec<Vr>, Array, Array),
    GetString(Vec<Vr>, Array, Array),
    SetReal(Vec<(Vr, Real)>, Array, Array),
    SetInteger(Vec<(Vr, i32)>, Array, Array),
    SetBoolean(Vec<(Vr, i32)>, Array, Array),
    SetString(Vec<Vr>, Array, Array),
    GetFmuState {
        slot: u8,
    },
    SetFmuState {
        slot: u8,
    },
    FreeFmuState {
        slot: u8,
    },
    SerializedSize {
        slot: u8,
        null_size: bool,
    },
    /// serializes a slot into a buffer of the right size plus `size_error`, then deserializes
    /// it (with one byte flipped when asked) into `into`
    SerializeRoundTrip {
        slot: u8,
        size_error: i8,
        null_buffer: bool,
        flip: Option<(u16, u8)>,
        into: u8,
    },
    DeSerializeBytes {
        bytes: Vec<u8>,
        into: u8,
    },
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep {
        t: StepTime,
        h: Real,
        no_set_prior: bool,
    },
    CancelStep,
    GetStatus(u32, bool),
    GetRealStatus(u32, bool),
    GetIntegerStatus(u32, bool),
    GetBooleanStatus(u32, bool),
    GetStringStatus(u32, bool),
    /// the same call on a null component
    NullComponent(u8),
}

#[derive(Arbitrary, Debug)]
pub struct Sequence {
    /// 0: start at Instantiated; 1: initialized; 2: initialized, with the default step taken
    prelude: u8,
    logging_on: bool,
    /// leave the saved states to fmi2FreeInstance instead of freeing them first
    leave_states: bool,
    ops: Vec<Op>,
}

const SLOTS: usize = 4;

/// The harness's model of the instance.
struct Model {
    c: fmi2Component,
    state: State,
    slots: [fmi2FMUstate; SLOTS],
    /// the machine state each slot holds
    slot_machine: [Option<State>; SLOTS],
}

impl Model {
    /// Checks a call's status against the table, then applies its consequence to the model.
    /// `success` is the state after an OK (None: unchanged).
    unsafe fn after(
        &mut self,
        call: Call,
        status: fmi2Status,
        errors_before: usize,
        success: Option<State>,
    ) {
        assert!(
            [OK, DISCARD, ERROR].contains(&status),
            "{} returned status {status}",
            call.name()
        );
        if !call.is_allowed_in(self.state) {
            assert_eq!(
                status,
                ERROR,
                "{} is illegal in {:?} but was accepted",
                call.name(),
                self.state
            );
        }
        match status {
            OK => {
                if let Some(s) = success {
                    self.state = s;
                }
            }
            ERROR => {
                assert!(
                    fmi::errors_logged() > errors_before,
                    "{} returned Error without logging",
                    call.name()
                );
                self.state = State::Terminated;
            }
            _ => {}
        }
        let actual = unsafe { fmi::machine_state(self.c) };
        assert_eq!(actual, self.state, "after {} ({status})", call.name());
    }
}

fn array<T>(v: &[T], a: Array) -> *const T {
    match a {
        Array::Valid => v.as_ptr(),
        Array::Null => null(),
    }
}

fn array_mut<T>(v: &mut [T], a: Array) -> *mut T {
    match a {
        Array::Valid => v.as_mut_ptr(),
        Array::Null => null_mut(),
    }
}

/// Must a getter or setter with these arguments be refused, whatever the state?
fn bad_arrays(n: usize, a: Array, b: Array) -> bool {
    n > 0 && (matches!(a, Array::Null) || matches!(b, Array::Null))
}

fn wrong_kind(vrs: &[u32], kind: Kind) -> bool {
    vrs.iter()
        .any(|&vr| lookup(vr).is_none_or(|v| v.kind != kind))
}

unsafe fn null_call(which: u8) -> fmi2Status {
    let c: fmi2Component = null_mut();
    let mut real = 0.0;
    let mut state: fmi2FMUstate = null_mut();
    unsafe {
        match which % 12 {
            0 => fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            1 => fmi2EnterInitializationMode(c),
            2 => fmi2ExitInitializationMode(c),
            3 => fmi2Terminate(c),
            4 => fmi2Reset(c),
            5 => fmi2GetReal(c, [0].as_ptr(), 1, &mut real),
            6 => fmi2SetReal(c, [0].as_ptr(), 1, &real),
            7 => fmi2DoStep(c, 0.0, 0.01, 0),
            8 => fmi2GetFMUstate(c, &mut state),
            9 => fmi2SetFMUstate(c, null_mut()),
            10 => fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut real),
            _ => {
                fmi2FreeInstance(c);
                ERROR
            }
        }
    }
}

unsafe fn run_op(m: &mut Model, op: Op) {
    let c = m.c;
    let before = fmi::errors_logged();
    unsafe {
        match op {
            Op::SetDebugLogging {
                on,
                categories,
                array: a,
            } => {
                let names: Vec<CString> = ["logEvents", "logStatusError", "logNothing"]
                    .iter()
                    .map(|s| CString::new(*s).unwrap())
                    .collect();
                let ptrs: Vec<fmi2String> = categories
                    .iter()
                    .map(|cat| match cat {
                        Category::Events => names[0].as_ptr(),
                        Category::StatusError => names[1].as_ptr(),
                        Category::Unknown => names[2].as_ptr(),
                        Category::Null => null(),
                    })
                    .collect();
                let s = fmi2SetDebugLogging(c, on as fmi2Boolean, ptrs.len(), array(&ptrs, a));
                let bad = bad_arrays(ptrs.len(), a, Array::Valid)
                    || categories
                        .iter()
                        .any(|c| matches!(c, Category::Unknown | Category::Null));
                if bad {
                    assert_eq!(s, ERROR);
                }
                m.after(Call::SetDebugLogging, s, before, None);
            }
            Op::SetupExperiment {
                tolerance_defined,
                tolerance,
                start,
                stop_defined,
                stop,
            } => {
                let (start, stop) = (start.value(), stop.value());
                let s = fmi2SetupExperiment(
                    c,
                    tolerance_defined as fmi2Boolean,
                    tolerance.value(),
                    start,
                    stop_defined as fmi2Boolean,
                    stop,
                );
                if !start.is_finite() || (stop_defined && (stop.is_nan() || stop < start)) {
                    assert_eq!(s, ERROR, "start {start}, stop {stop}");
                }
                m.after(Call::SetupExperiment, s, before, None);
            }
            Op::EnterInitializationMode => {
                let s = fmi2EnterInitializationMode(c);
                m.after(
                    Call::EnterInitializationMode,
                    s,
                    before,
                    Some(State::InitializationMode),
                );
            }
            Op::ExitInitializationMode => {
                let s = fmi2ExitInitializationMode(c);
                m.after(
                    Call::ExitInitializationMode,
                    s,
                    before,
                    Some(State::StepComplete),
                );
            }
            Op::Terminate => {
                let s = fmi2Terminate(c);
                m.after(Call::Terminate, s, before, Some(State::Terminated));
            }
            Op::Reset => {
                let s = fmi2Reset(c);
                if Call::Reset.is_allowed_in(m.state) {
                    assert_eq!(s, OK, "reset is always possible where it is legal");
                }
                m.after(Call::Reset, s, before, Some(State::Instantiated));
            }
            Op::GetReal(vrs, a, b) => {
                let vrs: Vec<u32> = vrs.iter().map(|v| v.value()).collect();
                let mut values = vec![f64::NAN; vrs.len()];
                let s = fmi2GetReal(c, array(&vrs, a), vrs.len(), array_mut(&mut values, b));
                if bad_arrays(vrs.len(), a, b) || wrong_kind(&vrs, Kind::Real) {
                    assert_eq!(s, ERROR);
                }
                m.after(Call::GetReal, s, before, None);
            }
            Op::GetInteger(vrs, a, b) => {
                let vrs: Vec<u32> = vrs.iter().map(|v| v.value()).collect();
                let mut values = vec![0; vrs.len()];
                let s = fmi2GetInteger(c, array(&vrs, a), vrs.len(), array_mut(&mut values, b));
                if bad_arrays(vrs.len(), a, b) || wrong_kind(&vrs, Kind::Integer) {
                    assert_eq!(s, ERROR);
                }
                m.after(Call::GetInteger, s, before, None);
            }
            Op::GetBoolean(vrs, a, b) => {
                let vrs: Vec<u32> = vrs.iter().map(|v| v.value()).collect();
                let mut values = vec![7; vrs.len()];
                let s = fmi2GetBoolean(c, array(&vrs, a), vrs.len(), array_mut(&mut values, b));
                if bad_arrays(vrs.len(), a, b) || wrong_kind(&vrs, Kind::Boolean) {
                    assert_eq!(s, ERROR);
                }
                if s == OK {
                    assert!(values.iter().all(|&v| v == 0 || v == 1), "{values:?}");
                }
                m.after(Call::GetBoolean, s, before, None);
            }
            Op::GetString(vrs, a, b) => {
                let vrs: Vec<u32> = vrs.iter().map(|v| v.value()).collect();
                let mut values: Vec<fmi2String> = vec![null(); vrs.len()];
                let s = fmi2GetString(c, array(&vrs, a), vrs.len(), array_mut(&mut values, b));
                if !vrs.is_empty() {
                    assert_eq!(s, ERROR, "this FMU has no String variable");
                }
                m.after(Call::GetString, s, before, None);
            }
            Op::SetReal(pairs, a, b) => {
                let vrs: Vec<u32> = pairs.iter().map(|(v, _)| v.value()).collect();
                let values: Vec<f64> = pairs.iter().map(|(_, r)| r.value()).collect();
                let s = fmi2SetReal(c, array(&vrs, a), vrs.len(), array(&values, b));
                let outputs = vrs
                    .iter()
                    .any(|&vr| lookup(vr).is_some_and(|v| v.causality == Causality::Output));
                let params_late = m.state != State::Instantiated
                    && m.state != State::InitializationMode
                    && vrs
                        .iter()
                        .any(|&vr| lookup(vr).is_some_and(|v| v.causality == Causality::Parameter));
                if bad_arrays(vrs.len(), a, b)
                    || wrong_kind(&vrs, Kind::Real)
                    || values.iter().any(|v| !v.is_finite())
                    || outputs
                    || params_late
                {
                    assert_eq!(s, ERROR);
                }
                m.after(Call::SetReal, s, before, None);
            }
            Op::SetInteger(pairs, a, b) => {
                let vrs: Vec<u32> = pairs.iter().map(|(v, _)| v.value()).collect();
                let values: Vec<i32> = pairs.iter().map(|(_, x)| *x).collect();
                let s = fmi2SetInteger(c, array(&vrs, a), vrs.len(), array(&values, b));
                if bad_arrays(vrs.len(), a, b) || wrong_kind(&vrs, Kind::Integer) {
                    assert_eq!(s, ERROR);
                }
                m.after(Call::SetInteger, s, before, None);
            }
            Op::SetBoolean(pairs, a, b) => {
                let vrs: Vec<u32> = pairs.iter().map(|(v, _)| v.value()).collect();
                let values: Vec<i32> = pairs.iter().map(|(_, x)| *x).collect();
                let s = fmi2SetBoolean(c, array(&vrs, a), vrs.len(), array(&values, b));
                if bad_arrays(vrs.len(), a, b) || wrong_kind(&vrs, Kind::Boolean) {
                    assert_eq!(s, ERROR);
                }
                m.after(Call::SetBoolean, s, before, None);
            }
            Op::SetString(vrs, a, b) => {
                let vrs: Vec<u32> = vrs.iter().map(|v| v.value()).collect();
                let text = CString::new("x").unwrap();
                let values: Vec<fmi2String> = vec![text.as_ptr(); vrs.len()];
                let s = fmi2SetString(c, array(&vrs, a), vrs.len(), array(&values, b));
                if !vrs.is_empty() {
                    assert_eq!(s, ERROR, "this FMU has no String variable");
                }
                m.after(Call::SetString, s, before, None);
            }
            Op::GetFmuState { slot } => {
                let i = slot as usize % SLOTS;
                let held = m.state;
                let s = fmi2GetFMUstate(c, &mut m.slots[i]);
                if s == OK {
                    assert!(!m.slots[i].is_null());
                    m.slot_machine[i] = Some(held);
                }
                m.after(Call::GetFmuState, s, before, None);
            }
            Op::SetFmuState { slot } => {
                let i = slot as usize % SLOTS;
                let s = fmi2SetFMUstate(c, m.slots[i]);
                if m.slots[i].is_null() {
                    assert_eq!(s, ERROR);
                }
                let restored = m.slot_machine[i];
                m.after(Call::SetFmuState, s, before, restored);
            }
            Op::FreeFmuState { slot } => {
                let i = slot as usize % SLOTS;
                let s = fmi2FreeFMUstate(c, &mut m.slots[i]);
                if s == OK {
                    assert!(m.slots[i].is_null());
                    m.slot_machine[i] = None;
                }
                m.after(Call::FreeFmuState, s, before, None);
            }
            Op::SerializedSize { slot, null_size } => {
                let i = slot as usize % SLOTS;
                let mut size = 0usize;
                let out = if null_size {
                    null_mut()
                } else {
                    &mut size as *mut usize
                };
                let s = fmi2SerializedFMUstateSize(c, m.slots[i], out);
                if null_size || m.slots[i].is_null() {
                    assert_eq!(s, ERROR);
                } else if s == OK {
                    assert!(size > 0);
                }
                m.after(Call::SerializedFmuStateSize, s, before, None);
            }
            Op::SerializeRoundTrip {
                slot,
                size_error,
                null_buffer,
                flip,
                into,
            } => {
                let i = slot as usize % SLOTS;
                let mut size = 0usize;
                let s = fmi2SerializedFMUstateSize(c, m.slots[i], &mut size);
                m.after(Call::SerializedFmuStateSize, s, before, None);
                if s != OK {
                    return;
                }
                let asked = (size as isize + size_error as isize).max(0) as usize;
                let mut buffer = vec![0u8; asked];
                let ptr = if null_buffer {
                    null_mut()
                } else {
                    buffer.as_mut_ptr().cast()
                };
                let before = fmi::errors_logged();
                let s = fmi2SerializeFMUstate(c, m.slots[i], ptr, asked);
                if asked != size || null_buffer {
                    assert_eq!(s, ERROR, "size {asked} of {size}, null {null_buffer}");
                }
                m.after(Call::SerializeFmuState, s, before, None);
                if s != OK {
                    return;
                }
                let flipped = flip.filter(|&(_, bit)| bit != 0);
                if let Some((at, bits)) = flipped {
                    let at = at as usize % buffer.len();
                    buffer[at] ^= bits;
                }
                let j = into as usize % SLOTS;
                let before = fmi::errors_logged();
                let s = fmi2DeSerializeFMUstate(
                    c,
                    buffer.as_ptr().cast(),
                    buffer.len(),
                    &mut m.slots[j],
                );
                if flipped.is_some() {
                    assert_eq!(s, ERROR, "a flipped byte went undetected");
                } else if Call::DeSerializeFmuState.is_allowed_in(m.state) {
                    assert_eq!(s, OK, "a state serialized a moment ago is refused");
                }
                if s == OK {
                    m.slot_machine[j] = m.slot_machine[i];
                }
                m.after(Call::DeSerializeFmuState, s, before, None);
            }
            Op::DeSerializeBytes { bytes, into } => {
                let j = into as usize % SLOTS;
                let s =
                    fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut m.slots[j]);
                // Arbitrary bytes almost never carry a valid checksum; the fmu_state target
                // covers what lies behind it.
                if s == OK {
                    let record = vsj_space_manipulator::fmu_state::deserialize(&bytes)
                        .expect("accepted through the ABI, so accepted directly");
                    m.slot_machine[j] = Some(record.machine);
                }
                m.after(Call::DeSerializeFmuState, s, before, None);
            }
            Op::GetDirectionalDerivative => {
                let s = fmi2GetDirectionalDerivative(c, null(), 0, null(), 0, null(), null_mut());
                assert_eq!(s, ERROR);
                m.after(Call::GetDirectionalDerivative, s, before, None);
            }
            Op::SetRealInputDerivatives => {
                let s = fmi2SetRealInputDerivatives(c, null(), 0, null(), null());
                assert_eq!(s, ERROR);
                m.after(Call::SetRealInputDerivatives, s, before, None);
            }
            Op::GetRealOutputDerivatives => {
                let s = fmi2GetRealOutputDerivatives(c, null(), 0, null(), null_mut());
                assert_eq!(s, ERROR);
                m.after(Call::GetRealOutputDerivatives, s, before, None);
            }
            Op::DoStep { t, h, no_set_prior } => {
                let now = if m.state == State::StepComplete {
                    Some(fmi::current_time(c))
                } else {
                    None
                };
                let t = match t {
                    StepTime::Current => now.unwrap_or(0.0),
                    StepTime::Off(d) => now.unwrap_or(0.0) + d.value(),
                    StepTime::Any(r) => r.value(),
                };
                let h = h.value();
                let before = fmi::errors_logged();
                let s = fmi2DoStep(c, t, h, no_set_prior as fmi2Boolean);
                if !(h > 0.0 && h.is_finite()) || !t.is_finite() {
                    assert_eq!(s, ERROR, "doStep({t}, {h})");
                }
                if s == OK {
                    assert_eq!(
                        fmi::current_time(c).to_bits(),
                        (t + h).to_bits(),
                        "doStep({t}, {h})"
                    );
                }
                m.after(Call::DoStep, s, before, None);
            }
            Op::CancelStep => {
                let s = fmi2CancelStep(c);
                assert_eq!(s, ERROR, "no step is ever in progress");
                m.after(Call::CancelStep, s, before, None);
            }
            Op::GetStatus(kind, null_value) => {
                let mut v: fmi2Status = 0;
                let p = if null_value {
                    null_mut()
                } else {
                    &mut v as *mut _
                };
                let s = fmi2GetStatus(c, kind, p);
                assert_ne!(s, OK, "this FMU is never pending");
                m.after(Call::GetStatus, s, before, None);
            }
            Op::GetRealStatus(kind, null_value) => {
                let mut v = f64::NAN;
                let p = if null_value {
                    null_mut()
                } else {
                    &mut v as *mut _
                };
                let s = fmi2GetRealStatus(c, kind, p);
                if s == OK {
                    assert!(!null_value && v.is_finite());
                }
                m.after(Call::GetRealStatus, s, before, None);
            }
            Op::GetIntegerStatus(kind, null_value) => {
                let mut v = 0;
                let p = if null_value {
                    null_mut()
                } else {
                    &mut v as *mut _
                };
                let s = fmi2GetIntegerStatus(c, kind, p);
                assert_ne!(s, OK);
                m.after(Call::GetIntegerStatus, s, before, None);
            }
            Op::GetBooleanStatus(kind, null_value) => {
                let mut v = 7;
                let p = if null_value {
                    null_mut()
                } else {
                    &mut v as *mut _
                };
                let s = fmi2GetBooleanStatus(c, kind, p);
                if s == OK {
                    assert!(!null_value && (v == 0 || v == 1));
                }
                m.after(Call::GetBooleanStatus, s, before, None);
            }
            Op::GetStringStatus(kind, null_value) => {
                let mut v: fmi2String = null();
                let p = if null_value {
                    null_mut()
                } else {
                    &mut v as *mut _
                };
                let s = fmi2GetStringStatus(c, kind, p);
                assert_ne!(s, OK);
                m.after(Call::GetStringStatus, s, before, None);
            }
            Op::NullComponent(which) => {
                assert_eq!(null_call(which), ERROR, "a null component was accepted");
            }
        }
    }
}

/// Runs one sequence on a fresh instance and frees everything.
pub fn run_sequence(seq: Sequence) {
    let c = fmi::instantiate("fuzz-calls", seq.logging_on);
    let mut m = Model {
        c,
        state: State::Instantiated,
        slots: [null_mut(); SLOTS],
        slot_machine: [None; SLOTS],
    };
    unsafe {
        if seq.prelude % 3 >= 1 {
            fmi::initialize(c);
            m.state = State::StepComplete;
        }
        if seq.prelude % 3 == 2 {
            assert_eq!(fmi2DoStep(c, 0.0, 0.01, 0), OK);
        }
        for op in seq.ops.into_iter().take(64) {
            run_op(&mut m, op);
        }
        if !seq.leave_states {
            for slot in &mut m.slots {
                if !slot.is_null() {
                    assert_eq!(fmi2FreeFMUstate(c, slot), OK);
                    assert!(slot.is_null());
                }
            }
        }
        assert!(Call::FreeInstance.is_allowed_in(m.state));
        fmi2FreeInstance(c);
    }
}
