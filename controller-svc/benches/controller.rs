//! Criterion benchmarks of the control step's parts: one soft-grasp step (= one CDEOLOC solve at the default
//! settings for the two-joint policy, from a post-impact state, warm-started), one eq. (30) rollout, and one ABSMC
//! update. Before criterion runs, the soft-grasp step's p50/p99/max over 2000 warm steps is printed, since the
//! target is a p99 under 2 ms on one core.

use std::hint::black_box;
use std::time::Instant;

use controller::absmc::{Absmc, AbsmcConfig};
use controller::policy::{
    FixedStiffness, FixedStiffnessConfig, Policy, SoftGrasp, SoftGraspConfig,
};
use controller::rollout::{RolloutConfig, StiffnessRollout};
use controller::simulation::{plant_state, run_closed_loop};
use criterion::{criterion_group, Criterion};
use vsj_dynamics::{Params, StiffnessMode};
use vsj_protocol::PlantState;

/// The plant 0.2 s after the impact ended (fixed stiffness, braked): joints and base ringing.
fn post_impact_state() -> PlantState {
    let params = Params {
        stiffness_mode: StiffnessMode::Direct,
        ..Params::default()
    };
    let mut fixed = FixedStiffness::new(FixedStiffnessConfig::default()).unwrap();
    let samples = run_closed_loop(&mut fixed, params, 230, 0.01).unwrap();
    plant_state(&samples.last().unwrap().outputs)
}

fn warm_policy(state: &PlantState) -> SoftGrasp {
    let mut policy = SoftGrasp::new(SoftGraspConfig::default()).unwrap();
    policy.step(2.0, 0.01, true, state).unwrap(); // the contact latches the brakes
    policy.step(2.1, 0.01, false, state).unwrap(); // the first solve initialises the population
    policy
}

fn tail_latency() {
    let state = post_impact_state();
    let mut policy = warm_policy(&state);
    let mut micros: Vec<f64> = (0..2000)
        .map(|j| {
            let started = Instant::now();
            black_box(
                policy
                    .step(2.1 + 0.01 * j as f64, 0.01, false, &state)
                    .unwrap(),
            );
            started.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    micros.sort_by(f64::total_cmp);
    let q = |p: f64| micros[((micros.len() - 1) as f64 * p).round() as usize];
    eprintln!(
        "soft-grasp step over 2000 warm solves: mean {:.0} us, p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        micros.iter().sum::<f64>() / micros.len() as f64,
        q(0.5),
        q(0.99),
        q(1.0)
    );
}

fn benches(c: &mut Criterion) {
    let state = post_impact_state();
    let mut policy = warm_policy(&state);
    let mut t = 2.1;
    c.bench_function(
        "soft_grasp_step (one CDEOLOC solve, default settings)",
        |b| {
            b.iter(|| {
                t += 0.01;
                black_box(policy.step(t, 0.01, false, black_box(&state)).unwrap())
            })
        },
    );

    let mut rollout = StiffnessRollout::new(&Params::default(), RolloutConfig::default()).unwrap();
    rollout.set_state(&state).unwrap();
    c.bench_function("fitness_rollout (eq. 30, default horizon)", |b| {
        b.iter(|| black_box(rollout.cost(black_box(&[1200.0, 2400.0]))))
    });

    let mut absmc = Absmc::new(AbsmcConfig::default()).unwrap();
    let mut theta = 10.0;
    c.bench_function("absmc_update", |b| {
        b.iter(|| {
            theta += 1e-6;
            black_box(absmc.update(0.01, black_box(theta), 0.1, 12.0).unwrap())
        })
    });
}

criterion_group!(group, benches);

fn main() {
    tail_latency();
    group();
    Criterion::default().configure_from_args().final_summary();
}
