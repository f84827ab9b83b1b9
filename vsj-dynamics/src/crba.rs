//! Composite-rigid-body algorithm (Featherstone, RBDA §6.2) for the floating planar chain.
//!
//! With every quantity in the inertial frame, the composite inertia of bodies j..n is a plain sum,
//! and `M[c][d] = S_c . (I^c_{body(max(c, d))} S_d)`.

use crate::kinematics::body_of_coordinate;
use crate::model::{Model, Workspace};
use crate::planar::Inertia;

/// Fills `ws.mass_matrix` ((3+n) x (3+n), both triangles) and `ws.body_inertia`/`ws.composite`.
/// Needs `forward_kinematics` first.
pub fn crba(model: &Model, ws: &mut Workspace) {
    let n = model.n();
    let nq = n + 3;
    debug_assert_eq!(ws.mass_matrix.shape(), (nq, nq));
    for j in 0..=n {
        ws.body_inertia[j] = Inertia::body(model.body_mass[j], model.body_inertia[j], &ws.com[j]);
    }
    ws.composite[n] = ws.body_inertia[n];
    for j in (0..n).rev() {
        ws.composite[j] = ws.body_inertia[j] + ws.composite[j + 1];
    }
    for d in 0..nq {
        let f = ws.composite[body_of_coordinate(d)] * ws.axes[d];
        for c in 0..=d {
            let m = ws.axes[c].dot(&f);
            ws.mass_matrix[(c, d)] = m;
            ws.mass_matrix[(d, c)] = m;
        }
    }
}
