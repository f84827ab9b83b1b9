//! The defects found by tracing CDEOLOC on the functions it lost (issue 11, item 8), each held by a test that fails
//! without its fix (`first_level = parent`; `reseed_on_cycle` doing nothing), and the trace's own promise.

use cdeoloc::benchmarks::{
    run_benchmark, run_benchmark_with, Algorithm, AlgorithmConfig, BenchFunction,
};
use cdeoloc::orthogonal_crossover::{FirstLevel, OrthogonalArray};
use cdeoloc::{Cdeoloc, CdeolocConfig};

fn benchmark_config(dim: usize, evals: u32) -> CdeolocConfig {
    match Algorithm::Cdeoloc.benchmark_config(dim, evals) {
        AlgorithmConfig::Cdeoloc(config) => config,
        AlgorithmConfig::De(_) => unreachable!(),
    }
}

/// The longest run of consecutive generations in which some cell was dead, over the traced generations.
fn longest_dead_streak(solver: &Cdeoloc) -> usize {
    let trace = solver.trace();
    let cells = trace[0].alive.len();
    (0..cells)
        .map(|cell| {
            let (mut streak, mut longest) = (0, 0);
            for generation in trace {
                streak = if generation.alive[cell] {
                    0
                } else {
                    streak + 1
                };
                longest = longest.max(streak);
            }
            longest
        })
        .max()
        .unwrap()
}

#[test]
fn every_cell_keeps_evolving_once_the_automaton_has_cycled() {
    // Every rule enters a cycle within a few generations on these grids; without re-seeding on a repeated state
    // (off by default: it costs the online controller its diversity), the cells dead throughout that cycle never
    // evolve again (2 of 25 in the median run).
    let problem = BenchFunction::Sphere.problem(5).unwrap();
    for (np, rule) in [
        (5, cdeoloc::CaRule::Rule3),
        (4, cdeoloc::CaRule::Rule3),
        (5, cdeoloc::CaRule::Rule2),
    ] {
        for seed in 0..5 {
            let config = CdeolocConfig {
                np,
                ca_rule: rule,
                seed,
                generations: 150,
                eval_budget: 1_000_000,
                reseed_on_cycle: true,
                ..CdeolocConfig::default()
            };
            let mut solver = Cdeoloc::new(config, problem.bounds()).unwrap();
            solver.set_tracing(true);
            solver.solve(&problem, problem.bounds());
            assert_eq!(solver.trace().len(), 150);
            let streak = longest_dead_streak(&solver);
            assert!(
                streak < 40,
                "np {np} {rule:?} seed {seed}: a cell was dead for {streak} generations"
            );
        }
    }
}

#[test]
fn the_pure_mutant_is_one_of_each_cells_trials() {
    // The paper's levels stand for "the mutation individual or the original individual, respectively": row 0 of
    // L_Q(2^d) is the pure mutant, and every row but the parent is evaluated (no row is the parent from d = 3 on).
    let config = CdeolocConfig::default();
    assert_eq!(config.first_level, FirstLevel::Mutant);
    for dim in [1, 2, 3, 5, 10] {
        let array = OrthogonalArray::two_level(dim);
        assert!(FirstLevel::Mutant
            .takes_mutant(&array.row(0))
            .iter()
            .all(|&m| m));
        let problem = BenchFunction::Rosenbrock.problem(dim).unwrap();
        let mut solver = Cdeoloc::new(
            CdeolocConfig {
                generations: 20,
                eval_budget: 1_000_000,
                ..config.clone()
            },
            problem.bounds(),
        )
        .unwrap();
        solver.set_tracing(true);
        solver.solve(&problem, problem.bounds());
        for generation in solver.trace() {
            let live = generation.alive.iter().filter(|&&a| a).count() as u32;
            // For d = 1 and 2 the last row is all second level, the parent itself, and is not evaluated again.
            let rows = if dim <= 2 {
                array.rows() as u32 - 1
            } else {
                array.rows() as u32
            };
            assert_eq!(generation.row_evaluations, live * rows, "d {dim}");
        }
    }
}

#[test]
fn rosenbrock_5_at_20000_evaluations_beats_de_as_issue_11_asked() {
    // With row 0 as the parent: CDEOLOC 0.60 against DE's 0.16 (medians over 11 seeds); with the pure mutant, 0.021.
    let cdeoloc =
        run_benchmark(BenchFunction::Rosenbrock, 5, 20_000, 11, Algorithm::Cdeoloc).unwrap();
    let de = run_benchmark(BenchFunction::Rosenbrock, 5, 20_000, 11, Algorithm::De).unwrap();
    assert!(
        cdeoloc.median < 0.5 * de.median,
        "{} vs {}",
        cdeoloc.median,
        de.median
    );
    let before = run_benchmark_with(
        BenchFunction::Rosenbrock,
        5,
        11,
        &AlgorithmConfig::Cdeoloc(CdeolocConfig {
            first_level: FirstLevel::Parent,
            ..benchmark_config(5, 20_000)
        }),
    )
    .unwrap();
    assert!(
        before.median > de.median,
        "the old behaviour lost: {} vs {}",
        before.median,
        de.median
    );
}

#[test]
fn tracing_changes_no_result() {
    let problem = BenchFunction::RotatedRastrigin.problem(4).unwrap();
    let config = CdeolocConfig {
        generations: 30,
        eval_budget: 3000,
        seed: 9,
        ..CdeolocConfig::default()
    };
    let mut plain = Cdeoloc::new(config.clone(), problem.bounds()).unwrap();
    let mut traced = Cdeoloc::new(config, problem.bounds()).unwrap();
    traced.set_tracing(true);
    for _ in 0..3 {
        assert_eq!(
            plain.solve(&problem, problem.bounds()),
            traced.solve(&problem, problem.bounds())
        );
    }
    assert_eq!(plain.population(), traced.population());
    assert_eq!(traced.trace().len(), 90);
    let spent: u32 = traced
        .trace()
        .iter()
        .map(|g| g.row_evaluations + g.prediction_evaluations)
        .sum();
    // Three calls: 32 opposition candidates, then 16 re-evaluations twice, and the generations' trials.
    assert!(spent > 0 && spent <= 3 * 3000 - 32 - 2 * 16);
    traced.set_tracing(false);
    assert!(traced.trace().is_empty());
}
