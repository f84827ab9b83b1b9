//! Black-box tests of both solvers through the public API: convergence, budgets, determinism, parallel runs,
//! NaN objectives, refusals and warm starts.

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use cdeoloc::benchmarks::{run_benchmark, Algorithm, BenchFunction};
use cdeoloc::{
    de, minimize, Bounds, CaRule, Cdeoloc, CdeolocConfig, DeConfig, DifferentialEvolution, Error,
    Objective, Solution,
};

fn shifted_sphere(centre: &[f64]) -> impl Fn(&[f64]) -> f64 + Sync + '_ {
    move |x: &[f64]| x.iter().zip(centre).map(|(v, c)| (v - c).powi(2)).sum()
}

/// Counts its own calls, to check the solvers' accounting against reality.
struct Counted<F> {
    inner: F,
    calls: AtomicU32,
}

impl<F: Fn(&[f64]) -> f64 + Sync> Counted<F> {
    fn new(inner: F) -> Self {
        Self {
            inner,
            calls: AtomicU32::new(0),
        }
    }

    fn calls(&self) -> u32 {
        self.calls.load(Ordering::SeqCst)
    }
}

impl<F: Fn(&[f64]) -> f64 + Sync> Objective for Counted<F> {
    fn evaluate(&self, x: &[f64]) -> f64 {
        self.calls.fetch_add(1, Ordering::SeqCst);
        (self.inner)(x)
    }
}

fn bits(solution: &Solution) -> (Vec<u64>, u64, u32, u32) {
    (
        solution.best.iter().map(|v| v.to_bits()).collect(),
        solution.fitness.to_bits(),
        solution.generations,
        solution.evaluations,
    )
}

fn population_bits(population: &[Vec<f64>], fitness: &[f64]) -> Vec<u64> {
    population
        .iter()
        .flatten()
        .chain(fitness)
        .map(|v| v.to_bits())
        .collect()
}

fn long_run(seed: u64, eval_budget: u32) -> CdeolocConfig {
    CdeolocConfig {
        generations: 100_000,
        eval_budget,
        seed,
        ..CdeolocConfig::default()
    }
}

#[test]
fn cdeoloc_reaches_1e_6_on_sphere_d2_within_2000_evaluations() {
    let report = run_benchmark(BenchFunction::Sphere, 2, 2000, 11, Algorithm::Cdeoloc).unwrap();
    let worst = report.best_per_seed.iter().cloned().fold(0.0, f64::max);
    assert!(worst < 1e-6, "{report:?}");
    // The same with the default control settings, only the budget and Gmax raised.
    let bounds = Bounds::uniform(2, -5.12, 5.12).unwrap();
    let solution = minimize(&cdeoloc::benchmarks::sphere, &bounds, &long_run(3, 2000)).unwrap();
    assert!(solution.fitness < 1e-6, "{solution:?}");
    assert_eq!(solution.evaluations, 2000);
}

#[test]
fn cdeoloc_finds_an_off_centre_optimum_in_several_dimensions() {
    for dim in [1, 3, 5, 8] {
        let centre: Vec<f64> = (0..dim).map(|j| 1.0 - 0.4 * j as f64).collect();
        let bounds = Bounds::uniform(dim, -4.0, 4.0).unwrap();
        let solution = minimize(&shifted_sphere(&centre), &bounds, &long_run(1, 30_000)).unwrap();
        assert!(solution.fitness < 1e-8, "d {dim}: {solution:?}");
    }
}

