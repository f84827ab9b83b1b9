//! The classic DE/rand/1/bin baseline of Storn and Price (eqs. 19-23), with the same budget rules, warm start and
//! error type as CDEOLOC, for side-by-side comparison.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::binomial_crossover::binomial_crossover;
use crate::config::{validate_budgets, validate_scale_factor};
use crate::evaluation::Evaluator;
use crate::mutation::{mutate, resample_out_of_bounds};
use crate::population::{Deadline, Population};
use crate::selection::greedy_select;
use crate::{Bounds, Error, Objective, Solution};

/// The largest DE population accepted.
pub const MAX_POPULATION: usize = 4096;

/// DE/rand/1/bin settings. Unknown keys are refused and missing ones take the defaults below.
///
/// Defaults: `population = 16` and `generations = 10`, so that one online `solve` (16 re-evaluations plus
/// 10 x 16 trials = 176 calls) costs about what default CDEOLOC spends for `d = 3`; `f = 0.5`, `cr = 0.9` are
/// Storn and Price's usual starting values; `eval_budget = 400` as for CDEOLOC.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeConfig {
    /// Population size `NP`, at least 4 (so that `i, r1, r2, r3` are distinct).
    pub population: usize,
    /// Generations per `solve` call (`Gmax`). At least 1.
    pub generations: u32,
    /// Scale factor `F` of eq. (20), finite and positive.
    pub f: f64,
    /// Crossover rate `CR` of eq. (22), in `[0, 1]`.
    pub cr: f64,
    /// Seed of the `ChaCha8Rng` that drives every random draw.
    pub seed: u64,
    /// Most objective calls per `solve` call, initialisation or re-evaluation included. At least 1.
    pub eval_budget: u32,
    /// Optional wall-clock limit per `solve` call, checked before each generation, us.
    pub time_budget_us: Option<u64>,
    /// Evaluate each generation's trials on rayon's thread pool (same results as serial).
    pub parallel: bool,
}

impl Default for DeConfig {
    fn default() -> Self {
        Self {
            population: 16,
            generations: 10,
            f: 0.5,
            cr: 0.9,
            seed: 0,
            eval_budget: 400,
            time_budget_us: None,
            parallel: false,
        }
    }
}

impl DeConfig {
    /// Checks every setting; the first problem found is returned.
    pub fn validate(&self) -> Result<(), Error> {
        if self.population < 4 {
            return Err(Error::PopulationTooSmall(self.population));
        }
        if self.population > MAX_POPULATION {
            return Err(Error::PopulationTooLarge {
                population: self.population,
                max: MAX_POPULATION,
            });
        }
        if self.generations == 0 {
            return Err(Error::ZeroGenerations);
        }
        validate_scale_factor(self.f)?;
        if !(0.0..=1.0).contains(&self.cr) {
            return Err(Error::InvalidCrossoverRate(self.cr));
        }
        validate_budgets(self.eval_budget, self.time_budget_us)
    }
}

/// Draws `r1, r2, r3` for eq. (20): distinct indices in `0..population`, all different from `i`.
///
/// # Panics
/// If `population < 4`, where no such triple need exist (rather than search for one forever).
pub fn pick_distinct_indices<R: Rng>(population: usize, i: usize, rng: &mut R) -> [usize; 3] {
    assert!(
        population >= 4,
        "DE/rand/1 needs at least 4 members, got {population}"
    );
    let mut r = [i; 3];
    for k in 0..3 {
        // Rejection sampling: with population >= 4 at least one index is always free.
        loop {
            let candidate = rng.random_range(0..population);
            if candidate != i && !r[..k].contains(&candidate) {
                r[k] = candidate;
                break;
            }
        }
    }
    r
}

/// A DE/rand/1/bin optimiser whose population and random stream persist between [`DifferentialEvolution::solve`]
/// calls, with the same warm-start rules as [`crate::Cdeoloc`].
#[derive(Debug, Clone)]
pub struct DifferentialEvolution {
    config: DeConfig,
    dim: usize,
    rng: ChaCha8Rng,
    population: Population,
}

