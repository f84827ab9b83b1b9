//! Orthogonal crossover on the two-level orthogonal array `L_Q(2^d)` (paper steps aiiii and biii; the array is
//! the paper's ref. 32).
//!
//! Each of the `d` factors is one component of the trial vector; level 0 takes it from the parent `X`, level 1
//! from the mutant `V`. The `Q` rows of the array are `Q` trial vectors that together test every pair of
//! factors in all four level combinations equally often.
//!
//! Which vector a level stands for is [`FirstLevel`]: the paper says its two levels stand for the mutant and the
//! original individual "respectively", which with Taguchi's levels 1 and 2 makes the first level (our level 0, the
//! whole of row 0) the mutant ([`FirstLevel::Mutant`]). An earlier reading took row 0 as the parent
//! ([`FirstLevel::Parent`]); the pure mutant is then no row at all.
//!
//! What the solver does with the array (documented here because the paper leaves it open):
//! - A row that is the parent itself (row 0 with [`FirstLevel::Parent`]) is not evaluated again; its known fitness
//!   takes part in the factor analysis. Every other row is evaluated: `Q` calls a cell with the mutant first,
//!   `Q - 1` with the parent first.
//! - Factor analysis (Leung & Wang's orthogonal design) then predicts the best combination: for each factor,
//!   the level whose rows have the smaller fitness sum. That combination is evaluated as one extra trial unless
//!   it is a row already tried or the parent.
//! - The offspring `U` is the best evaluated trial (NaN worst, first on ties), then eq. (23) decides.

use std::cmp::Ordering;

use serde::{Deserialize, Serialize};

use crate::selection::fitness_cmp;

/// Which vector the array's first level (level 0; Taguchi's level 1, the whole of row 0) takes components from;
/// the second level takes them from the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FirstLevel {
    /// Level 0 is the mutant `V`, level 1 the parent `X`: the paper's "mutation individual or the original
    /// individual, respectively". Row 0 is the pure mutant; no row is the parent (for `d >= 2`).
    #[default]
    Mutant,
    /// Level 0 is the parent `X`, level 1 the mutant `V`: row 0 is the parent, and the pure mutant is never tried.
    Parent,
}

impl FirstLevel {
    /// Per factor, whether a trial with array levels `levels` takes the mutant's component.
    pub fn takes_mutant(self, levels: &[bool]) -> Vec<bool> {
        let flip = self == FirstLevel::Mutant;
        levels.iter().map(|&level| level != flip).collect()
    }
}

/// A two-level orthogonal array `L_Q(2^d)`, built from its construction rule, not tabulated.
///
/// `Q` is the smallest power of two strictly greater than `d`. Rows are `r = 0..Q`; the columns are the first
/// `d` of the `Q - 1` nonzero masks `m = 1, 2, ..., Q - 1`; the level at `(r, m)` is the parity of
/// `popcount(r & m)` (a Sylvester-Hadamard construction). Two distinct nonzero masks are independent linear forms
/// over GF(2), so every pair of columns shows each level pair in exactly `Q / 4` rows.
///
/// Levels are computed on demand from that rule, so the array costs no memory even for a large `d`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OrthogonalArray {
    rows: usize,
    factors: usize,
}

impl OrthogonalArray {
    /// `L_Q(2^d)` for `d = factors` factors.
    pub fn two_level(factors: usize) -> Self {
        Self {
            rows: (factors + 1).next_power_of_two(),
            factors,
        }
    }

    /// Number of rows (experiments) `Q`.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of factors (columns) `d`.
    pub fn factors(&self) -> usize {
        self.factors
    }

    /// The level at `(row, factor)`; `true` is level 1 (take the mutant's component). Column `factor` is the mask
    /// `factor + 1`.
    pub fn level(&self, row: usize, factor: usize) -> bool {
        (row & (factor + 1)).count_ones() % 2 == 1
    }

    /// The `d` levels of one row.
    pub fn row(&self, row: usize) -> Vec<bool> {
        (0..self.factors)
            .map(|factor| self.level(row, factor))
            .collect()
    }

    /// The row whose levels are `levels`, if there is one.
    pub fn row_index(&self, levels: &[bool]) -> Option<usize> {
        if levels.len() != self.factors {
            return None;
        }
        // Every power of two below Q is a column mask (Q / 2 <= d), and the level in column 2^k is bit k of the row.
        let row = (0..self.rows.trailing_zeros())
            .filter(|&k| levels[(1usize << k) - 1])
            .fold(0usize, |r, k| r | (1 << k));
        let matches = levels
            .iter()
            .enumerate()
            .all(|(factor, &level)| self.level(row, factor) == level);
        matches.then_some(row)
    }
}