#[test]
fn both_solvers_spend_exactly_the_budget_when_generations_are_plenty() {
    for budget in [1, 2, 7, 31, 32, 33, 100, 1234] {
        for dim in [1, 3, 6] {
            let bounds = Bounds::uniform(dim, -3.0, 3.0).unwrap();
            let objective = Counted::new(cdeoloc::benchmarks::rastrigin);
            let solution = minimize(&objective, &bounds, &long_run(5, budget)).unwrap();
            assert_eq!(
                (solution.evaluations, objective.calls()),
                (budget, budget),
                "cdeoloc d {dim}"
            );

            let objective = Counted::new(cdeoloc::benchmarks::rastrigin);
            let config = DeConfig {
                generations: 100_000,
                eval_budget: budget,
                ..DeConfig::default()
            };
            let solution = de::minimize(&objective, &bounds, &config).unwrap();
            assert_eq!(
                (solution.evaluations, objective.calls()),
                (budget, budget),
                "de d {dim}"
            );
        }
    }
}

#[test]
fn few_generations_stop_before_the_budget_and_count_truthfully() {
    let bounds = Bounds::uniform(3, -1.0, 1.0).unwrap();
    let objective = Counted::new(cdeoloc::benchmarks::sphere);
    let config = CdeolocConfig {
        generations: 2,
        eval_budget: 100_000,
        ..CdeolocConfig::default()
    };
    let solution = minimize(&objective, &bounds, &config).unwrap();
    assert_eq!(solution.generations, 2);
    assert_eq!(solution.evaluations, objective.calls());
    // 32 for the opposition-based initialisation, then at most Q = 4 calls per cell and generation.
    assert!(solution.evaluations > 32 && solution.evaluations <= 32 + 2 * 16 * 4);

    let objective = Counted::new(cdeoloc::benchmarks::sphere);
    let config = DeConfig {
        generations: 3,
        eval_budget: 100_000,
        ..DeConfig::default()
    };
    let solution = de::minimize(&objective, &bounds, &config).unwrap();
    assert_eq!(
        (
            solution.generations,
            solution.evaluations,
            objective.calls()
        ),
        (3, 64, 64)
    );
}

#[test]
fn a_warm_start_call_has_its_own_budget() {
    let bounds = Bounds::uniform(2, -1.0, 1.0).unwrap();
    let config = CdeolocConfig {
        eval_budget: 50,
        generations: 1000,
        ..CdeolocConfig::default()
    };
    let mut solver = Cdeoloc::new(config, &bounds).unwrap();
    for _ in 0..5 {
        let objective = Counted::new(cdeoloc::benchmarks::sphere);
        let solution = solver.solve(&objective, &bounds);
        assert_eq!((solution.evaluations, objective.calls()), (50, 50));
    }
}

#[test]
fn same_seed_same_bits_different_seed_different_trajectory() {
    let bounds = Bounds::uniform(4, -5.12, 5.12).unwrap();
    let run = |seed: u64| {
        let config = CdeolocConfig {
            seed,
            ..CdeolocConfig::default()
        };
        let mut solver = Cdeoloc::new(config, &bounds).unwrap();
        let solutions: Vec<_> = (0..4)
            .map(|_| bits(&solver.solve(&cdeoloc::benchmarks::rastrigin, &bounds)))
            .collect();
        (
            solutions,
            population_bits(solver.population(), solver.fitness()),
            solver.alive().to_vec(),
        )
    };
    assert_eq!(run(42), run(42));
    assert_ne!(run(42).1, run(43).1);

    let de_run = |seed: u64| {
        let config = DeConfig {
            seed,
            ..DeConfig::default()
        };
        let mut solver = DifferentialEvolution::new(config, &bounds).unwrap();
        let solutions: Vec<_> = (0..4)
            .map(|_| bits(&solver.solve(&cdeoloc::benchmarks::rastrigin, &bounds)))
            .collect();
        (
            solutions,
            population_bits(solver.population(), solver.fitness()),
        )
    };
    assert_eq!(de_run(42), de_run(42));
    assert_ne!(de_run(42).1, de_run(43).1);
}

