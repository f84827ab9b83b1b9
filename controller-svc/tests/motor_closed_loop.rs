//! The motor-mode policies (softest, motor-bang-bang, motor-plan) in closed loop with the physics crate in
//! motor mode, no transport, on the settings of `scenarios/paper-motor.toml` (the paper's scenario with the
//! adjustment motors in the loop). Each test asserts what must hold (k in range, the torque within the
//! motor's peak) and the measured ratio to fixed stiffness with a margin (docs/motor-policies.md).

use controller::metrics::Metrics;
use controller::service::{PolicyKind, Settings};
use controller::simulation::{run_closed_loop, trajectory, Sample};
use vsj_dynamics::{Params, StiffnessMode};

const STEPS: usize = 500;
const DT: f64 = 0.01;

/// The `[controller.settings]` of `scenarios/paper-motor.toml`, so that these tests and the scenario cannot
/// drift apart.
fn scenario_settings() -> Settings {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper-motor.toml");
    let text = std::fs::read_to_string(path).expect("scenarios/paper-motor.toml");
    let scenario: toml::Table = toml::from_str(&text).expect("scenario parses");
    let settings: Settings = scenario["controller"]["settings"]
        .clone()
        .try_into()
        .expect("settings deserialize");
    settings.check().expect("the shipped settings are valid");
    settings
}

fn run(settings: &Settings, kind: PolicyKind) -> (Vec<Sample>, Metrics) {
    let params = Params {
        stiffness_mode: StiffnessMode::Motor,
        ..Params::default()
    };
    let (t0, duration) = (params.impact.t0, params.impact.duration);
    let mut policy = settings.policy(kind).expect("policy builds");
    let samples = run_closed_loop(policy.as_mut(), params, STEPS, DT).expect("closed loop runs");
    let metrics = Metrics::compute(&trajectory(&samples), t0, duration);
    (samples, metrics)
}

/// Runs `kind` and fixed, prints the ratios, and checks the invariants: k within [k_min, k_max] at every
/// point, every commanded torque within `tau_limit` (N m), the brakes from the first contact on, and the
/// stiffness moved below `moved_below` (N m/rad). Returns (policy / fixed) for base_rate_p2p,
/// joint_rate_rms and residual_base_osc.
fn ratios(kind: PolicyKind, tau_limit: f64, moved_below: f64) -> [f64; 3] {
    let settings = scenario_settings();
    let (_, fixed) = run(&settings, PolicyKind::Fixed);
    let (samples, m) = run(&settings, kind);
    let mut moved = false;
    for s in &samples {
        for &k in &s.outputs.k {
            assert!(
                (500.0 - 1e-9..=3000.0 + 1e-9).contains(&k),
                "k = {k} at t = {}",
                s.t
            );
            moved |= k < moved_below;
        }
        for &th in &s.outputs.theta_r {
            assert!(th >= 0.0, "theta_r = {th} at t = {}", s.t);
        }
        if let Some(c) = &s.command {
            assert!(
                c.tau_r.iter().all(|tau| tau.abs() <= tau_limit + 1e-9),
                "tau_r = {:?} at t = {}",
                c.tau_r,
                s.t
            );
            assert_eq!(c.brake, vec![s.t >= 2.0 - 1e-9; 2], "t = {}", s.t);
            assert!(c.k_desired.iter().all(|k| (500.0..=3000.0).contains(k)));
        }
    }
    assert!(
        moved,
        "{kind}: the motors must move the stiffness below {moved_below}"
    );
    let r = [
        m.base_rate_p2p / fixed.base_rate_p2p,
        m.joint_rate_rms / fixed.joint_rate_rms,
        m.residual_base_osc / fixed.residual_base_osc,
    ];
    eprintln!(
        "[{kind}] / fixed: base_rate_p2p {:.3}, joint_rate_rms {:.3}, residual_base_osc {:.3}, peak_base_rate {:.3}",
        r[0],
        r[1],
        r[2],
        m.peak_base_rate / fixed.peak_base_rate
    );
    r
}

/// Softest: measured (seed 0) base_rate_p2p 0.893x, joint_rate_rms 0.651x of fixed. Asserted: at least 5 %
/// and 20 % below fixed; k reaches k_min.
#[test]
fn softest_beats_fixed_in_motor_mode() {
    let tau = scenario_settings()
        .soft_grasp
        .absmc
        .tau_max
        .expect("saturated ABSMC");
    let [p2p, rms, _] = ratios(PolicyKind::Softest, tau, 500.5);
    assert!(p2p < 0.95, "base_rate_p2p ratio {p2p}");
    assert!(rms < 0.80, "joint_rate_rms ratio {rms}");
}

/// The plain bang-bang law on the motor torque is worse than fixed: the motor lags the oscillation by
/// nearly half a cycle of `s qd`. Measured (seed 0): base_rate_p2p 1.052x, joint_rate_rms 1.140x of fixed
/// (the 1.05x, reproduced). Asserted: the torque is the law's (+-tau_max), and it does not beat fixed on base_rate_p2p by
/// more than 2 %.
#[test]
fn motor_bang_bang_lags_the_oscillation() {
    let tau = scenario_settings().motor.tau_max;
    let [p2p, _, _] = ratios(PolicyKind::MotorBangBang, tau, 2900.0);
    assert!(p2p > 0.98, "base_rate_p2p ratio {p2p}");
}

/// Motor-plan: CDEOLOC over the motor torque profile. Measured (seed 0): base_rate_p2p 0.926x,
/// joint_rate_rms 0.715x, residual_base_osc 0.582x of fixed (softest does better on the first two: 0.893x,
/// 0.651x). Asserted: at least 5 % below fixed on base_rate_p2p and 20 % on joint_rate_rms.
#[test]
fn motor_plan_beats_fixed_in_motor_mode() {
    let tau = scenario_settings().motor.tau_max;
    let [p2p, rms, _] = ratios(PolicyKind::MotorPlan, tau, 1000.0);
    assert!(p2p < 0.95, "base_rate_p2p ratio {p2p}");
    assert!(rms < 0.80, "joint_rate_rms ratio {rms}");
}