/// The trial vector that takes component `j` from `mutant` where `levels[j]` is set, else from `parent`
/// (the three have the same length; a longer one is cut to the shortest).
pub fn combine(parent: &[f64], mutant: &[f64], levels: &[bool]) -> Vec<f64> {
    parent
        .iter()
        .zip(mutant)
        .zip(levels)
        .map(|((&x, &v), &from_mutant)| if from_mutant { v } else { x })
        .collect()
}

/// The trial vector of one row of `array`.
pub fn orthogonal_trial(
    array: &OrthogonalArray,
    row: usize,
    parent: &[f64],
    mutant: &[f64],
) -> Vec<f64> {
    combine(parent, mutant, &array.row(row))
}

/// The trial vectors of rows `1..Q` of `array` (row 0 is the parent itself and is left out).
pub fn orthogonal_trials(array: &OrthogonalArray, parent: &[f64], mutant: &[f64]) -> Vec<Vec<f64>> {
    (1..array.rows())
        .map(|row| orthogonal_trial(array, row, parent, mutant))
        .collect()
}

/// Factor analysis: the level of each factor predicted best from the fitness of all `Q` rows
/// (`fitness[0]` is the parent's).
///
/// # Panics
/// If `fitness.len()` is not `Q`.
///
/// For each factor the level whose rows have the smaller fitness sum wins; a tie goes to level 1 (mutant). For a
/// separable objective this is the best of all `2^d` combinations. If any fitness is NaN or infinite, or a sum
/// overflows, the sums are taken over ranks instead (NaN ranked last, ties in row order), so that one bad
/// experiment cannot decide every factor.
pub fn factor_analysis(array: &OrthogonalArray, fitness: &[f64]) -> Vec<bool> {
    assert_eq!(
        fitness.len(),
        array.rows(),
        "factor analysis needs one fitness per row"
    );
    if fitness.iter().all(|f| f.is_finite()) {
        if let Some(levels) = main_effect_levels(array, fitness) {
            return levels;
        }
    }
    let mut order: Vec<usize> = (0..fitness.len()).collect();
    order.sort_by(|&a, &b| fitness_cmp(fitness[a], fitness[b]));
    let mut ranks = vec![0.0; fitness.len()];
    for (rank, &row) in order.iter().enumerate() {
        ranks[row] = rank as f64;
    }
    main_effect_levels(array, &ranks).unwrap_or_else(|| vec![true; array.factors()])
}