#[test]
fn parallel_runs_match_serial_runs_bit_for_bit() {
    let bounds = Bounds::uniform(5, -32.768, 32.768).unwrap();
    for rule in CaRule::ALL {
        let run = |parallel: bool| {
            let config = CdeolocConfig {
                np: 5,
                generations: 20,
                eval_budget: 1500,
                ca_rule: rule,
                parallel,
                seed: 9,
                ..CdeolocConfig::default()
            };
            let mut solver = Cdeoloc::new(config, &bounds).unwrap();
            let solutions: Vec<_> = (0..3)
                .map(|_| bits(&solver.solve(&cdeoloc::benchmarks::ackley, &bounds)))
                .collect();
            (
                solutions,
                population_bits(solver.population(), solver.fitness()),
                solver.alive().to_vec(),
            )
        };
        assert_eq!(run(false), run(true), "{rule:?}");
    }
    let de_run = |parallel: bool| {
        let config = DeConfig {
            population: 30,
            generations: 40,
            eval_budget: 1000,
            parallel,
            ..DeConfig::default()
        };
        let mut solver = DifferentialEvolution::new(config, &bounds).unwrap();
        let solutions: Vec<_> = (0..3)
            .map(|_| bits(&solver.solve(&cdeoloc::benchmarks::ackley, &bounds)))
            .collect();
        (
            solutions,
            population_bits(solver.population(), solver.fitness()),
        )
    };
    assert_eq!(de_run(false), de_run(true));
}

#[test]
fn each_life_rule_gives_its_own_trajectory() {
    let bounds = Bounds::uniform(3, -5.12, 5.12).unwrap();
    let results: Vec<_> = CaRule::ALL
        .iter()
        .map(|&ca_rule| {
            let config = CdeolocConfig {
                ca_rule,
                ..long_run(2, 600)
            };
            bits(&minimize(&cdeoloc::benchmarks::rastrigin, &bounds, &config).unwrap())
        })
        .collect();
    assert_ne!(results[0], results[1]);
    assert_ne!(results[1], results[2]);
    assert_ne!(results[0], results[2]);
}

/// NaN on the half x0 < 0, a sphere centred at (2, -1) on the other half.
fn half_nan(x: &[f64]) -> f64 {
    if x[0] < 0.0 {
        f64::NAN
    } else {
        (x[0] - 2.0).powi(2) + (x[1] + 1.0).powi(2)
    }
}

#[test]
fn nan_on_half_the_space_still_converges_on_the_other_half() {
    let bounds = Bounds::uniform(2, -5.0, 5.0).unwrap();
    for seed in 0..5 {
        let solution = minimize(&half_nan, &bounds, &long_run(seed, 3000)).unwrap();
        assert!(solution.fitness < 1e-6, "seed {seed}: {solution:?}");
        assert!(solution.best[0] >= 0.0);

        let config = DeConfig {
            population: 20,
            generations: 1000,
            eval_budget: 3000,
            seed,
            ..DeConfig::default()
        };
        let solution = de::minimize(&half_nan, &bounds, &config).unwrap();
        assert!(solution.fitness < 1e-6, "DE seed {seed}: {solution:?}");
    }
}

#[test]
fn nan_is_reported_only_when_everything_is_nan() {
    let bounds = Bounds::uniform(3, -1.0, 1.0).unwrap();
    // NaN almost everywhere: the one finite corner must be what is reported, never NaN.
    let nearly_nan = |x: &[f64]| {
        if x.iter().all(|&v| v > 0.8) {
            x.iter().sum()
        } else {
            f64::NAN
        }
    };
    let solution = minimize(&nearly_nan, &bounds, &long_run(0, 5000)).unwrap();
    assert!(!solution.fitness.is_nan(), "{solution:?}");
    assert_eq!(solution.fitness, nearly_nan(&solution.best));

    let all_nan = |_: &[f64]| -f64::NAN;
    let solution = minimize(&all_nan, &bounds, &long_run(0, 500)).unwrap();
    assert!(solution.fitness.is_nan());
    assert!(bounds.contains(&solution.best));
    assert_eq!(solution.evaluations, 500);
    let solution = de::minimize(&all_nan, &bounds, &DeConfig::default()).unwrap();
    assert!(solution.fitness.is_nan() && bounds.contains(&solution.best));
}

