//! Binomial crossover (eq. 22), used by the DE/rand/1/bin baseline.

use rand::Rng;

/// The trial `U`: component `j` from the mutant if `rand <= CR` or `j = j_rand`, else from the parent.
///
/// `j_rand` is drawn first, then one `rand` per component, so the draw count is `1 + d` whatever `CR` is.
///
/// # Panics
/// If `parent` is empty.
pub fn binomial_crossover<R: Rng>(
    parent: &[f64],
    mutant: &[f64],
    cr: f64,
    rng: &mut R,
) -> Vec<f64> {
    let j_rand = rng.random_range(0..parent.len());
    parent
        .iter()
        .zip(mutant)
        .enumerate()
        .map(|(j, (&x, &v))| {
            // eq. (22): u_j = v_j if rand <= CR or j = j_rand, else x_j
            let take_mutant = rng.random::<f64>() <= cr;
            if take_mutant || j == j_rand {
                v
            } else {
                x
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn cr_zero_takes_exactly_one_mutant_component() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let parent = [0.0; 6];
        let mutant = [1.0; 6];
        let mut positions = [0u32; 6];
        for _ in 0..600 {
            let u = binomial_crossover(&parent, &mutant, 0.0, &mut rng);
            let ones: Vec<usize> = (0..6).filter(|&j| u[j] == 1.0).collect();
            assert_eq!(ones.len(), 1);
            positions[ones[0]] += 1;
        }
        assert!(
            positions.iter().all(|&c| (60..140).contains(&c)),
            "{positions:?}"
        );
    }

    #[test]
    fn cr_one_takes_the_whole_mutant() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let u = binomial_crossover(&[0.0; 5], &[1.0, 2.0, 3.0, 4.0, 5.0], 1.0, &mut rng);
        assert_eq!(u, vec![1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn mutant_share_tracks_cr() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let d = 50;
        let mut from_mutant = 0usize;
        for _ in 0..400 {
            let u = binomial_crossover(&vec![0.0; d], &vec![1.0; d], 0.3, &mut rng);
            from_mutant += u.iter().filter(|&&x| x == 1.0).count();
        }
        // Expected share: CR + (1 - CR) / d = 0.314.
        let share = from_mutant as f64 / (400.0 * d as f64);
        assert!((share - 0.314).abs() < 0.02, "{share}");
    }
}
