//! The paper's scenario (SPEC.md §1: 5 s, 10 ms steps, impact (30, 40) N at t0 = 2 s for 0.1 s) in direct mode,
//! with the physics crate as the plant and no transport: fixed stiffness against soft-grasp.

use controller::metrics::Metrics;
use controller::policy::{
    FixedStiffness, FixedStiffnessConfig, Policy, SoftGrasp, SoftGraspConfig,
};
use controller::simulation::{run_closed_loop, trajectory, Sample};
use vsj_dynamics::{Params, StiffnessMode};

const STEPS: usize = 500;
const DT: f64 = 0.01;

fn plant_params() -> Params {
    Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    }
}

fn run(policy: &mut dyn Policy) -> (Vec<Sample>, Metrics) {
    let params = plant_params();
    let (t0, duration) = (params.impact.t0, params.impact.duration);
    let samples = run_closed_loop(policy, params, STEPS, DT).expect("closed loop runs");
    assert_eq!(samples.len(), STEPS + 1);
    let metrics = Metrics::compute(&trajectory(&samples), t0, duration);
    (samples, metrics)
}

fn fixed_metrics() -> Metrics {
    let mut fixed = FixedStiffness::new(FixedStiffnessConfig::default()).unwrap();
    run(&mut fixed).1
}

fn report(label: &str, fixed: &Metrics, soft: &Metrics) {
    eprintln!("[{label}] metric              fixed        soft-grasp   soft/fixed");
    for (name, f, s) in [
        ("peak_base_rate", fixed.peak_base_rate, soft.peak_base_rate),
        ("base_rate_p2p", fixed.base_rate_p2p, soft.base_rate_p2p),
        (
            "residual_base_osc",
            fixed.residual_base_osc,
            soft.residual_base_osc,
        ),
        ("joint_rate_rms", fixed.joint_rate_rms, soft.joint_rate_rms),
        (
            "max_stiffness_rate",
            fixed.max_stiffness_rate,
            soft.max_stiffness_rate,
        ),
    ] {
        let ratio = if f > 0.0 { s / f } else { f64::NAN };
        eprintln!("[{label}] {name:<19} {f:<12.5} {s:<12.5} {ratio:.3}");
    }
}

/// Soft-grasp must meet issue 5's direct-mode targets. Measured (seed 0): base_rate_p2p 0.47x, joint_rate_rms
/// 0.010x, residual_base_osc 0.012x of fixed. Asserted: the targets themselves, base_rate_p2p <= 0.60x and
/// joint_rate_rms < 0.05x of fixed.
#[test]
fn soft_grasp_beats_fixed_stiffness() {
    let fixed = fixed_metrics();
    let mut soft_policy = SoftGrasp::new(SoftGraspConfig::default()).unwrap();
    let (samples, soft) = run(&mut soft_policy);
    report("nominal", &fixed, &soft);

    assert!(
        fixed.base_rate_p2p > 0.1,
        "the impact must excite the base: {fixed:?}"
    );
    assert_eq!(fixed.max_stiffness_rate, 0.0);
    assert!(
        soft.base_rate_p2p <= 0.60 * fixed.base_rate_p2p,
        "base_rate_p2p {} vs fixed {}",
        soft.base_rate_p2p,
        fixed.base_rate_p2p
    );
    assert!(
        soft.joint_rate_rms < 0.05 * fixed.joint_rate_rms,
        "joint_rate_rms {} vs fixed {}",
        soft.joint_rate_rms,
        fixed.joint_rate_rms
    );
    assert!(soft.residual_base_osc < 0.1 * fixed.residual_base_osc);

    // The stiffness stays in the mechanism's range, is 3000 until the contact ends, and moves afterwards.
    let mut moved = false;
    for s in &samples {
        for &k in &s.outputs.k {
            assert!((500.0..=3000.0).contains(&k), "k = {k} at t = {}", s.t);
        }
        if let Some(command) = &s.command {
            assert_eq!(command.brake, vec![s.t >= 2.0 - 1e-9; 2], "t = {}", s.t);
            if s.t < 2.1 - 1e-9 {
                assert_eq!(command.k_cmd, vec![3000.0; 2], "t = {}", s.t);
                assert!(command.stats.is_none());
            } else {
                let stats = command.stats.expect("a solve every post-impact step");
                assert!(stats.evaluations > 0 && stats.fitness.is_finite());
                moved |= command.k_cmd.iter().any(|&k| k < 2900.0);
            }
        }
    }
    assert!(moved);
}