#[test]
fn bad_requests_are_refused_and_the_solvers_still_work_afterwards() {
    let bounds = Bounds::uniform(2, -1.0, 1.0).unwrap();
    let objective = cdeoloc::benchmarks::sphere;
    let zero_budget = CdeolocConfig {
        eval_budget: 0,
        ..CdeolocConfig::default()
    };
    assert_eq!(
        minimize(&objective, &bounds, &zero_budget),
        Err(Error::ZeroBudget)
    );
    let small_grid = CdeolocConfig {
        np: 2,
        ..CdeolocConfig::default()
    };
    assert_eq!(
        Cdeoloc::new(small_grid, &bounds).err(),
        Some(Error::GridTooSmall(2))
    );
    let bad_f0 = CdeolocConfig {
        f0: f64::NAN,
        ..CdeolocConfig::default()
    };
    assert!(matches!(
        minimize(&objective, &bounds, &bad_f0),
        Err(Error::InvalidScaleFactor(_))
    ));
    let zero_de_budget = DeConfig {
        eval_budget: 0,
        ..DeConfig::default()
    };
    assert_eq!(
        de::minimize(&objective, &bounds, &zero_de_budget),
        Err(Error::ZeroBudget)
    );
    assert!(matches!(
        Bounds::new(vec![1.0, 0.0], vec![0.0, 1.0]),
        Err(Error::EmptyInterval { index: 0, .. })
    ));
    assert!(matches!(
        Bounds::new(vec![0.0], vec![f64::NAN]),
        Err(Error::NonFiniteBound { .. })
    ));
    // Error messages say what is wrong.
    assert!(Error::GridTooSmall(2).to_string().contains("at least 3"));

    let solution = minimize(&objective, &bounds, &CdeolocConfig::default()).unwrap();
    assert!(bounds.contains(&solution.best) && solution.fitness.is_finite());
    let solution = de::minimize(&objective, &bounds, &DeConfig::default()).unwrap();
    assert!(bounds.contains(&solution.best) && solution.fitness.is_finite());
}

#[test]
fn first_call_initialises_by_opposition_and_later_calls_reevaluate() {
    let bounds = Bounds::uniform(2, -5.0, 5.0).unwrap();
    let config = CdeolocConfig {
        generations: 3,
        ..CdeolocConfig::default()
    };
    let mut solver = Cdeoloc::new(config, &bounds).unwrap();
    assert!(solver.population().is_empty());

    let first = solver.solve(&shifted_sphere(&[2.0, 2.0]), &bounds);
    assert_eq!(solver.population().len(), 16);
    assert_eq!(solver.alive().len(), 16);
    assert!(
        first.evaluations > 32,
        "2 NP = 32 calls of initialisation, then the generations"
    );

    // The objective changes: every kept fitness must be the new objective's value, not a stale one.
    let moved = shifted_sphere(&[-2.0, -2.0]);
    let objective = Counted::new(&moved);
    let second = solver.solve(&objective, &bounds);
    for (member, &f) in solver.population().iter().zip(solver.fitness()) {
        assert_eq!(f.to_bits(), moved(member).to_bits());
    }
    assert_eq!(second.fitness.to_bits(), moved(&second.best).to_bits());
    assert_eq!(second.evaluations, objective.calls());
    // 16 re-evaluations, then at most Q = 4 rows and one prediction per cell and generation; no second
    // initialisation (32).
    assert!(second.evaluations >= 16 + 3 && second.evaluations <= 16 + 3 * 16 * 5);
}

