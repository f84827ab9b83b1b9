//! Greedy one-to-one selection (eq. 23) and the fitness order it rests on, in which NaN is always the worst.

use std::cmp::Ordering;

/// Orders two fitness values for minimisation: smaller is better, and NaN (of either sign) is worse than
/// everything, `+inf` included. Two NaNs are equal.
pub fn fitness_cmp(a: f64, b: f64) -> Ordering {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => Ordering::Equal,
        (true, false) => Ordering::Greater,
        (false, true) => Ordering::Less,
        // -0.0 and 0.0 compare equal here, so that neither sign of zero is preferred.
        (false, false) => a.partial_cmp(&b).unwrap_or(Ordering::Equal),
    }
}

/// Whether the trial `U` replaces the parent `X`.
pub fn greedy_select(f_trial: f64, f_parent: f64) -> bool {
    // eq. (23): X^{G+1} = U if f(U) <= f(X), else X; a NaN trial never wins, a NaN parent always loses
    // to a non-NaN trial.
    fitness_cmp(f_trial, f_parent) != Ordering::Greater && !f_trial.is_nan()
}

/// Index of the best (smallest, NaN last) value; the first one on ties; `None` for an empty slice.
pub fn best_index(fitness: &[f64]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &f) in fitness.iter().enumerate() {
        match best {
            Some(b) if fitness_cmp(f, fitness[b]) != Ordering::Less => {}
            _ => best = Some(i),
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_is_worse_than_infinity_whatever_its_sign() {
        let negative_nan = -f64::NAN;
        assert!(negative_nan.is_sign_negative());
        for nan in [f64::NAN, negative_nan] {
            assert_eq!(fitness_cmp(nan, f64::INFINITY), Ordering::Greater);
            assert_eq!(fitness_cmp(f64::NEG_INFINITY, nan), Ordering::Less);
            assert_eq!(fitness_cmp(nan, f64::NAN), Ordering::Equal);
        }
        assert_eq!(fitness_cmp(1.0, 2.0), Ordering::Less);
        assert_eq!(fitness_cmp(-0.0, 0.0), Ordering::Equal);
    }

    #[test]
    fn greedy_selection_follows_eq_23_with_ties_going_to_the_trial() {
        assert!(greedy_select(1.0, 2.0));
        assert!(greedy_select(2.0, 2.0));
        assert!(!greedy_select(3.0, 2.0));
        assert!(greedy_select(1e300, f64::NAN));
        assert!(greedy_select(f64::INFINITY, f64::NAN));
        assert!(!greedy_select(f64::NAN, 2.0));
        assert!(!greedy_select(f64::NAN, f64::NAN));
        assert!(!greedy_select(-f64::NAN, f64::INFINITY));
    }

    #[test]
    fn best_index_skips_nan_and_takes_the_first_tie() {
        assert_eq!(best_index(&[]), None);
        assert_eq!(best_index(&[f64::NAN, 3.0, 1.0, 1.0, f64::NAN]), Some(2));
        assert_eq!(best_index(&[f64::NAN, -f64::NAN]), Some(0));
        assert_eq!(
            best_index(&[-f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
            Some(2)
        );
    }
}
