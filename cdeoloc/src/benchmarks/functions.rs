//! The suite's test functions: plain Rust functions of `x`, a name for each ([`BenchFunction`]), and the
//! [`Problem`] that fixes a function's dimension, box, and for the rotated ones the seeded `z = M (x - o)`.
//!
//! Definitions and boxes follow M. Molga and C. Smutnicki, "Test functions for optimization needs" (2005), M. Jamil
//! and X.-S. Yang, "A literature survey of benchmark functions for global optimization problems", Int. J. Math.
//! Modelling and Numerical Optimisation 4(2), 2013, and for the rotated and ill-conditioned ones the CEC 2005 and
//! 2017 suites (Suganthan et al. 2005; Awad et al. 2016). Every function has global minimum 0.

use serde::{Deserialize, Serialize};
use std::f64::consts::{E, PI};

use super::transform::{Rotation, SplitMix64};
use crate::{Bounds, Error, Objective};

/// Sphere (De Jong's function 1): `sum x_i^2`; minimum 0 at the origin (Molga & Smutnicki 2.1; Jamil & Yang f137).
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// Ellipsoid (high-conditioned elliptic): `sum 10^(6 i / (d - 1)) x_i^2`, `i = 0..d` (weight 1 for `d = 1`);
/// condition number 10^6, minimum 0 at the origin (CEC 2005 F3 without its transform).
pub fn ellipsoid(x: &[f64]) -> f64 {
    let span = (x.len().max(2) - 1) as f64;
    x.iter()
        .enumerate()
        .map(|(i, v)| 10f64.powf(6.0 * i as f64 / span) * v * v)
        .sum()
}

/// Schwefel's problem 1.2 (double sum): `sum_i (sum_{j <= i} x_j)^2`; minimum 0 at the origin (Jamil & Yang f?,
/// "Schwefel 1.2"; CEC 2005 F2 without its shift). Non-separable and unimodal.
pub fn schwefel_1_2(x: &[f64]) -> f64 {
    x.iter()
        .scan(0.0, |partial, v| {
            *partial += v;
            Some(*partial * *partial)
        })
        .sum()
}

/// Bent cigar: `x_0^2 + 10^6 sum_{i >= 1} x_i^2`; minimum 0 at the origin (CEC 2017 F1 without its transform).
pub fn bent_cigar(x: &[f64]) -> f64 {
    x.first().map_or(0.0, |v| v * v) + 1e6 * x.iter().skip(1).map(|v| v * v).sum::<f64>()
}

/// Rosenbrock's valley (De Jong's function 2): `sum_{i<d} 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2`; minimum 0 at
/// `(1, ..., 1)` (Molga & Smutnicki 2.4; Jamil & Yang f105). For `d = 1` the sum is empty and the function is
/// `(1 - x)^2`, so the one-dimensional case still has its minimum at 1.
pub fn rosenbrock(x: &[f64]) -> f64 {
    if x.len() == 1 {
        return (1.0 - x[0]).powi(2);
    }
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Rastrigin: `10 d + sum (x_i^2 - 10 cos(2 pi x_i))`; minimum 0 at the origin (Molga & Smutnicki 2.5).
pub fn rastrigin(x: &[f64]) -> f64 {
    // Written as sum (x^2 + 10 (1 - cos 2 pi x)) so that the origin gives exactly 0.
    x.iter()
        .map(|v| v * v + 10.0 * (1.0 - (2.0 * PI * v).cos()))
        .sum()
}

/// Ackley: `-20 exp(-0.2 sqrt(sum x_i^2 / d)) - exp(sum cos(2 pi x_i) / d) + 20 + e`; minimum 0 at the origin
/// (Molga & Smutnicki 2.9; Jamil & Yang f1).
pub fn ackley(x: &[f64]) -> f64 {
    let d = x.len() as f64;
    let radius = (x.iter().map(|v| v * v).sum::<f64>() / d).sqrt();
    let mean_cos = x.iter().map(|v| (2.0 * PI * v).cos()).sum::<f64>() / d;
    // Same function, rearranged with expm1 so that the origin gives exactly 0 rather than a rounding residue.
    -20.0 * (-0.2 * radius).exp_m1() - E * (mean_cos - 1.0).exp_m1()
}

/// Griewank: `sum x_i^2 / 4000 - prod cos(x_i / sqrt(i)) + 1` (`i` from 1); minimum 0 at the origin
/// (Molga & Smutnicki 2.7; Jamil & Yang f59).
pub fn griewank(x: &[f64]) -> f64 {
    let sum = x.iter().map(|v| v * v).sum::<f64>() / 4000.0;
    let product: f64 = x
        .iter()
        .enumerate()
        .map(|(i, v)| (v / ((i + 1) as f64).sqrt()).cos())
        .product();
    sum - product + 1.0
}

/// One function of the suite. The `Rotated*` ones are their base function of `z = M (x - o)`, with a seeded random
/// orthogonal `M` and shift `o` (see [`super::transform`]); the others are the base function of `x` itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BenchFunction {
    /// [`sphere`] on `[-5.12, 5.12]^d`.
    Sphere,
    /// [`ellipsoid`] on `[-100, 100]^d`.
    Ellipsoid,
    /// [`ellipsoid`] of `M (x - o)` on `[-100, 100]^d`.
    RotatedEllipsoid,
    /// [`schwefel_1_2`] on `[-100, 100]^d`.
    #[serde(rename = "schwefel_1_2")]
    Schwefel12,
    /// [`rosenbrock`] on `[-2.048, 2.048]^d`.
    Rosenbrock,
    /// [`rastrigin`] on `[-5.12, 5.12]^d`.
    Rastrigin,
    /// [`rastrigin`] of `M (x - o)` on `[-5.12, 5.12]^d`.
    RotatedRastrigin,
    /// [`ackley`] on `[-32.768, 32.768]^d`.
    Ackley,
    /// [`ackley`] of `M (x - o)` on `[-32.768, 32.768]^d`.
    RotatedAckley,
    /// [`griewank`] on `[-600, 600]^d`.
    Griewank,
    /// [`griewank`] of `M (x - o)` on `[-600, 600]^d`.
    RotatedGriewank,
    /// [`bent_cigar`] of `M (x - o)` on `[-100, 100]^d`.
    RotatedBentCigar,
}

