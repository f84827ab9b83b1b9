//! FMI 3.0 Co-Simulation: the `fmi` crate unpacks the FMU, parses `modelDescription.xml` and
//! loads the library; the calls go through its raw binding here, because `fmi` 0.8's FMI 3.0
//! instance has no FMU-state API (and panics on a status code outside the standard's). Every
//! function pointer is checked before it is called, every status is checked after, and the values
//! an FMU writes are read as plain integers or floats, never as a Rust `bool`, so that a wrong FMU
//! gives an error, never undefined behaviour.
//!
//! The instance runs without event mode, early return or intermediate update (`eventModeUsed`,
//! `earlyReturnAllowed` false, no intermediate variables), so after initialization it is always
//! in Step Mode.

mod description;

pub(super) use description::describe;

use super::{Access, Group, Number};
use anyhow::{anyhow, bail, Result};
use fmi::fmi3::binding::{self as b, fmi3FMUState, fmi3Instance, fmi3Status};
use fmi::fmi3::import::Fmi3Import;
use fmi::traits::FmiImport;
use std::ffi::{c_char, CStr, CString};

/// The importer's fmi3LogMessageCallback: FMU messages go to the `log` crate (target `fmu`).
unsafe extern "C" fn log_message(
    _environment: b::fmi3InstanceEnvironment,
    status: fmi3Status,
    category: b::fmi3String,
    message: b::fmi3String,
) {
    // A panic must not unwind into the FMU.
    let _ = std::panic::catch_unwind(|| {
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                // SAFETY: the FMU passes NUL-terminated strings that live during the call.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            }
        };
        let level = match status {
            b::fmi3Status_fmi3OK => log::Level::Info,
            b::fmi3Status_fmi3Warning | b::fmi3Status_fmi3Discard => log::Level::Warn,
            _ => log::Level::Error,
        };
        log::log!(target: "fmu", level, "[{}] {}", text(category), text(message));
    });
}

/// The status of `call` as a result (Warning passes, with a log line).
fn check(status: fmi3Status, call: &str) -> Result<()> {
    match status {
        b::fmi3Status_fmi3OK => Ok(()),
        b::fmi3Status_fmi3Warning => {
            log::warn!("{call} returned Warning");
            Ok(())
        }
        b::fmi3Status_fmi3Discard => bail!("{call} returned Discard"),
        b::fmi3Status_fmi3Error => bail!("{call} returned Error"),
        b::fmi3Status_fmi3Fatal => bail!("{call} returned Fatal"),
        other => bail!("{call} returned {other}, which is no fmi3Status"),
    }
}

/// The function pointer of `f`, or an error naming the missing export.
fn function<F: Copy, E: std::fmt::Display>(f: &Result<F, E>, name: &str) -> Result<F> {
    f.as_ref()
        .copied()
        .map_err(|e| anyhow!("the FMU's binary does not export {name}: {e}"))
}

/// An FMI 3.0 Co-Simulation instance.
pub(super) struct Instance {
    binding: b::Fmi3Binding,
    ptr: fmi3Instance,
    /// states taken with fmi3GetFMUState, freed before the instance
    saved: Vec<fmi3FMUState>,
    /// 8-byte slots that every getter writes into (each FMI 3.0 type fits one)
    scratch: Vec<u64>,
}

macro_rules! read_numbers {
    ($self:ident, $g:ident, $values:ident, $func:ident, $t:ty) => {{
        let f = function(&$self.binding.$func, stringify!($func))?;
        let n = $g.vrs.len();
        $self.scratch.clear();
        $self.scratch.resize(n, 0);
        let out = $self.scratch.as_mut_ptr() as *mut $t;
        // SAFETY: `ptr` is live; `out` has room for n values of $t (at most 8 bytes, alignment 8).
        let status = unsafe { f($self.ptr, $g.vrs.as_ptr(), n, out, n) };
        check(status, stringify!($func))?;
        for (i, slot) in $g.slots.iter().enumerate() {
            // SAFETY: in bounds (above); every bit pattern is a valid $t.
            $values[*slot] = unsafe { out.add(i).read() } as f64;
        }
    }};
}

