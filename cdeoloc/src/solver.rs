//! The CDEOLOC loop (paper steps a-d), kept alive between calls for online use.

use std::cmp::Ordering;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::cellular_automaton::{ca_step, random_states, reseed_if_extinct};
use crate::evaluation::Evaluator;
use crate::grid::{pick_mutation_partners, Torus};
use crate::mutation::{mutate, resample_out_of_bounds};
use crate::opposition::opposition_init_with;
use crate::orthogonal_crossover::{combine, factor_analysis, orthogonal_trial, OrthogonalArray};
use crate::population::{Deadline, Population};
use crate::scale_factor::scale_factor;
use crate::selection::{best_index, fitness_cmp, greedy_select};
use crate::{Bounds, CdeolocConfig, Error, Objective, Solution};

/// A CDEOLOC optimiser whose population, fitness, live/dead grid and random stream persist between
/// [`Cdeoloc::solve`] calls.
///
/// The first call initialises by opposition-based learning; each later call warm-starts from the kept
/// population. Each call gets the configured evaluation budget, generation count and time budget afresh, and
/// restarts the `F` schedule at `G = 0`.
#[derive(Debug, Clone)]
pub struct Cdeoloc {
    config: CdeolocConfig,
    torus: Torus,
    array: OrthogonalArray,
    rng: ChaCha8Rng,
    population: Population,
    alive: Vec<bool>,
}

/// One live cell's share of a generation, drawn before any evaluation.
struct CellPlan {
    cell: usize,
    mutant: Vec<f64>,
}

