//! What the adjustment motor can reach within a horizon under its acceleration and speed bounds,
//! in angle and in stiffness: the bounds of the motor-mode search.

use vsj_dynamics::StiffnessMap;

/// Largest displacement in the + direction within `horizon` (s) from rate `v0` (rad/s) under `|thdd| <= accel`
/// (rad/s^2) and `|thd| <= v_max` (rad/s): accelerate at `accel` until `v_max`, then cruise.
pub fn reachable_displacement(v0: f64, accel: f64, v_max: f64, horizon: f64) -> f64 {
    let v0 = v0.clamp(-v_max, v_max);
    let t_cruise = (v_max - v0) / accel;
    if t_cruise >= horizon {
        v0 * horizon + 0.5 * accel * horizon * horizon
    } else {
        v0 * t_cruise + 0.5 * accel * t_cruise * t_cruise + v_max * (horizon - t_cruise)
    }
}

/// The stiffness interval `(lo, hi)`, N m/rad, reachable within `horizon` (s) from adjustment-motor angle
/// `theta_r` (rad) and rate `theta_r_dot` (rad/s) under the acceleration and speed bounds: the reachable angle
/// interval, clipped to the stops `[0, theta_r_max]`, mapped through `k(theta_r)` and clipped to
/// `[k_min, k_max]`. The result always has `lo < hi`: an interval narrower than 1e-6 (k_max - k_min) (e.g. on a
/// stop with the motor pushing into it) is widened minimally about its middle, inside `[k_min, k_max]`.
pub fn reachable_stiffness(
    map: &StiffnessMap,
    theta_r: f64,
    theta_r_dot: f64,
    accel: f64,
    v_max: f64,
    horizon: f64,
) -> (f64, f64) {
    let top = map.theta_r_max();
    let up = (theta_r + reachable_displacement(theta_r_dot, accel, v_max, horizon)).clamp(0.0, top);
    let down =
        (theta_r - reachable_displacement(-theta_r_dot, accel, v_max, horizon)).clamp(0.0, top);
    let (k_min, k_max) = (map.k_min(), map.k_max());
    let mut lo = map.stiffness(down.min(up)).clamp(k_min, k_max);
    let mut hi = map.stiffness(up.max(down)).clamp(k_min, k_max);
    let min_width = 1e-6 * (k_max - k_min);
    if hi - lo < min_width {
        let mid = 0.5 * (lo + hi);
        lo = mid - 0.5 * min_width;
        hi = mid + 0.5 * min_width;
        if lo < k_min {
            hi += k_min - lo;
            lo = k_min;
        }
        if hi > k_max {
            lo -= hi - k_max;
            hi = k_max;
        }
    }
    (lo, hi)
}