macro_rules! set_one {
    ($self:ident, $func:ident, $vr:expr, $value:expr) => {{
        let f = function(&$self.binding.$func, stringify!($func))?;
        let value = $value;
        // SAFETY: `ptr` is live; one value reference and one value.
        check(
            unsafe { f($self.ptr, &$vr, 1, &value, 1) },
            stringify!($func),
        )
    }};
}

impl Instance {
    pub fn new(
        import: &Fmi3Import,
        model_identifier: &str,
        token: &str,
        instance_name: &str,
        can_get_and_set_state: bool,
    ) -> Result<Self> {
        let binding = import
            .binding(model_identifier)
            .map_err(|e| anyhow!("loading the FMU's binary: {e}"))?;
        for (present, name) in [
            (binding.fmi3FreeInstance.is_ok(), "fmi3FreeInstance"),
            (binding.fmi3DoStep.is_ok(), "fmi3DoStep"),
            (
                !can_get_and_set_state || binding.fmi3FreeFMUState.is_ok(),
                "fmi3FreeFMUState",
            ),
        ] {
            if !present {
                bail!("the FMU's binary does not export {name}");
            }
        }
        let instantiate = function(
            &binding.fmi3InstantiateCoSimulation,
            "fmi3InstantiateCoSimulation",
        )?;
        let name = CString::new(instance_name)
            .map_err(|_| anyhow!("the instance name {instance_name:?} holds a NUL"))?;
        let token = CString::new(token)
            .map_err(|_| anyhow!("the instantiationToken holds a NUL character"))?;
        let resources = import.resource_path();
        let resources = resources
            .is_dir()
            .then(|| std::path::absolute(&resources).ok())
            .flatten()
            .and_then(|p| CString::new(format!("{}/", p.display())).ok());
        // SAFETY: every string outlives the call; no intermediate variables, no callbacks but the
        // logger, which never unwinds.
        let ptr = unsafe {
            instantiate(
                name.as_ptr(),
                token.as_ptr(),
                resources.as_ref().map_or(std::ptr::null(), |r| r.as_ptr()),
                false,
                true,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                Some(log_message),
                None,
            )
        };
        if ptr.is_null() {
            bail!("instantiating the FMU: fmi3InstantiateCoSimulation returned NULL (see the FMU's log)");
        }
        Ok(Self {
            binding,
            ptr,
            saved: vec![],
            scratch: vec![],
        })
    }

    pub fn initialize(&mut self, start: f64, stop: f64) -> Result<()> {
        let enter = function(
            &self.binding.fmi3EnterInitializationMode,
            "fmi3EnterInitializationMode",
        )?;
        // SAFETY: `ptr` is live.
        check(
            unsafe { enter(self.ptr, false, 0.0, start, true, stop) },
            "fmi3EnterInitializationMode",
        )
        .map_err(|e| anyhow!("entering initialization mode: {e}"))?;
        let exit = function(
            &self.binding.fmi3ExitInitializationMode,
            "fmi3ExitInitializationMode",
        )?;
        // SAFETY: `ptr` is live.
        check(unsafe { exit(self.ptr) }, "fmi3ExitInitializationMode")
            .map_err(|e| anyhow!("exiting initialization mode (are the parameters valid?): {e}"))
    }

