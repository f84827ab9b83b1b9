//! Tests of `policy.rs`.

use super::*;
use crate::simulation::{plant_state, run_closed_loop};
use vsj_dynamics::Plant;

fn measured_at_rest() -> PlantState {
    plant_state(&Plant::new(Params::default(), 0.0).unwrap().outputs())
}

#[test]
fn every_bad_setting_is_refused_at_construction() {
    let base = SoftGraspConfig::default();
    let mut bad_weights = base.clone();
    bad_weights.rollout.weights = vec![0.5, 0.3, 0.3];
    let mut few_weights = base.clone();
    few_weights.rollout.weights = vec![0.5, 0.5];
    let mut nan_horizon = base.clone();
    nan_horizon.rollout.horizon_s = f64::NAN;
    let mut small_grid = base.clone();
    small_grid.optimizer.np = 2;
    let mut zero_budget = base.clone();
    zero_budget.optimizer.eval_budget = 0;
    let mut unstable = base.clone();
    unstable.absmc.beta = 0.01;
    let mut bad_pd = base.clone();
    bad_pd.pd.kp = f64::NAN;
    let mut bad_limit = base.clone();
    bad_limit.motor_limits.v_max = 0.0;
    let mut bad_hold = base.clone();
    bad_hold.hold_stiffness = 4000.0;
    let mut bad_model = base.clone();
    bad_model.model.vsj.k_min = 5000.0; // k_min >= k_max: empty stiffness bounds
    let mut nan_model = base.clone();
    nan_model.model.links[0].m = f64::NAN;
    type Expect = fn(&ConfigError) -> bool;
    let cases: Vec<(SoftGraspConfig, Expect)> = vec![
        (bad_weights, |e| {
            matches!(e, ConfigError::Rollout(RolloutError::WeightSum(_)))
        }),
        (few_weights, |e| {
            matches!(e, ConfigError::Rollout(RolloutError::WeightCount { .. }))
        }),
        (nan_horizon, |e| {
            matches!(e, ConfigError::Rollout(RolloutError::Horizon(_)))
        }),
        (small_grid, |e| {
            matches!(e, ConfigError::Optimizer(cdeoloc::Error::GridTooSmall(2)))
        }),
        (zero_budget, |e| {
            matches!(e, ConfigError::Optimizer(cdeoloc::Error::ZeroBudget))
        }),
        (unstable, |e| {
            matches!(e, ConfigError::Absmc(AbsmcError::Unstable { .. }))
        }),
        (bad_pd, |e| {
            matches!(e, ConfigError::Invalid { name: "pd.kp", .. })
        }),
        (bad_limit, |e| {
            matches!(
                e,
                ConfigError::Invalid {
                    name: "motor_limits.v_max",
                    ..
                }
            )
        }),
        (bad_hold, |e| matches!(e, ConfigError::HoldStiffness { .. })),
        (bad_model, |e| matches!(e, ConfigError::Params(_))),
        (nan_model, |e| matches!(e, ConfigError::Params(_))),
    ];
    for (config, expected) in cases {
        let err = SoftGrasp::new(config).unwrap_err();
        assert!(expected(&err), "unexpected error: {err}");
    }
    assert!(SoftGrasp::new(base).is_ok());
    let fixed_bad = FixedStiffnessConfig {
        stiffness: f64::NAN,
        ..FixedStiffnessConfig::default()
    };
    assert!(matches!(
        FixedStiffness::new(fixed_bad),
        Err(ConfigError::HoldStiffness { .. })
    ));
}

