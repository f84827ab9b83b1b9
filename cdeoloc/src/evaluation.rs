//! Budgeted batch evaluation of the objective, serial or on rayon's pool, with the same results either way.

use rayon::prelude::*;

use crate::Objective;

/// Counts objective calls against a budget and evaluates batches in order.
pub(crate) struct Evaluator<'a, O: Objective + ?Sized> {
    objective: &'a O,
    parallel: bool,
    remaining: u32,
    used: u32,
}

impl<'a, O: Objective + ?Sized> Evaluator<'a, O> {
    pub(crate) fn new(objective: &'a O, budget: u32, parallel: bool) -> Self {
        Self {
            objective,
            parallel,
            remaining: budget,
            used: 0,
        }
    }

    /// Objective calls made so far.
    pub(crate) fn used(&self) -> u32 {
        self.used
    }

    /// Objective calls still allowed.
    pub(crate) fn remaining(&self) -> u32 {
        self.remaining
    }

    /// Evaluates the first `min(points.len(), remaining)` points, in order; the rest are left out
    /// (deterministic truncation). The returned values are in the points' order.
    pub(crate) fn evaluate(&mut self, points: &[Vec<f64>]) -> Vec<f64> {
        let take = points.len().min(self.remaining as usize);
        let batch = &points[..take];
        let values: Vec<f64> = if self.parallel && batch.len() > 1 {
            // Each value depends only on its own point, and collect keeps the order, so this matches the serial
            // path bit for bit for any objective that is a pure function of its argument.
            batch
                .par_iter()
                .map(|x| self.objective.evaluate(x))
                .collect()
        } else {
            batch.iter().map(|x| self.objective.evaluate(x)).collect()
        };
        // take <= remaining, which is a u32.
        let calls = take as u32;
        self.remaining -= calls;
        self.used += calls;
        values
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU32, Ordering};

    #[test]
    fn truncates_to_the_budget_and_counts_every_call() {
        let calls = AtomicU32::new(0);
        let objective = |x: &[f64]| {
            calls.fetch_add(1, Ordering::Relaxed);
            x[0] * 2.0
        };
        for parallel in [false, true] {
            calls.store(0, Ordering::Relaxed);
            let mut evaluator = Evaluator::new(&objective, 5, parallel);
            let points: Vec<Vec<f64>> = (0..4).map(|i| vec![f64::from(i)]).collect();
            assert_eq!(evaluator.evaluate(&points), vec![0.0, 2.0, 4.0, 6.0]);
            assert_eq!(evaluator.evaluate(&points), vec![0.0]);
            assert!(evaluator.evaluate(&points).is_empty());
            assert_eq!((evaluator.used(), evaluator.remaining()), (5, 0));
            assert_eq!(calls.load(Ordering::Relaxed), 5);
        }
    }
}
