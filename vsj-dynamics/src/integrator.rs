//! Explicit Runge-Kutta integrators over one [`OdeSystem`] trait:
//! - [`Dopri5`], Dormand-Prince 5(4) (Dormand & Prince 1980; Hairer, Norsett & Wanner, "Solving
//!   ODEs I", §II.5) with FSAL, local extrapolation and PI-free step-size control: the plant's;
//! - [`Rk4`], the classic fourth-order method at a fixed step: the controller's rollout and the
//!   ABSMC rig.
//!
//! The caller splits time at input discontinuities; inside one call the right-hand side must be
//! smooth. Discrete modes (the adjustment motors' stops) change at events: [`Events`] describes
//! them, and [`Dopri5::integrate_to_event`] ends the integration at the first one.

use thiserror::Error;

/// A first-order system `dy/dt = f(t, y)`.
pub trait OdeSystem {
    /// Writes `f(t, y)` into `dy` (`t` in s; `y` and `dy` of the system's dimension).
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]);
}

/// Event functions of a system with discrete modes, watched by [`Dopri5::integrate_to_event`]:
/// each `g_i(t, y)` is >= 0 while the system's current mode holds, and an event is the first
/// time one of them becomes negative.
pub trait Events: OdeSystem {
    /// Number of event functions.
    fn event_count(&self) -> usize;
    /// Writes the event functions at `(t, y)` into `g` (of length [`Self::event_count`]).
    fn event_functions(&mut self, t: f64, y: &[f64], g: &mut [f64]);
}

/// An event located by [`Dopri5::integrate_to_event`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    /// Its time, s: to within [`EVENT_TIME_TOLERANCE`] (relative to max(1, |t|)), on the side
    /// where the event function is already negative.
    pub t: f64,
    /// Which event function fired.
    pub index: usize,
}

/// Relative width (to max(1, |t|)) to which an event's time is bracketed.
pub const EVENT_TIME_TOLERANCE: f64 = 1e-14;

/// Step-size control settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Relative error tolerance per step (of each component's largest magnitude so far).
    pub rtol: f64,
    /// Absolute error tolerance per step, in each component's unit.
    pub atol: f64,
    /// s
    pub max_step: f64,
}

/// Work done by one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IntegrationStats {
    /// Steps accepted.
    pub accepted: u64,
    /// Steps rejected by the error control (and retried smaller).
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub evaluations: u64,
}

impl std::ops::AddAssign for IntegrationStats {
    fn add_assign(&mut self, o: Self) {
        self.accepted += o.accepted;
        self.rejected += o.rejected;
        self.evaluations += o.evaluations;
    }
}

/// Why an integration stopped before its end; the state is then not to be used.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum IntegrationError {
    /// The state handed in, or reached, holds NaN or infinity.
    #[error("the state became non-finite at t = {t}")]
    NonFinite {
        /// Time reached, s.
        t: f64,
    },
    /// The error control asked for a step below the time resolution.
    #[error("step size underflow at t = {t} (h = {h:e})")]
    StepUnderflow {
        /// Time reached, s.
        t: f64,
        /// The step asked for, s.
        h: f64,
    },
    /// [`MAX_ATTEMPTS`] step attempts did not reach the end.
    #[error(
        "more than {} substeps needed: stopped at t = {t} of {t1}",
        MAX_ATTEMPTS
    )]
    TooManySteps {
        /// Time reached, s.
        t: f64,
        /// Time asked for, s.
        t1: f64,
    },
    /// More events than a step may hold: modes switching without end (chattering).
    #[error("more than {limit} events within one step, at t = {t}")]
    TooManyEvents {
        /// Time reached, s.
        t: f64,
        /// The limit.
        limit: usize,
    },
}

/// Most step attempts (accepted and rejected) in one `integrate` call: Hairer's NMAX of
/// DOPRI5, whose default this is. It bounds the work of a call whatever its span and
/// tolerances (without it, a span of 1e300 s at a 0.01 s max step never returns).
#[cfg(not(fuzzing))]
pub const MAX_ATTEMPTS: u64 = 100_000;
/// Under cargo-fuzz (which sets `cfg(fuzzing)`) the same limit is smaller, so that an input that
/// reaches it costs milliseconds and not seconds of instrumented code.
#[cfg(fuzzing)]
pub const MAX_ATTEMPTS: u64 = 2_000;