    pub fn read(&mut self, groups: &[Group], values: &mut [f64]) -> Result<()> {
        for g in groups {
            match g.access {
                Access::Float64 => read_numbers!(self, g, values, fmi3GetFloat64, f64),
                Access::Float32 => read_numbers!(self, g, values, fmi3GetFloat32, f32),
                Access::Int8 => read_numbers!(self, g, values, fmi3GetInt8, i8),
                Access::UInt8 => read_numbers!(self, g, values, fmi3GetUInt8, u8),
                Access::Int16 => read_numbers!(self, g, values, fmi3GetInt16, i16),
                Access::UInt16 => read_numbers!(self, g, values, fmi3GetUInt16, u16),
                Access::Int32 => read_numbers!(self, g, values, fmi3GetInt32, i32),
                Access::UInt32 => read_numbers!(self, g, values, fmi3GetUInt32, u32),
                // beyond 2^53 the f64 column rounds
                Access::Int64 => read_numbers!(self, g, values, fmi3GetInt64, i64),
                Access::UInt64 => read_numbers!(self, g, values, fmi3GetUInt64, u64),
                Access::Boolean => {
                    let f = function(&self.binding.fmi3GetBoolean, "fmi3GetBoolean")?;
                    let n = g.vrs.len();
                    self.scratch.clear();
                    self.scratch.resize(n, 0);
                    let out = self.scratch.as_mut_ptr() as *mut b::fmi3Boolean;
                    // SAFETY: `ptr` is live; room for n one-byte values.
                    check(
                        unsafe { f(self.ptr, g.vrs.as_ptr(), n, out, n) },
                        "fmi3GetBoolean",
                    )?;
                    for (i, slot) in g.slots.iter().enumerate() {
                        // read as a byte: an FMU that writes 2 must not make a Rust bool of it
                        // SAFETY: in bounds.
                        let byte = unsafe { (out as *const u8).add(i).read() };
                        values[*slot] = f64::from(u8::from(byte != 0));
                    }
                }
            }
        }
        Ok(())
    }

    pub fn set_float64s(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        let f = function(&self.binding.fmi3SetFloat64, "fmi3SetFloat64")?;
        let n = vrs.len().min(values.len());
        // SAFETY: `ptr` is live; n value references and n values.
        check(
            unsafe { f(self.ptr, vrs.as_ptr(), n, values.as_ptr(), n) },
            "fmi3SetFloat64",
        )
    }

    pub fn set_booleans(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        let f = function(&self.binding.fmi3SetBoolean, "fmi3SetBoolean")?;
        let n = vrs.len().min(values.len());
        // SAFETY: as above.
        check(
            unsafe { f(self.ptr, vrs.as_ptr(), n, values.as_ptr(), n) },
            "fmi3SetBoolean",
        )
    }

    /// Sets one numeric variable of C type `access` to `value`, refusing what does not fit.
    pub fn set_number(&mut self, access: Access, vr: u32, value: Number) -> Result<()> {
        let integer = |what: &str| -> Result<i64> {
            match value {
                Number::Integer(i) => Ok(i),
                Number::Real(x) => bail!("value reference {vr} is {what}: {x} is not an integer"),
            }
        };
        let fit = |what: &str| {
            let i = integer(what).unwrap_or_default();
            anyhow!("{i} does not fit {what} (value reference {vr})")
        };
        macro_rules! int {
            ($func:ident, $t:ty, $what:literal) => {{
                let x = <$t>::try_from(integer($what)?).map_err(|_| fit($what))?;
                set_one!(self, $func, vr, x)
            }};
        }
        match access {
            Access::Float64 => {
                let x = match value {
                    Number::Real(x) => x,
                    Number::Integer(i) => i as f64,
                };
                set_one!(self, fmi3SetFloat64, vr, x)
            }
            Access::Float32 => {
                let x = match value {
                    Number::Real(x) => x,
                    Number::Integer(i) => i as f64,
                };
                if x.is_finite() && x.abs() > f64::from(f32::MAX) {
                    bail!("{x} does not fit Float32 (value reference {vr})");
                }
                set_one!(self, fmi3SetFloat32, vr, x as f32)
            }
            Access::Int8 => int!(fmi3SetInt8, i8, "Int8"),
            Access::UInt8 => int!(fmi3SetUInt8, u8, "UInt8"),
            Access::Int16 => int!(fmi3SetInt16, i16, "Int16"),
            Access::UInt16 => int!(fmi3SetUInt16, u16, "UInt16"),
            Access::Int32 => int!(fmi3SetInt32, i32, "Int32"),
            Access::UInt32 => int!(fmi3SetUInt32, u32, "UInt32"),
            Access::Int64 => int!(fmi3SetInt64, i64, "Int64"),
            Access::UInt64 => int!(fmi3SetUInt64, u64, "UInt64"),
            Access::Boolean => bail!("value reference {vr} is Boolean, not a number"),
        }
    }

