//! Physical laws the plant must obey (SPEC.md §1): momentum, impulse, energy, and the
//! integrator's order of convergence; plus the stop, brake and direct-mode conventions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vsj_dynamics::integrator::{Dopri5, OdeSystem};
use vsj_dynamics::nalgebra::Vector2;
use vsj_dynamics::{Drive, Model, MotorMode, Params, Plant, StiffnessMode, Transition, Workspace};

const H: f64 = 0.01;

fn tight(mut p: Params) -> Params {
    p.solver.rtol = 1e-12;
    p.solver.atol = 1e-14;
    p.solver.max_step = 2e-3;
    p
}

#[test]
fn momentum_is_constant_under_joint_torques_without_external_force() {
    // 1e-9 at tight tolerances (the law); the default solver settings stay within 1e-8.
    for (params, bound) in [(tight(Params::default()), 1e-9), (Params::default(), 1e-8)] {
        let mut params = params;
        params.impact.fx = 0.0;
        params.impact.fy = 0.0;
        let mut plant = Plant::new(params.clone(), 0.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut worst: f64 = 0.0;
        for _ in 0..300 {
            let u = plant.inputs_mut();
            u.tau_d = vec![rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05)];
            u.tau_r = vec![rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)];
            plant.advance(H).unwrap();
            let o = plant.outputs();
            worst = worst
                .max(o.momentum_px.abs())
                .max(o.momentum_py.abs())
                .max(o.momentum_l.abs());
        }
        let o = plant.outputs();
        assert!(
            o.qd.iter().any(|v| v.abs() > 1e-2),
            "the arm must actually move"
        );
        eprintln!("momentum drift {worst:e} at rtol {}", params.solver.rtol);
        assert!(
            worst < bound,
            "momentum drift {worst:e} at rtol {}",
            params.solver.rtol
        );
    }
}

#[test]
fn impulse_equals_the_integral_of_the_force_even_mid_step() {
    // Communication steps that do not line up with the impact edges still integrate it exactly.
    for step in [0.01, 0.03, 0.0137] {
        let mut plant = Plant::new(Params::default(), 0.0).unwrap();
        let mut t = 0.0;
        while t < 2.5 {
            plant.advance(step).unwrap();
            t += step;
        }
        let o = plant.outputs();
        assert!(
            (o.momentum_px - 3.0).abs() < 1e-6 && (o.momentum_py - 4.0).abs() < 1e-6,
            "step {step}: P = ({}, {})",
            o.momentum_px,
            o.momentum_py
        );
    }
}

#[test]
fn angular_momentum_changes_only_by_the_moment_of_the_impact() {
    // dL/dt about the (moving) system COM = (r_tip - r_com) x F; integrate it on the side.
    let mut params = tight(Params::default());
    params.impact.duration = 0.05;
    let mut plant = Plant::new(params.clone(), 0.0).unwrap();
    let model = Model::new(&params).unwrap();
    let mut ws = Workspace::new(&model);
    let mut predicted = 0.0;
    let fine = 1e-4;
    let mut t: f64 = 0.0;
    while t < 2.2 {
        let moment = |plant: &Plant, ws: &mut Workspace| {
            let y = plant.state();
            vsj_dynamics::kinematics::forward_kinematics(&model, &y[..5], ws);
            let mass: f64 = model.body_mass.iter().sum();
            let com = (0..3).fold([0.0, 0.0], |c, j| {
                [
                    c[0] + model.body_mass[j] * ws.com[j][0] / mass,
                    c[1] + model.body_mass[j] * ws.com[j][1] / mass,
                ]
            });
            let r = [ws.tip[0] - com[0], ws.tip[1] - com[1]];
            r[0] * params.impact.fy - r[1] * params.impact.fx
        };
        let active = Plant::impact_active(&params.impact, t);
        let m0 = if active { moment(&plant, &mut ws) } else { 0.0 };
        plant.advance(fine).unwrap();
        let m1 = if active { moment(&plant, &mut ws) } else { 0.0 };
        predicted += 0.5 * (m0 + m1) * fine;
        t += fine;
    }
    let l = plant.outputs().momentum_l;
    assert!(predicted.abs() > 0.1);
    assert!(
        (l - predicted).abs() < 1e-6 * predicted.abs(),
        "L = {l}, integral of the moment = {predicted}"
    );
}