// Butcher tableau of DOPRI5.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// dense output (Hairer's CONTD5): the fourth-order continuous extension
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;
// error coefficients: b - b* of the embedded 4th-order solution
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// The stage nodes c_i, exposed for the order-condition test.
pub const NODES: [f64; 7] = [0.0, C2, C3, C4, C5, 1.0, 1.0];
/// The 5th-order weights b_i.
pub const WEIGHTS: [f64; 7] = [B1, 0.0, B3, B4, B5, B6, 0.0];
/// The embedded error weights b_i - b*_i.
pub const ERROR_WEIGHTS: [f64; 7] = [E1, 0.0, E3, E4, E5, E6, E7];
/// Rows of the stage matrix a_ij.
pub const STAGES: [[f64; 6]; 7] = [
    [0.0; 6],
    [A21, 0.0, 0.0, 0.0, 0.0, 0.0],
    [A31, A32, 0.0, 0.0, 0.0, 0.0],
    [A41, A42, A43, 0.0, 0.0, 0.0],
    [A51, A52, A53, A54, 0.0, 0.0],
    [A61, A62, A63, A64, A65, 0.0],
    [B1, 0.0, B3, B4, B5, B6],
];

/// DOPRI5 with its stage buffers; keep one per system to avoid allocation.
#[derive(Clone, Debug)]
pub struct Dopri5 {
    k: [Vec<f64>; 7],
    stage: Vec<f64>,
    y_new: Vec<f64>,
    /// the state at the start of the last accepted step (for the dense output)
    y_old: Vec<f64>,
    /// event functions at the start and end of a step, and at a trial point
    g_old: Vec<f64>,
    g_new: Vec<f64>,
    g_trial: Vec<f64>,
    /// step size the controller proposes next, s (0 = not yet chosen)
    pub next_step: f64,
    /// largest |y_i| seen so far: the error scale is relative to each component's magnitude
    /// over the run, not to its momentary value, so zero crossings do not force tiny steps
    pub magnitude: Vec<f64>,
}

impl Dopri5 {
    /// Buffers for a system of dimension `dim`; the first step will be `max_step`.
    pub fn new(dim: usize) -> Self {
        Self {
            k: std::array::from_fn(|_| vec![0.0; dim]),
            stage: vec![0.0; dim],
            y_new: vec![0.0; dim],
            y_old: vec![0.0; dim],
            g_old: Vec::new(),
            g_new: Vec::new(),
            g_trial: Vec::new(),
            next_step: 0.0,
            magnitude: vec![0.0; dim],
        }
    }

