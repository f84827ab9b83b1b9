//! Opposition-based initialisation (eqs. 19 and 29, paper step aii).

use rand::Rng;

use crate::evaluation::Evaluator;
use crate::selection::fitness_cmp;
use crate::{Bounds, Objective};

/// The opposite of `x` in the box: `a + b - x`, componentwise.
pub fn opposite_point(x: &[f64], bounds: &Bounds) -> Vec<f64> {
    x.iter()
        .zip(bounds.lo().iter().zip(bounds.hi()))
        // eq. (29): opposite point; the clamp only absorbs rounding of a + b - x at the edges.
        .map(|(&v, (&a, &b))| (a + b - v).clamp(a, b))
        .collect()
}

/// `count` uniform points (eq. 19) each followed by its opposite (eq. 29): `[x1, x1', x2, x2', ...]`.
///
/// Pairs are interleaved so that a budget that cuts the list short still keeps whole opposition pairs.
pub fn opposition_candidates<R: Rng>(bounds: &Bounds, count: usize, rng: &mut R) -> Vec<Vec<f64>> {
    let mut candidates = Vec::with_capacity(2 * count);
    for _ in 0..count {
        let x = bounds.sample_point(rng);
        let opposite = opposite_point(&x, bounds);
        candidates.push(x);
        candidates.push(opposite);
    }
    candidates
}

/// The `count` best candidates by fitness (NaN worst, earlier candidate first on ties), best first.
///
/// # Panics
/// If `fitness` is shorter than `candidates`.
pub fn keep_best(
    candidates: Vec<Vec<f64>>,
    fitness: &[f64],
    count: usize,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut order: Vec<usize> = (0..candidates.len()).collect();
    order.sort_by(|&a, &b| fitness_cmp(fitness[a], fitness[b]));
    order.truncate(count);
    let kept_fitness = order.iter().map(|&i| fitness[i]).collect();
    let mut slots: Vec<Option<Vec<f64>>> = candidates.into_iter().map(Some).collect();
    let kept = order.iter().filter_map(|&i| slots[i].take()).collect();
    (kept, kept_fitness)
}

/// A population and its fitness, with the number of objective calls spent on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Initialisation {
    /// The kept members, best first.
    pub population: Vec<Vec<f64>>,
    /// Their fitness; NaN for a member that the budget left unevaluated (or whose value was NaN).
    pub fitness: Vec<f64>,
    /// Objective calls made.
    pub evaluations: u32,
}

/// Draws `count` points and their opposites, evaluates all `2 count` (fewer if `budget` is smaller: the first
/// ones in candidate order), and keeps the best `count`.
pub fn opposition_based_init<O: Objective + ?Sized, R: Rng>(
    objective: &O,
    bounds: &Bounds,
    count: usize,
    budget: u32,
    parallel: bool,
    rng: &mut R,
) -> Initialisation {
    let mut evaluator = Evaluator::new(objective, budget, parallel);
    let (population, fitness) = opposition_init_with(&mut evaluator, bounds, count, rng);
    Initialisation {
        population,
        fitness,
        evaluations: evaluator.used(),
    }
}

/// [`opposition_based_init`] on the solver's running evaluator.
pub(crate) fn opposition_init_with<O: Objective + ?Sized, R: Rng>(
    evaluator: &mut Evaluator<'_, O>,
    bounds: &Bounds,
    count: usize,
    rng: &mut R,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let candidates = opposition_candidates(bounds, count, rng);
    let mut fitness = evaluator.evaluate(&candidates);
    fitness.resize(candidates.len(), f64::NAN);
    keep_best(candidates, &fitness, count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn opposite_reflects_through_the_box_centre() {
        let bounds = Bounds::new(vec![-1.0, 0.0, 10.0], vec![3.0, 1.0, 20.0]).unwrap();
        assert_eq!(
            opposite_point(&[0.0, 0.25, 10.0], &bounds),
            vec![2.0, 0.75, 20.0]
        );
        // The opposite of the opposite is the point again.
        let x = [1.5, 0.125, 12.5];
        assert_eq!(
            opposite_point(&opposite_point(&x, &bounds), &bounds),
            x.to_vec()
        );
    }

    #[test]
    fn candidates_are_interleaved_opposition_pairs_inside_the_box() {
        let bounds = Bounds::uniform(3, -5.0, 2.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let candidates = opposition_candidates(&bounds, 10, &mut rng);
        assert_eq!(candidates.len(), 20);
        for pair in candidates.chunks(2) {
            assert!(bounds.contains(&pair[0]) && bounds.contains(&pair[1]));
            assert_eq!(opposite_point(&pair[0], &bounds), pair[1]);
        }
    }

    #[test]
    fn keeps_the_best_half_of_all_2np_with_nan_worst() {
        let bounds = Bounds::uniform(1, 0.0, 1.0).unwrap();
        let objective = |x: &[f64]| if x[0] > 0.9 { f64::NAN } else { x[0] };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let init = opposition_based_init(&objective, &bounds, 16, 1000, false, &mut rng);
        assert_eq!(init.evaluations, 32);
        assert_eq!(init.population.len(), 16);
        // Rebuild the same 32 candidates and check the kept ones are exactly the 16 smallest.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut all: Vec<f64> = opposition_candidates(&bounds, 16, &mut rng)
            .iter()
            .map(|x| objective(x))
            .collect();
        all.sort_by(|a, b| fitness_cmp(*a, *b));
        assert_eq!(init.fitness, all[..16].to_vec());
        assert!(init.fitness.iter().all(|f| !f.is_nan()));
        for (x, &f) in init.population.iter().zip(&init.fitness) {
            assert_eq!(objective(x), f);
        }
    }

    #[test]
    fn opposition_beats_plain_uniform_init_on_a_corner_optimum() {
        // Opposition's point: a member and its opposite cannot both be far from a corner optimum.
        let bounds = Bounds::uniform(4, 0.0, 1.0).unwrap();
        let objective = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>();
        let (mut opposed, mut plain) = (0.0, 0.0);
        for seed in 0..50 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let init = opposition_based_init(&objective, &bounds, 9, 100, false, &mut rng);
            opposed += init.fitness.iter().sum::<f64>();
            let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
            plain += (0..9)
                .map(|_| objective(&bounds.sample_point(&mut rng)))
                .sum::<f64>();
        }
        assert!(opposed < 0.8 * plain, "opposed {opposed} plain {plain}");
    }

    #[test]
    fn a_short_budget_evaluates_a_prefix_and_marks_the_rest_unknown() {
        let bounds = Bounds::uniform(2, -1.0, 1.0).unwrap();
        let objective = |x: &[f64]| x[0] + x[1];
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let init = opposition_based_init(&objective, &bounds, 9, 5, true, &mut rng);
        assert_eq!(init.evaluations, 5);
        assert_eq!(init.population.len(), 9);
        assert_eq!(init.fitness.iter().filter(|f| !f.is_nan()).count(), 5);
        // The evaluated ones come first, sorted.
        assert!(init.fitness[..5].windows(2).all(|w| w[0] <= w[1]));
        assert!(init.fitness[5..].iter().all(|f| f.is_nan()));
    }
}
