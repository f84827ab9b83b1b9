//! Floating-base planar forward kinematics: body COMs, joint points, the tip, joint axes
//! (motion subspaces) and the tip Jacobian.
//!
//! Generalised coordinates `x = (x0, y0, theta0, q1..qn)`; link i's absolute angle is
//! `phi_i = theta0 + q1 + ... + qi` (the paper's eqs. 1-3 in the plane).

use crate::model::{Model, Workspace};
use crate::planar::{Motion, Point, Vector};

/// Index of the body that coordinate `c` moves last: the base for (x0, y0, theta0), link i for q_i.
pub fn body_of_coordinate(c: usize) -> usize {
    c.saturating_sub(2)
}

/// Fills `ws.phi`, `ws.com`, `ws.joint`, `ws.tip` and `ws.axes` for the positions `x`.
pub fn forward_kinematics(model: &Model, x: &[f64], ws: &mut Workspace) {
    let n = model.n();
    let (x0, y0, theta0) = (x[0], x[1], x[2]);
    let (s0, c0) = theta0.sin_cos();
    let base = Point::new(x0, y0);
    ws.phi[0] = theta0;
    ws.com[0] = base;
    let mut joint = base + Vector::new(c0, s0) * model.base.l0;
    ws.axes[0] = Motion::new(0.0, 1.0, 0.0);
    ws.axes[1] = Motion::new(0.0, 0.0, 1.0);
    ws.axes[2] = Motion::revolute_axis(&base);
    let mut phi = theta0;
    for i in 0..n {
        phi += x[3 + i];
        let (s, c) = phi.sin_cos();
        let along = Vector::new(c, s);
        let link = &model.links[i];
        ws.phi[i + 1] = phi;
        ws.joint[i] = joint;
        ws.axes[3 + i] = Motion::revolute_axis(&joint);
        let com = joint + along * link.a;
        ws.com[i + 1] = com;
        joint = com + along * link.b;
    }
    ws.tip = joint;
}

/// Tip Jacobian `J_e` (2 x (3+n), row-major): `v_tip = J_e xd`. Needs `forward_kinematics` first.
pub fn tip_jacobian(ws: &Workspace, out: &mut [f64]) {
    let nq = ws.axes.len();
    for (c, axis) in ws.axes.iter().enumerate() {
        let v = axis.point_velocity(&ws.tip);
        out[c] = v.x;
        out[nq + c] = v.y;
    }
}

/// Spatial velocity of every body (`ws.velocity`) for the coordinate rates `xd`.
pub fn body_velocities(ws: &mut Workspace, xd: &[f64]) {
    let mut v = Motion::default();
    for (c, axis) in ws.axes.iter().enumerate() {
        v = v + *axis * xd[c];
        if c >= 2 {
            ws.velocity[body_of_coordinate(c)] = v;
        }
    }
}