/// Per factor, level 1 if its rows' score sum is not larger than level 0's; `None` if a sum is not finite.
fn main_effect_levels(array: &OrthogonalArray, scores: &[f64]) -> Option<Vec<bool>> {
    (0..array.factors())
        .map(|factor| {
            let mut sums = [0.0f64; 2];
            for (row, &score) in scores.iter().enumerate() {
                sums[usize::from(array.level(row, factor))] += score;
            }
            let finite = sums.iter().all(|s| s.is_finite());
            finite.then(|| fitness_cmp(sums[1], sums[0]) != Ordering::Greater)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::BTreeSet;

    #[test]
    fn q_is_the_smallest_power_of_two_above_d() {
        let expected = [
            (1, 2),
            (2, 4),
            (3, 4),
            (4, 8),
            (7, 8),
            (8, 16),
            (15, 16),
            (16, 32),
            (20, 32),
        ];
        for (d, q) in expected {
            let array = OrthogonalArray::two_level(d);
            assert_eq!((array.factors(), array.rows()), (d, q));
        }
    }

    #[test]
    fn columns_are_pairwise_orthogonal_for_d_1_to_20() {
        for d in 1..=20 {
            let array = OrthogonalArray::two_level(d);
            let q = array.rows();
            for j in 0..d {
                let ones = (0..q).filter(|&r| array.level(r, j)).count();
                assert_eq!(ones, q / 2, "d {d} column {j} unbalanced");
                for k in j + 1..d {
                    let mut counts = [0usize; 4];
                    for r in 0..q {
                        counts[2 * usize::from(array.level(r, j))
                            + usize::from(array.level(r, k))] += 1;
                    }
                    assert_eq!(counts, [q / 4; 4], "d {d} columns {j},{k}");
                }
            }
        }
    }

    fn taguchi_rows(table: &[&str]) -> BTreeSet<Vec<bool>> {
        table
            .iter()
            .map(|row| row.bytes().map(|c| c == b'2').collect())
            .collect()
    }

    #[test]
    fn rows_match_the_published_l4_and_l8_tables() {
        // Taguchi's standard tables, levels written 1/2; the same set of rows, possibly in another order.
        let l4 = taguchi_rows(&["111", "122", "212", "221"]);
        let l8 = taguchi_rows(&[
            "1111111", "1112222", "1221122", "1222211", "2121212", "2122121", "2211221", "2212112",
        ]);
        let ours = |d: usize| -> BTreeSet<Vec<bool>> {
            let array = OrthogonalArray::two_level(d);
            (0..array.rows()).map(|r| array.row(r)).collect()
        };
        assert_eq!(ours(3), l4);
        assert_eq!(ours(7), l8);
    }

    #[test]
    fn row_zero_is_the_parent_and_every_other_row_uses_the_mutant() {
        for d in 1..=20 {
            let array = OrthogonalArray::two_level(d);
            assert!(array.row(0).iter().all(|&l| !l));
            for r in 1..array.rows() {
                assert!(array.row(r).iter().any(|&l| l), "d {d} row {r}");
            }
            let distinct: BTreeSet<Vec<bool>> = (0..array.rows()).map(|r| array.row(r)).collect();
            assert_eq!(distinct.len(), array.rows());
            for r in 0..array.rows() {
                assert_eq!(array.row_index(&array.row(r)), Some(r));
            }
        }
    }

    #[test]
    fn row_index_recognises_exactly_the_rows() {
        for d in 1..=10 {
            let array = OrthogonalArray::two_level(d);
            let rows: BTreeSet<Vec<bool>> = (0..array.rows()).map(|r| array.row(r)).collect();
            for combination in 0u32..(1 << d) {
                let levels: Vec<bool> = (0..d).map(|j| combination >> j & 1 == 1).collect();
                assert_eq!(
                    array.row_index(&levels).is_some(),
                    rows.contains(&levels),
                    "d {d}"
                );
            }
            assert_eq!(array.row_index(&vec![false; d + 1]), None);
        }
    }

    #[test]
    fn trials_take_each_component_from_the_level_chosen_parent() {
        let array = OrthogonalArray::two_level(3);
        let parent = [1.0, 2.0, 3.0];
        let mutant = [-1.0, -2.0, -3.0];
        let trials = orthogonal_trials(&array, &parent, &mutant);
        assert_eq!(trials.len(), 3);
        for (k, trial) in trials.iter().enumerate() {
            for j in 0..3 {
                let expected = if array.level(k + 1, j) {
                    mutant[j]
                } else {
                    parent[j]
                };
                assert_eq!(trial[j], expected);
            }
        }
    }

    #[test]
    fn factor_analysis_finds_the_best_combination_of_a_separable_function() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for d in 1..=10 {
            let array = OrthogonalArray::two_level(d);
            for _ in 0..20 {
                let centre: Vec<f64> = (0..d).map(|_| rng.random_range(-1.0..1.0)).collect();
                let weight: Vec<f64> = (0..d).map(|_| rng.random_range(0.1..3.0)).collect();
                let f = |x: &[f64]| -> f64 {
                    (0..d).map(|j| weight[j] * (x[j] - centre[j]).powi(2)).sum()
                };
                let parent: Vec<f64> = (0..d).map(|_| rng.random_range(-1.0..1.0)).collect();
                let mutant: Vec<f64> = (0..d).map(|_| rng.random_range(-1.0..1.0)).collect();
                let fitness: Vec<f64> = (0..array.rows())
                    .map(|r| f(&orthogonal_trial(&array, r, &parent, &mutant)))
                    .collect();
                let predicted = factor_analysis(&array, &fitness);
                // Brute force over all 2^d combinations: per component, the closer of parent and mutant.
                let best: Vec<bool> = (0..d)
                    .map(|j| (mutant[j] - centre[j]).abs() <= (parent[j] - centre[j]).abs())
                    .collect();
                assert_eq!(predicted, best, "d {d}");
            }
        }
    }

    #[test]
    fn factor_analysis_falls_back_to_ranks_when_an_experiment_is_nan() {
        // Rows of L4(2^3): 0 = 000, 1 = 101, 2 = 011, 3 = 110. Ranks: row1 0, row3 1, row0 2, row2 3.
        let array = OrthogonalArray::two_level(3);
        let levels = factor_analysis(&array, &[5.0, 1.0, f64::NAN, 3.0]);
        // Factor 0: level 1 sum 0 + 1 < level 0 sum 2 + 3. Factor 1: 3 + 1 > 2 + 0. Factor 2: 0 + 3 = 2 + 1 (tie).
        assert_eq!(levels, vec![true, false, true]);
        // An infinite value takes the same path; all-NaN still yields a full-length answer.
        assert_eq!(
            factor_analysis(&array, &[5.0, 1.0, f64::INFINITY, 3.0]),
            vec![true, false, true]
        );
        assert_eq!(factor_analysis(&array, &[f64::NAN; 4]).len(), 3);
    }

    #[test]
    fn factor_analysis_survives_overflowing_sums() {
        let array = OrthogonalArray::two_level(2);
        // Rows: 00, 10, 01, 11. Finite values whose level sums overflow.
        let levels = factor_analysis(&array, &[f64::MAX, f64::MAX, 0.0, 1.0]);
        // Ranks: row2 0, row3 1, row0 2, row1 3. Factor 0: rows 1,3 -> 4 vs rows 0,2 -> 2: parent.
        // Factor 1: rows 2,3 -> 1 vs rows 0,1 -> 5: mutant.
        assert_eq!(levels, vec![false, true]);
    }
}