impl BenchFunction {
    /// Every function, in the order above.
    pub const ALL: [BenchFunction; 12] = [
        BenchFunction::Sphere,
        BenchFunction::Ellipsoid,
        BenchFunction::RotatedEllipsoid,
        BenchFunction::Schwefel12,
        BenchFunction::Rosenbrock,
        BenchFunction::Rastrigin,
        BenchFunction::RotatedRastrigin,
        BenchFunction::Ackley,
        BenchFunction::RotatedAckley,
        BenchFunction::Griewank,
        BenchFunction::RotatedGriewank,
        BenchFunction::RotatedBentCigar,
    ];

    /// Name, as serialised and as given on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BenchFunction::Sphere => "sphere",
            BenchFunction::Ellipsoid => "ellipsoid",
            BenchFunction::RotatedEllipsoid => "rotated_ellipsoid",
            BenchFunction::Schwefel12 => "schwefel_1_2",
            BenchFunction::Rosenbrock => "rosenbrock",
            BenchFunction::Rastrigin => "rastrigin",
            BenchFunction::RotatedRastrigin => "rotated_rastrigin",
            BenchFunction::Ackley => "ackley",
            BenchFunction::RotatedAckley => "rotated_ackley",
            BenchFunction::Griewank => "griewank",
            BenchFunction::RotatedGriewank => "rotated_griewank",
            BenchFunction::RotatedBentCigar => "rotated_bent_cigar",
        }
    }

    /// The function named `name` (see [`BenchFunction::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The function's fixed number, from which the seed of its transform is made (`1000 code + d`).
    pub fn code(self) -> u64 {
        match self {
            BenchFunction::Sphere => 1,
            BenchFunction::Ellipsoid => 2,
            BenchFunction::RotatedEllipsoid => 3,
            BenchFunction::Schwefel12 => 4,
            BenchFunction::Rosenbrock => 5,
            BenchFunction::Rastrigin => 6,
            BenchFunction::RotatedRastrigin => 7,
            BenchFunction::Ackley => 8,
            BenchFunction::RotatedAckley => 9,
            BenchFunction::Griewank => 10,
            BenchFunction::RotatedGriewank => 11,
            BenchFunction::RotatedBentCigar => 12,
        }
    }

    /// The base function, of `x` or of `z = M (x - o)`.
    pub fn base(self) -> fn(&[f64]) -> f64 {
        match self {
            BenchFunction::Sphere => sphere,
            BenchFunction::Ellipsoid | BenchFunction::RotatedEllipsoid => ellipsoid,
            BenchFunction::Schwefel12 => schwefel_1_2,
            BenchFunction::Rosenbrock => rosenbrock,
            BenchFunction::Rastrigin | BenchFunction::RotatedRastrigin => rastrigin,
            BenchFunction::Ackley | BenchFunction::RotatedAckley => ackley,
            BenchFunction::Griewank | BenchFunction::RotatedGriewank => griewank,
            BenchFunction::RotatedBentCigar => bent_cigar,
        }
    }

    /// Whether the function is of `z = M (x - o)`.
    pub fn rotated(self) -> bool {
        matches!(
            self,
            BenchFunction::RotatedEllipsoid
                | BenchFunction::RotatedRastrigin
                | BenchFunction::RotatedAckley
                | BenchFunction::RotatedGriewank
                | BenchFunction::RotatedBentCigar
        )
    }

    /// Whether the function is a sum of one-variable terms, so that each coordinate can be optimised on its own
    /// (what orthogonal crossover's factor analysis assumes). Ackley is not a sum, but both of its inner sums are,
    /// and the outer functions are increasing, so each coordinate still has its own best value whatever the others
    /// are: it counts as separable here.
    pub fn separable(self) -> bool {
        matches!(
            self,
            BenchFunction::Sphere
                | BenchFunction::Ellipsoid
                | BenchFunction::Rastrigin
                | BenchFunction::Ackley
        )
    }

    /// The per-dimension search interval `(lo, hi)`.
    pub fn interval(self) -> (f64, f64) {
        match self {
            BenchFunction::Sphere | BenchFunction::Rastrigin | BenchFunction::RotatedRastrigin => {
                (-5.12, 5.12)
            }
            BenchFunction::Ellipsoid
            | BenchFunction::RotatedEllipsoid
            | BenchFunction::Schwefel12
            | BenchFunction::RotatedBentCigar => (-100.0, 100.0),
            BenchFunction::Rosenbrock => (-2.048, 2.048),
            BenchFunction::Ackley | BenchFunction::RotatedAckley => (-32.768, 32.768),
            BenchFunction::Griewank | BenchFunction::RotatedGriewank => (-600.0, 600.0),
        }
    }

    /// The search box in `dim` dimensions.
    pub fn bounds(self, dim: usize) -> Result<Bounds, Error> {
        if dim == 0 {
            return Err(Error::ZeroDimension);
        }
        let (lo, hi) = self.interval();
        Bounds::uniform(dim, lo, hi)
    }

    /// The function in `dim` dimensions, its transform drawn.
    pub fn problem(self, dim: usize) -> Result<Problem, Error> {
        Problem::new(self, dim)
    }
}

