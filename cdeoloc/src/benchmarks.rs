//! Standard test functions and a seeded benchmark runner, to compare CDEOLOC with DE away from the plant.
//!
//! Definitions and search boxes follow M. Molga and C. Smutnicki, "Test functions for optimization needs" (2005),
//! and M. Jamil and X.-S. Yang, "A literature survey of benchmark functions for global optimization problems",
//! Int. J. Math. Modelling and Numerical Optimisation 4(2), 2013. Every function here has global minimum 0.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::{E, PI};

use crate::{de, solver, Bounds, CdeolocConfig, DeConfig, Error, Objective};

/// Sphere (De Jong's function 1): `sum x_i^2`, searched on `[-5.12, 5.12]^d`; minimum 0 at the origin
/// (Molga & Smutnicki 2.1; Jamil & Yang f137).
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// Rosenbrock's valley (De Jong's function 2): `sum_{i<d} 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2`, searched on
/// `[-2.048, 2.048]^d`; minimum 0 at `(1, ..., 1)` (Molga & Smutnicki 2.4; Jamil & Yang f105). For `d = 1` the
/// sum is empty and the function is `(1 - x)^2`, so the one-dimensional case still has its minimum at 1.
pub fn rosenbrock(x: &[f64]) -> f64 {
    if x.len() == 1 {
        return (1.0 - x[0]).powi(2);
    }
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Rastrigin: `10 d + sum (x_i^2 - 10 cos(2 pi x_i))`, searched on `[-5.12, 5.12]^d`; minimum 0 at the origin
/// (Molga & Smutnicki 2.5; Jamil & Yang, Rastrigin).
pub fn rastrigin(x: &[f64]) -> f64 {
    // Written as sum (x^2 + 10 (1 - cos 2 pi x)) so that the origin gives exactly 0.
    x.iter()
        .map(|v| v * v + 10.0 * (1.0 - (2.0 * PI * v).cos()))
        .sum()
}

/// Ackley: `-20 exp(-0.2 sqrt(sum x_i^2 / d)) - exp(sum cos(2 pi x_i) / d) + 20 + e`, searched on
/// `[-32.768, 32.768]^d`; minimum 0 at the origin (Molga & Smutnicki 2.9; Jamil & Yang f1).
pub fn ackley(x: &[f64]) -> f64 {
    let d = x.len() as f64;
    let radius = (x.iter().map(|v| v * v).sum::<f64>() / d).sqrt();
    let mean_cos = x.iter().map(|v| (2.0 * PI * v).cos()).sum::<f64>() / d;
    // Same function, rearranged with expm1 so that the origin gives exactly 0 rather than a rounding residue.
    -20.0 * (-0.2 * radius).exp_m1() - E * (mean_cos - 1.0).exp_m1()
}

/// Griewank: `sum x_i^2 / 4000 - prod cos(x_i / sqrt(i)) + 1` (`i` from 1), searched on `[-600, 600]^d`;
/// minimum 0 at the origin (Molga & Smutnicki 2.7; Jamil & Yang f59).
pub fn griewank(x: &[f64]) -> f64 {
    let sum = x.iter().map(|v| v * v).sum::<f64>() / 4000.0;
    let product: f64 = x
        .iter()
        .enumerate()
        .map(|(i, v)| (v / ((i + 1) as f64).sqrt()).cos())
        .product();
    sum - product + 1.0
}

/// One of the standard test functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BenchFunction {
    /// [`sphere`] on `[-5.12, 5.12]^d`.
    Sphere,
    /// [`rosenbrock`] on `[-2.048, 2.048]^d`.
    Rosenbrock,
    /// [`rastrigin`] on `[-5.12, 5.12]^d`.
    Rastrigin,
    /// [`ackley`] on `[-32.768, 32.768]^d`.
    Ackley,
    /// [`griewank`] on `[-600, 600]^d`.
    Griewank,
}

impl BenchFunction {
    /// Every function, in the order above.
    pub const ALL: [BenchFunction; 5] = [
        BenchFunction::Sphere,
        BenchFunction::Rosenbrock,
        BenchFunction::Rastrigin,
        BenchFunction::Ackley,
        BenchFunction::Griewank,
    ];

    /// The function's value at `x`.
    pub fn evaluate(self, x: &[f64]) -> f64 {
        match self {
            BenchFunction::Sphere => sphere(x),
            BenchFunction::Rosenbrock => rosenbrock(x),
            BenchFunction::Rastrigin => rastrigin(x),
            BenchFunction::Ackley => ackley(x),
            BenchFunction::Griewank => griewank(x),
        }
    }