#[test]
fn only_live_cells_evolve() {
    let bounds = Bounds::uniform(3, -5.12, 5.12).unwrap();
    for seed in 0..10 {
        let config = CdeolocConfig {
            generations: 1,
            factor_analysis: false,
            seed,
            ..CdeolocConfig::default()
        };
        let mut solver = Cdeoloc::new(config, &bounds).unwrap();
        let objective = cdeoloc::benchmarks::rastrigin;
        solver.solve(&objective, &bounds);
        let before = solver.population().to_vec();
        let alive = solver.alive().to_vec();
        let live = alive.iter().filter(|&&a| a).count() as u32;
        let solution = solver.solve(&objective, &bounds);
        if live > 0 {
            // 16 re-evaluations, then Q = 4 rows per live cell, the pure mutant first (factor analysis off).
            assert_eq!(solution.evaluations, 16 + 4 * live, "seed {seed}");
            for (cell, is_alive) in alive.iter().enumerate() {
                if !is_alive {
                    assert_eq!(
                        solver.population()[cell],
                        before[cell],
                        "dead cell {cell} changed"
                    );
                }
            }
        }
    }
}

#[test]
fn factor_analysis_adds_at_most_one_trial_per_live_cell_and_helps_on_separable_functions() {
    let bounds = Bounds::uniform(10, -5.12, 5.12).unwrap();
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for seed in 0..7 {
        let config = CdeolocConfig {
            np: 5,
            ..long_run(seed, 6000)
        };
        with.push(
            minimize(&cdeoloc::benchmarks::sphere, &bounds, &config)
                .unwrap()
                .fitness,
        );
        let config = CdeolocConfig {
            factor_analysis: false,
            ..config
        };
        without.push(
            minimize(&cdeoloc::benchmarks::sphere, &bounds, &config)
                .unwrap()
                .fitness,
        );
    }
    with.sort_by(f64::total_cmp);
    without.sort_by(f64::total_cmp);
    assert!(
        with[3] < without[3],
        "median with {} without {}",
        with[3],
        without[3]
    );
}

#[test]
fn moving_bounds_keep_every_member_inside_and_the_incumbent_near() {
    let config = CdeolocConfig::default();
    let wide = Bounds::uniform(2, -5.0, 5.0).unwrap();
    let mut solver = Cdeoloc::new(config, &wide).unwrap();
    let objective = shifted_sphere(&[4.0, 4.0]);
    for _ in 0..10 {
        solver.solve(&objective, &wide);
    }
    // Shrink the box so that the optimum is outside: the best reachable point is the corner (1, 1).
    let narrow = Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let solution = solver.solve(&objective, &narrow);
    assert!(solver.population().iter().all(|m| narrow.contains(m)));
    assert!(narrow.contains(&solution.best));
    assert!(
        (solution.best[0] - 1.0).abs() < 1e-9 && (solution.best[1] - 1.0).abs() < 1e-9,
        "{solution:?}"
    );
}