/// A suite function fixed in one dimension: its box, and for a rotated one its rotation `M` and shift `o`.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    function: BenchFunction,
    bounds: Bounds,
    transform: Option<(Rotation, Vec<f64>)>,
}

impl Problem {
    /// `function` in `dim >= 1` dimensions.
    pub fn new(function: BenchFunction, dim: usize) -> Result<Self, Error> {
        let bounds = function.bounds(dim)?;
        let transform = function.rotated().then(|| {
            let mut stream = SplitMix64::new(1000 * function.code() + dim as u64);
            let rotation = Rotation::random(dim, &mut stream);
            let shift = bounds
                .lo()
                .iter()
                .zip(bounds.hi())
                .map(|(&lo, &hi)| 0.8 * (lo + stream.uniform() * (hi - lo)))
                .collect();
            (rotation, shift)
        });
        Ok(Self {
            function,
            bounds,
            transform,
        })
    }

    /// Which function this is.
    pub fn function(&self) -> BenchFunction {
        self.function
    }

    /// Dimension `d`.
    pub fn dim(&self) -> usize {
        self.bounds.dim()
    }

    /// The search box.
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The rotation `M`, for a rotated function.
    pub fn rotation(&self) -> Option<&Rotation> {
        self.transform.as_ref().map(|(rotation, _)| rotation)
    }

    /// The shift `o`, for a rotated function.
    pub fn shift(&self) -> Option<&[f64]> {
        self.transform.as_ref().map(|(_, shift)| shift.as_slice())
    }

    /// The global minimiser (value 0).
    pub fn optimum(&self) -> Vec<f64> {
        match (&self.transform, self.function) {
            (Some((_, shift)), _) => shift.clone(),
            (None, BenchFunction::Rosenbrock) => vec![1.0; self.dim()],
            (None, _) => vec![0.0; self.dim()],
        }
    }

    /// The function's value at `x` (`x.len()` is the dimension).
    pub fn value(&self, x: &[f64]) -> f64 {
        let base = self.function.base();
        match &self.transform {
            None => base(x),
            Some((rotation, shift)) => {
                let offset: Vec<f64> = x.iter().zip(shift).map(|(v, o)| v - o).collect();
                base(&rotation.apply(&offset))
            }
        }
    }
}