    /// The per-dimension search interval `(lo, hi)`.
    pub fn interval(self) -> (f64, f64) {
        match self {
            BenchFunction::Sphere | BenchFunction::Rastrigin => (-5.12, 5.12),
            BenchFunction::Rosenbrock => (-2.048, 2.048),
            BenchFunction::Ackley => (-32.768, 32.768),
            BenchFunction::Griewank => (-600.0, 600.0),
        }
    }

    /// The search box in `dim` dimensions.
    pub fn bounds(self, dim: usize) -> Result<Bounds, Error> {
        if dim == 0 {
            return Err(Error::ZeroDimension);
        }
        let (lo, hi) = self.interval();
        Bounds::uniform(dim, lo, hi)
    }

    /// The global minimiser in `dim` dimensions (value 0).
    pub fn optimum(self, dim: usize) -> Vec<f64> {
        match self {
            BenchFunction::Rosenbrock => vec![1.0; dim],
            _ => vec![0.0; dim],
        }
    }

    /// Lower-case name, as serialised.
    pub fn name(self) -> &'static str {
        match self {
            BenchFunction::Sphere => "sphere",
            BenchFunction::Rosenbrock => "rosenbrock",
            BenchFunction::Rastrigin => "rastrigin",
            BenchFunction::Ackley => "ackley",
            BenchFunction::Griewank => "griewank",
        }
    }
}

impl Objective for BenchFunction {
    fn evaluate(&self, x: &[f64]) -> f64 {
        BenchFunction::evaluate(*self, x)
    }
}

/// Which optimiser a benchmark runs, with its benchmark settings chosen by [`Algorithm::benchmark_config`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// CDEOLOC.
    Cdeoloc,
    /// DE/rand/1/bin.
    De,
}

/// An optimiser with explicit settings, for [`run_benchmark_with`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlgorithmConfig {
    /// CDEOLOC with these settings.
    Cdeoloc(CdeolocConfig),
    /// DE/rand/1/bin with these settings.
    De(DeConfig),
}

/// Share of cells assumed alive when sizing `Gmax` for a budget. S2468/B1357 on a 5 x 5 torus keeps 40-55 % alive
/// (measured over seeds); the lower figure, with `Q - 1` calls per live cell, over-estimates `Gmax` a little, so
/// that the budget, not `Gmax`, ends a benchmark run.
const ASSUMED_LIVE_FRACTION: f64 = 0.35;

impl Algorithm {
    /// Display name.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Cdeoloc => "CDEOLOC",
            Algorithm::De => "DE/rand/1/bin",
        }
    }

    /// Settings for an offline benchmark of `evals` calls in `dim` dimensions, where the budget, not the control
    /// period, is the limit.
    ///
    /// - CDEOLOC: `np = 5` (`NP = 25`), other settings default; `Gmax` is set so that the adaptive `F` schedule
    ///   spans about the budget, assuming 35 % of the cells alive and `Q - 1` calls per live cell.
    /// - DE: `NP = 10 d` (at least 4), `F = 0.5`, `CR = 0.9` (Storn & Price 1997), `Gmax = evals / NP`.
    ///
    /// The CDEOLOC grid is one size up from the control default because a budget of thousands of calls affords more
    /// cells, and on a 4 x 4 torus the automaton freezes a larger share of cells dead (they then never evolve).
    ///
    /// Both get `eval_budget = evals`, so the budget ends every run.
    pub fn benchmark_config(self, dim: usize, evals: u32) -> AlgorithmConfig {
        match self {
            Algorithm::Cdeoloc => {
                let np = 5usize;
                let population = (np * np) as f64;
                let rows = ((dim + 1).next_power_of_two() - 1) as f64;
                let per_generation = (ASSUMED_LIVE_FRACTION * population * rows).max(1.0);
                let after_init = (f64::from(evals) - 2.0 * population).max(0.0);
                let generations = (after_init / per_generation)
                    .ceil()
                    .clamp(1.0, f64::from(u32::MAX));
                AlgorithmConfig::Cdeoloc(CdeolocConfig {
                    np,
                    generations: generations as u32,
                    eval_budget: evals,
                    ..CdeolocConfig::default()
                })
            }
            Algorithm::De => {
                let population = (10 * dim).max(4);
                let generations = (evals as usize / population).max(1);
                AlgorithmConfig::De(DeConfig {
                    population,
                    generations: u32::try_from(generations).unwrap_or(u32::MAX),
                    eval_budget: evals,
                    ..DeConfig::default()
                })
            }
        }
    }
}