fn excited(params: &Params) -> (Plant, f64) {
    let mut plant = Plant::new(params.clone(), 0.0).unwrap();
    for _ in 0..215 {
        plant.advance(H).unwrap();
    }
    let e = plant.outputs().energy;
    assert!(e > 0.1, "the impact must inject energy, got {e}");
    (plant, e)
}

#[test]
fn energy_is_conserved_without_damping_in_both_modes() {
    // 1e-9 at tight tolerances (the law); the default settings stay within 1e-7.
    for (mode, tolerance, bound) in [
        (StiffnessMode::Motor, true, 1e-9),
        (StiffnessMode::Direct, true, 1e-9),
        (StiffnessMode::Motor, false, 1e-7),
        (StiffnessMode::Direct, false, 1e-7),
    ] {
        let mut params = if tolerance {
            tight(Params::default())
        } else {
            Params::default()
        };
        params.stiffness_mode = mode;
        params.init.k = vec![1500.0, 1500.0]; // away from the stops, so tau_R can move the pivot freely
        for j in &mut params.joints {
            j.phid = 0.0;
            j.phir = 0.0;
        }
        let (mut plant, e0) = excited(&params);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            plant.advance(H).unwrap();
            worst = worst.max((plant.outputs().energy - e0).abs() / e0);
        }
        let o = plant.outputs();
        if mode == StiffnessMode::Motor {
            assert!(
                (o.k[0] - 1500.0).abs() > 1e-6,
                "tau_R must have moved the pivot"
            );
        }
        eprintln!(
            "{mode:?}, rtol {}: relative energy drift {worst:e}",
            params.solver.rtol
        );
        assert!(worst < bound, "{mode:?}: relative energy drift {worst:e}");
    }
}

#[test]
fn energy_strictly_decreases_with_damping() {
    let (mut plant, mut previous) = excited(&Params::default());
    for k in 0..250 {
        plant.advance(H).unwrap();
        let e = plant.outputs().energy;
        assert!(e < previous, "step {k}: energy rose from {previous} to {e}");
        previous = e;
    }
}

struct Free<'a> {
    model: &'a Model,
    ws: Workspace,
    drive: Drive,
}

impl OdeSystem for Free<'_> {
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        self.model.derivatives(&mut self.ws, y, &self.drive, dy);
    }
}

#[test]
fn integrator_converges_with_order_five_on_the_plant() {
    let mut params = Params::default();
    params.init.k = vec![1500.0, 2200.0];
    let model = Model::new(&params).unwrap();
    let lay = model.layout;
    let mut y0 = model.initial_state(&params);
    y0[lay.qd(0)] = 0.4;
    y0[lay.qd(1)] = -0.7;
    y0[lay.nq() + 2] = 0.1;
    y0[lay.theta_d_dot(0)] = 3.0;
    let drive = Drive {
        tip_force: Vector2::new(30.0, 40.0),
        ..Drive::idle(2, 3000.0)
    };
    let solve = |steps: usize| {
        let mut sys = Free {
            model: &model,
            ws: Workspace::new(&model),
            drive: drive.clone(),
        };
        let mut y = y0.clone();
        Dopri5::new(y.len()).integrate_fixed(&mut sys, &mut y, 0.0, 0.5, steps);
        y
    };
    let reference = solve(16384);
    let error = |steps| {
        let y = solve(steps);
        y.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let (e1, e2, e3) = (error(256), error(512), error(1024));
    let (p1, p2) = ((e1 / e2).log2(), (e2 / e3).log2());
    assert!(
        (4.6..5.6).contains(&p1) && (4.6..5.6).contains(&p2),
        "measured orders {p1:.2}, {p2:.2} (errors {e1:e} {e2:e} {e3:e})"
    );
}

#[test]
fn adjustment_motor_stops_are_inelastic() {
    let params = Params::default(); // init.k = k_max: theta_r sits on the upper stop
    let top = vsj_dynamics::StiffnessMap::new(&params.vsj).theta_r_max();
    let mut plant = Plant::new(params, 0.0).unwrap();
    plant.inputs_mut().tau_r = vec![2.0, 2.0];
    for _ in 0..50 {
        plant.advance(H).unwrap();
        let o = plant.outputs();
        assert_eq!(o.theta_r[0], top, "pushed outward it stays on the stop");
        assert_eq!(o.theta_r_dot[0], 0.0);
    }
    plant.inputs_mut().tau_r = vec![-20.0, -20.0];
    for _ in 0..100 {
        plant.advance(H).unwrap();
    }
    let o = plant.outputs();
    assert!(o.theta_r[0] < top, "pushed inward it leaves");
    for _ in 0..300 {
        plant.advance(H).unwrap();
        let o = plant.outputs();
        assert!(o.theta_r[0] >= 0.0 && o.k[0] >= 500.0 - 1e-9);
    }
    let o = plant.outputs();
    assert_eq!(
        (o.theta_r[0], o.theta_r_dot[0]),
        (0.0, 0.0),
        "it rests on the lower stop"
    );
    assert!((o.k[0] - 500.0).abs() < 1e-9);
}

#[test]
fn brake_and_direct_mode_conventions() {
    let params = Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    };
    let mut plant = Plant::new(params, 0.0).unwrap();
    plant.inputs_mut().tau_d = vec![0.01, 0.0];
    plant.advance(H).unwrap();
    assert!(plant.outputs().theta_d_dot[0] > 0.0);
    let theta_r = plant.outputs().theta_r.clone();
    let u = plant.inputs_mut();
    u.brake = vec![true, false];
    u.k_cmd = vec![10.0, 1e6];
    plant.advance(H).unwrap();
    let o = plant.outputs();
    assert_eq!(
        o.theta_d_dot[0], 0.0,
        "an engaged brake stops the rotor at once"
    );
    assert_eq!(o.k, vec![500.0, 3000.0], "k = clamp(k_cmd)");
    assert_eq!(o.theta_r, theta_r);
    assert_eq!(o.tau_R, vec![0.0, 0.0]);
}