impl Objective for Problem {
    fn evaluate(&self, x: &[f64]) -> f64 {
        self.value(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn every_function_is_zero_at_its_optimum_inside_the_box() {
        for function in BenchFunction::ALL {
            for dim in [1, 2, 5, 10, 30] {
                let problem = function.problem(dim).unwrap();
                let optimum = problem.optimum();
                assert_eq!(problem.value(&optimum), 0.0, "{function:?} d {dim}");
                assert!(problem.bounds().contains(&optimum));
            }
        }
    }

    #[test]
    fn every_function_is_positive_away_from_its_optimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for function in BenchFunction::ALL {
            for dim in [1, 2, 10] {
                let problem = function.problem(dim).unwrap();
                for _ in 0..2000 {
                    let x = problem.bounds().sample_point(&mut rng);
                    assert!(problem.value(&x) > 0.0, "{function:?} at {x:?}");
                }
                // Small steps off the optimum along each axis, both directions.
                for j in 0..dim {
                    for step in [1e-3, -1e-3, 0.5, -0.5] {
                        let mut x = problem.optimum();
                        x[j] += step;
                        assert!(problem.value(&x) > 0.0, "{function:?} step {step} axis {j}");
                    }
                }
            }
        }
    }

    #[test]
    fn functions_match_hand_computed_values() {
        assert_eq!(sphere(&[1.0, 2.0, 3.0]), 14.0);
        // Rosenbrock at the origin: (1 - 0)^2 per term.
        assert_eq!(rosenbrock(&[0.0, 0.0, 0.0]), 2.0);
        assert_eq!(rosenbrock(&[1.0, 2.0]), 100.0);
        // Rastrigin at integers: the cosine term vanishes, leaving sum x^2.
        assert!((rastrigin(&[1.0, -2.0]) - 5.0).abs() < 1e-12);
        // Ackley at x = (1, 1): -20 e^-0.2 - e^1 + 20 + e = 20 (1 - e^-0.2).
        assert!((ackley(&[1.0, 1.0]) - 20.0 * (1.0 - (-0.2f64).exp())).abs() < 1e-12);
        // Griewank at (pi, 0): pi^2/4000 - cos(pi) cos(0) + 1 = pi^2/4000 + 2.
        assert!((griewank(&[PI, 0.0]) - (PI * PI / 4000.0 + 2.0)).abs() < 1e-12);
        // Ellipsoid in 3-D: weights 1, 10^3, 10^6.
        assert_eq!(ellipsoid(&[1.0, 1.0, 1.0]), 1.0 + 1e3 + 1e6);
        assert_eq!(ellipsoid(&[2.0]), 4.0);
        // Schwefel 1.2: partial sums 1, 3, 0.
        assert_eq!(schwefel_1_2(&[1.0, 2.0, -3.0]), 1.0 + 9.0 + 0.0);
        assert_eq!(bent_cigar(&[3.0, 1.0, -1.0]), 9.0 + 2e6);
    }

    #[test]
    fn rotated_functions_are_their_base_of_the_transformed_point() {
        for function in BenchFunction::ALL.into_iter().filter(|f| f.rotated()) {
            let problem = function.problem(5).unwrap();
            let rotation = problem.rotation().unwrap();
            let shift = problem.shift().unwrap();
            let x = [0.1, -0.2, 0.3, 0.05, -0.4];
            let z = rotation.apply(&x.iter().zip(shift).map(|(v, o)| v - o).collect::<Vec<_>>());
            assert_eq!(problem.value(&x), function.base()(&z));
            // The shift lies in the inner 80 % of the box.
            let (lo, hi) = function.interval();
            assert!(shift.iter().all(|o| 0.8 * lo <= *o && *o <= 0.8 * hi));
        }
        assert!(BenchFunction::Sphere
            .problem(5)
            .unwrap()
            .rotation()
            .is_none());
    }

    #[test]
    fn rotation_breaks_separability() {
        // A separable function's best value along one axis does not depend on the other coordinates; once rotated,
        // it does. Compare the best x_0 on a grid over the box at two settings of the other coordinates.
        let best_x0 = |problem: &Problem, offset: f64| {
            let mut x = problem.optimum();
            for v in &mut x[1..] {
                *v += offset;
            }
            (0..=20_000)
                .map(|k| -100.0 + 0.01 * f64::from(k))
                .map(|x0| {
                    x[0] = x0;
                    (x0, problem.value(&x))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap()
                .0
        };
        let plain = BenchFunction::Ellipsoid.problem(4).unwrap();
        assert_eq!(best_x0(&plain, -10.0), best_x0(&plain, 10.0));
        let rotated = BenchFunction::RotatedEllipsoid.problem(4).unwrap();
        assert!((best_x0(&rotated, -10.0) - best_x0(&rotated, 10.0)).abs() > 1.0);
    }

    #[test]
    fn names_round_trip_and_codes_are_distinct() {
        let mut codes: Vec<u64> = BenchFunction::ALL.iter().map(|f| f.code()).collect();
        codes.sort_unstable();
        codes.dedup();
        assert_eq!(codes.len(), BenchFunction::ALL.len());
        for function in BenchFunction::ALL {
            assert_eq!(BenchFunction::from_name(function.name()), Some(function));
            let json = serde_json::to_string(&function).unwrap();
            assert_eq!(json, format!("\"{}\"", function.name()));
        }
        assert_eq!(BenchFunction::from_name("nope"), None);
    }
}
