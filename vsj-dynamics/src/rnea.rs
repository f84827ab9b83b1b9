//! Recursive Newton-Euler algorithm (Featherstone, RBDA §5.3) for the floating planar chain, used
//! with zero accelerations to give the bias forces `c(x, xd)` (no gravity in orbit).

use crate::kinematics::body_of_coordinate;
use crate::model::{Model, Workspace};
use crate::planar::{Force, Motion};

/// Fills `ws.velocity` and `ws.bias` with `c(x, xd)` such that `M xdd + c = Q`.
/// Needs `forward_kinematics` and `crba` (for the body inertias) first.
pub fn rnea_bias(model: &Model, ws: &mut Workspace, xd: &[f64]) {
    let n = model.n();
    // Forward pass along the coordinate chain x0 -> y0 -> theta0 -> q1 -> ... -> qn.
    let mut v = Motion::default();
    let mut a = Motion::default();
    for (c, axis) in ws.axes.iter().enumerate() {
        // the axis is fixed in its predecessor, so dS/dt = v_pred x S
        a = a + v.cross_motion(axis) * xd[c];
        v = v + *axis * xd[c];
        if c >= 2 {
            let j = body_of_coordinate(c);
            ws.velocity[j] = v;
            ws.acceleration[j] = a;
        }
    }
    // Body forces, then their sums from the tip inwards.
    let mut total = Force::default();
    for j in (0..=n).rev() {
        let inertia = ws.body_inertia[j];
        let vj = ws.velocity[j];
        total += inertia * ws.acceleration[j] + vj.cross_force(&(inertia * vj));
        ws.subtree_force[j] = total;
    }
    for (c, axis) in ws.axes.iter().enumerate() {
        ws.bias[c] = axis.dot(&ws.subtree_force[body_of_coordinate(c)]);
    }
}
