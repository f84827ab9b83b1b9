//! The CDEOLOC loop (paper steps a-d), kept alive between calls for online use.

use std::cmp::Ordering;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::cellular_automaton::{ca_step, random_states, reseed_if_extinct, StateHistory};
use crate::evaluation::Evaluator;
use crate::grid::{pick_mutation_partners, Torus};
use crate::mutation::{mutate, resample_out_of_bounds};
use crate::opposition::opposition_init_with;
use crate::orthogonal_crossover::{combine, factor_analysis, OrthogonalArray};
use crate::population::{Deadline, Population};
use crate::scale_factor::scale_factor;
use crate::selection::{best_index, fitness_cmp, greedy_select};
use crate::trace::{diversity, GenerationTrace};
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
    /// The grids seen since the last seeding (with `reseed_on_cycle`).
    history: StateHistory,
    /// `Some` while tracing: one record per generation since tracing was switched on.
    trace: Option<Vec<GenerationTrace>>,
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
            history: StateHistory::default(),
            trace: None,
            config,
        })
    }

    /// Switches the per-generation trace on (records start empty) or off (records are dropped). Tracing changes
    /// no result: it only reads what each generation did.
    pub fn set_tracing(&mut self, on: bool) {
        self.trace = on.then(Vec::new);
    }

    /// The generations recorded since tracing was switched on (empty when it is off).
    pub fn trace(&self) -> &[GenerationTrace] {
        self.trace.as_deref().unwrap_or_default()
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
            self.history.clear();
            self.history.revisits(&self.alive);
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
        let reseeded = reseed_if_extinct(&self.torus, &mut self.alive, &mut self.rng);
        if reseeded {
            self.history.clear();
            self.history.revisits(&self.alive);
        }
        let f = scale_factor(
            self.config.f_schedule,
            self.config.f0,
            g,
            self.config.generations,
        );
        let members = &self.population.members;
        let used_before = evaluator.used();

        // All randomness first, in cell order, so that evaluation order cannot change the stream.
        let mut plans = Vec::new();
        let mut resampled = 0;
        for cell in (0..self.torus.cells()).filter(|&c| self.alive[c]) {
            let [r1, r2, r3] = pick_mutation_partners(&self.torus, cell, &mut self.rng);
            let mut mutant = mutate(&members[r1], &members[r2], &members[r3], f);
            resampled += resample_out_of_bounds(&mut mutant, bounds, &mut self.rng);
            plans.push(CellPlan { cell, mutant });
        }
        // Every row of every live cell that is not the parent itself, in cell order, cut where the budget ends.
        let q = self.array.rows();
        let masks: Vec<Vec<bool>> = (0..q)
            .map(|row| self.config.first_level.takes_mutant(&self.array.row(row)))
            .collect();
        let is_parent = |mask: &[bool]| !mask.contains(&true);
        let budget_left = evaluator.remaining() as usize;
        let mut owners = Vec::new();
        let trials: Vec<Vec<f64>> = plans
            .iter()
            .enumerate()
            .flat_map(|(k, plan)| {
                masks
                    .iter()
                    .enumerate()
                    .map(move |(row, mask)| (k, plan, row, mask))
            })
            .filter(|(_, _, _, mask)| !is_parent(mask))
            .take(budget_left)
            .map(|(k, plan, row, mask)| {
                owners.push((k, row));
                combine(&members[plan.cell], &plan.mutant, mask)
            })
            .collect();
        let trial_fitness = evaluator.evaluate(&trials);
        let row_evaluations = evaluator.used() - used_before;
        // experiments[k][row]: the fitness of cell k's row, the parent's where the row is the parent, None where the
        // budget ended first.
        let mut experiments: Vec<Vec<Option<f64>>> = plans
            .iter()
            .map(|plan| {
                masks
                    .iter()
                    .map(|mask| is_parent(mask).then(|| self.population.fitness[plan.cell]))
                    .collect()
            })
            .collect();
        // The offspring candidates of each cell: (trial index, fitness), rows in order.
        let mut candidates: Vec<Vec<(usize, f64)>> = vec![Vec::new(); plans.len()];
        for (t, (&(k, row), &value)) in owners.iter().zip(&trial_fitness).enumerate() {
            experiments[k][row] = Some(value);
            candidates[k].push((t, value));
        }

        // Factor analysis for every cell whose rows were all evaluated: one predicted trial each, unless the
        // prediction is a row already tried or the parent.
        let mut predicted_owner = Vec::new();
        let mut predicted_points = Vec::new();
        let mut predictions_skipped = 0;
        if self.config.factor_analysis {
            for (k, plan) in plans.iter().enumerate() {
                let Some(values) = experiments[k].iter().copied().collect::<Option<Vec<f64>>>()
                else {
                    break;
                };
                let levels = factor_analysis(&self.array, &values);
                let mask = self.config.first_level.takes_mutant(&levels);
                if self.array.row_index(&levels).is_none() && !is_parent(&mask) {
                    predicted_owner.push(k);
                    predicted_points.push(combine(&members[plan.cell], &plan.mutant, &mask));
                } else {
                    predictions_skipped += 1;
                }
            }
        }
        let predicted_fitness = evaluator.evaluate(&predicted_points);
        let prediction_evaluations = evaluator.used() - used_before - row_evaluations;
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
        for ((plan, cell_candidates), predicted) in plans.iter().zip(&candidates).zip(prediction) {
            let values: Vec<f64> = cell_candidates.iter().map(|&(_, value)| value).collect();
            let Some(r) = best_index(&values) else {
                break;
            };
            let (t, best_row) = cell_candidates[r];
            let (u, f_u, from_prediction) = match predicted {
                Some((x, f_x)) if fitness_cmp(f_x, best_row) == Ordering::Less => (x, f_x, true),
                _ => (trials[t].clone(), best_row, false),
            };
            if greedy_select(f_u, self.population.fitness[plan.cell]) {
                let pure_mutant = u == plan.mutant;
                winners.push((plan.cell, u, f_u, from_prediction, pure_mutant));
            }
        }
        let mut record = self.trace.is_some().then(|| GenerationTrace {
            generation: g,
            f,
            alive: self.alive.clone(),
            reseeded,
            cycle_reseeded: false,
            row_evaluations,
            prediction_evaluations,
            predictions_skipped,
            resampled_components: u32::try_from(resampled).unwrap_or(u32::MAX),
            replaced_by_row: 0,
            replaced_by_prediction: 0,
            replaced_by_pure_mutant: 0,
            strict_improvements: 0,
            best_fitness: f64::NAN,
            diversity: 0.0,
        });
        for (cell, u, f_u, from_prediction, pure_mutant) in winners {
            if let Some(record) = record.as_mut() {
                record.replaced_by_pure_mutant += u32::from(pure_mutant);
                if from_prediction {
                    record.replaced_by_prediction += 1;
                } else {
                    record.replaced_by_row += 1;
                }
                if fitness_cmp(f_u, self.population.fitness[cell]) == Ordering::Less {
                    record.strict_improvements += 1;
                }
            }
            self.population.members[cell] = u;
            self.population.fitness[cell] = f_u;
        }
        // Step c: the automaton decides which cells evolve next generation.
        let alive_now = std::mem::take(&mut self.alive);
        self.alive = ca_step(&self.torus, self.config.ca_rule, &alive_now);
        let cycle_reseeded = self.config.reseed_on_cycle && self.history.revisits(&self.alive);
        if cycle_reseeded {
            self.alive = random_states(&self.torus, &mut self.rng);
            self.history.clear();
            self.history.revisits(&self.alive);
        }

        if let (Some(mut record), Some(trace)) = (record, self.trace.as_mut()) {
            record.cycle_reseeded = cycle_reseeded;
            record.best_fitness = best_index(&self.population.fitness)
                .map_or(f64::NAN, |b| self.population.fitness[b]);
            record.diversity = diversity(&self.population.members, bounds);
            trace.push(record);
        }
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