impl Cdeoloc {
    /// Checks `config` and prepares a solver for objectives over `bounds`' dimension.
    pub fn new(config: CdeolocConfig, bounds: &Bounds) -> Result<Self, Error> {
        config.validate()?;
        Ok(Self {
            torus: Torus::new(config.np)?,
            array: OrthogonalArray::two_level(bounds.dim()),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            population: Population::default(),
            alive: Vec::new(),
            config,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &CdeolocConfig {
        &self.config
    }

    /// The members, cell by cell (empty before the first call).
    pub fn population(&self) -> &[Vec<f64>] {
        &self.population.members
    }

    /// The members' fitness on the objective of the latest call (NaN: unknown or NaN).
    pub fn fitness(&self) -> &[f64] {
        &self.population.fitness
    }

    /// Which cells are alive, i.e. will evolve in the next generation.
    pub fn alive(&self) -> &[bool] {
        &self.alive
    }

    /// Runs one optimisation call on `objective` over `bounds`.
    ///
    /// - First call, or `bounds` of another dimension than the population's: opposition-based initialisation and
    ///   random live states (the old population, if any, is discarded).
    /// - Later calls: members are moved into `bounds` (see below), then all of them are re-evaluated on
    ///   `objective`, since both may have changed since the last call. The incumbent best is clamped into the new
    ///   box; other out-of-bounds components are re-drawn as in eq. (21).
    /// - Then up to `generations` generations run, stopping early when the evaluation budget is spent (the last
    ///   generation's trials are then cut in cell order) or, if set, the time budget has passed.
    pub fn solve<O: Objective + ?Sized>(&mut self, objective: &O, bounds: &Bounds) -> Solution {
        let deadline = Deadline::new(Instant::now(), self.config.time_budget_us);
        let mut evaluator =
            Evaluator::new(objective, self.config.eval_budget, self.config.parallel);
        let fresh = self.population.members.is_empty() || bounds.dim() != self.array.factors();
        if fresh {
            if bounds.dim() != self.array.factors() {
                self.array = OrthogonalArray::two_level(bounds.dim());
            }
            let (members, fitness) =
                opposition_init_with(&mut evaluator, bounds, self.torus.cells(), &mut self.rng);
            self.population = Population { members, fitness };
            // Step aiii: random live states once the population exists.
            self.alive = random_states(&self.torus, &mut self.rng);
        } else {
            self.population.refit_into_bounds(bounds, &mut self.rng);
            self.population.reevaluate(&mut evaluator);
        }
        let mut generations = 0;
        while generations < self.config.generations
            && evaluator.remaining() > 0
            && !deadline.passed()
        {
            self.generation(generations, &mut evaluator, bounds);
            generations += 1;
        }
        self.population.solution(generations, evaluator.used())
    }

    /// Steps b and c for generation `g`: live cells mutate, cross orthogonally and select; then the automaton steps.
    fn generation<O: Objective + ?Sized>(
        &mut self,
        g: u32,
        evaluator: &mut Evaluator<'_, O>,
        bounds: &Bounds,
    ) {
        reseed_if_extinct(&self.torus, &mut self.alive, &mut self.rng);
        let f = scale_factor(
            self.config.f_schedule,
            self.config.f0,
            g,
            self.config.generations,
        );
        let members = &self.population.members;

        // All randomness first, in cell order, so that evaluation order cannot change the stream.
        let mut plans = Vec::new();
        for cell in (0..self.torus.cells()).filter(|&c| self.alive[c]) {
            let [r1, r2, r3] = pick_mutation_partners(&self.torus, cell, &mut self.rng);
            let mut mutant = mutate(&members[r1], &members[r2], &members[r3], f);
            resample_out_of_bounds(&mut mutant, bounds, &mut self.rng);
            plans.push(CellPlan { cell, mutant });
        }
        // Rows 1..Q of every live cell, in cell order, cut where the budget ends.
        let rows_per_cell = self.array.rows() - 1;
        let budget_left = evaluator.remaining() as usize;
        let trials: Vec<Vec<f64>> = plans
            .iter()
            .flat_map(|plan| (1..self.array.rows()).map(move |row| (plan, row)))
            .take(budget_left)
            .map(|(plan, row)| {
                orthogonal_trial(&self.array, row, &members[plan.cell], &plan.mutant)
            })
            .collect();
        let row_fitness = evaluator.evaluate(&trials);

        // Factor analysis for every cell whose rows were all evaluated: one predicted trial each, unless the
        // prediction is a row already tried (the parent included).
        let mut predicted_owner = Vec::new();
        let mut predicted_points = Vec::new();
        if self.config.factor_analysis {
            for (k, plan) in plans.iter().enumerate() {
                let Some(values) = row_fitness.get(k * rows_per_cell..(k + 1) * rows_per_cell)
                else {
                    break;
                };
                let mut experiments = Vec::with_capacity(self.array.rows());
                experiments.push(self.population.fitness[plan.cell]);
                experiments.extend_from_slice(values);
                let levels = factor_analysis(&self.array, &experiments);
                if self.array.row_index(&levels).is_none() {
                    predicted_owner.push(k);
                    predicted_points.push(combine(&members[plan.cell], &plan.mutant, &levels));
                }
            }
        }
        let predicted_fitness = evaluator.evaluate(&predicted_points);
        let mut prediction: Vec<Option<(Vec<f64>, f64)>> = vec![None; plans.len()];
        for ((k, x), f_x) in predicted_owner
            .into_iter()
            .zip(predicted_points)
            .zip(predicted_fitness)
        {
            prediction[k] = Some((x, f_x));
        }

        // Offspring U of each cell: its best evaluated trial (rows first, then the prediction, first on ties);
        // then eq. (23) against the parent.
        let mut winners = Vec::new();
        for ((k, plan), predicted) in plans.iter().enumerate().zip(prediction) {
            let start = k * rows_per_cell;
            let Some(values) = row_fitness.get(start..row_fitness.len().min(start + rows_per_cell))
            else {
                break;
            };
            let Some(r) = best_index(values) else {
                break;
            };
            let (u, f_u) = match predicted {
                Some((x, f_x)) if fitness_cmp(f_x, values[r]) == Ordering::Less => (x, f_x),
                _ => (trials[start + r].clone(), values[r]),
            };
            if greedy_select(f_u, self.population.fitness[plan.cell]) {
                winners.push((plan.cell, u, f_u));
            }
        }
        for (cell, u, f_u) in winners {
            self.population.members[cell] = u;
            self.population.fitness[cell] = f_u;
        }

        // Step c: the automaton decides which cells evolve next generation.
        self.alive = ca_step(&self.torus, self.config.ca_rule, &self.alive);
    }
}

/// One-shot CDEOLOC: checks `config`, initialises, runs, and returns the best point found.
pub fn minimize<O: Objective + ?Sized>(
    objective: &O,
    bounds: &Bounds,
    config: &CdeolocConfig,
) -> Result<Solution, Error> {
    let mut solver = Cdeoloc::new(config.clone(), bounds)?;
    Ok(solver.solve(objective, bounds))
}
