//! Times one warm-start `solve` with the default settings on a cheap 2-D objective: the optimiser's share of a
//! 10 ms control step, apart from the objective's own cost.

use std::hint::black_box;

use cdeoloc::{Bounds, Cdeoloc, CdeolocConfig};
use criterion::{criterion_group, criterion_main, Criterion};

fn warm_start_step(c: &mut Criterion) {
    let bounds =
        Bounds::new(vec![1000.0, 1000.0], vec![5000.0, 5000.0]).expect("valid stiffness box");
    let mut solver =
        Cdeoloc::new(CdeolocConfig::default(), &bounds).expect("default settings are valid");
    let mut step = 0u32;
    let target = |step: u32| {
        let t = f64::from(step) * 0.01;
        [3000.0 + 500.0 * t.sin(), 2500.0 + 300.0 * t.cos()]
    };
    // The first call initialises; the benchmark measures the calls after it, as in the control loop.
    let first = target(0);
    solver.solve(
        &|x: &[f64]| (x[0] - first[0]).powi(2) + (x[1] - first[1]).powi(2),
        &bounds,
    );
    c.bench_function("cdeoloc warm-start solve, d = 2, default config", |b| {
        b.iter(|| {
            step = step.wrapping_add(1);
            let centre = target(step);
            let objective = |x: &[f64]| (x[0] - centre[0]).powi(2) + (x[1] - centre[1]).powi(2);
            black_box(solver.solve(&objective, black_box(&bounds)))
        })
    });
}

criterion_group!(benches, warm_start_step);
criterion_main!(benches);
