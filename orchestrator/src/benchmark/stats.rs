//! The statistics of `benchmark.json`: the median of a sample with a seeded percentile-bootstrap
//! interval, and the win rate of one policy against another over paired scenarios.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use vsj_metrics::stats::{median, quantile};

/// A median and its bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    /// the sample's median
    pub median: f64,
    /// the lower end of the interval
    pub lo: f64,
    /// the upper end of the interval
    pub hi: f64,
    /// the sample size
    pub n: usize,
}

/// The median of `sample` (NaNs dropped) and its `level` (e.g. 0.95) percentile-bootstrap interval
/// from `resamples` resamples with replacement, drawn from ChaCha8 seeded with `seed` on stream
/// `stream`; None for an empty sample.
pub fn bootstrap_median(
    sample: &[f64],
    resamples: usize,
    level: f64,
    seed: u64,
    stream: u64,
) -> Option<Interval> {
    let values: Vec<f64> = sample.iter().copied().filter(|v| !v.is_nan()).collect();
    let center = median(&values)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    let mut medians = Vec::with_capacity(resamples);
    let mut resample = vec![0.0; values.len()];
    for _ in 0..resamples {
        for slot in resample.iter_mut() {
            *slot = values[rng.random_range(0..values.len())];
        }
        medians.push(median(&resample)?);
    }
    let tail = (1.0 - level) / 2.0;
    Some(Interval {
        median: center,
        lo: quantile(&medians, tail)?,
        hi: quantile(&medians, 1.0 - tail)?,
        n: values.len(),
    })
}

/// The share of pairs `(a_i, b_i)` with `a_i < b_i` (lower is better for every SPEC §5 metric),
/// a tie counting one half, over the pairs where both are numbers; None when there is none.
pub fn win_rate(pairs: impl IntoIterator<Item = (f64, f64)>) -> Option<f64> {
    let (mut wins, mut n) = (0.0, 0usize);
    for (a, b) in pairs {
        if a.is_nan() || b.is_nan() {
            continue;
        }
        n += 1;
        wins += if a < b {
            1.0
        } else if a == b {
            0.5
        } else {
            0.0
        };
    }
    (n > 0).then(|| wins / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_covers_the_median_and_is_seeded() {
        let sample: Vec<f64> = (0..101).map(|i| (i as f64 * 0.37).sin()).collect();
        let a = bootstrap_median(&sample, 2000, 0.95, 7, 3).unwrap();
        assert_eq!(a.median, median(&sample).unwrap());
        assert!(a.lo <= a.median && a.median <= a.hi && a.lo < a.hi, "{a:?}");
        assert_eq!(a, bootstrap_median(&sample, 2000, 0.95, 7, 3).unwrap());
        assert_ne!(a, bootstrap_median(&sample, 2000, 0.95, 7, 4).unwrap());
        // A constant sample has a zero-width interval.
        let c = bootstrap_median(&[2.0; 9], 2000, 0.95, 0, 0).unwrap();
        assert_eq!((c.lo, c.median, c.hi, c.n), (2.0, 2.0, 2.0, 9));
        assert_eq!(bootstrap_median(&[f64::NAN], 2000, 0.95, 0, 0), None);
    }

    #[test]
    fn the_interval_shrinks_like_one_over_root_n() {
        // Uniform(0, 1): the median's standard error is 1 / (2 sqrt(n)), so a 95 % interval is
        // about 1.96 / sqrt(n) wide.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [400usize, 1600] {
            let sample: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
            let i = bootstrap_median(&sample, 2000, 0.95, 5, 0).unwrap();
            let expected = 1.96 / (n as f64).sqrt();
            let width = i.hi - i.lo;
            assert!(
                (width / expected - 1.0).abs() < 0.3,
                "n = {n}: width {width}, expected about {expected}"
            );
        }
    }

    #[test]
    fn win_rates_count_ties_as_half_and_skip_missing_pairs() {
        let pairs = [
            (1.0, 2.0),
            (3.0, 2.0),
            (2.0, 2.0),
            (f64::NAN, 1.0),
            (1.0, 5.0),
        ];
        assert_eq!(win_rate(pairs), Some(2.5 / 4.0));
        let reversed = pairs.map(|(a, b)| (b, a));
        assert_eq!(win_rate(reversed), Some(1.5 / 4.0));
        assert_eq!(win_rate([(f64::NAN, 1.0)]), None);
    }
}
