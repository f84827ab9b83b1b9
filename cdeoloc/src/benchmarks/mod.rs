//! A suite of standard test functions, separable and rotated ([`BenchFunction`], [`Problem`]), and a seeded
//! benchmark runner, to compare CDEOLOC with DE away from the plant.

mod functions;
pub mod transform;

pub use functions::{
    ackley, bent_cigar, ellipsoid, griewank, rastrigin, rosenbrock, schwefel_1_2, sphere,
    BenchFunction, Problem,
};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{de, solver, CdeolocConfig, DeConfig, Error};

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

/// Share of cells assumed alive when sizing `Gmax` for a budget. S2468/B1357 on a 5 x 5 torus keeps 45-50 % alive
/// (the `diagnose` example's "live share"); the lower figure, with `Q - 1` calls per live cell (a cell costs `Q` rows
/// and up to one prediction), over-estimates `Gmax`, so that the budget, not `Gmax`, ends a benchmark run. `F` then
/// ends the run at about 1.1-1.2 `F0` rather than `F0`; sizing `Gmax` to the generations actually run was worse on
/// Rosenbrock (`docs/optimizer.md`, "The F schedule").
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
    let problem = function.problem(dim)?;
    let bounds = problem.bounds();
    match config {
        AlgorithmConfig::Cdeoloc(c) => c.validate()?,
        AlgorithmConfig::De(c) => c.validate()?,
    }
    let runs: Vec<(f64, u32)> = (0..seeds)
        .into_par_iter()
        .map(|seed| {
            let solution = match config.with_seed(u64::from(seed)) {
                AlgorithmConfig::Cdeoloc(c) => solver::minimize(&problem, bounds, &c),
                AlgorithmConfig::De(c) => de::minimize(&problem, bounds, &c),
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
