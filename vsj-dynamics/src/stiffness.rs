//! The AwAS-II-class lever stiffness mechanism: a spring at the lever end, a pivot moved by a
//! ball screw that the adjustment motor turns (SPEC.md §1, "Stiffness mechanism").

use crate::params::VsjParams;
use std::f64::consts::TAU;

/// Stiffness map of one joint: pivot distance r(theta_r), k(r) = K0 (r / (L - r))^2 with
/// K0 = 2 k_s L^2, and hard stops at k_min (theta_r = 0) and k_max.
#[derive(Clone, Debug, PartialEq)]
pub struct StiffnessMap {
    k0: f64,
    l: f64,
    lead: f64,
    r_min: f64,
    k_min: f64,
    k_max: f64,
    theta_r_max: f64,
}

impl StiffnessMap {
    /// The map of the mechanism `p`: K0, the pivot range and the upper stop follow from it.
    pub fn new(p: &VsjParams) -> Self {
        let k0 = 2.0 * p.ks * p.l * p.l;
        let pivot_for = |k: f64| {
            let rho = (k / k0).sqrt();
            rho * p.l / (1.0 + rho)
        };
        let r_min = pivot_for(p.k_min);
        let r_max = pivot_for(p.k_max);
        Self {
            k0,
            l: p.l,
            lead: p.lead,
            r_min,
            k_min: p.k_min,
            k_max: p.k_max,
            theta_r_max: TAU * (r_max - r_min) / p.lead,
        }
    }

    /// Pivot distance r, m.
    pub fn pivot(&self, theta_r: f64) -> f64 {
        self.r_min + self.lead * theta_r / TAU
    }

    /// k(theta_r), N m/rad. Defined smoothly beyond the stops, so that an integrator stage that
    /// overshoots a stop still sees a continuous map.
    pub fn stiffness(&self, theta_r: f64) -> f64 {
        let r = self.pivot(theta_r);
        let ratio = r / (self.l - r);
        self.k0 * ratio * ratio
    }

    /// dk/dtheta_r, N m/rad^2.
    pub fn dk_dtheta(&self, theta_r: f64) -> f64 {
        let r = self.pivot(theta_r);
        let d = self.l - r;
        2.0 * self.k0 * r * self.l / (d * d * d) * self.lead / TAU
    }

    /// (k, dk/dtheta_r) together, sharing the pivot computation.
    pub fn stiffness_and_slope(&self, theta_r: f64) -> (f64, f64) {
        let r = self.pivot(theta_r);
        let d = self.l - r;
        let ratio = r / d;
        (
            self.k0 * ratio * ratio,
            2.0 * self.k0 * ratio * self.l / (d * d) * self.lead / TAU,
        )
    }

    /// Inverse map theta_r(k), rad. `k` is clamped into [k_min, k_max] first.
    pub fn theta_for_stiffness(&self, k: f64) -> f64 {
        let rho = (self.clamp(k) / self.k0).sqrt();
        let r = rho * self.l / (1.0 + rho);
        (TAU * (r - self.r_min) / self.lead).clamp(0.0, self.theta_r_max)
    }

    /// Resistance torque on the adjustment motor, tau_R = dV/dtheta_r = 0.5 s^2 dk/dtheta_r, N m.
    pub fn resistance_torque(&self, theta_r: f64, deflection: f64) -> f64 {
        0.5 * deflection * deflection * self.dk_dtheta(theta_r)
    }

    /// `k` (N m/rad) clamped into [k_min, k_max].
    pub fn clamp(&self, k: f64) -> f64 {
        k.clamp(self.k_min, self.k_max)
    }

    /// The lower stop's stiffness, N m/rad.
    pub fn k_min(&self) -> f64 {
        self.k_min
    }

    /// The upper stop's stiffness, N m/rad.
    pub fn k_max(&self) -> f64 {
        self.k_max
    }

    /// The upper stop's motor angle (the lower stop is 0), rad.
    pub fn theta_r_max(&self) -> f64 {
        self.theta_r_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn map() -> StiffnessMap {
        StiffnessMap::new(&Params::default().vsj)
    }

    #[test]
    fn stops_are_k_min_and_k_max() {
        let m = map();
        assert!((m.stiffness(0.0) - 500.0).abs() < 1e-9);
        assert!((m.stiffness(m.theta_r_max()) - 3000.0).abs() < 1e-9);
        // SPEC: theta_r spans about 0 .. 27.6 rad
        assert!((m.theta_r_max() - 27.6).abs() < 0.05, "{}", m.theta_r_max());
    }

    #[test]
    fn inverse_round_trips() {
        let m = map();
        for i in 0..=100 {
            let k = 500.0 + 25.0 * i as f64;
            let back = m.stiffness(m.theta_for_stiffness(k));
            assert!((back - k).abs() < 1e-9 * k, "{k} -> {back}");
        }
    }

    #[test]
    fn slope_matches_central_difference() {
        let m = map();
        for i in 0..20 {
            let th = 0.5 + 1.3 * i as f64;
            let h = 1e-5;
            let fd = (m.stiffness(th + h) - m.stiffness(th - h)) / (2.0 * h);
            let (k, dk) = m.stiffness_and_slope(th);
            assert_eq!(k, m.stiffness(th));
            assert!((dk - fd).abs() < 1e-6 * dk.abs(), "{dk} vs {fd}");
            assert!((m.dk_dtheta(th) - dk).abs() < 1e-9 * dk);
        }
    }

    #[test]
    fn resistance_is_the_derivative_of_spring_energy() {
        let m = map();
        let s = 0.013;
        let energy = |th: f64| 0.5 * m.stiffness(th) * s * s;
        let th = 11.0;
        let h = 1e-5;
        let fd = (energy(th + h) - energy(th - h)) / (2.0 * h);
        assert!((m.resistance_torque(th, s) - fd).abs() < 1e-7 * fd);
        assert!(
            m.resistance_torque(th, s) > 0.0,
            "tau_R pushes toward lower stiffness"
        );
    }
}
