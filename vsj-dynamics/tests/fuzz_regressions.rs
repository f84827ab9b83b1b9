//! Regression tests for what the fuzz targets found (docs/fuzzing.md).

use vsj_dynamics::{Params, Plant};

/// From fuzz/corpus/fmu_state/crash-subnormal-lever-length: a saved state whose plant had
/// vsj.L = 5.18067e-319. Every parameter was finite and positive, but K0 = 2 ks L^2 underflowed
/// to 0, the upper stop of the adjustment motor became NaN, and Plant::new panicked in
/// `f64::clamp`. Such parameters are now refused.
#[test]
fn parameters_that_give_a_degenerate_stiffness_map_are_refused() {
    type Change = fn(&mut Params);
    let cases: [(&str, Change); 3] = [
        ("subnormal L", |p| p.vsj.l = 5.18067e-319),
        ("K0 overflows", |p| {
            p.vsj.ks = 1e300;
            p.vsj.l = 1e10
        }),
        ("subnormal ks", |p| p.vsj.ks = 5e-324),
    ];
    for (what, change) in cases {
        let mut params = Params::default();
        change(&mut params);
        let err = params.validate().expect_err(what).to_string();
        assert!(err.contains("stiffness map"), "{what}: {err}");
        assert!(Plant::new(params, 0.0).is_err(), "{what}");
    }
    // The reference parameters, and a small but ordinary lever, still build a plant.
    Plant::new(Params::default(), 0.0).unwrap();
    let mut small = Params::default();
    small.vsj.l = 1e-3;
    small.vsj.lead = 1e-5;
    Plant::new(small, 0.0).unwrap();
}