impl AlgorithmConfig {
    /// Display name.
    pub fn name(&self) -> &'static str {
        match self {
            AlgorithmConfig::Cdeoloc(_) => Algorithm::Cdeoloc.name(),
            AlgorithmConfig::De(_) => Algorithm::De.name(),
        }
    }

    /// The evaluation budget of these settings.
    pub fn eval_budget(&self) -> u32 {
        match self {
            AlgorithmConfig::Cdeoloc(config) => config.eval_budget,
            AlgorithmConfig::De(config) => config.eval_budget,
        }
    }

    /// The same settings with another seed.
    fn with_seed(&self, seed: u64) -> Self {
        match self {
            AlgorithmConfig::Cdeoloc(config) => AlgorithmConfig::Cdeoloc(CdeolocConfig {
                seed,
                ..config.clone()
            }),
            AlgorithmConfig::De(config) => AlgorithmConfig::De(DeConfig {
                seed,
                ..config.clone()
            }),
        }
    }
}

/// How the quantiles of a [`BenchReport`] are computed.
pub const QUANTILE_METHOD: &str =
    "linear interpolation between order statistics at h = (n - 1) p (Hyndman & Fan type 7, numpy's default)";

/// Results of one algorithm on one function over several seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// Algorithm name.
    pub algorithm: String,
    /// Test function.
    pub function: BenchFunction,
    /// Dimension `d`.
    pub dim: usize,
    /// Objective calls allowed per run.
    pub eval_budget: u32,
    /// Best fitness of each run, seed `0, 1, ...` in order.
    pub best_per_seed: Vec<f64>,
    /// Median of `best_per_seed`.
    pub median: f64,
    /// 25th percentile of `best_per_seed`.
    pub q25: f64,
    /// 75th percentile of `best_per_seed`.
    pub q75: f64,
    /// Interquartile range `q75 - q25`.
    pub iqr: f64,
    /// How the quantiles were computed ([`QUANTILE_METHOD`]).
    pub quantile_method: &'static str,
    /// Mean objective calls per run.
    pub mean_evaluations: f64,
}

/// The `p`-quantile (`0 <= p <= 1`) of `values` by [`QUANTILE_METHOD`]; NaN sorts last; `None` if empty.
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(|a, b| crate::selection::fitness_cmp(*a, *b));
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let below = h.floor() as usize;
    let above = (below + 1).min(sorted.len() - 1);
    let (lo, hi) = (sorted[below], sorted[above]);
    Some(if lo == hi {
        lo
    } else {
        lo + (h - below as f64) * (hi - lo)
    })
}

/// Runs `algorithm` with its [`Algorithm::benchmark_config`] on `function` in `dim` dimensions, `evals` calls per
/// run, for seeds `0..seeds`, and summarises the best values.
pub fn run_benchmark(
    function: BenchFunction,
    dim: usize,
    evals: u32,
    seeds: u32,
    algorithm: Algorithm,
) -> Result<BenchReport, Error> {
    run_benchmark_with(
        function,
        dim,
        seeds,
        &algorithm.benchmark_config(dim, evals),
    )
}

