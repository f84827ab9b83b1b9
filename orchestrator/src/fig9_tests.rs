//! Fig. 9's statistics on a synthetic trajectory, against a hand computation: the reference of a
//! step from rest has the closed form of a triple pole, `D + (theta0 - D) e^{-w t} (1 + w t +
//! (w t)^2 / 2)`, independent of the filter's stepping code.

use super::*;
use std::path::Path;
use vsj_protocol::StepReply;

/// One motor held at theta_r = 0 for t = 0, 0.01, ..., 0.04 (the last point without a command),
/// desired angle 1 rad throughout, torques 1, -2, 3, -4 N m.
fn synthetic() -> Trajectory {
    let mut t = Trajectory::new(vec!["theta_r[1]".into()], Some(1));
    let torques = [1.0, -2.0, 3.0, -4.0];
    for k in 0..5 {
        let reply = torques.get(k).map(|&torque| StepReply {
            version: 1,
            seq: k as u64,
            tau_d: vec![0.0],
            brake: vec![true],
            tau_r: vec![torque],
            k_cmd: vec![800.0],
            k_desired: vec![800.0],
            theta_r_desired: vec![1.0],
            stats: None,
        });
        t.push(k as f64 * 0.01, &[0.0], reply.as_ref());
    }
    t
}

/// The triple pole's step response from rest at 0 towards 1, at `t` (s), bandwidth `w` (rad/s).
fn closed_form(w: f64, t: f64) -> f64 {
    let x = w * t;
    1.0 - (-x).exp() * (1.0 + x + 0.5 * x * x)
}

#[test]
fn the_statistics_match_a_hand_computation() {
    let w = 10.0;
    let fig = fig9(&synthetic(), 0.0, w).unwrap();
    assert_eq!(fig.time, vec![0.0, 0.01, 0.02, 0.03]);
    // The reference ABSMC used at step k is the filter advanced k + 1 steps.
    let expected: Vec<f64> = (1..=4).map(|k| closed_form(w, k as f64 * 0.01)).collect();
    for (got, want) in fig.motors[0].reference.iter().zip(&expected) {
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
    let s = fig.stats()[0];
    assert_eq!(s.joint, 1);
    // theta_r = 0, so e = -theta_rd: the largest is the last; the RMS over the four.
    assert!((s.error_reference.max_abs - expected[3]).abs() < 1e-12);
    let rms = (expected.iter().map(|e| e * e).sum::<f64>() / 4.0).sqrt();
    assert!((s.error_reference.rms - rms).abs() < 1e-12);
    assert_eq!(s.error_desired.max_abs, 1.0);
    assert_eq!(s.error_desired.rms, 1.0);
    assert_eq!(s.torque.max_abs, 4.0);
    assert!((s.torque.rms - (30.0f64 / 4.0).sqrt()).abs() < 1e-12);
    // From 0.02 s on: two rows, the reference still built from t = 0.
    let late = fig9(&synthetic(), 0.02, w).unwrap();
    assert_eq!(late.time, vec![0.02, 0.03]);
    assert!((late.motors[0].reference[0] - expected[2]).abs() < 1e-12);
    assert_eq!(late.stats()[0].torque.max_abs, 4.0);
    assert!((late.stats()[0].torque.rms - (12.5f64).sqrt()).abs() < 1e-12);
    let table = fig.table();
    assert!(table.contains("| 1 | "), "{table}");
    assert!(table.contains("4.00 / 2.74 N m"), "{table}");
    assert!(table.contains("1.000 / 1.000 rad"), "{table}");
}

#[test]
fn the_plot_is_written() {
    let dir = std::env::temp_dir().join(format!("vsj-fig9-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("fig9.png");
    fig9(&synthetic(), 0.0, 10.0).unwrap().plot(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unusable_trajectories_are_refused_with_the_reason() {
    let e = fig9(&synthetic(), 0.05, 10.0).unwrap_err().to_string();
    assert!(e.contains("no commanded step at or after t = 0.05"), "{e}");
    let mut alone = synthetic();
    alone.joints = None;
    assert!(fig9(&alone, 0.0, 10.0)
        .unwrap_err()
        .to_string()
        .contains("commands"));
    let mut other = synthetic();
    other.outputs = vec!["x".into()];
    let e = fig9(&other, 0.0, 10.0).unwrap_err().to_string();
    assert!(e.contains("no column theta_r[1]"), "{e}");
    assert!(fig9(&synthetic(), 0.0, 0.0).is_err());
}

#[test]
fn the_bandwidth_is_the_policys_setting_or_the_controllers_default() {
    let text = "[experiment]\nstop = 1.0\nstep = 0.01\n[fmu]\npath = \"x.fmu\"\n\
                [controller.settings.soft_grasp.absmc]\nreference_bandwidth = 20.0\n";
    let s = Scenario::parse(text, Path::new("s.toml")).unwrap();
    assert_eq!(
        reference_bandwidth(&s, PolicyKind::SoftGrasp).unwrap(),
        20.0
    );
    assert_eq!(
        reference_bandwidth(&s, PolicyKind::Switching).unwrap(),
        20.0
    );
    assert_eq!(
        reference_bandwidth(&s, PolicyKind::Fixed).unwrap(),
        DEFAULT_BANDWIDTH
    );
    let bad = text.replace("20.0", "-1.0");
    let s = Scenario::parse(&bad, Path::new("s.toml")).unwrap();
    assert!(reference_bandwidth(&s, PolicyKind::SoftGrasp).is_err());
}
