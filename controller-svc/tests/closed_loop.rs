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

/// Soft-grasp must clearly beat fixed stiffness. Measured (seed 0): base_rate_p2p 0.56x, joint_rate_rms about
/// 0.09x of fixed. Asserted: at least 25 % lower base_rate_p2p and at least 50 % lower joint_rate_rms.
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
        soft.base_rate_p2p < 0.75 * fixed.base_rate_p2p,
        "base_rate_p2p {} vs fixed {}",
        soft.base_rate_p2p,
        fixed.base_rate_p2p
    );
    assert!(
        soft.joint_rate_rms < 0.5 * fixed.joint_rate_rms,
        "joint_rate_rms {} vs fixed {}",
        soft.joint_rate_rms,
        fixed.joint_rate_rms
    );
    assert!(soft.residual_base_osc < fixed.residual_base_osc);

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
/// Measured (seed 0): base_rate_p2p 0.60x / 0.54x and joint_rate_rms 0.11x / 0.16x of fixed for x0.8 / x1.2.
/// Asserted: at least 20 % lower base_rate_p2p and at least 50 % lower joint_rate_rms, both ways.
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
            soft.base_rate_p2p < 0.8 * fixed.base_rate_p2p,
            "x{scale}: base_rate_p2p {} vs {}",
            soft.base_rate_p2p,
            fixed.base_rate_p2p
        );
        assert!(
            soft.joint_rate_rms < 0.5 * fixed.joint_rate_rms,
            "x{scale}: joint_rate_rms {} vs {}",
            soft.joint_rate_rms,
            fixed.joint_rate_rms
        );
    }
}
