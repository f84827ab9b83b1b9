//! The motor-mode policies' laws and settings, and the torque rollout against the plant.

use super::*;
use crate::policy::{ConfigError, Policy};
use crate::rollout::{CostAggregate, RolloutError};
use crate::simulation::{plant_state, run_closed_loop};
use vsj_dynamics::{Params, Plant, StiffnessMode};
use vsj_protocol::PlantState;

fn motor_soft_grasp() -> SoftGraspConfig {
    SoftGraspConfig {
        mode: StiffnessMode::Motor,
        ..SoftGraspConfig::default()
    }
}

/// A hand-made post-impact state: joint 1 deflected +0.01 rad and moving further out (loading), joint 2
/// deflected +0.02 rad and moving back (unloading); the rotors braked at theta_d = 0.
fn hand_made(qd: [f64; 2]) -> PlantState {
    let mut state = plant_state(&Plant::new(Params::default(), 0.0).unwrap().outputs());
    state.q = vec![0.01, 0.02];
    state.theta_d = vec![0.0, 0.0];
    state.theta_d_dot = vec![0.0, 0.0];
    state.qd = qd.to_vec();
    state
}

#[test]
fn bang_bang_drives_a_loading_spring_stiffer_and_an_unloading_one_softer() {
    let motor = MotorConfig::default();
    let mut policy = MotorBangBang::new(motor_soft_grasp(), &motor).unwrap();
    let dt = 0.01;
    // Before the contact and during it: ABSMC holds k = 3000, no bang-bang.
    let before = policy
        .step(0.0, dt, false, &hand_made([0.5, -0.5]))
        .unwrap();
    assert_eq!(before.brake, vec![false; 2]);
    assert_eq!(before.k_desired, vec![3000.0; 2]);
    let during = policy
        .step(0.01, dt, true, &hand_made([0.5, -0.5]))
        .unwrap();
    assert_eq!(during.brake, vec![true; 2]);
    assert_eq!(during.k_desired, vec![3000.0; 2]);
    // After it: joint 1 loads (s > 0, s_dot > 0) -> +tau_max; joint 2 unloads -> -tau_max.
    let after = policy
        .step(0.02, dt, false, &hand_made([0.5, -0.5]))
        .unwrap();
    assert_eq!(after.tau_r, vec![20.0, -20.0]);
    assert_eq!(after.k_desired, vec![3000.0, 500.0]);
    let swapped = policy
        .step(0.03, dt, false, &hand_made([-0.5, 0.5]))
        .unwrap();
    assert_eq!(swapped.tau_r, vec![-20.0, 20.0]);
    // The negative side: s < 0 moving further negative loads.
    let mut negative = hand_made([-0.5, 0.5]);
    negative.q = vec![-0.01, -0.02];
    assert_eq!(
        policy.step(0.04, dt, false, &negative).unwrap().tau_r,
        vec![20.0, -20.0]
    );
    // s = q - theta_d / N: a rotor at N q leaves no deflection, so no loading: towards k_min.
    let mut relaxed = hand_made([0.5, 0.5]);
    relaxed.theta_d = vec![1.0, 2.0];
    assert_eq!(
        policy.step(0.05, dt, false, &relaxed).unwrap().tau_r,
        vec![-20.0, -20.0]
    );
    // The level is [motor] tau_max.
    let weaker = MotorConfig {
        tau_max: 7.5,
        ..MotorConfig::default()
    };
    let policy = MotorBangBang::new(motor_soft_grasp(), &weaker).unwrap();
    assert_eq!(policy.law(&[0.01, 0.01], &[1.0, -1.0]), vec![7.5, -7.5]);
    let mut inverted = MotorConfig::default();
    inverted.bang_bang.invert = true;
    let policy = MotorBangBang::new(motor_soft_grasp(), &inverted).unwrap();
    assert_eq!(policy.law(&[0.01, -0.01], &[1.0, 1.0]), vec![-20.0, 20.0]);
}