/// Runs `config` (its seed replaced by `0..seeds`) on `function` in `dim` dimensions, and summarises the best
/// values. Seeds run in parallel on rayon's pool; each run is deterministic, so the report is too.
pub fn run_benchmark_with(
    function: BenchFunction,
    dim: usize,
    seeds: u32,
    config: &AlgorithmConfig,
) -> Result<BenchReport, Error> {
    if seeds == 0 {
        return Err(Error::ZeroSeeds);
    }
    let bounds = function.bounds(dim)?;
    match config {
        AlgorithmConfig::Cdeoloc(c) => c.validate()?,
        AlgorithmConfig::De(c) => c.validate()?,
    }
    let runs: Vec<(f64, u32)> = (0..seeds)
        .into_par_iter()
        .map(|seed| {
            let solution = match config.with_seed(u64::from(seed)) {
                AlgorithmConfig::Cdeoloc(c) => solver::minimize(&function, &bounds, &c),
                AlgorithmConfig::De(c) => de::minimize(&function, &bounds, &c),
            };
            // Settings and bounds were validated above, so every run succeeds.
            solution.map_or((f64::NAN, 0), |s| (s.fitness, s.evaluations))
        })
        .collect();
    let best_per_seed: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let mean_evaluations = runs.iter().map(|r| f64::from(r.1)).sum::<f64>() / f64::from(seeds);
    let q = |p| quantile(&best_per_seed, p).unwrap_or(f64::NAN);
    let (q25, median, q75) = (q(0.25), q(0.5), q(0.75));
    Ok(BenchReport {
        algorithm: config.name().to_string(),
        function,
        dim,
        eval_budget: config.eval_budget(),
        best_per_seed,
        median,
        q25,
        q75,
        iqr: q75 - q25,
        quantile_method: QUANTILE_METHOD,
        mean_evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn every_function_is_zero_at_its_optimum() {
        for function in BenchFunction::ALL {
            for dim in [1, 2, 5, 10, 30] {
                let value = function.evaluate(&function.optimum(dim));
                assert_eq!(value, 0.0, "{function:?} d {dim}");
                assert!(function
                    .bounds(dim)
                    .unwrap()
                    .contains(&function.optimum(dim)));
            }
        }
    }

    #[test]
    fn every_function_is_positive_away_from_its_optimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for function in BenchFunction::ALL {
            for dim in [1, 2, 10] {
                let bounds = function.bounds(dim).unwrap();
                for _ in 0..2000 {
                    let x = bounds.sample_point(&mut rng);
                    assert!(function.evaluate(&x) > 0.0, "{function:?} at {x:?}");
                }
                // Small steps off the optimum along each axis, both directions.
                for j in 0..dim {
                    for step in [1e-3, -1e-3, 0.5, -0.5] {
                        let mut x = function.optimum(dim);
                        x[j] += step;
                        assert!(
                            function.evaluate(&x) > 0.0,
                            "{function:?} step {step} axis {j}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn functions_match_hand_computed_values() {
        assert_eq!(sphere(&[1.0, 2.0, 3.0]), 14.0);
        // Rosenbrock at the origin: (1 - 0)^2 per term.
        assert_eq!(rosenbrock(&[0.0, 0.0, 0.0]), 2.0);
        assert_eq!(rosenbrock(&[1.0, 2.0]), 100.0);
        // Rastrigin at integers: the cosine term vanishes, leaving sum x^2.
        assert!((rastrigin(&[1.0, -2.0]) - 5.0).abs() < 1e-12);
        // Ackley at x = (1, 1): -20 e^-0.2 - e^1 + 20 + e = 20 (1 - e^-0.2).
        assert!((ackley(&[1.0, 1.0]) - 20.0 * (1.0 - (-0.2f64).exp())).abs() < 1e-12);
        // Griewank at (pi, 0): pi^2/4000 - cos(pi) cos(0) + 1 = pi^2/4000 + 2.
        assert!((griewank(&[PI, 0.0]) - (PI * PI / 4000.0 + 2.0)).abs() < 1e-12);
    }

    #[test]
    fn quantiles_follow_type_7() {
        let values = [3.0, 1.0, 4.0, 1.0, 5.0];
        // Sorted: 1 1 3 4 5; h = 4 p.
        assert_eq!(quantile(&values, 0.5), Some(3.0));
        assert_eq!(quantile(&values, 0.25), Some(1.0));
        assert_eq!(quantile(&values, 0.75), Some(4.0));
        assert_eq!(quantile(&[1.0, 2.0], 0.5), Some(1.5));
        assert_eq!(quantile(&[7.0], 0.9), Some(7.0));
        assert_eq!(quantile(&[], 0.5), None);
        // NaN sorts last, so a single NaN run shows up only in the upper quantiles.
        assert_eq!(quantile(&[f64::NAN, 1.0, 2.0], 0.0), Some(1.0));
    }

    #[test]
    fn benchmark_requests_are_checked() {
        assert_eq!(
            run_benchmark(BenchFunction::Sphere, 2, 100, 0, Algorithm::De),
            Err(Error::ZeroSeeds)
        );
        assert_eq!(
            run_benchmark(BenchFunction::Sphere, 0, 100, 3, Algorithm::Cdeoloc),
            Err(Error::ZeroDimension)
        );
        assert_eq!(
            run_benchmark(BenchFunction::Sphere, 2, 0, 3, Algorithm::Cdeoloc),
            Err(Error::ZeroBudget)
        );
        assert!(run_benchmark(BenchFunction::Sphere, 2, 100, 3, Algorithm::De).is_ok());
    }

    #[test]
    fn report_summarises_the_runs_and_serialises() {
        let report =
            run_benchmark(BenchFunction::Rastrigin, 3, 1500, 5, Algorithm::Cdeoloc).unwrap();
        assert_eq!(report.best_per_seed.len(), 5);
        assert_eq!(report.eval_budget, 1500);
        assert_eq!(report.mean_evaluations, 1500.0);
        assert_eq!(report.median, quantile(&report.best_per_seed, 0.5).unwrap());
        assert_eq!(report.iqr, report.q75 - report.q25);
        assert!(report.q25 <= report.median && report.median <= report.q75);
        let json = serde_json::to_value(&report).unwrap();
        assert_eq!(json["function"], "rastrigin");
        assert_eq!(json["algorithm"], "CDEOLOC");
        // Same request, same numbers.
        assert_eq!(
            run_benchmark(BenchFunction::Rastrigin, 3, 1500, 5, Algorithm::Cdeoloc).unwrap(),
            report
        );
    }
}