    /// fmi3DoStep; `Some(time)` when the FMU set `terminateSimulation`, the time being its
    /// `lastSuccessfulTime`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Option<f64>> {
        let f = function(&self.binding.fmi3DoStep, "fmi3DoStep")?;
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
        // noSetFMUStatePriorToCurrentPoint is false: a resumed run rolls back to a checkpoint.
        // SAFETY: `ptr` is live; the out pointers are valid for the call.
        let status = unsafe {
            f(
                self.ptr,
                t,
                h,
                false,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        check(status, "fmi3DoStep").map_err(|e| anyhow!("fmi3DoStep({t}, {h}) failed: {e}"))?;
        if terminate {
            return Ok(Some(last));
        }
        if early {
            bail!("fmi3DoStep({t}, {h}) returned early at t = {last}, which was not allowed");
        }
        Ok(None)
    }

    fn get_state_into(&mut self, state: &mut fmi3FMUState) -> Result<()> {
        let f = function(&self.binding.fmi3GetFMUState, "fmi3GetFMUState")?;
        // SAFETY: `ptr` is live; `state` is null or a state of this instance.
        check(unsafe { f(self.ptr, state) }, "fmi3GetFMUState")
            .map_err(|e| anyhow!("fmi3GetFMUState (checkpoint) failed: {e}"))
    }

    /// Saves a new state; the handle is an index into this instance's states.
    pub fn save_state(&mut self) -> Result<usize> {
        let mut state: fmi3FMUState = std::ptr::null_mut();
        self.get_state_into(&mut state)?;
        if state.is_null() {
            bail!("fmi3GetFMUState returned OK but no state");
        }
        self.saved.push(state);
        Ok(self.saved.len() - 1)
    }

    /// Overwrites saved state `index` with the current state.
    pub fn update_state(&mut self, index: usize) -> Result<()> {
        let mut state = *self
            .saved
            .get(index)
            .ok_or_else(|| anyhow!("no FMU state {index}"))?;
        self.get_state_into(&mut state)?;
        self.saved[index] = state;
        Ok(())
    }

    pub fn restore_state(&mut self, index: usize) -> Result<()> {
        let state = *self
            .saved
            .get(index)
            .ok_or_else(|| anyhow!("no FMU state {index}"))?;
        let f = function(&self.binding.fmi3SetFMUState, "fmi3SetFMUState")?;
        // SAFETY: `ptr` is live; `state` came from fmi3GetFMUState of this instance.
        check(unsafe { f(self.ptr, state) }, "fmi3SetFMUState")
            .map_err(|e| anyhow!("fmi3SetFMUState (rollback) failed: {e}"))
    }

    pub fn terminate(&mut self) {
        if let Ok(f) = function(&self.binding.fmi3Terminate, "fmi3Terminate") {
            // SAFETY: `ptr` is live.
            let _ = check(unsafe { f(self.ptr) }, "fmi3Terminate");
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if let Ok(free_state) = function(&self.binding.fmi3FreeFMUState, "fmi3FreeFMUState") {
            for mut state in std::mem::take(&mut self.saved) {
                // SAFETY: each state came from this live instance and is freed once.
                let _ = unsafe { free_state(self.ptr, &mut state) };
            }
        }
        if let Ok(free) = function(&self.binding.fmi3FreeInstance, "fmi3FreeInstance") {
            // SAFETY: `ptr` came from fmi3InstantiateCoSimulation and is freed once.
            unsafe { free(self.ptr) };
        }
    }
}
