//! Property tests: whatever the box, seed, grid, budget or objective, answers stay inside the bounds and within
//! the budget.

use cdeoloc::{de, Bounds, Cdeoloc, CdeolocConfig, DeConfig};
use proptest::prelude::*;

/// A box of 1-5 dimensions with random offsets and widths from 1e-3 to 200.
fn boxes() -> impl Strategy<Value = Bounds> {
    prop::collection::vec((-100.0f64..100.0, 1e-3f64..200.0), 1..=5).prop_map(|intervals| {
        let lo: Vec<f64> = intervals.iter().map(|(a, _)| *a).collect();
        let hi: Vec<f64> = intervals.iter().map(|(a, w)| a + w).collect();
        Bounds::new(lo, hi).expect("positive widths make a valid box")
    })
}

/// Objectives that push towards the edges, have their optimum outside the box, or return NaN on part of it.
fn objective(kind: u8, x: &[f64]) -> f64 {
    match kind % 4 {
        0 => x.iter().sum(),
        1 => x.iter().map(|v| (v - 1e3).powi(2)).sum(),
        2 => {
            if x[0].fract().abs() < 0.5 {
                f64::NAN
            } else {
                -x.iter().map(|v| v.abs()).sum::<f64>()
            }
        }
        _ => x.iter().map(|v| (3.0 * v).sin()).product(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn cdeoloc_answers_lie_inside_the_bounds(
        first in boxes(),
        shift in -50.0f64..50.0,
        seed in any::<u64>(),
        np in 3usize..=5,
        budget in 1u32..400,
        kind in any::<u8>(),
        parallel in any::<bool>(),
    ) {
        let config = CdeolocConfig {
            np,
            seed,
            eval_budget: budget,
            generations: 50,
            parallel,
            ..CdeolocConfig::default()
        };
        let f = |x: &[f64]| objective(kind, x);
        let mut solver = Cdeoloc::new(config, &first).unwrap();
        let solution = solver.solve(&f, &first);
        prop_assert!(first.contains(&solution.best), "{:?} outside {:?}", solution.best, first);
        prop_assert!(solution.evaluations <= budget);
        // The box moves between calls: every member and the answer follow it.
        let lo: Vec<f64> = first.lo().iter().map(|a| a + shift).collect();
        let hi: Vec<f64> = first.hi().iter().map(|b| b + shift).collect();
        let moved = Bounds::new(lo, hi).unwrap();
        let solution = solver.solve(&f, &moved);
        prop_assert!(moved.contains(&solution.best), "{:?} outside {:?}", solution.best, moved);
        prop_assert!(solver.population().iter().all(|m| moved.contains(m)));
        prop_assert!(solution.evaluations <= budget);
    }

    #[test]
    fn de_answers_lie_inside_the_bounds(
        bounds in boxes(),
        seed in any::<u64>(),
        population in 4usize..=20,
        budget in 1u32..400,
        kind in any::<u8>(),
        cr in 0.0f64..=1.0,
    ) {
        let config = DeConfig {
            population,
            seed,
            cr,
            eval_budget: budget,
            generations: 50,
            ..DeConfig::default()
        };
        let solution = de::minimize(&|x: &[f64]| objective(kind, x), &bounds, &config).unwrap();
        prop_assert!(bounds.contains(&solution.best), "{:?} outside {:?}", solution.best, bounds);
        prop_assert!(solution.evaluations <= budget);
    }
}
