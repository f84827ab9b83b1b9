//! Tests of `rollout.rs`.

use super::*;
use vsj_dynamics::Plant;

/// A post-impact measurement: the reference plant in direct mode, braked from the impact on, at `t`.
pub(crate) fn post_impact_outputs(t_end: f64) -> PlantState {
    let params = Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    };
    let mut plant = Plant::new(params, 0.0).unwrap();
    let steps = (t_end / 0.01).round() as usize;
    for j in 0..steps {
        let t = j as f64 * 0.01;
        plant.inputs_mut().brake.fill(t >= 2.0 - 1e-9);
        plant.advance(0.01).unwrap();
    }
    crate::simulation::plant_state(&plant.outputs())
}

#[test]
fn weights_are_validated() {
    assert!(validate_weights(&[0.4, 0.3, 0.3], 2).is_ok());
    assert_eq!(
        validate_weights(&[0.5, 0.5], 2),
        Err(RolloutError::WeightCount {
            expected: 3,
            actual: 2
        })
    );
    assert!(matches!(
        validate_weights(&[0.5, 0.6, -0.1], 2),
        Err(RolloutError::Weight { index: 2, .. })
    ));
    assert!(matches!(
        validate_weights(&[0.5, f64::NAN, 0.5], 2),
        Err(RolloutError::Weight { index: 1, .. })
    ));
    assert!(matches!(
        validate_weights(&[0.5, 0.3, 0.3], 2),
        Err(RolloutError::WeightSum(_))
    ));
    assert!(validate_weights(&[0.5, 0.25, 0.25 + 5e-10], 2).is_ok());
    let params = Params::default();
    for bad in [
        RolloutConfig {
            horizon_s: 0.0,
            ..RolloutConfig::default()
        },
        RolloutConfig {
            horizon_s: f64::NAN,
            ..RolloutConfig::default()
        },
        RolloutConfig {
            substeps: 0,
            ..RolloutConfig::default()
        },
        RolloutConfig {
            weights: vec![1.0],
            ..RolloutConfig::default()
        },
    ] {
        assert!(StiffnessRollout::new(&params, bad).is_err());
    }
    assert!(serde_json::from_str::<RolloutConfig>(r#"{"horizon": 0.1}"#).is_err());
}

#[test]
fn measurement_is_validated_and_a_refusal_keeps_the_old_state() {
    let mut rollout = StiffnessRollout::new(&Params::default(), RolloutConfig::default()).unwrap();
    let good = post_impact_outputs(2.3);
    rollout.set_state(&good).unwrap();
    let before = rollout.start_state().to_vec();
    let mut short = good.clone();
    short.qd.pop();
    assert_eq!(
        rollout.set_state(&short),
        Err(StateError::Length {
            field: "qd",
            expected: 2,
            actual: 1
        })
    );
    let mut nan = good.clone();
    nan.theta_r[1] = f64::NAN;
    assert_eq!(
        rollout.set_state(&nan),
        Err(StateError::NonFinite("theta_r[1]".into()))
    );
    let mut nan = good.clone();
    nan.base_omega = f64::INFINITY;
    assert!(rollout.set_state(&nan).is_err());
    assert_eq!(rollout.start_state(), &before[..]);
    assert!(rollout.cost(&[3000.0, 3000.0]).is_finite());
}

/// Independent check: the rollout's terminal cost at the plant's own stiffness equals eq. (30) on the
/// plant (adaptive DOPRI5, tight tolerances) advanced over the same horizon with the same inputs.
#[test]
fn terminal_cost_matches_the_plant() {
    let measured = post_impact_outputs(2.3);
    let config = RolloutConfig {
        horizon_s: 0.1,
        substeps: 100,
        cost: CostAggregate::Terminal,
        tail: RolloutTail::Held,
        ..RolloutConfig::default()
    };
    let mut rollout = StiffnessRollout::new(&Params::default(), config.clone()).unwrap();
    rollout.set_state(&measured).unwrap();
    let k = [1200.0, 2500.0];
    let predicted = rollout.cost(&k);

    let mut params = Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    };
    params.solver.rtol = 1e-11;
    params.solver.atol = 1e-13;
    let mut plant = Plant::new(params, 0.0).unwrap();
    for j in 0..230 {
        let t = j as f64 * 0.01;
        plant.inputs_mut().brake.fill(t >= 2.0 - 1e-9);
        plant.advance(0.01).unwrap();
    }
    plant.inputs_mut().k_cmd = k.to_vec();
    plant.advance(0.1).unwrap();
    let out = plant.outputs();
    let w = &config.weights;
    let actual = w[0] * out.base_omega.abs() + w[1] * out.qd[0].abs() + w[2] * out.qd[1].abs();
    assert!(
        (predicted - actual).abs() < 1e-6 * actual.max(1e-3),
        "{predicted} vs {actual}"
    );
}

/// Independent check of the switching tail: the rollout's terminal cost equals eq. (30) on the plant (tight
/// DOPRI5) driven step by step by the same rule: the candidate for 10 ms, then each joint at k_max while
/// `deflection * qd > 0` and k_min otherwise, decided from the plant's outputs every 1 ms.
#[test]
fn switching_tail_matches_the_plant_under_the_switching_law() {
    let measured = post_impact_outputs(2.3);
    let config = RolloutConfig {
        horizon_s: 0.1,
        substeps: 100,
        cost: CostAggregate::Terminal,
        tail: RolloutTail::Switching,
        hold_substeps: 10,
        ..RolloutConfig::default()
    };
    let mut rollout = StiffnessRollout::new(&Params::default(), config.clone()).unwrap();
    rollout.set_state(&measured).unwrap();
    let k = [1200.0, 2500.0];
    let predicted = rollout.cost(&k);
    let held = RolloutConfig {
        tail: RolloutTail::Held,
        ..config.clone()
    };
    let mut held_rollout = StiffnessRollout::new(&Params::default(), held).unwrap();
    held_rollout.set_state(&measured).unwrap();
    assert!(
        (held_rollout.cost(&k) - predicted).abs() > 1e-3,
        "the tail must matter here"
    );

    let mut params = Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    };
    params.solver.rtol = 1e-11;
    params.solver.atol = 1e-13;
    let mut plant = Plant::new(params, 0.0).unwrap();
    for j in 0..230 {
        let t = j as f64 * 0.01;
        plant.inputs_mut().brake.fill(t >= 2.0 - 1e-9);
        plant.advance(0.01).unwrap();
    }
    let mut switches = 0;
    for step in 0..100 {
        let out = plant.outputs();
        let k_cmd: Vec<f64> = if step < 10 {
            k.to_vec()
        } else {
            (0..2)
                .map(|i| {
                    if out.deflection[i] * out.qd[i] > 0.0 {
                        3000.0
                    } else {
                        500.0
                    }
                })
                .collect()
        };
        switches += usize::from(k_cmd != plant.inputs_mut().k_cmd);
        plant.inputs_mut().k_cmd = k_cmd;
        plant.advance(0.001).unwrap();
    }
    assert!(switches >= 2, "the law must switch: {switches}");
    let out = plant.outputs();
    let w = &config.weights;
    let actual = w[0] * out.base_omega.abs() + w[1] * out.qd[0].abs() + w[2] * out.qd[1].abs();
    assert!(
        (predicted - actual).abs() < 1e-6 * actual.max(1e-3),
        "{predicted} vs {actual}"
    );
}

