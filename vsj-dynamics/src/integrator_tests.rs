//! Tests of `integrator.rs`.

use super::*;

/// Order conditions of a 5th-order method (Butcher trees up to order 5, the ones with c).
#[test]
fn tableau_satisfies_order_conditions() {
    let b = WEIGHTS;
    let c = NODES;
    for (q, expected) in [(0, 1.0), (1, 0.5), (2, 1.0 / 3.0), (3, 0.25), (4, 0.2)] {
        let s: f64 = (0..7).map(|i| b[i] * c[i].powi(q)).sum();
        assert!((s - expected).abs() < 1e-14, "sum b c^{q} = {s}");
    }
    // row sums equal the nodes
    for i in 0..7 {
        let s: f64 = STAGES[i].iter().sum();
        assert!((s - c[i]).abs() < 1e-14, "row {i}");
    }
    // sum b_i a_ij c_j = 1/6, sum b_i c_i a_ij c_j = 1/8, sum b_i a_ij c_j^2 = 1/12
    let bac: f64 = (0..7)
        .map(|i| b[i] * (0..6).map(|j| STAGES[i][j] * c[j]).sum::<f64>())
        .sum();
    assert!((bac - 1.0 / 6.0).abs() < 1e-14);
    let bcac: f64 = (0..7)
        .map(|i| b[i] * c[i] * (0..6).map(|j| STAGES[i][j] * c[j]).sum::<f64>())
        .sum();
    assert!((bcac - 1.0 / 8.0).abs() < 1e-14);
    let bac2: f64 = (0..7)
        .map(|i| b[i] * (0..6).map(|j| STAGES[i][j] * c[j] * c[j]).sum::<f64>())
        .sum();
    assert!((bac2 - 1.0 / 12.0).abs() < 1e-14);
    // the embedded method is consistent: error weights sum to zero
    let e: f64 = ERROR_WEIGHTS.iter().sum();
    assert!(e.abs() < 1e-15);
}

struct Oscillator;
impl OdeSystem for Oscillator {
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = -y[0];
    }
}

#[test]
fn adaptive_meets_tolerance_on_harmonic_oscillator() {
    let mut y = [1.0, 0.0];
    let mut solver = Dopri5::new(2);
    let tol = Tolerance {
        rtol: 1e-10,
        atol: 1e-12,
        max_step: 1.0,
    };
    let stats = solver
        .integrate(&mut Oscillator, &mut y, 0.0, 10.0, &tol)
        .unwrap();
    assert!((y[0] - 10f64.cos()).abs() < 1e-8, "{}", y[0]);
    assert!(stats.rejected < stats.accepted);
}

#[test]
fn a_span_too_long_for_its_max_step_stops_after_nmax_attempts() {
    let mut y = [1.0, 0.0];
    let mut solver = Dopri5::new(2);
    let tol = Tolerance {
        rtol: 1e-6,
        atol: 1e-9,
        max_step: 0.01,
    };
    let err = solver
        .integrate(&mut Oscillator, &mut y, 0.0, 1e300, &tol)
        .unwrap_err();
    let IntegrationError::TooManySteps { t, t1 } = err else {
        panic!("{err:?}");
    };
    assert_eq!(t1, 1e300);
    assert!(
        (t - MAX_ATTEMPTS as f64 * 0.01).abs() < 1.0,
        "stopped at {t}"
    );
    // The same span in steps the limit allows completes.
    let mut y = [1.0, 0.0];
    solver
        .integrate(
            &mut Oscillator,
            &mut y,
            0.0,
            0.5 * MAX_ATTEMPTS as f64 * 0.01,
            &tol,
        )
        .unwrap();
}

/// y' = t y, y(0) = 1: y = exp(t^2 / 2). A time-dependent right-hand side checks the stage
/// times as well as the weights.
struct Growth;
impl OdeSystem for Growth {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = t * y[0];
    }
}

#[test]
fn rk4_has_order_four_with_time_dependence() {
    let err = |steps| {
        let mut y = [1.0];
        let stats = Rk4::new(1).integrate(&mut Growth, &mut y, 0.0, 1.5, steps);
        assert_eq!(stats.evaluations, 4 * steps as u64);
        (y[0] - (1.5f64 * 1.5 / 2.0).exp()).abs()
    };
    let order = (err(40) / err(80)).log2();
    assert!((order - 4.0).abs() < 0.2, "order {order}");
    let mut y = [1.0, 0.0];
    Rk4::new(2).integrate(&mut Oscillator, &mut y, 0.0, 2.0, 200);
    assert!((y[0] - 2f64.cos()).abs() < 1e-8);
}

#[test]
fn dopri5_sees_the_stage_times() {
    let mut y = [1.0];
    let tol = Tolerance {
        rtol: 1e-11,
        atol: 1e-13,
        max_step: 0.1,
    };
    Dopri5::new(1)
        .integrate(&mut Growth, &mut y, 0.0, 1.5, &tol)
        .unwrap();
    assert!((y[0] - (1.5f64 * 1.5 / 2.0).exp()).abs() < 1e-9, "{}", y[0]);
    let mut y = [1.0];
    Dopri5::new(1).integrate_fixed(&mut Growth, &mut y, 0.0, 1.5, 30);
    assert!((y[0] - (1.5f64 * 1.5 / 2.0).exp()).abs() < 1e-7, "{}", y[0]);
}

#[test]
fn fixed_step_order_is_five_on_oscillator() {
    let err = |steps| {
        let mut y = [1.0, 0.0];
        Dopri5::new(2).integrate_fixed(&mut Oscillator, &mut y, 0.0, 2.0, steps);
        (y[0] - 2f64.cos()).hypot(y[1] + 2f64.sin())
    };
    let order = (err(20) / err(40)).log2();
    assert!((order - 5.0).abs() < 0.3, "order {order}");
}
