//! The `np x np` torus of cells and its C9 (3 x 3 Moore) neighbourhood (paper fig. 3).
//!
//! Cell `i` sits at row `i / np`, column `i % np`; rows and columns wrap around.

use rand::Rng;

use crate::{Error, MAX_NP};

/// A square torus of `np x np` cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Torus {
    side: usize,
}

/// Row and column offsets of the 8 Moore neighbours, in the fixed order used by [`Torus::neighbours`].
const MOORE_OFFSETS: [(isize, isize); 8] = [
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
];

impl Torus {
    /// A torus of side `3 <= side <=` [`MAX_NP`]; from side 3 up, the 8 Moore neighbours of a cell are distinct
    /// cells other than itself.
    pub fn new(side: usize) -> Result<Self, Error> {
        if side < 3 {
            return Err(Error::GridTooSmall(side));
        }
        if side > MAX_NP {
            return Err(Error::GridTooLarge {
                np: side,
                max: MAX_NP,
            });
        }
        Ok(Self { side })
    }

    /// Grid side `np`.
    pub fn side(&self) -> usize {
        self.side
    }

    /// Number of cells `NP = np * np`.
    pub fn cells(&self) -> usize {
        self.side * self.side
    }

    /// The 8 Moore neighbours of `cell` (the C9 neighbourhood without the cell itself), with wrap-around.
    pub fn neighbours(&self, cell: usize) -> [usize; 8] {
        let n = self.side as isize;
        let (row, col) = ((cell / self.side) as isize, (cell % self.side) as isize);
        MOORE_OFFSETS.map(|(dr, dc)| {
            let r = (row + dr).rem_euclid(n);
            let c = (col + dc).rem_euclid(n);
            (r * n + c) as usize
        })
    }

    /// The C9 neighbourhood of `cell`: the cell itself first, then its 8 Moore neighbours.
    pub fn c9(&self, cell: usize) -> [usize; 9] {
        let mut out = [cell; 9];
        out[1..].copy_from_slice(&self.neighbours(cell));
        out
    }
}

/// Draws `r1, r2, r3` for eq. (20): three distinct Moore neighbours of `cell`, none of them `cell` itself,
/// uniformly among the ordered triples.
pub fn pick_mutation_partners<R: Rng>(torus: &Torus, cell: usize, rng: &mut R) -> [usize; 3] {
    let mut pool = torus.neighbours(cell);
    // Partial Fisher-Yates: the first three slots become a uniform ordered sample without replacement.
    for k in 0..3 {
        let j = rng.random_range(k..pool.len());
        pool.swap(k, j);
    }
    [pool[0], pool[1], pool[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Moore adjacency on the torus, computed independently of `neighbours`.
    fn adjacent(side: usize, a: usize, b: usize) -> bool {
        let wrap = |x: usize, y: usize| {
            let d = x.abs_diff(y);
            d.min(side - d)
        };
        let (ra, ca, rb, cb) = (a / side, a % side, b / side, b % side);
        a != b && wrap(ra, rb) <= 1 && wrap(ca, cb) <= 1
    }

    #[test]
    fn neighbours_are_the_eight_distinct_moore_cells_with_wrap() {
        for side in 3..=7 {
            let torus = Torus::new(side).unwrap();
            for cell in 0..torus.cells() {
                let mut n = torus.neighbours(cell).to_vec();
                assert!(
                    n.iter().all(|&m| adjacent(side, cell, m)),
                    "side {side} cell {cell}"
                );
                n.sort_unstable();
                n.dedup();
                assert_eq!(n.len(), 8);
                let expected = (0..torus.cells())
                    .filter(|&m| adjacent(side, cell, m))
                    .count();
                assert_eq!(expected, 8);
            }
        }
    }

    #[test]
    fn corner_cell_wraps_to_the_far_edges() {
        let torus = Torus::new(4).unwrap();
        let mut n = torus.neighbours(0).to_vec();
        n.sort_unstable();
        // Row 3 and column 3 are the wrapped neighbours of (0, 0).
        assert_eq!(n, vec![1, 3, 4, 5, 7, 12, 13, 15]);
        assert_eq!(torus.c9(0)[0], 0);
    }

    #[test]
    fn sides_below_three_or_above_the_cap_are_refused() {
        assert_eq!(Torus::new(2), Err(Error::GridTooSmall(2)));
        assert_eq!(
            Torus::new(MAX_NP + 1),
            Err(Error::GridTooLarge {
                np: MAX_NP + 1,
                max: MAX_NP
            })
        );
        assert_eq!(Torus::new(3).map(|t| t.cells()), Ok(9));
    }

    #[test]
    fn neighbourhood_is_symmetric() {
        let torus = Torus::new(5).unwrap();
        for a in 0..torus.cells() {
            for b in torus.neighbours(a) {
                assert!(torus.neighbours(b).contains(&a));
            }
        }
    }

    #[test]
    fn partners_are_distinct_neighbours_and_cover_all_of_them() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for side in [3, 4, 6] {
            let torus = Torus::new(side).unwrap();
            for cell in 0..torus.cells() {
                let neighbours = torus.neighbours(cell);
                let mut seen = [[0u32; 8]; 3];
                for _ in 0..400 {
                    let r = pick_mutation_partners(&torus, cell, &mut rng);
                    assert!(r[0] != r[1] && r[1] != r[2] && r[0] != r[2]);
                    for (slot, &ri) in r.iter().enumerate() {
                        assert_ne!(ri, cell);
                        let k = neighbours.iter().position(|&m| m == ri).unwrap();
                        seen[slot][k] += 1;
                    }
                }
                // Each slot draws every neighbour with probability 1/8: 400 draws give ~50 each.
                for slot in seen {
                    assert!(slot.iter().all(|&c| (20..=90).contains(&c)), "{slot:?}");
                }
            }
        }
    }
}