    /// One DOPRI5 step of size `h` from `(t, y)` (with `k[0] = f(t, y)` already set) into
    /// `y_new`, filling `k[6] = f(t + h, y_new)`. Returns the scaled RMS error estimate.
    fn attempt<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        y: &[f64],
        h: f64,
        tol: Option<&Tolerance>,
    ) -> f64 {
        for (s, row) in STAGES.iter().enumerate().skip(1) {
            for (i, (stage, y_i)) in self.stage.iter_mut().zip(y).enumerate() {
                let mut acc = 0.0;
                for (k_j, a) in self.k.iter().zip(row).take(s) {
                    acc += a * k_j[i];
                }
                *stage = y_i + h * acc;
            }
            let (_, rest) = self.k.split_at_mut(s);
            let t_stage = t + NODES[s] * h;
            if s < 6 {
                sys.rhs(t_stage, &self.stage, &mut rest[0]);
            } else {
                self.y_new.copy_from_slice(&self.stage);
                sys.rhs(t_stage, &self.y_new, &mut rest[0]);
            }
        }
        let Some(tol) = tol else { return 0.0 };
        let mut sum = 0.0;
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        for (i, (y_i, y_new_i)) in y.iter().zip(&self.y_new).enumerate() {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let scale = tol.atol + tol.rtol * y_i.abs().max(y_new_i.abs()).max(self.magnitude[i]);
            sum += (e / scale) * (e / scale);
        }
        (sum / y.len() as f64).sqrt()
    }

    /// Integrates `y` from `t0` to `t1` adaptively, landing exactly on `t1`.
    pub fn integrate<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        y: &mut [f64],
        t0: f64,
        t1: f64,
        tol: &Tolerance,
    ) -> Result<IntegrationStats, IntegrationError> {
        let mut stats = IntegrationStats::default();
        let mut t = t0;
        if t1 <= t0 {
            return Ok(stats);
        }
        if !y.iter().all(|v| v.is_finite()) {
            return Err(IntegrationError::NonFinite { t });
        }
        sys.rhs(t, y, &mut self.k[0]);
        stats.evaluations += 1;
        let mut h = if self.next_step > 0.0 {
            self.next_step
        } else {
            tol.max_step
        };
        let mut rejected_last = false;
        loop {
            h = h.min(tol.max_step);
            let remaining = t1 - t;
            let last = h >= remaining * (1.0 - 1e-12);
            if last {
                h = remaining;
            }
            if h <= 1e-14 * t.abs().max(1.0) {
                return Err(IntegrationError::StepUnderflow { t, h });
            }
            if stats.accepted + stats.rejected >= MAX_ATTEMPTS {
                return Err(IntegrationError::TooManySteps { t, t1 });
            }
            let err = self.attempt(sys, t, y, h, Some(tol));
            stats.evaluations += 6;
            if !err.is_finite() {
                // Overflow in a step far too large: shrink hard; underflow ends it.
                h *= 0.1;
                stats.rejected += 1;
                rejected_last = true;
                continue;
            }
            if err <= 1.0 {
                stats.accepted += 1;
                y.copy_from_slice(&self.y_new);
                for (m, v) in self.magnitude.iter_mut().zip(y.iter()) {
                    *m = m.max(v.abs());
                }
                t = if last { t1 } else { t + h };
                let mut factor = if err == 0.0 {
                    5.0
                } else {
                    (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
                };
                if rejected_last {
                    factor = factor.min(1.0);
                }
                rejected_last = false;
                let proposal = (h * factor).min(tol.max_step);
                // Keep the unclipped proposal when the last step was clipped to t1.
                if !last || proposal > self.next_step {
                    self.next_step = proposal;
                }
                if last {
                    return Ok(stats);
                }
                h = proposal;
                let (first, rest) = self.k.split_at_mut(1);
                first[0].copy_from_slice(&rest[5]); // FSAL
            } else {
                stats.rejected += 1;
                rejected_last = true;
                h *= (0.9 * err.powf(-0.2)).clamp(0.2, 1.0);
            }
        }
    }

    /// The dense output of the last step, from `(t, y_old)` over `h`, at `t + theta h` (theta in
    /// [0, 1]) into `out`: Hairer's fourth-order continuous extension of DOPRI5.
    fn dense(&self, h: f64, theta: f64, out: &mut [f64]) {
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        let eta = 1.0 - theta;
        for (i, o) in out.iter_mut().enumerate() {
            let (y0, y1) = (self.y_old[i], self.y_new[i]);
            let r2 = y1 - y0;
            let r3 = h * k1[i] - r2;
            let r4 = r2 - h * k7[i] - r3;
            let r5 =
                h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
            *o = y0 + theta * (r2 + eta * (r3 + theta * (r4 + eta * r5)));
        }
    }

    /// The earliest event of the last step (from `(t, y_old)` over `h`, with the event functions
    /// `g_old` at its start and `g_new` at its end): for each function that became negative, its
    /// crossing is bracketed on the dense output by the Illinois method. Returns the fraction of
    /// the step and the function; leaves the state there in `stage`.
    fn locate<S: Events>(&mut self, sys: &mut S, t: f64, h: f64) -> (f64, usize) {
        let mut best: Option<(f64, usize)> = None;
        let width = EVENT_TIME_TOLERANCE * t.abs().max(1.0) / h;
        let mut y_trial = std::mem::take(&mut self.stage);
        for index in 0..self.g_new.len() {
            if self.g_new[index] >= 0.0 {
                continue;
            }
            let (mut a, mut b) = (0.0, best.map_or(1.0, |(theta, _)| theta));
            let (mut ga, mut gb) = (self.g_old[index].max(0.0), {
                self.dense(h, b, &mut y_trial);
                sys.event_functions(t + b * h, &y_trial, &mut self.g_trial);
                self.g_trial[index]
            });
            if gb >= 0.0 {
                continue; // crosses only after an earlier event
            }
            let mut side = 0i8;
            for _ in 0..200 {
                if b - a <= width {
                    break;
                }
                let secant = b - gb * (b - a) / (gb - ga);
                let c = if secant > a && secant < b {
                    secant
                } else {
                    0.5 * (a + b)
                };
                self.dense(h, c, &mut y_trial);
                sys.event_functions(t + c * h, &y_trial, &mut self.g_trial);
                let gc = self.g_trial[index];
                if gc < 0.0 {
                    (b, gb) = (c, gc);
                    if side == -1 {
                        ga *= 0.5; // Illinois: the retained end's value halved
                    }
                    side = -1;
                } else {
                    (a, ga) = (c, gc);
                    if side == 1 {
                        gb *= 0.5;
                    }
                    side = 1;
                }
            }
            if best.is_none_or(|(theta, _)| b < theta) {
                best = Some((b, index));
            }
        }
        let (theta, index) = best.expect("an event function became negative");
        self.dense(h, theta, &mut y_trial);
        self.stage = y_trial;
        (theta, index)
    }

    /// Integrates `y` from `t0` towards `t1` adaptively, like [`Self::integrate`], and stops at
    /// the first event of `sys` (the first time one of its event functions becomes negative),
    /// located on the dense output of the step that crossed it. Returns the work done and the
    /// event, with `y` the state at the event's time; or no event, with `y` at `t1`.
    ///
    /// The event functions must be >= 0 at the start; a negative one is an event at `t0`.
    pub fn integrate_to_event<S: Events>(
        &mut self,
        sys: &mut S,
        y: &mut [f64],
        t0: f64,
        t1: f64,
        tol: &Tolerance,
    ) -> Result<(IntegrationStats, Option<Event>), IntegrationError> {
        let mut stats = IntegrationStats::default();
        let mut t = t0;
        if t1 <= t0 {
            return Ok((stats, None));
        }
        if !y.iter().all(|v| v.is_finite()) {
            return Err(IntegrationError::NonFinite { t });
        }
        let count = sys.event_count();
        for g in [&mut self.g_old, &mut self.g_new, &mut self.g_trial] {
            g.resize(count, 0.0);
        }
        sys.event_functions(t, y, &mut self.g_old);
        if let Some(index) = self.g_old.iter().position(|g| *g < 0.0) {
            return Ok((stats, Some(Event { t, index })));
        }
        sys.rhs(t, y, &mut self.k[0]);
        stats.evaluations += 1;
        let mut h = if self.next_step > 0.0 {
            self.next_step
        } else {
            tol.max_step
        };
        let mut rejected_last = false;
        loop {
            h = h.min(tol.max_step);
            let remaining = t1 - t;
            let last = h >= remaining * (1.0 - 1e-12);
            if last {
                h = remaining;
            }
            if h <= 1e-14 * t.abs().max(1.0) {
                return Err(IntegrationError::StepUnderflow { t, h });
            }
            if stats.accepted + stats.rejected >= MAX_ATTEMPTS {
                return Err(IntegrationError::TooManySteps { t, t1 });
            }
            let err = self.attempt(sys, t, y, h, Some(tol));
            stats.evaluations += 6;
            if !err.is_finite() {
                h *= 0.1;
                stats.rejected += 1;
                rejected_last = true;
                continue;
            }
            if err > 1.0 {
                stats.rejected += 1;
                rejected_last = true;
                h *= (0.9 * err.powf(-0.2)).clamp(0.2, 1.0);
                continue;
            }
            stats.accepted += 1;
            self.y_old.copy_from_slice(y);
            y.copy_from_slice(&self.y_new);
            for (m, v) in self.magnitude.iter_mut().zip(y.iter()) {
                *m = m.max(v.abs());
            }
            let t_end = if last { t1 } else { t + h };
            let mut factor = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            if rejected_last {
                factor = factor.min(1.0);
            }
            rejected_last = false;
            let proposal = (h * factor).min(tol.max_step);
            if !last || proposal > self.next_step {
                self.next_step = proposal;
            }
            let mut g_new = std::mem::take(&mut self.g_new);
            sys.event_functions(t_end, y, &mut g_new);
            self.g_new = g_new;
            if self.g_new.iter().any(|g| *g < 0.0) {
                let (theta, index) = self.locate(sys, t, h);
                let t_event = if theta >= 1.0 { t_end } else { t + theta * h };
                y.copy_from_slice(&self.stage);
                return Ok((stats, Some(Event { t: t_event, index })));
            }
            if last {
                return Ok((stats, None));
            }
            t = t_end;
            std::mem::swap(&mut self.g_old, &mut self.g_new);
            h = proposal;
            let (first, rest) = self.k.split_at_mut(1);
            first[0].copy_from_slice(&rest[5]); // FSAL
        }
    }

    /// Integrates with `steps` equal steps and no error control (for convergence studies).
    pub fn integrate_fixed<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        y: &mut [f64],
        t0: f64,
        t1: f64,
        steps: usize,
    ) -> IntegrationStats {
        let h = (t1 - t0) / steps as f64;
        for j in 0..steps {
            let t = t0 + j as f64 * h;
            sys.rhs(t, y, &mut self.k[0]);
            self.attempt(sys, t, y, h, None);
            y.copy_from_slice(&self.y_new);
        }
        IntegrationStats {
            accepted: steps as u64,
            rejected: 0,
            evaluations: 7 * steps as u64,
        }
    }
}

