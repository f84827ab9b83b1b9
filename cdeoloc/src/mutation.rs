//! Differential mutation (eq. 20) and bound handling by re-sampling (eq. 21).

use rand::Rng;

use crate::Bounds;

/// The mutant `V = X_r1 + F (X_r2 - X_r3)`. All three vectors have the same length.
pub fn mutate(x_r1: &[f64], x_r2: &[f64], x_r3: &[f64], f: f64) -> Vec<f64> {
    x_r1.iter()
        .zip(x_r2.iter().zip(x_r3))
        // eq. (20): V = X_r1 + F (X_r2 - X_r3)
        .map(|(&a, (&b, &c))| a + f * (b - c))
        .collect()
}

/// Replaces every component of `v` outside `[a_j, b_j]` (or NaN) with a uniform draw in `[a_j, b_j]`;
/// returns how many components were re-drawn. Components inside are left bit for bit.
///
/// # Panics
/// If `v` is longer than `bounds` has dimensions.
pub fn resample_out_of_bounds<R: Rng>(v: &mut [f64], bounds: &Bounds, rng: &mut R) -> usize {
    let mut redrawn = 0;
    for (j, vj) in v.iter_mut().enumerate() {
        let (a, b) = (bounds.lo()[j], bounds.hi()[j]);
        // eq. (21): V_j = a_j + rand (b_j - a_j) if V_j < a_j or V_j > b_j
        if !(a <= *vj && *vj <= b) {
            *vj = bounds.sample_component(j, rng);
            redrawn += 1;
        }
    }
    redrawn
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn mutant_is_base_plus_scaled_difference() {
        let v = mutate(&[1.0, 2.0, 3.0], &[4.0, 0.0, 1.0], &[2.0, 2.0, 1.0], 0.5);
        assert_eq!(v, vec![2.0, 1.0, 3.0]);
    }

    #[test]
    fn equal_difference_vectors_leave_the_base_unchanged() {
        let base = [0.3, -7.25];
        assert_eq!(mutate(&base, &[1.0, 1.0], &[1.0, 1.0], 0.9), base.to_vec());
    }

    #[test]
    fn only_out_of_bounds_components_are_redrawn() {
        let bounds = Bounds::new(vec![0.0, 0.0, 0.0, 0.0], vec![1.0, 1.0, 1.0, 1.0]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut v = [0.25, -0.1, 1.0, f64::NAN];
        let redrawn = resample_out_of_bounds(&mut v, &bounds, &mut rng);
        assert_eq!(redrawn, 2);
        assert_eq!(v[0], 0.25);
        assert_eq!(v[2], 1.0);
        assert!(bounds.contains(&v));
        assert_ne!(v[1], 0.0, "re-sampled, not clamped");
    }

    #[test]
    fn redrawn_components_are_uniform_over_the_interval() {
        let bounds = Bounds::new(vec![-2.0], vec![6.0]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut histogram = [0u32; 8];
        for _ in 0..8000 {
            let mut v = [100.0];
            resample_out_of_bounds(&mut v, &bounds, &mut rng);
            histogram[((v[0] + 2.0).floor() as usize).min(7)] += 1;
        }
        assert!(
            histogram.iter().all(|&c| (850..1150).contains(&c)),
            "{histogram:?}"
        );
    }
}
