//! The tip force sensor (`ee.Fx`, `ee.Fy`): the impulse law checks it. The bodies' linear momentum
//! changes only by the external force, so the sum of the sensed force times the step over a run
//! (the force is held over each step, its edges on the communication grid) equals the momentum
//! gained, for the impact alone and with F_ext on top.

use vsj_dynamics::{Params, Plant};

const H: f64 = 0.01;

fn run(f_ext: [f64; 2]) -> ([f64; 2], [f64; 2], usize) {
    let mut params = Params::default();
    params.solver.rtol = 1e-12;
    params.solver.atol = 1e-14;
    params.impact.t0 = 0.2;
    params.impact.duration = 0.1;
    params.impact.fx = 30.0;
    params.impact.fy = -40.0;
    let mut plant = Plant::new(params, 0.0).unwrap();
    plant.inputs_mut().f_ext = f_ext;
    let mut impulse = [0.0; 2];
    let mut contact_steps = 0;
    for _ in 0..50 {
        let o = plant.outputs();
        let expected = if o.contact { [30.0, -40.0] } else { [0.0, 0.0] };
        assert_eq!(
            [o.ee_fx, o.ee_fy],
            [expected[0] + f_ext[0], expected[1] + f_ext[1]]
        );
        contact_steps += usize::from(o.contact);
        impulse[0] += o.ee_fx * H;
        impulse[1] += o.ee_fy * H;
        plant.advance(H).unwrap();
    }
    let o = plant.outputs();
    (impulse, [o.momentum_px, o.momentum_py], contact_steps)
}

#[test]
fn the_sensed_force_integrates_to_the_momentum_gained() {
    for f_ext in [[0.0, 0.0], [2.0, 1.5]] {
        let (impulse, momentum, contact_steps) = run(f_ext);
        assert_eq!(contact_steps, 10, "0.1 s of contact at 10 ms steps");
        for axis in 0..2 {
            assert!(
                (impulse[axis] - momentum[axis]).abs() < 1e-8 * impulse[axis].abs().max(1.0),
                "F_ext {f_ext:?}, axis {axis}: impulse {} vs momentum {}",
                impulse[axis],
                momentum[axis]
            );
        }
    }
}