#[test]
fn nan_costs_infinity_and_cost_depends_on_stiffness() {
    let mut rollout = StiffnessRollout::new(&Params::default(), RolloutConfig::default()).unwrap();
    rollout.set_state(&post_impact_outputs(2.3)).unwrap();
    assert_eq!(rollout.cost(&[f64::NAN, 1000.0]), f64::INFINITY);
    assert_eq!(rollout.cost(&[1000.0]), f64::INFINITY);
    let soft = rollout.cost(&[500.0, 500.0]);
    let stiff = rollout.cost(&[3000.0, 3000.0]);
    assert!(soft.is_finite() && stiff.is_finite() && soft != stiff);
    // Out-of-range candidates are clamped like the plant does.
    assert_eq!(rollout.cost(&[10.0, 1e6]), rollout.cost(&[500.0, 3000.0]));
    // A state that blows the integrator up (absurd rates) is never best.
    let mut wild = post_impact_outputs(2.3);
    wild.qd = vec![1e200, -1e200];
    rollout.set_state(&wild).unwrap();
    let c = rollout.cost(&[3000.0, 3000.0]);
    assert!(c == f64::INFINITY || c.is_finite());
    assert!(!c.is_nan());
}

#[test]
fn parallel_evaluation_gives_the_serial_values() {
    use rayon::prelude::*;
    let mut rollout = StiffnessRollout::new(&Params::default(), RolloutConfig::default()).unwrap();
    rollout.set_state(&post_impact_outputs(2.2)).unwrap();
    let candidates: Vec<[f64; 2]> = (0..64)
        .map(|j| [500.0 + 39.0 * j as f64, 3000.0 - 30.0 * j as f64])
        .collect();
    let serial: Vec<f64> = candidates.iter().map(|k| rollout.cost(k)).collect();
    let parallel: Vec<f64> = candidates.par_iter().map(|k| rollout.cost(k)).collect();
    assert_eq!(serial, parallel);
}