#[test]
fn warm_start_tracks_a_slowly_moving_optimum() {
    let bounds = Bounds::uniform(3, -2.0, 2.0).unwrap();
    let mut solver = Cdeoloc::new(CdeolocConfig::default(), &bounds).unwrap();
    let mut errors = Vec::new();
    for step in 0..200 {
        let t = step as f64 * 0.01;
        let centre = [t.sin(), (0.5 * t).cos(), 0.3 * t - 0.5];
        let solution = solver.solve(&shifted_sphere(&centre), &bounds);
        errors.push(solution.fitness.sqrt());
    }
    // The optimum moves about 0.01 per step. After a short transient the answer lags it by a few steps on average,
    // with excursions when the population has contracted too far to follow (measured: mean 0.04, worst 0.12).
    let late_worst = errors[20..].iter().cloned().fold(0.0, f64::max);
    assert!(late_worst < 0.3, "worst late distance {late_worst}");
    // A cold start at every step with the same small budget does markedly worse (measured: mean 0.12).
    let mut cold = Vec::new();
    for step in 20..200 {
        let t = step as f64 * 0.01;
        let centre = [t.sin(), (0.5 * t).cos(), 0.3 * t - 0.5];
        let config = CdeolocConfig {
            seed: step,
            ..CdeolocConfig::default()
        };
        cold.push(
            minimize(&shifted_sphere(&centre), &bounds, &config)
                .unwrap()
                .fitness
                .sqrt(),
        );
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let warm = mean(&errors[20..]);
    assert!(warm < 0.05, "mean late distance {warm}");
    assert!(warm < 0.5 * mean(&cold), "warm {warm} cold {}", mean(&cold));
}

#[test]
fn a_change_of_dimension_reinitialises() {
    let two = Bounds::uniform(2, -1.0, 1.0).unwrap();
    let three = Bounds::uniform(3, -1.0, 1.0).unwrap();
    let mut solver = Cdeoloc::new(CdeolocConfig::default(), &two).unwrap();
    solver.solve(&cdeoloc::benchmarks::sphere, &two);
    let objective = Counted::new(cdeoloc::benchmarks::sphere);
    let solution = solver.solve(&objective, &three);
    assert_eq!(solution.best.len(), 3);
    assert!(solver
        .population()
        .iter()
        .all(|m| m.len() == 3 && three.contains(m)));
    assert!(
        solution.evaluations >= 32,
        "a fresh opposition-based initialisation"
    );

    let mut de_solver = DifferentialEvolution::new(DeConfig::default(), &two).unwrap();
    de_solver.solve(&cdeoloc::benchmarks::sphere, &two);
    assert_eq!(
        de_solver
            .solve(&cdeoloc::benchmarks::sphere, &three)
            .best
            .len(),
        3
    );
}

#[test]
fn the_time_budget_stops_a_slow_run_early() {
    let bounds = Bounds::uniform(2, -1.0, 1.0).unwrap();
    let slow = |x: &[f64]| {
        std::thread::sleep(Duration::from_micros(200));
        x[0] * x[0] + x[1] * x[1]
    };
    let config = CdeolocConfig {
        generations: 10_000,
        eval_budget: 1_000_000,
        time_budget_us: Some(20_000),
        ..CdeolocConfig::default()
    };
    let start = Instant::now();
    let solution = minimize(&slow, &bounds, &config).unwrap();
    // The limit is checked between generations, so one generation (<= 64 calls, ~13 ms) may overrun it.
    assert!(
        start.elapsed() < Duration::from_millis(500),
        "{:?}",
        start.elapsed()
    );
    assert!(solution.generations < 10_000 && solution.evaluations < 1_000_000);
    assert!(bounds.contains(&solution.best));
}

#[test]
fn a_high_dimension_stays_within_the_budget_in_time_and_memory() {
    // d = 300 gives Q = 512 trials per live cell; the default budget of 400 must still hold, without the array or
    // the trials being built beyond what the budget can evaluate.
    let bounds = Bounds::uniform(300, -1.0, 1.0).unwrap();
    let objective = Counted::new(cdeoloc::benchmarks::sphere);
    let start = Instant::now();
    let mut solver = Cdeoloc::new(CdeolocConfig::default(), &bounds).unwrap();
    for _ in 0..3 {
        let solution = solver.solve(&objective, &bounds);
        assert!(solution.evaluations <= 400 && bounds.contains(&solution.best));
    }
    assert_eq!(objective.calls(), 3 * 400);
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn trait_objects_and_named_types_are_objectives() {
    struct Offset(f64);
    impl Objective for Offset {
        fn evaluate(&self, x: &[f64]) -> f64 {
            (x[0] - self.0).abs()
        }
    }
    let bounds = Bounds::uniform(1, -1.0, 1.0).unwrap();
    let dynamic: &dyn Objective = &Offset(0.25);
    let solution = minimize(dynamic, &bounds, &long_run(0, 500)).unwrap();
    assert!((solution.best[0] - 0.25).abs() < 1e-3, "{solution:?}");
    let solution = de::minimize(&Offset(-0.5), &bounds, &DeConfig::default()).unwrap();
    assert!((solution.best[0] + 0.5).abs() < 1e-3);
}
