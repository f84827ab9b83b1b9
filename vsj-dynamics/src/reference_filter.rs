//! The reference prefilter of the stiffness-adjustment motor: a critically damped third-order
//! filter that turns a step target `theta_r,desired` into a smooth reference `theta_rd` with
//! consistent first and second derivatives, the `theta_rd`, `thd_rd`, `thdd_rd` of the paper's
//! eqs. (37)-(45).
//!
//! It is here, beside the motor model, because two crates need the same one: the controller's
//! ABSMC tracks it, and the master rebuilds it from a recorded trajectory (the desired angles and
//! the first measured angle) to report ABSMC's error against its own reference (fig. 9). It is a
//! signal model: it decides nothing.

/// The default natural frequency of the prefilter, rad/s (ABSMC's `reference_bandwidth`).
pub const DEFAULT_BANDWIDTH: f64 = 4.0;

/// The reference `theta_rd` and its derivatives at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reference {
    /// rad
    pub theta: f64,
    /// rad/s
    pub rate: f64,
    /// rad/s^2
    pub accel: f64,
}

/// Critically damped third-order prefilter `theta_rd''' = -3 w theta_rd'' - 3 w^2 theta_rd' - w^3 (theta_rd - target)`
/// (a triple pole at `-w`), integrated exactly over each step with the target held.
///
/// Why third order: a step in the target then gives a reference whose acceleration starts at zero and stays
/// continuous, so the feedforward `J^ thdd_des` of the control law has no jump. For a step of size `D` the peak
/// rate is `2 e^-2 w D = 0.271 w D` (at `t = 2/w`) and the peak acceleration `0.231 w^2 D` (at `t = 0.586/w`);
/// with the default `w = 4 rad/s` and the full 27.6 rad range that is 30 rad/s and 102 rad/s^2. There is no
/// overshoot: the reference is monotone for a step from rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceFilter {
    omega: f64,
    state: Reference,
}

impl ReferenceFilter {
    /// A filter of natural frequency `omega` (rad/s) at rest at `theta` (rad).
    pub fn new(omega: f64, theta: f64) -> Self {
        Self {
            omega,
            state: Reference {
                theta,
                rate: 0.0,
                accel: 0.0,
            },
        }
    }

    /// Puts the filter at rest at `theta`.
    pub fn reset(&mut self, theta: f64) {
        self.state = Reference {
            theta,
            rate: 0.0,
            accel: 0.0,
        };
    }

    /// The current reference.
    pub fn reference(&self) -> Reference {
        self.state
    }

    /// Advances the filter by `dt` (s) towards `target` (rad), exactly, and returns the new reference.
    pub fn advance(&mut self, dt: f64, target: f64) -> Reference {
        let w = self.omega;
        // z = theta_rd - target solves z(t) = e^{-w t} (c0 + c1 t + c2 t^2) for a triple pole.
        let z0 = self.state.theta - target;
        let (v0, a0) = (self.state.rate, self.state.accel);
        let c0 = z0;
        let c1 = v0 + w * c0;
        let c2 = 0.5 * (a0 - w * w * c0 + 2.0 * w * c1);
        let decay = (-w * dt).exp();
        let p = c0 + c1 * dt + c2 * dt * dt;
        let dp = c1 + 2.0 * c2 * dt;
        let ddp = 2.0 * c2;
        self.state = Reference {
            theta: target + decay * p,
            rate: decay * (dp - w * p),
            accel: decay * (ddp - 2.0 * w * dp + w * w * p),
        };
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact step must satisfy the filter's ODE: compare with a fine RK4 integration of the same ODE.
    #[test]
    fn reference_filter_matches_its_ode_and_is_consistent() {
        let w = 4.0;
        let target = 10.0;
        let mut filter = ReferenceFilter::new(w, 2.0);
        let mut x = [2.0, 0.0, 0.0];
        let f = |x: [f64; 3]| {
            [
                x[1],
                x[2],
                -3.0 * w * x[2] - 3.0 * w * w * x[1] - w * w * w * (x[0] - target),
            ]
        };
        let h = 1e-4;
        for _ in 0..100 {
            let r = filter.advance(0.01, target);
            for _ in 0..100 {
                let k1 = f(x);
                let k2 = f(std::array::from_fn(|i| x[i] + 0.5 * h * k1[i]));
                let k3 = f(std::array::from_fn(|i| x[i] + 0.5 * h * k2[i]));
                let k4 = f(std::array::from_fn(|i| x[i] + h * k3[i]));
                x = std::array::from_fn(|i| {
                    x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                });
            }
            assert!((r.theta - x[0]).abs() < 1e-9, "{} vs {}", r.theta, x[0]);
            assert!((r.rate - x[1]).abs() < 1e-8);
            assert!((r.accel - x[2]).abs() < 1e-7);
            assert!(r.theta <= target + 1e-12, "no overshoot");
        }
        // After 10 s (w t = 40) the reference has settled on the target.
        for _ in 0..900 {
            filter.advance(0.01, target);
        }
        assert!((filter.reference().theta - target).abs() < 1e-9 * target);
        // Peak rate 0.271 w D for a step from rest.
        let mut filter = ReferenceFilter::new(w, 0.0);
        let peak = (0..1000)
            .map(|_| filter.advance(0.001, 1.0).rate)
            .fold(0.0, f64::max);
        assert!((peak - 2.0 * (-2.0f64).exp() * w).abs() < 1e-3, "{peak}");
    }
}
