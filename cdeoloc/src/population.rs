//! What both solvers keep between calls: the members, their fitness on the latest objective, and the
//! warm-start steps that carry them over to new bounds and a new objective.

use std::time::{Duration, Instant};

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::evaluation::Evaluator;
use crate::mutation::resample_out_of_bounds;
use crate::selection::best_index;
use crate::{Bounds, Objective};

/// The result of one `solve` or `minimize` call.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// The best member found, inside the bounds of the call.
    pub best: Vec<f64>,
    /// Its objective value; NaN only if every evaluated point gave NaN.
    pub fitness: f64,
    /// Generations run in this call (the last one possibly cut short by the evaluation budget).
    pub generations: u32,
    /// Objective calls made in this call, initialisation or re-evaluation included.
    pub evaluations: u32,
}

/// Members and their fitness, index-aligned.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Population {
    pub(crate) members: Vec<Vec<f64>>,
    pub(crate) fitness: Vec<f64>,
}

impl Population {
    /// Moves every member into `bounds`: the incumbent best is projected (clamped), so that a shift of the bounds
    /// keeps the nearest reachable point to what was best; every other out-of-bounds component is re-drawn as in
    /// eq. (21), so that the others do not pile up on the boundary and lose their difference vectors.
    pub(crate) fn refit_into_bounds<R: Rng>(&mut self, bounds: &Bounds, rng: &mut R) {
        let incumbent = best_index(&self.fitness);
        for (i, member) in self.members.iter_mut().enumerate() {
            if Some(i) == incumbent {
                bounds.clamp_point(member);
            } else {
                resample_out_of_bounds(member, bounds, rng);
            }
        }
    }

    /// Re-evaluates every member on the (possibly changed) objective, in index order; members the budget does not
    /// reach get NaN (unknown), so that stale values are never compared with fresh ones.
    pub(crate) fn reevaluate<O: Objective + ?Sized>(&mut self, evaluator: &mut Evaluator<'_, O>) {
        let mut fitness = evaluator.evaluate(&self.members);
        fitness.resize(self.members.len(), f64::NAN);
        self.fitness = fitness;
    }

    /// The best member as a [`Solution`].
    pub(crate) fn solution(&self, generations: u32, evaluations: u32) -> Solution {
        // Both solvers hold at least 4 members, so there is always a best index; the fallback is unreachable.
        let best = best_index(&self.fitness).unwrap_or(0);
        Solution {
            best: self.members.get(best).cloned().unwrap_or_default(),
            fitness: self.fitness.get(best).copied().unwrap_or(f64::NAN),
            generations,
            evaluations,
        }
    }
}

/// When a `solve` call must stop for lack of time.
pub(crate) struct Deadline(Option<Instant>);

impl Deadline {
    pub(crate) fn new(start: Instant, time_budget_us: Option<u64>) -> Self {
        Self(time_budget_us.and_then(|us| start.checked_add(Duration::from_micros(us))))
    }

    pub(crate) fn passed(&self) -> bool {
        self.0.is_some_and(|deadline| Instant::now() >= deadline)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn refit_clamps_the_incumbent_and_redraws_the_rest() {
        let mut population = Population {
            members: vec![vec![5.0, 0.5], vec![5.0, 0.5], vec![0.25, 0.75]],
            fitness: vec![2.0, 1.0, 3.0],
        };
        let bounds = Bounds::uniform(2, 0.0, 1.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        population.refit_into_bounds(&bounds, &mut rng);
        assert_eq!(population.members[1], vec![1.0, 0.5], "incumbent projected");
        assert_ne!(
            population.members[0][0], 1.0,
            "others re-drawn, not clamped"
        );
        assert_eq!(population.members[0][1], 0.5);
        assert_eq!(
            population.members[2],
            vec![0.25, 0.75],
            "inside members untouched"
        );
        assert!(population.members.iter().all(|m| bounds.contains(m)));
    }

    #[test]
    fn reevaluation_replaces_stale_fitness_and_marks_the_unreached() {
        let mut population = Population {
            members: vec![vec![1.0], vec![2.0], vec![3.0]],
            fitness: vec![-10.0, -20.0, -30.0],
        };
        let objective = |x: &[f64]| x[0] * 10.0;
        let mut evaluator = Evaluator::new(&objective, 2, false);
        population.reevaluate(&mut evaluator);
        assert_eq!(population.fitness[..2], [10.0, 20.0]);
        assert!(population.fitness[2].is_nan());
        let solution = population.solution(0, evaluator.used());
        assert_eq!(
            (solution.best, solution.fitness, solution.evaluations),
            (vec![1.0], 10.0, 2)
        );
    }

    #[test]
    fn deadline_without_budget_never_passes() {
        assert!(!Deadline::new(Instant::now(), None).passed());
        assert!(!Deadline::new(Instant::now(), Some(60_000_000)).passed());
        let start = Instant::now();
        std::thread::sleep(Duration::from_millis(2));
        assert!(Deadline::new(start, Some(1)).passed());
    }
}