impl DifferentialEvolution {
    /// Checks `config` and prepares a solver for objectives over `bounds`' dimension.
    pub fn new(config: DeConfig, bounds: &Bounds) -> Result<Self, Error> {
        config.validate()?;
        Ok(Self {
            dim: bounds.dim(),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            population: Population::default(),
            config,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &DeConfig {
        &self.config
    }

    /// The members (empty before the first call).
    pub fn population(&self) -> &[Vec<f64>] {
        &self.population.members
    }

    /// The members' fitness on the objective of the latest call (NaN: unknown or NaN).
    pub fn fitness(&self) -> &[f64] {
        &self.population.fitness
    }

    /// Runs one optimisation call: uniform initialisation (eq. 19) on the first call or a change of dimension,
    /// otherwise refit into `bounds` and re-evaluation; then up to `generations` generations within the budgets.
    pub fn solve<O: Objective + ?Sized>(&mut self, objective: &O, bounds: &Bounds) -> Solution {
        let deadline = Deadline::new(Instant::now(), self.config.time_budget_us);
        let mut evaluator =
            Evaluator::new(objective, self.config.eval_budget, self.config.parallel);
        if self.population.members.is_empty() || bounds.dim() != self.dim {
            self.dim = bounds.dim();
            let members: Vec<Vec<f64>> = (0..self.config.population)
                .map(|_| bounds.sample_point(&mut self.rng))
                .collect();
            self.population = Population {
                members,
                fitness: Vec::new(),
            };
        } else {
            self.population.refit_into_bounds(bounds, &mut self.rng);
        }
        self.population.reevaluate(&mut evaluator);
        let mut generations = 0;
        while generations < self.config.generations
            && evaluator.remaining() > 0
            && !deadline.passed()
        {
            self.generation(&mut evaluator, bounds);
            generations += 1;
        }
        self.population.solution(generations, evaluator.used())
    }

    /// One generation: every member mutates (eqs. 20, 21), crosses (eq. 22) and is selected (eq. 23).
    fn generation<O: Objective + ?Sized>(
        &mut self,
        evaluator: &mut Evaluator<'_, O>,
        bounds: &Bounds,
    ) {
        let members = &self.population.members;
        let n = members.len();
        let trials: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let [r1, r2, r3] = pick_distinct_indices(n, i, &mut self.rng);
                let mut mutant = mutate(&members[r1], &members[r2], &members[r3], self.config.f);
                resample_out_of_bounds(&mut mutant, bounds, &mut self.rng);
                binomial_crossover(&members[i], &mutant, self.config.cr, &mut self.rng)
            })
            .collect();
        let trial_fitness = evaluator.evaluate(&trials);
        for (i, (u, f_u)) in trials.into_iter().zip(trial_fitness).enumerate() {
            if greedy_select(f_u, self.population.fitness[i]) {
                self.population.members[i] = u;
                self.population.fitness[i] = f_u;
            }
        }
    }
}

/// One-shot DE/rand/1/bin: checks `config`, initialises, runs, and returns the best point found.
pub fn minimize<O: Objective + ?Sized>(
    objective: &O,
    bounds: &Bounds,
    config: &DeConfig,
) -> Result<Solution, Error> {
    let mut solver = DifferentialEvolution::new(config.clone(), bounds)?;
    Ok(solver.solve(objective, bounds))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partners_are_distinct_and_never_the_target() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for population in [4, 5, 16] {
            let mut seen = vec![0u32; population];
            for t in 0..2000 {
                let i = t % population;
                let r = pick_distinct_indices(population, i, &mut rng);
                assert!(r.iter().all(|&x| x != i && x < population));
                assert!(r[0] != r[1] && r[0] != r[2] && r[1] != r[2]);
                seen[r[0]] += 1;
            }
            assert!(seen.iter().all(|&c| c > 0));
        }
    }

    #[test]
    #[should_panic(expected = "at least 4 members")]
    fn partners_refuse_a_population_too_small_instead_of_hanging() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        pick_distinct_indices(3, 0, &mut rng);
    }

    #[test]
    fn each_bad_setting_has_its_own_error() {
        let base = DeConfig::default();
        assert_eq!(base.validate(), Ok(()));
        let cases = [
            (
                DeConfig {
                    population: 3,
                    ..base.clone()
                },
                Error::PopulationTooSmall(3),
            ),
            (
                DeConfig {
                    population: MAX_POPULATION + 1,
                    ..base.clone()
                },
                Error::PopulationTooLarge {
                    population: MAX_POPULATION + 1,
                    max: MAX_POPULATION,
                },
            ),
            (
                DeConfig {
                    generations: 0,
                    ..base.clone()
                },
                Error::ZeroGenerations,
            ),
            (
                DeConfig {
                    eval_budget: 0,
                    ..base.clone()
                },
                Error::ZeroBudget,
            ),
            (
                DeConfig {
                    time_budget_us: Some(0),
                    ..base.clone()
                },
                Error::ZeroTimeBudget,
            ),
            (
                DeConfig {
                    f: 0.0,
                    ..base.clone()
                },
                Error::InvalidScaleFactor(0.0),
            ),
            (
                DeConfig {
                    cr: 1.5,
                    ..base.clone()
                },
                Error::InvalidCrossoverRate(1.5),
            ),
            (
                DeConfig {
                    cr: -0.1,
                    ..base.clone()
                },
                Error::InvalidCrossoverRate(-0.1),
            ),
        ];
        for (config, expected) in cases {
            assert_eq!(config.validate(), Err(expected));
        }
        assert!(DeConfig {
            cr: f64::NAN,
            ..base
        }
        .validate()
        .is_err());
    }

    #[test]
    fn converges_on_a_shifted_sphere() {
        let bounds = Bounds::uniform(3, -5.0, 5.0).unwrap();
        let objective = |x: &[f64]| x.iter().map(|v| (v - 1.5).powi(2)).sum::<f64>();
        let config = DeConfig {
            population: 20,
            generations: 300,
            eval_budget: 6000,
            ..DeConfig::default()
        };
        let solution = minimize(&objective, &bounds, &config).unwrap();
        assert!(solution.fitness < 1e-8, "{solution:?}");
        assert!(solution.best.iter().all(|v| (v - 1.5).abs() < 1e-4));
    }
}