#[test]
fn bad_inputs_are_refused_and_leave_the_plant_unchanged() {
    let mut plant = Plant::new(Params::default(), 0.0).unwrap();
    plant.advance(H).unwrap();
    let before = plant.state().to_vec();
    for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(plant.advance(h).is_err());
    }
    plant.inputs_mut().tau_r[1] = f64::NAN;
    let err = plant.advance(H).unwrap_err();
    assert!(err.to_string().contains("tau_r[2]"), "{err}");
    assert_eq!(plant.state(), &before[..]);
    let mut bad = Params::default();
    bad.links[1].m = -1.0;
    assert!(Plant::new(bad, 0.0)
        .unwrap_err()
        .to_string()
        .contains("link[2].m"));
}

/// The motor alone (no deflection, so tau_R = 0): J thdd + phi thd = tau from rest at theta0 has
/// theta(t) = theta0 + (tau / phi) (t - (J / phi)(1 - exp(-phi t / J))). The plant must locate the
/// arrival at the lower stop at that curve's root, between communication points, and put the
/// motor there at rest.
#[test]
fn a_stop_arrival_is_located_in_time_and_inelastic() {
    let mut params = tight(Params::default());
    params.impact.fx = 0.0;
    params.impact.fy = 0.0;
    params.init.k = vec![3000.0, 800.0];
    let (jr, phir) = (params.joints[1].jr, params.joints[1].phir);
    let map = vsj_dynamics::StiffnessMap::new(&params.vsj);
    let theta0 = map.theta_for_stiffness(800.0);
    let tau = -1.0;
    let theta = |t: f64| theta0 + tau / phir * (t - jr / phir * (1.0 - (-phir * t / jr).exp()));
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if theta(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let arrival = 0.5 * (lo + hi);
    let speed = tau / phir * (1.0 - (-phir * arrival / jr).exp());
    assert!(arrival > 3.0 && arrival < 4.5, "{arrival}");

    let mut plant = Plant::new(params, 0.0).unwrap();
    plant.inputs_mut().tau_r = vec![0.0, tau];
    let mut seen = Vec::new();
    let mut t = 0.0;
    while t < arrival + 0.1 {
        plant.advance(H).unwrap();
        t += H;
        seen.extend_from_slice(plant.stop_events());
        let o = plant.outputs();
        assert!(o.theta_r[1] >= 0.0 && o.k[1] >= 500.0, "t = {t}: {o:?}");
        if t < arrival - 1e-6 {
            assert!((o.theta_r[1] - theta(t)).abs() < 1e-8, "t = {t}");
        } else {
            assert_eq!((o.theta_r[1], o.theta_r_dot[1]), (0.0, 0.0), "t = {t}");
            assert!((o.k[1] - 500.0).abs() < 1e-9, "t = {t}: k = {}", o.k[1]);
        }
    }
    assert_eq!(seen.len(), 1, "{seen:?}");
    let event = seen[0];
    assert_eq!(event.joint, 1);
    assert!(
        (event.t - arrival).abs() < 1e-9,
        "arrival at {} s, the analytic curve reaches 0 at {arrival} s",
        event.t
    );
    let Transition::Arrival { mode, theta_dot } = event.transition else {
        panic!("{event:?}");
    };
    assert_eq!(mode, MotorMode::OnLowStop);
    assert!((theta_dot - speed).abs() < 1e-8, "{theta_dot} vs {speed}");
    assert_eq!(plant.motor_modes()[1], MotorMode::OnLowStop);
}

/// Energy across a stop arrival, with no damping: between the communication points around it,
/// the energy changes by the motors' work (tau constant over the step: tau times the rotor's
/// travel) less the rotor's kinetic energy at the arrival, 0.5 J_r thd^2, exactly.
#[test]
fn a_stop_arrival_loses_exactly_the_rotors_kinetic_energy() {
    let mut params = tight(Params::default());
    params.impact.fx = 0.0;
    params.impact.fy = 0.0;
    params.init.k = vec![2000.0, 800.0];
    for j in &mut params.joints {
        j.phid = 0.0;
        j.phir = 0.0;
    }
    let jr = params.joints[1].jr;
    let mut plant = Plant::new(params, 0.0).unwrap();
    let tau_d = [0.01, -0.01];
    let tau_r = [0.0, -1.0];
    {
        let u = plant.inputs_mut();
        u.tau_d = tau_d.to_vec();
        u.tau_r = tau_r.to_vec();
    }
    let mut arrivals = 0;
    let mut worst_free: f64 = 0.0;
    for _ in 0..300 {
        let before = plant.outputs();
        plant.advance(H).unwrap();
        let after = plant.outputs();
        let work: f64 = (0..2)
            .map(|i| {
                tau_d[i] * (after.theta_d[i] - before.theta_d[i])
                    + tau_r[i] * (after.theta_r[i] - before.theta_r[i])
            })
            .sum();
        let lost: f64 = plant
            .stop_events()
            .iter()
            .map(|e| match e.transition {
                Transition::Arrival { theta_dot, .. } => 0.5 * jr * theta_dot * theta_dot,
                Transition::Departure { .. } => 0.0,
            })
            .sum();
        let balance = after.energy - before.energy - work + lost;
        if lost > 0.0 {
            arrivals += 1;
            eprintln!(
                "arrival: energy {} -> {} J, work {work} J, rotor energy lost {lost} J, balance {balance:e} J",
                before.energy, after.energy
            );
            assert!(lost > 1.0, "the rotor was fast: {lost} J");
            assert!(
                balance.abs() < 1e-8,
                "balance {balance:e} J with {lost} J lost"
            );
        } else {
            worst_free = worst_free.max(balance.abs());
        }
    }
    assert_eq!(arrivals, 1);
    assert!(
        worst_free < 1e-8,
        "energy balance off by {worst_free:e} J without arrivals"
    );
}

/// The issue-12 defect as a user met it: motor mode, init.k[2] = 800, tau_r[2] = -1 held, brakes
/// off, small main-motor torques. No communication point may show the motor past its stop or k
/// outside [k_min, k_max], and the point after the arrival has it on the stop at rest.
#[test]
fn no_output_ever_leaves_the_stops() {
    let mut params = Params::default();
    params.init.k = vec![3000.0, 800.0];
    let top = vsj_dynamics::StiffnessMap::new(&params.vsj).theta_r_max();
    let mut plant = Plant::new(params, 0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut arrived_at = None;
    for step in 0..600 {
        let u = plant.inputs_mut();
        u.tau_d = vec![rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
        u.tau_r = vec![rng.random_range(-3.0..3.0), -1.0];
        plant.advance(H).unwrap();
        let o = plant.outputs();
        for i in 0..2 {
            assert!(
                (0.0..=top).contains(&o.theta_r[i]) && (500.0..=3000.0).contains(&o.k[i]),
                "step {step}, joint {}: theta_r = {}, k = {}",
                i + 1,
                o.theta_r[i],
                o.k[i]
            );
        }
        let arrival = plant.stop_events().iter().any(|e| {
            e.joint == 1
                && matches!(
                    e.transition,
                    Transition::Arrival {
                        mode: MotorMode::OnLowStop,
                        ..
                    }
                )
        });
        if arrival && arrived_at.is_none() {
            arrived_at = Some(step);
            assert_eq!((o.theta_r[1], o.theta_r_dot[1]), (0.0, 0.0));
            assert!((o.k[1] - 500.0).abs() < 1e-9);
        }
    }
    assert!(arrived_at.is_some(), "the motor must reach its stop");
}