/// The classic fourth-order Runge-Kutta method at a fixed step, with its stage buffers; keep one
/// per system to avoid allocation. It locates no events: a user with modes applies its mode rule
/// between steps.
#[derive(Clone, Debug)]
pub struct Rk4 {
    k: [Vec<f64>; 4],
    stage: Vec<f64>,
}

impl Rk4 {
    /// Buffers for a system of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Self {
            k: std::array::from_fn(|_| vec![0.0; dim]),
            stage: vec![0.0; dim],
        }
    }

    /// One step of size `h` (s) from `(t, y)`, in place:
    /// `y + h/6 (k1 + 2 k2 + 2 k3 + k4)` with the stages at `t`, `t + h/2`, `t + h/2` and `t + h`.
    pub fn step<S: OdeSystem>(&mut self, sys: &mut S, t: f64, y: &mut [f64], h: f64) {
        let Self { k, stage } = self;
        sys.rhs(t, y, &mut k[0]);
        for ((st, &y_i), &k_i) in stage.iter_mut().zip(y.iter()).zip(&k[0]) {
            *st = y_i + 0.5 * h * k_i;
        }
        sys.rhs(t + 0.5 * h, stage, &mut k[1]);
        for ((st, &y_i), &k_i) in stage.iter_mut().zip(y.iter()).zip(&k[1]) {
            *st = y_i + 0.5 * h * k_i;
        }
        sys.rhs(t + 0.5 * h, stage, &mut k[2]);
        for ((st, &y_i), &k_i) in stage.iter_mut().zip(y.iter()).zip(&k[2]) {
            *st = y_i + h * k_i;
        }
        sys.rhs(t + h, stage, &mut k[3]);
        let [k1, k2, k3, k4] = &*k;
        for (j, y_j) in y.iter_mut().enumerate() {
            *y_j += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }

    /// Integrates `y` from `t0` to `t1` (s) in `steps` equal steps.
    pub fn integrate<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        y: &mut [f64],
        t0: f64,
        t1: f64,
        steps: usize,
    ) -> IntegrationStats {
        let h = (t1 - t0) / steps as f64;
        for j in 0..steps {
            self.step(sys, t0 + j as f64 * h, y, h);
        }
        IntegrationStats {
            accepted: steps as u64,
            rejected: 0,
            evaluations: 4 * steps as u64,
        }
    }
}

#[cfg(test)]
#[path = "integrator_tests.rs"]
mod tests;
