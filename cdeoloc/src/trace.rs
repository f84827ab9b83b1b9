//! An optional per-generation record of what CDEOLOC did: the `F` used, which cells were alive, where the
//! evaluations went (orthogonal rows, factor-analysis predictions) and which trials won, and how spread out the
//! population is. It exists to explain a run (why a budget bought little progress), not to steer one: the
//! solver's results are the same bit for bit with tracing on or off.

use serde::{Deserialize, Serialize};

use crate::Bounds;

/// What one generation of [`crate::Cdeoloc`] did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationTrace {
    /// Generation index `G` inside its `solve` call (0-based).
    pub generation: u32,
    /// The scale factor `F` used for every mutant of this generation.
    pub f: f64,
    /// Which cells were alive (evolved) in this generation, cell by cell.
    pub alive: Vec<bool>,
    /// Whether the grid was found extinct and re-seeded before this generation.
    pub reseeded: bool,
    /// Whether the automaton's step after this generation came back to an earlier state and the grid was
    /// re-seeded (with `reseed_on_cycle`).
    pub cycle_reseeded: bool,
    /// Objective calls spent on the orthogonal array's rows.
    pub row_evaluations: u32,
    /// Objective calls spent on factor-analysis predictions.
    pub prediction_evaluations: u32,
    /// Predictions not evaluated because they were a row already tried (the parent included).
    pub predictions_skipped: u32,
    /// Mutant components re-drawn by eq. (21) because they left the box.
    pub resampled_components: u32,
    /// Cells whose offspring replaced the parent (eq. 23), with the offspring from an evaluated row.
    pub replaced_by_row: u32,
    /// Cells whose offspring replaced the parent, with the offspring the factor-analysis prediction.
    pub replaced_by_prediction: u32,
    /// Replacing offspring that were the pure mutant `V` (every component from the mutant), row or prediction.
    pub replaced_by_pure_mutant: u32,
    /// Cells whose replacing offspring was strictly better than the parent (the others tied).
    pub strict_improvements: u32,
    /// Best fitness in the population after the generation.
    pub best_fitness: f64,
    /// Population spread after the generation: the root mean square distance of the members from their centroid,
    /// each component divided by its interval width (0 once every member is the same point).
    pub diversity: f64,
}

/// Root mean square distance of `members` from their centroid, in units of each component's interval width.
pub fn diversity(members: &[Vec<f64>], bounds: &Bounds) -> f64 {
    if members.is_empty() {
        return 0.0;
    }
    let n = members.len() as f64;
    let mut sum_sq = 0.0;
    for j in 0..bounds.dim() {
        let width = bounds.hi()[j] - bounds.lo()[j];
        let mean = members.iter().map(|m| m[j]).sum::<f64>() / n;
        sum_sq += members
            .iter()
            .map(|m| ((m[j] - mean) / width).powi(2))
            .sum::<f64>();
    }
    (sum_sq / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diversity_is_zero_for_identical_members_and_scales_with_the_box() {
        let bounds = Bounds::uniform(2, 0.0, 2.0).unwrap();
        assert_eq!(diversity(&vec![vec![0.5, 0.5]; 4], &bounds), 0.0);
        // Two points at the ends of the box along one axis: each is one half-width (1/2 box) from the centroid.
        let spread = diversity(&[vec![0.0, 1.0], vec![2.0, 1.0]], &bounds);
        assert!((spread - 0.5).abs() < 1e-15, "{spread}");
        let wide = Bounds::uniform(2, 0.0, 4.0).unwrap();
        let half = diversity(&[vec![0.0, 1.0], vec![2.0, 1.0]], &wide);
        assert!((half - 0.25).abs() < 1e-15, "{half}");
        assert_eq!(diversity(&[], &bounds), 0.0);
    }
}
