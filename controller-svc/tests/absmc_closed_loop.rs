//! ABSMC in closed loop with the adjustment-motor model of the physics crate's reference joint
//! (J_r = 0.106 kg m^2, phi_r = 0.5 N m s/rad; the controller's J^ and phi^ at 80 %), with the tau_R disturbance
//! of `StiffnessMap::resistance_torque` driven by a nonzero deflection signal, over a reference sweep (steps to
//! both stops and between, a sinusoid, a final hold). Then on the full plant in motor mode.

use controller::absmc::{Absmc, AbsmcConfig};
use controller::policy::{FixedStiffness, FixedStiffnessConfig, SoftGrasp, SoftGraspConfig};
use controller::simulation::{
    run_closed_loop, sweep_deflection, sweep_target, AdjustMotorRig, MotorRecord, SWEEP_DURATION_S,
};
use vsj_dynamics::{Params, StiffnessMap, StiffnessMode};

fn sweep(boundary_layer: f64, control_dt: f64) -> MotorRecord {
    let params = Params::default();
    assert_eq!((params.joints[0].jr, params.joints[0].phir), (0.106, 0.5));
    let map = StiffnessMap::new(&params.vsj);
    let top = map.theta_r_max();
    let rig = AdjustMotorRig {
        joint: &params.joints[0],
        map: &map,
        control_dt,
        substeps: 10,
    };
    let mut absmc = Absmc::new(AbsmcConfig {
        boundary_layer,
        ..AbsmcConfig::default()
    })
    .unwrap();
    assert!((absmc.config().j_hat - 0.8 * 0.106).abs() < 1e-12);
    rig.run(
        &mut absmc,
        0.0,
        SWEEP_DURATION_S,
        &|t| sweep_target(top, t),
        &sweep_deflection,
    )
    .unwrap()
}

/// max |e| over samples with t in [from, to).
fn max_error(record: &MotorRecord, from: f64, to: f64) -> f64 {
    record
        .t
        .iter()
        .zip(&record.error)
        .filter(|(&t, _)| t >= from && t < to)
        .fold(0.0, |m, (_, e)| m.max(e.abs()))
}

fn check(label: &str, record: &MotorRecord, final_bound: f64) {
    let max_e = max_error(record, 0.0, SWEEP_DURATION_S);
    let final_e = record.error.last().unwrap().abs();
    let max_tau = record.torque.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!("[{label}] max |e| {max_e:.4e} rad, final |e| {final_e:.4e} rad, max |tau| {max_tau:.3} N m");
    // Bounded: measured 0.15-0.19 rad during the full-range steps (J^ 20 % low against 100 rad/s^2 references).
    assert!(max_e < 0.3, "{label}: max |e| = {max_e}");
    // Converging: the last 0.5 s of every step segment is well inside the transient (measured <= 1.9e-2 rad
    // with sat at 10 ms, the worst being the step onto the upper stop; <= 8.4e-4 rad with sgn at 1 ms).
    for segment in 0..5 {
        let end = 3.0 * (segment + 1) as f64;
        let settled = max_error(record, end - 0.5, end);
        eprintln!("[{label}]   step {segment}: max |e| over the last 0.5 s = {settled:.3e} rad");
        assert!(
            settled < 0.05,
            "{label}: step {segment} settles to {settled}"
        );
    }
    assert!(final_e < final_bound, "{label}: final |e| = {final_e}");
    assert!(max_tau < 25.0, "{label}: max |tau| = {max_tau}");
    assert!(record.theta.iter().all(|v| v.is_finite()));
}

/// sat with the default boundary layer (0.5 rad/s) at the 10 ms co-simulation step.
#[test]
fn sat_tracks_the_sweep_at_10_ms() {
    check("sat, 10 ms", &sweep(0.5, 0.01), 5e-3);
}

/// The paper's sgn (Phi = 0). At a 10 ms held torque the switching term makes the estimate rho^ wind up
/// (discrete-time chattering: rho^ dt / J_r exceeds any velocity band), so sgn is tested at a 1 ms control rate.
#[test]
fn sgn_tracks_the_sweep_at_1_ms() {
    check("sgn, 1 ms", &sweep(0.0, 0.001), 1e-3);
}

/// The full plant in motor mode: the fixed policy holds k = 1500 through ABSMC, across the impact (tau_R from
/// the real spring deflection); then soft-grasp in motor mode runs the scenario with reachable-stiffness bounds.
#[test]
fn motor_mode_tracks_stiffness_on_the_full_plant() {
    let mut params = Params {
        stiffness_mode: StiffnessMode::Motor,
        ..Params::default()
    };
    params.init.k = vec![1500.0; 2];
    let mut fixed = FixedStiffness::new(FixedStiffnessConfig {
        mode: StiffnessMode::Motor,
        stiffness: 1500.0,
        ..FixedStiffnessConfig::default()
    })
    .unwrap();
    let samples = run_closed_loop(&mut fixed, params.clone(), 500, 0.01).unwrap();
    let worst = samples
        .iter()
        .flat_map(|s| s.outputs.k.iter().map(|k| (k - 1500.0).abs()))
        .fold(0.0, f64::max);
    let last = &samples.last().unwrap().outputs;
    eprintln!(
        "[motor, fixed 1500] max |k - 1500| = {worst:.3} N m/rad, final k = {:?}",
        last.k
    );
    assert!(worst < 15.0, "k strays by {worst}");
    assert!(
        last.k.iter().all(|k| (k - 1500.0).abs() < 1.0),
        "{:?}",
        last.k
    );

    params.init.k = vec![3000.0; 2];
    let mut soft = SoftGrasp::new(SoftGraspConfig {
        mode: StiffnessMode::Motor,
        ..SoftGraspConfig::default()
    })
    .unwrap();
    let samples = run_closed_loop(&mut soft, params, 500, 0.01).unwrap();
    let mut tracking = 0.0f64;
    let mut k_min_seen = f64::INFINITY;
    for s in &samples {
        for &k in &s.outputs.k {
            assert!((500.0 - 1e-9..=3000.0 + 1e-9).contains(&k));
            k_min_seen = k_min_seen.min(k);
        }
        if let Some(c) = &s.command {
            assert!(c.tau_r.iter().all(|v| v.is_finite()));
            // The desired stiffness of a step lies in that step's reachable interval, so it is near the actual k.
            for (kd, k) in c.k_desired.iter().zip(&s.outputs.k) {
                tracking = tracking.max((kd - k).abs());
            }
        }
    }
    eprintln!("[motor, soft-grasp] max |k_desired - k| = {tracking:.1} N m/rad, lowest k = {k_min_seen:.1}");
    assert!(
        k_min_seen < 2990.0,
        "soft-grasp in motor mode never moved the stiffness"
    );
}
