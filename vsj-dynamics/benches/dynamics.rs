//! Cost of the equations of motion and of plant steps, without any FMI layer.
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use vsj_dynamics::{Drive, Model, Params, Plant, Workspace};

fn derivatives(c: &mut Criterion) {
    let params = Params::default();
    let model = Model::new(&params).unwrap();
    let mut ws = Workspace::new(&model);
    let lay = model.layout;
    let mut y = model.initial_state(&params);
    for (i, v) in y.iter_mut().enumerate() {
        *v += 0.01 * i as f64;
    }
    let drive = Drive::idle(2, 3000.0);
    let mut dy = vec![0.0; lay.dim()];
    c.bench_function("derivatives (n = 2)", |b| {
        b.iter(|| model.derivatives(&mut ws, black_box(&y), &drive, &mut dy))
    });
}

fn plant_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("plant");
    group.sample_size(20);
    group.bench_function("paper scenario, 500 steps of 0.01 s", |b| {
        b.iter(|| {
            let mut plant = Plant::new(Params::default(), 0.0).unwrap();
            for _ in 0..500 {
                plant.advance(0.01).unwrap();
            }
            black_box(plant.state()[0])
        })
    });
    group.finish();
}

criterion_group!(benches, derivatives, plant_steps);
criterion_main!(benches);