/// With a lead, the sign is taken on the model's prediction: a joint about to pass its turning point
/// (deflected, slowing down) switches before it does, while the plain law still sees it loading.
#[test]
fn bang_bang_with_a_lead_switches_on_the_predicted_state() {
    let mut measured = hand_made([0.05, 0.05]);
    measured.q = vec![0.02, 0.02];
    let plain = MotorBangBang::new(motor_soft_grasp(), &MotorConfig::default()).unwrap();
    let led = MotorConfig {
        bang_bang: BangBangConfig {
            lead_s: 0.05,
            invert: false,
        },
        ..MotorConfig::default()
    };
    let mut ahead = MotorBangBang::new(motor_soft_grasp(), &led).unwrap();
    assert_eq!(plain.law(&[0.02, 0.02], &[0.05, 0.05]), vec![20.0, 20.0]);
    ahead.step(0.0, 0.01, true, &measured).unwrap(); // latch the brakes
    let command = ahead.step(0.01, 0.01, false, &measured).unwrap();
    // Independently: the plant, braked, advanced 0.05 s from the same state with zero motor torque.
    let predictor = TorqueRolloutConfig {
        horizon_s: 0.05,
        substeps: 50,
        pieces: 1,
        ..TorqueRolloutConfig::default()
    };
    let mut rollout = TorqueRollout::new(&Params::default(), predictor).unwrap();
    rollout.set_state(&measured).unwrap();
    let y = rollout.simulate(&[0.0, 0.0], 0.05, |_, _| {}).unwrap();
    let lay = rollout.model().layout;
    let expected: Vec<f64> = (0..2)
        .map(|i| {
            if rollout.model().deflection(&y, i) * y[lay.qd(i)] > 0.0 {
                20.0
            } else {
                -20.0
            }
        })
        .collect();
    assert_eq!(command.tau_r, expected);
    assert!(
        expected.contains(&-20.0),
        "the springs (k = 3000, 0.05 rad/s at 0.02 rad) turn within 50 ms: {expected:?}"
    );
}

#[test]
fn softest_drives_both_motors_to_the_low_stop_and_stays() {
    let params = Params {
        stiffness_mode: StiffnessMode::Motor,
        ..Params::default()
    };
    let mut config = motor_soft_grasp();
    config.absmc.reference_bandwidth = 20.0;
    config.absmc.tau_max = Some(20.0);
    let mut policy = Softest::new(config).unwrap();
    let samples = run_closed_loop(&mut policy, params, 500, 0.01).unwrap();
    let top = vsj_dynamics::StiffnessMap::new(&Params::default().vsj).theta_r_max();
    for s in &samples {
        if let Some(c) = &s.command {
            let softening = s.t >= 2.1 - 1e-9;
            let k = if softening { 500.0 } else { 3000.0 };
            assert_eq!(c.k_desired, vec![k; 2], "t = {}", s.t);
            assert!(c.tau_r.iter().all(|tau| tau.abs() <= 20.0 + 1e-9));
            if !softening {
                assert!(c.theta_r_desired.iter().all(|th| (th - top).abs() < 1e-9));
            } else {
                assert!(c.theta_r_desired.iter().all(|th| th.abs() < 1e-9));
            }
        }
        // 1.5 s after the contact, both motors are at theta_r = 0 (k_min) and stay there.
        if s.t >= 3.6 {
            for (th, k) in s.outputs.theta_r.iter().zip(&s.outputs.k) {
                assert!(th.abs() < 1e-3, "theta_r = {th} at t = {}", s.t);
                assert!((k - 500.0).abs() < 1.0, "k = {k} at t = {}", s.t);
            }
        }
    }
}

/// A post-impact motor-mode state: the reference plant in motor mode (tight DOPRI5), no motor torque,
/// braked from the impact on, at t = 2.3 s; and the plant itself, to continue.
fn motor_plant_at(t_end: f64) -> Plant {
    let mut params = Params {
        stiffness_mode: StiffnessMode::Motor,
        ..Params::default()
    };
    params.solver.rtol = 1e-11;
    params.solver.atol = 1e-13;
    let mut plant = Plant::new(params, 0.0).unwrap();
    for j in 0..(t_end / 0.01).round() as usize {
        let t = j as f64 * 0.01;
        plant.inputs_mut().brake.fill(t >= 2.0 - 1e-9);
        plant.advance(0.01).unwrap();
    }
    plant
}