/// The controller's model has the base and link masses and inertias 20 % off (both ways); the plant is nominal.
/// Measured (seed 0): base_rate_p2p 0.48x / 0.48x and joint_rate_rms 0.006x / 0.008x of fixed for x0.8 / x1.2.
/// Asserted: issue 5's direct-mode targets (base_rate_p2p <= 0.60x, joint_rate_rms < 0.05x), both ways.
#[test]
fn soft_grasp_beats_fixed_under_mass_mismatch() {
    let fixed = fixed_metrics();
    for scale in [0.8, 1.2] {
        let mut model = Params::default();
        model.base.m *= scale;
        model.base.j *= scale;
        for link in &mut model.links {
            link.m *= scale;
            link.j *= scale;
        }
        let config = SoftGraspConfig {
            model,
            ..SoftGraspConfig::default()
        };
        let mut soft_policy = SoftGrasp::new(config).unwrap();
        let (_, soft) = run(&mut soft_policy);
        report(&format!("mass x{scale}"), &fixed, &soft);
        assert!(
            soft.base_rate_p2p <= 0.60 * fixed.base_rate_p2p,
            "x{scale}: base_rate_p2p {} vs {}",
            soft.base_rate_p2p,
            fixed.base_rate_p2p
        );
        assert!(
            soft.joint_rate_rms < 0.05 * fixed.joint_rate_rms,
            "x{scale}: joint_rate_rms {} vs {}",
            soft.joint_rate_rms,
            fixed.joint_rate_rms
        );
    }
}

/// The `[controller.settings.<case>]` table of `scenarios/paper-motor.toml`, the shipped motor-mode scenario, so
/// that this test and the scenario cannot drift apart.
fn motor_scenario_settings<T: serde::de::DeserializeOwned>(case: &str) -> T {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper-motor.toml");
    let text = std::fs::read_to_string(path).expect("scenarios/paper-motor.toml");
    let scenario: toml::Table = toml::from_str(&text).expect("scenario parses");
    let settings = scenario["controller"]["settings"][case].clone();
    settings.try_into().expect("settings deserialize")
}

/// The full system (motor mode, SPEC.md §1): ABSMC drives the adjustment motors, and the stiffness search is
/// limited to what they reach within the horizon, with the settings of `scenarios/paper-motor.toml` (motor
/// peak 20 N m, top speed 40 rad/s). The motor needs about 0.8 s for the full range, longer than the joints'
/// half-periods, so the direct-mode switching is out of reach (docs/results.md). Measured (seed 0):
/// base_rate_p2p 0.91x, joint_rate_rms 0.73x, residual_base_osc 0.59x of fixed. Asserted: at least 5 % lower
/// base_rate_p2p, 15 % lower joint_rate_rms and 25 % lower residual_base_osc; the torque within the motor's
/// peak; the stiffness within range and following the adjustment motor.
#[test]
fn soft_grasp_beats_fixed_stiffness_in_motor_mode() {
    let params = Params {
        stiffness_mode: StiffnessMode::Motor,
        ..Params::default()
    };
    let (t0, duration) = (params.impact.t0, params.impact.duration);
    let metrics = |samples: &[Sample]| Metrics::compute(&trajectory(samples), t0, duration);
    let fixed_config: FixedStiffnessConfig = motor_scenario_settings("fixed");
    let mut fixed_policy = FixedStiffness::new(fixed_config).unwrap();
    let fixed = metrics(&run_closed_loop(&mut fixed_policy, params.clone(), STEPS, DT).unwrap());
    let config: SoftGraspConfig = motor_scenario_settings("soft_grasp");
    assert_eq!(config.mode, StiffnessMode::Motor);
    let tau_limit = config.motor_limits.tau_max;
    assert_eq!(config.absmc.tau_max, Some(tau_limit));
    let mut soft_policy = SoftGrasp::new(config).unwrap();
    let samples = run_closed_loop(&mut soft_policy, params, STEPS, DT).unwrap();
    let soft = metrics(&samples);
    report("motor", &fixed, &soft);
    assert!(
        soft.base_rate_p2p < 0.95 * fixed.base_rate_p2p,
        "base_rate_p2p {} vs fixed {}",
        soft.base_rate_p2p,
        fixed.base_rate_p2p
    );
    assert!(
        soft.joint_rate_rms < 0.85 * fixed.joint_rate_rms,
        "joint_rate_rms {} vs fixed {}",
        soft.joint_rate_rms,
        fixed.joint_rate_rms
    );
    assert!(soft.residual_base_osc < 0.75 * fixed.residual_base_osc);
    let mut softened = false;
    for s in &samples {
        for &k in &s.outputs.k {
            assert!(
                (500.0 - 1e-9..=3000.0 + 1e-9).contains(&k),
                "k = {k} at t = {}",
                s.t
            );
            softened |= k < 1000.0;
        }
        if let Some(command) = &s.command {
            assert!(command
                .tau_r
                .iter()
                .all(|tau| tau.abs() <= tau_limit + 1e-9));
            assert!(command.k_cmd.iter().all(|k| (500.0..=3000.0).contains(k)));
        }
    }
    assert!(softened, "the adjustment motors must move the stiffness");
}