#[test]
fn serde_config_refuses_unknown_keys_and_fills_defaults() {
    let config: SoftGraspConfig =
        serde_json::from_str(r#"{"mode": "motor", "rollout": {"horizon_s": 0.1}}"#).unwrap();
    assert_eq!(config.mode, StiffnessMode::Motor);
    assert_eq!(config.rollout.horizon_s, 0.1);
    assert_eq!(config.rollout.weights, RolloutConfig::default().weights);
    assert!(serde_json::from_str::<SoftGraspConfig>(r#"{"horizon": 0.1}"#).is_err());
    assert!(serde_json::from_str::<SoftGraspConfig>(r#"{"pd": {"kp": 1, "ki": 2}}"#).is_err());
    let back: SoftGraspConfig =
        serde_json::from_str(&serde_json::to_string(&config).unwrap()).unwrap();
    assert_eq!(back, config);
}

#[test]
fn bad_measurements_are_refused_and_the_policy_keeps_working() {
    let mut policy = SoftGrasp::new(SoftGraspConfig::default()).unwrap();
    let good = measured_at_rest();
    let mut short = good.clone();
    short.theta_r.truncate(1);
    assert!(matches!(
        policy.step(0.0, 0.01, false, &short),
        Err(PolicyError::Measurement(StateError::Length {
            field: "theta_r",
            ..
        }))
    ));
    let mut nan = good.clone();
    nan.theta_d[0] = f64::NAN;
    assert!(matches!(
        policy.step(0.0, 0.01, true, &nan),
        Err(PolicyError::Measurement(StateError::NonFinite(_)))
    ));
    assert!(matches!(
        policy.step(0.0, 0.0, false, &good),
        Err(PolicyError::Time { .. })
    ));
    assert!(matches!(
        policy.step(f64::NAN, 0.01, false, &good),
        Err(PolicyError::Time { .. })
    ));
    // The refused contact above did not latch the brakes.
    let command = policy.step(0.0, 0.01, false, &good).unwrap();
    assert_eq!(command.brake, vec![false; 2]);
    assert_eq!(command.k_cmd, vec![3000.0; 2]);
    let command = policy.step(0.01, 0.01, true, &good).unwrap();
    assert_eq!(command.brake, vec![true; 2]);
    // Latched: braked after the contact too, and optimising.
    let command = policy.step(0.02, 0.01, false, &good).unwrap();
    assert_eq!(command.brake, vec![true; 2]);
    let stats = command.stats.unwrap();
    assert!(stats.evaluations > 0 && stats.generations > 0);
    assert!(command.k_cmd.iter().all(|k| (500.0..=3000.0).contains(k)));
    // Reset releases the latch.
    policy.reset();
    assert_eq!(
        policy.step(0.0, 0.01, false, &good).unwrap().brake,
        vec![false; 2]
    );
}

/// The pre-impact PD hold must be stable at the 10 ms step: a 0.5 s tip push well before any impact, then
/// the joints must come back to rest near the hold angles, with no growth.
#[test]
fn pre_impact_hold_is_stable() {
    let mut params = Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    };
    params.impact.t0 = 100.0;
    let mut plant = Plant::new(params, 0.0).unwrap();
    let mut policy = FixedStiffness::new(FixedStiffnessConfig::default()).unwrap();
    let mut late_peak = 0.0f64;
    let mut push_peak = 0.0f64;
    for j in 0..1000 {
        let t = j as f64 * 0.01;
        let out = plant.outputs();
        let command = policy
            .step(t, 0.01, out.contact, &plant_state(&out))
            .unwrap();
        assert_eq!(command.brake, vec![false; 2]);
        let inputs = plant.inputs_mut();
        inputs.tau_d.clone_from(&command.tau_d);
        inputs.f_ext = if (0.5..1.0).contains(&t) {
            [0.0, 2.0]
        } else {
            [0.0, 0.0]
        };
        plant.advance(0.01).unwrap();
        let swing = out
            .q
            .iter()
            .chain(&out.qd)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if t < 2.0 {
            push_peak = push_peak.max(swing);
        } else if t > 8.0 {
            late_peak = late_peak.max(swing);
        }
    }
    assert!(
        push_peak > 1e-3,
        "the push must move the joints: {push_peak}"
    );
    assert!(
        late_peak < 0.1 * push_peak,
        "hold not settling: {late_peak} vs {push_peak}"
    );
}

#[test]
fn reachable_stiffness_respects_the_motor_limits() {
    let map = StiffnessMap::new(&Params::default().vsj);
    let top = map.theta_r_max();
    // From rest: +- a H^2 / 2 about the current angle.
    assert!((reachable_displacement(0.0, 10.0, 100.0, 0.1) - 0.05).abs() < 1e-12);
    // Speed-limited: accelerate 0 -> 1 in 0.1 s (0.05 rad), then cruise 0.9 s at 1 rad/s.
    assert!((reachable_displacement(0.0, 10.0, 1.0, 1.0) - 0.95).abs() < 1e-12);
    let mid = 0.5 * top;
    let (lo, hi) = reachable_stiffness(&map, mid, 0.0, 94.0, 30.0, 0.12);
    let d = 0.5 * 94.0 * 0.12 * 0.12;
    assert!(
        (lo - map.stiffness(mid - d)).abs() < 1e-9 && (hi - map.stiffness(mid + d)).abs() < 1e-9
    );
    // Moving fast upward: the lower end is above the current stiffness.
    let (lo, _) = reachable_stiffness(&map, mid, 20.0, 94.0, 30.0, 0.12);
    assert!(lo > map.stiffness(mid));
    // On the upper stop pushing outward: the interval collapses onto k_max and is widened inside the range.
    let (lo, hi) = reachable_stiffness(&map, top, 30.0, 1.0, 30.0, 0.01);
    assert!(lo < hi && hi <= 3000.0 && lo >= 500.0, "{lo} {hi}");
    let (lo, hi) = reachable_stiffness(&map, 0.0, -30.0, 1.0, 30.0, 0.01);
    assert!(lo < hi && lo >= 500.0 && hi <= 3000.0, "{lo} {hi}");
    assert!(Bounds::new(vec![lo], vec![hi]).is_ok());
}

#[test]
fn fixed_policy_brakes_from_first_contact_and_holds_3000() {
    let params = Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    };
    let mut policy = FixedStiffness::new(FixedStiffnessConfig::default()).unwrap();
    let samples = run_closed_loop(&mut policy, params, 250, 0.01).unwrap();
    for s in samples
        .iter()
        .filter_map(|s| Some((s.t, s.command.as_ref()?)))
    {
        let (t, c) = s;
        assert_eq!(c.k_cmd, vec![3000.0; 2]);
        assert_eq!(c.brake, vec![t >= 2.0 - 1e-9; 2], "t = {t}");
        assert!(c.stats.is_none());
    }
}