/// Independent check: the torque rollout (RK4, 1 ms) under a three-piece profile per motor ends where the
/// plant (adaptive DOPRI5, rtol 1e-11, stops as events) driven by the same torques ends, and its terminal
/// eq. (30) is the plant's.
#[test]
fn torque_rollout_matches_the_plant_under_the_same_profile() {
    let mut plant = motor_plant_at(2.3);
    let measured = plant_state(&plant.outputs());
    let config = TorqueRolloutConfig {
        horizon_s: 0.3,
        substeps: 300,
        pieces: 3,
        weights: vec![0.2, 0.4, 0.4],
        cost: CostAggregate::Terminal,
    };
    let mut rollout = TorqueRollout::new(&Params::default(), config.clone()).unwrap();
    rollout.set_state(&measured).unwrap();
    // Motor 1: [-15, -5, -10] N m; motor 2: [-20, 5, -3] N m.
    let profile = [-15.0, -5.0, -10.0, -20.0, 5.0, -3.0];
    let top = rollout.model().stiffness_map.theta_r_max();
    let lay = rollout.model().layout;
    let mut inside = true;
    let y = rollout
        .simulate(&profile, 0.3, |_, y| {
            inside &= (0..2).all(|i| y[lay.theta_r(i)] > 0.0 && y[lay.theta_r(i)] < top);
        })
        .unwrap();
    assert!(inside, "the profile must keep both motors off their stops");
    let predicted = rollout.cost(&profile);
    for piece in 0..3 {
        plant.inputs_mut().tau_r = vec![profile[piece], profile[3 + piece]];
        plant.advance(0.1).unwrap();
    }
    let out = plant.outputs();
    let pairs = [
        ("theta_r[1]", y[lay.theta_r(0)], out.theta_r[0]),
        ("theta_r[2]", y[lay.theta_r(1)], out.theta_r[1]),
        ("theta_r_dot[1]", y[lay.theta_r_dot(0)], out.theta_r_dot[0]),
        ("theta_r_dot[2]", y[lay.theta_r_dot(1)], out.theta_r_dot[1]),
        ("qd[1]", y[lay.qd(0)], out.qd[0]),
        ("qd[2]", y[lay.qd(1)], out.qd[1]),
        ("q[1]", y[lay.q(0)], out.q[0]),
        ("base_omega", y[lay.nq() + 2], out.base_omega),
    ];
    for (name, rolled, actual) in pairs {
        assert!(
            (rolled - actual).abs() < 1e-7 * actual.abs().max(1.0),
            "{name}: rollout {rolled} vs plant {actual}"
        );
    }
    // The motors really moved the stiffness (so the comparison covers the motor dynamics).
    assert!(
        (out.theta_r[0] - measured.theta_r[0]).abs() > 0.5,
        "{:?}",
        out.theta_r
    );
    let w = &config.weights;
    let actual = w[0] * out.base_omega.abs() + w[1] * out.qd[0].abs() + w[2] * out.qd[1].abs();
    assert!(
        (predicted - actual).abs() < 1e-7 * actual.max(1e-3),
        "{predicted} vs {actual}"
    );
}

#[test]
fn torque_rollout_keeps_the_motors_within_their_stops_and_refuses_bad_profiles() {
    let mut plant = motor_plant_at(2.3);
    let mut rollout =
        TorqueRollout::new(&Params::default(), TorqueRolloutConfig::default()).unwrap();
    rollout.set_state(&plant_state(&plant.outputs())).unwrap();
    let top = rollout.model().stiffness_map.theta_r_max();
    let lay = rollout.model().layout;
    for tau in [-20.0, 20.0] {
        let mut seen = vec![];
        rollout
            .simulate(&[tau; 20], 0.5, |_, y| seen.push(y[lay.theta_r(0)]))
            .unwrap();
        assert!(seen.iter().all(|th| (0.0..=top).contains(th)), "{seen:?}");
    }
    assert_eq!(rollout.cost(&[0.0; 19]), f64::INFINITY);
    let mut nan = [0.0; 20];
    nan[3] = f64::NAN;
    assert_eq!(rollout.cost(&nan), f64::INFINITY);
    assert!(rollout.cost(&[0.0; 20]).is_finite());
    assert!(rollout.simulate(&[0.0; 2], 0.1, |_, _| {}).is_none());
}

