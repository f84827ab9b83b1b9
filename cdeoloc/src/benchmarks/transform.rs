//! The seeded shift and rotation of the suite's non-separable functions, `z = M (x - o)`.
//!
//! They are generated from a stream simple enough to re-implement anywhere, so that another implementation
//! (the Python one in `tests/python/suite.py`, which runs SciPy on the same functions) can rebuild them from the
//! seed alone and check them against ours:
//! - the stream is SplitMix64 (Steele, Lea and Flood 2014; the constants of Vigna's reference code);
//! - a uniform in `[0, 1)` is the top 53 bits of one output times `2^-53`;
//! - a standard normal is Box-Muller's cosine branch, `sqrt(-2 ln(1 - u1)) cos(2 pi u2)`, two uniforms each;
//! - `M` is the `Q` factor of a `d x d` matrix of standard normals (filled row by row) by modified Gram-Schmidt
//!   over its columns, done twice for orthogonality to rounding; the diagonal of `R` is positive, which makes `M`
//!   Haar-distributed over the orthogonal group (Mezzadri 2007);
//! - after `M`, the shift `o` takes one uniform per component: `o_j = 0.8 (lo_j + u (hi_j - lo_j))`, inside the
//!   inner 80 % of the box around its centre (for a box centred on 0);
//! - the seed of a function in `d` dimensions is `1000 code + d`, `code` being the function's fixed number.

use std::f64::consts::PI;

/// The SplitMix64 generator.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A stream starting from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform draw in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal draw (Box-Muller, cosine branch).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform();
        let u2 = self.uniform();
        (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

/// A `d x d` orthogonal matrix, row-major: `rows[i][j]` is `M_ij`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rotation {
    rows: Vec<Vec<f64>>,
}

impl Rotation {
    /// The Haar-random orthogonal matrix drawn from `stream` (module docs).
    pub fn random(dim: usize, stream: &mut SplitMix64) -> Self {
        let normals: Vec<Vec<f64>> = (0..dim)
            .map(|_| (0..dim).map(|_| stream.normal()).collect())
            .collect();
        // Work on columns: column k of the Gaussian matrix becomes column k of Q.
        let mut columns: Vec<Vec<f64>> = (0..dim)
            .map(|k| normals.iter().map(|row| row[k]).collect())
            .collect();
        for k in 0..dim {
            for _pass in 0..2 {
                for i in 0..k {
                    let projection = dot(&columns[i], &columns[k]);
                    let (done, rest) = columns.split_at_mut(k);
                    for (c, q) in rest[0].iter_mut().zip(&done[i]) {
                        *c -= projection * q;
                    }
                }
            }
            let norm = dot(&columns[k], &columns[k]).sqrt();
            for c in &mut columns[k] {
                *c /= norm;
            }
        }
        let rows = (0..dim)
            .map(|i| columns.iter().map(|column| column[i]).collect())
            .collect();
        Self { rows }
    }

    /// The matrix, row by row.
    pub fn rows(&self) -> &[Vec<f64>] {
        &self.rows
    }

    /// `M v`.
    pub fn apply(&self, v: &[f64]) -> Vec<f64> {
        self.rows.iter().map(|row| dot(row, v)).collect()
    }
}

/// Left-to-right dot product (the order the Python twin uses too).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |sum, (x, y)| sum + x * y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_outputs() {
        // First outputs of Vigna's splitmix64.c from seed 1234567.
        let mut stream = SplitMix64::new(1234567);
        let expected = [
            6457827717110365317u64,
            3203168211198807973,
            9817491932198370423,
            4593380528125082431,
            16408922859458223821,
        ];
        for value in expected {
            assert_eq!(stream.next_u64(), value);
        }
    }

    #[test]
    fn uniforms_and_normals_have_the_right_moments() {
        let mut stream = SplitMix64::new(7);
        let n = 200_000;
        let uniforms: Vec<f64> = (0..n).map(|_| stream.uniform()).collect();
        assert!(uniforms.iter().all(|u| (0.0..1.0).contains(u)));
        let mean = uniforms.iter().sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        let normals: Vec<f64> = (0..n).map(|_| stream.normal()).collect();
        let mean = normals.iter().sum::<f64>() / n as f64;
        let variance = normals.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.01 && (variance - 1.0).abs() < 0.02,
            "{mean} {variance}"
        );
    }

    #[test]
    fn rotation_is_orthogonal_and_preserves_lengths() {
        for dim in [1, 2, 5, 10, 30] {
            let rotation = Rotation::random(dim, &mut SplitMix64::new(dim as u64));
            let m = rotation.rows();
            for i in 0..dim {
                for k in 0..dim {
                    let product = dot(&m[i], &m[k]);
                    let expected = if i == k { 1.0 } else { 0.0 };
                    assert!(
                        (product - expected).abs() < 1e-14,
                        "d {dim} ({i},{k}) {product}"
                    );
                }
            }
            let v: Vec<f64> = (0..dim).map(|j| j as f64 - 1.5).collect();
            let rotated = rotation.apply(&v);
            assert!((dot(&rotated, &rotated) - dot(&v, &v)).abs() < 1e-10);
        }
    }

    #[test]
    fn rotation_mixes_every_coordinate_and_depends_on_the_seed() {
        let a = Rotation::random(10, &mut SplitMix64::new(1));
        let b = Rotation::random(10, &mut SplitMix64::new(2));
        assert_ne!(a, b);
        // A Haar matrix has no negligible entry in practice: each output mixes all inputs.
        let smallest = a
            .rows()
            .iter()
            .flatten()
            .fold(f64::INFINITY, |m, v| m.min(v.abs()));
        assert!(smallest > 1e-6, "{smallest}");
        assert_eq!(a, Rotation::random(10, &mut SplitMix64::new(1)));
    }
}
