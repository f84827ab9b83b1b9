//! The search box `[a_j, b_j]` of eqs. (19), (21) and (29), valid by construction.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::Error;

/// Box bounds `lo[j] <= x[j] <= hi[j]`.
///
/// Built only through [`Bounds::new`] (or deserialised through the same checks), so a value of this type
/// always has at least one dimension, finite bounds, `lo < hi` strictly and a finite width.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawBounds")]
pub struct Bounds {
    lo: Vec<f64>,
    hi: Vec<f64>,
}

/// The unchecked serde form of [`Bounds`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBounds {
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl TryFrom<RawBounds> for Bounds {
    type Error = Error;

    fn try_from(raw: RawBounds) -> Result<Self, Error> {
        Bounds::new(raw.lo, raw.hi)
    }
}

impl Bounds {
    /// Checks and builds a box: same length >= 1, all finite, `lo < hi` strictly, `hi - lo` finite.
    pub fn new(lo: Vec<f64>, hi: Vec<f64>) -> Result<Self, Error> {
        if lo.len() != hi.len() {
            return Err(Error::BoundsLengthMismatch {
                lo: lo.len(),
                hi: hi.len(),
            });
        }
        if lo.is_empty() {
            return Err(Error::EmptyBounds);
        }
        for (index, (&a, &b)) in lo.iter().zip(&hi).enumerate() {
            if !a.is_finite() || !b.is_finite() {
                return Err(Error::NonFiniteBound {
                    index,
                    lo: a,
                    hi: b,
                });
            }
            if a >= b {
                return Err(Error::EmptyInterval {
                    index,
                    lo: a,
                    hi: b,
                });
            }
            if !(b - a).is_finite() {
                return Err(Error::IntervalTooWide {
                    index,
                    lo: a,
                    hi: b,
                });
            }
        }
        Ok(Self { lo, hi })
    }

    /// The same interval `[lo, hi]` in each of `dim` dimensions.
    pub fn uniform(dim: usize, lo: f64, hi: f64) -> Result<Self, Error> {
        Self::new(vec![lo; dim], vec![hi; dim])
    }

    /// Number of dimensions `d`.
    pub fn dim(&self) -> usize {
        self.lo.len()
    }

    /// Lower bounds `a_j`.
    pub fn lo(&self) -> &[f64] {
        &self.lo
    }

    /// Upper bounds `b_j`.
    pub fn hi(&self) -> &[f64] {
        &self.hi
    }

    /// Whether `x` has this box's dimension and lies inside it (a NaN component is outside).
    pub fn contains(&self, x: &[f64]) -> bool {
        x.len() == self.dim()
            && x.iter()
                .zip(self.lo.iter().zip(&self.hi))
                .all(|(&v, (&a, &b))| a <= v && v <= b)
    }

    /// One component drawn uniformly in `[a_j, b_j]`.
    pub(crate) fn sample_component<R: Rng>(&self, j: usize, rng: &mut R) -> f64 {
        let (a, b) = (self.lo[j], self.hi[j]);
        // eq. (19): x = a + rand * (b - a); the clamp only absorbs a last-ulp rounding past b.
        (a + rng.random::<f64>() * (b - a)).clamp(a, b)
    }

    /// A point drawn uniformly in the box.
    pub(crate) fn sample_point<R: Rng>(&self, rng: &mut R) -> Vec<f64> {
        (0..self.dim())
            .map(|j| self.sample_component(j, rng))
            .collect()
    }

    /// `x` projected componentwise onto the box.
    pub(crate) fn clamp_point(&self, x: &mut [f64]) {
        for (v, (&a, &b)) in x.iter_mut().zip(self.lo.iter().zip(&self.hi)) {
            // A NaN component has no nearest point; the lower bound is as good as any.
            *v = if v.is_nan() { a } else { v.clamp(a, b) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn accepts_a_proper_box() {
        let bounds = Bounds::new(vec![-1.0, 0.0], vec![1.0, 2.5]).unwrap();
        assert_eq!(bounds.dim(), 2);
        assert_eq!(bounds.lo(), &[-1.0, 0.0]);
        assert_eq!(bounds.hi(), &[1.0, 2.5]);
        assert!(bounds.contains(&[-1.0, 2.5]));
        assert!(!bounds.contains(&[-1.0 - 1e-12, 1.0]));
        assert!(!bounds.contains(&[f64::NAN, 1.0]));
        assert!(!bounds.contains(&[0.0]));
    }

    #[test]
    fn refuses_each_kind_of_bad_box() {
        assert_eq!(Bounds::new(vec![], vec![]), Err(Error::EmptyBounds));
        assert_eq!(
            Bounds::new(vec![0.0], vec![1.0, 2.0]),
            Err(Error::BoundsLengthMismatch { lo: 1, hi: 2 })
        );
        assert!(matches!(
            Bounds::new(vec![0.0, f64::NAN], vec![1.0, 1.0]),
            Err(Error::NonFiniteBound { index: 1, .. })
        ));
        assert!(matches!(
            Bounds::new(vec![0.0], vec![f64::INFINITY]),
            Err(Error::NonFiniteBound { index: 0, .. })
        ));
        assert!(matches!(
            Bounds::new(vec![0.0, 1.0], vec![1.0, 1.0]),
            Err(Error::EmptyInterval { index: 1, .. })
        ));
        assert!(matches!(
            Bounds::new(vec![2.0], vec![1.0]),
            Err(Error::EmptyInterval { index: 0, .. })
        ));
        assert!(matches!(
            Bounds::new(vec![-f64::MAX], vec![f64::MAX]),
            Err(Error::IntervalTooWide { index: 0, .. })
        ));
        // A refusal leaves nothing broken: the next good box still builds.
        assert!(Bounds::uniform(3, -1.0, 1.0).is_ok());
    }

    #[test]
    fn deserialisation_runs_the_same_checks() {
        let good: Bounds = serde_json::from_str(r#"{"lo":[0.0],"hi":[1.0]}"#).unwrap();
        assert_eq!(good.dim(), 1);
        assert!(serde_json::from_str::<Bounds>(r#"{"lo":[1.0],"hi":[0.0]}"#).is_err());
        assert!(serde_json::from_str::<Bounds>(r#"{"lo":[0.0],"hi":[1.0],"x":1}"#).is_err());
    }

    #[test]
    fn samples_stay_inside_even_for_tiny_and_offset_intervals() {
        let bounds = Bounds::new(vec![1e9, -1e-300, 0.1], vec![1e9 + 1e-6, 1e-300, 0.3]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..10_000 {
            assert!(bounds.contains(&bounds.sample_point(&mut rng)));
        }
    }

    #[test]
    fn clamp_projects_onto_the_box() {
        let bounds = Bounds::uniform(3, -1.0, 1.0).unwrap();
        let mut x = [5.0, -3.0, f64::NAN];
        bounds.clamp_point(&mut x);
        assert_eq!(x, [1.0, -1.0, -1.0]);
    }
}