#[test]
fn motor_plan_commands_a_bounded_torque_from_a_solve_after_the_contact() {
    let mut plant = motor_plant_at(2.3);
    let measured = plant_state(&plant.outputs());
    let mut motor = MotorConfig::default();
    motor.plan.anchors = true;
    let mut policy = MotorPlan::new(motor_soft_grasp(), &motor).unwrap();
    let during = policy.step(2.0, 0.01, true, &measured).unwrap();
    assert!(during.stats.is_none() && during.brake == vec![true; 2]);
    let after = policy.step(2.1, 0.01, false, &measured).unwrap();
    let stats = after.stats.expect("a solve after the contact");
    assert!(stats.evaluations > 0 && stats.fitness.is_finite());
    assert!(after.tau_r.iter().all(|tau| tau.abs() <= 20.0));
    // With the anchors, the plan is at least as good as each constant profile.
    for level in [-20.0, 0.0, 20.0] {
        assert!(
            stats.fitness <= policy.rollout().cost(&[level; 20]),
            "{level}"
        );
    }
    // The reported plan is where the first piece's torque takes the motors.
    assert!(after.k_desired.iter().all(|k| (500.0..=3000.0).contains(k)));
    let map = &policy.rollout().model().stiffness_map;
    for (k, th) in after.k_desired.iter().zip(&after.theta_r_desired) {
        assert!((map.stiffness(*th) - k).abs() < 1e-6 * k);
    }
}

#[test]
fn every_bad_motor_setting_is_refused() {
    let good = MotorConfig::default();
    good.validate(2).unwrap();
    let mut cases: Vec<(MotorConfig, &str)> = vec![];
    for tau in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        cases.push((
            MotorConfig {
                tau_max: tau,
                ..good.clone()
            },
            "motor.tau_max",
        ));
    }
    for lead in [-0.01, f64::NAN, 2.0] {
        let mut c = good.clone();
        c.bang_bang.lead_s = lead;
        cases.push((c, "motor.bang_bang.lead_s"));
    }
    for pieces in [0, 3] {
        let mut c = good.clone();
        c.plan.rollout.pieces = pieces;
        cases.push((c, "motor.plan.rollout.pieces"));
    }
    let mut c = good.clone();
    c.plan.rollout.horizon_s = 0.0;
    cases.push((c, "horizon"));
    let mut c = good.clone();
    c.plan.rollout.weights = vec![0.5, 0.5];
    cases.push((c, "weights"));
    let mut c = good.clone();
    c.plan.optimizer.np = 2;
    cases.push((c, "optimiser"));
    for (config, needle) in cases {
        let err = config.validate(2).unwrap_err();
        assert!(err.to_string().contains(needle), "{needle}: {err}");
        assert!(MotorPlan::new(motor_soft_grasp(), &config).is_err());
    }
    let mut c = good.clone();
    c.plan.rollout.weights = vec![0.5, 0.5];
    assert!(matches!(
        c.validate(2),
        Err(ConfigError::Rollout(RolloutError::WeightCount { .. }))
    ));
    // Direct-mode settings are refused by every motor-mode policy.
    let direct = SoftGraspConfig::default();
    assert!(matches!(
        Softest::new(direct.clone()),
        Err(ConfigError::MotorModeOnly { policy: "softest" })
    ));
    assert!(matches!(
        MotorBangBang::new(direct.clone(), &good),
        Err(ConfigError::MotorModeOnly { .. })
    ));
    let err = MotorPlan::new(direct, &good).unwrap_err().to_string();
    assert!(
        err.contains("motor-plan") && err.contains("soft_grasp.mode"),
        "{err}"
    );
    // And the policy still builds with good settings afterwards; unknown keys are refused.
    assert!(MotorPlan::new(motor_soft_grasp(), &good).is_ok());
    assert!(serde_json::from_str::<MotorConfig>(r#"{"plan": {"pieces": 3}}"#).is_err());
    let parsed: MotorConfig = serde_json::from_str(r#"{"plan": {"tracking": "absmc"}}"#).unwrap();
    assert_eq!(parsed.plan.tracking, Tracking::Absmc);
    let mut policy = MotorBangBang::new(motor_soft_grasp(), &good).unwrap();
    policy.reset();
}
