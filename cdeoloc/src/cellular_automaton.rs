//! The live/dead cellular automaton that decides which cells evolve (eqs. 24-28, paper steps aiii and c).
//!
//! A rule is a survive set `S1` (live neighbour counts that keep a live cell alive, eq. 24) and a birth set
//! `S2` (counts that bring a dead cell to life, eq. 25), on the count of live Moore neighbours on the torus.
//! The paper's garbled eqs. (26)-(28) are read as S23/B3, S1234/B4567 and S2468/B1357 (SPEC section 4).
//!
//! The automaton is deterministic and the grid small, so from any start it soon enters a cycle (a period of 1-3
//! generations after 0-40 on a 5 x 5 torus, for every rule), and a cell dead throughout that cycle never evolves
//! again. [`StateHistory`] spots the first repeated state, so that the solver can re-seed the grid there, as it
//! does when the grid dies out (which is the cycle of period 1 on the empty grid).

use std::collections::HashSet;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::grid::Torus;

/// One of the paper's three life rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CaRule {
    /// eq. (26), "stability": S23/B3 (Conway's life).
    Rule1,
    /// eq. (27), "cycle": S1234/B4567.
    Rule2,
    /// eq. (28), "complexity": S2468/B1357.
    Rule3,
}

impl CaRule {
    /// Every rule, in the paper's order.
    pub const ALL: [CaRule; 3] = [CaRule::Rule1, CaRule::Rule2, CaRule::Rule3];

    /// Whether a live cell with `live_neighbours` live neighbours stays alive (`S in S1`, eq. 24).
    pub fn survives(self, live_neighbours: usize) -> bool {
        match self {
            CaRule::Rule1 => matches!(live_neighbours, 2 | 3),
            CaRule::Rule2 => matches!(live_neighbours, 1..=4),
            CaRule::Rule3 => matches!(live_neighbours, 2 | 4 | 6 | 8),
        }
    }

    /// Whether a dead cell with `live_neighbours` live neighbours comes alive (`S in S2`, eq. 25).
    pub fn born(self, live_neighbours: usize) -> bool {
        match self {
            CaRule::Rule1 => live_neighbours == 3,
            CaRule::Rule2 => matches!(live_neighbours, 4..=7),
            CaRule::Rule3 => matches!(live_neighbours, 1 | 3 | 5 | 7),
        }
    }

    /// The rule in survive/birth notation, e.g. `"S23/B3"`.
    pub fn notation(self) -> &'static str {
        match self {
            CaRule::Rule1 => "S23/B3",
            CaRule::Rule2 => "S1234/B4567",
            CaRule::Rule3 => "S2468/B1357",
        }
    }
}

/// Number of live Moore neighbours of `cell`.
///
/// # Panics
/// If `alive` has fewer entries than the torus has cells.
pub fn live_neighbours(torus: &Torus, alive: &[bool], cell: usize) -> usize {
    torus.neighbours(cell).iter().filter(|&&m| alive[m]).count()
}

/// One synchronous step of the automaton on the torus: every cell's next state from the current grid.
///
/// # Panics
/// If `alive` has fewer entries than the torus has cells.
pub fn ca_step(torus: &Torus, rule: CaRule, alive: &[bool]) -> Vec<bool> {
    (0..torus.cells())
        .map(|cell| {
            let s = live_neighbours(torus, alive, cell);
            if alive[cell] {
                rule.survives(s) // eq. (24)
            } else {
                rule.born(s) // eq. (25)
            }
        })
        .collect()
}

/// Random live/dead states, each cell alive with probability 1/2, with at least one live cell
/// (paper step aiii; also the re-seed when every cell has died).
pub fn random_states<R: Rng>(torus: &Torus, rng: &mut R) -> Vec<bool> {
    let mut alive: Vec<bool> = (0..torus.cells()).map(|_| rng.random_bool(0.5)).collect();
    if !alive.contains(&true) {
        let cell = rng.random_range(0..alive.len());
        alive[cell] = true;
    }
    alive
}

/// Re-seeds `alive` with [`random_states`] if every cell is dead; returns whether it did.
pub fn reseed_if_extinct<R: Rng>(torus: &Torus, alive: &mut Vec<bool>, rng: &mut R) -> bool {
    if alive.contains(&true) {
        return false;
    }
    *alive = random_states(torus, rng);
    true
}

/// The live/dead grids seen since the grid was last seeded.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StateHistory {
    seen: HashSet<Vec<bool>>,
}

/// The most states a [`StateHistory`] keeps before it starts over (a cycle longer than this goes unnoticed;
/// none of the rules comes near it on the grids used).
const HISTORY_LIMIT: usize = 1 << 16;

impl StateHistory {
    /// Forgets every state (the grid has just been seeded).
    pub fn clear(&mut self) {
        self.seen.clear();
    }

    /// Records `alive` and says whether it had been seen since the last [`StateHistory::clear`]: the
    /// deterministic automaton then repeats the states in between forever.
    pub fn revisits(&mut self, alive: &[bool]) -> bool {
        if self.seen.len() >= HISTORY_LIMIT {
            self.seen.clear();
        }
        !self.seen.insert(alive.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn grid(side: usize, live: &[(usize, usize)]) -> Vec<bool> {
        let mut alive = vec![false; side * side];
        for &(r, c) in live {
            alive[r * side + c] = true;
        }
        alive
    }

    #[test]
    fn rule_tables_match_the_survive_and_birth_sets() {
        let sets: [(CaRule, &[usize], &[usize]); 3] = [
            (CaRule::Rule1, &[2, 3], &[3]),
            (CaRule::Rule2, &[1, 2, 3, 4], &[4, 5, 6, 7]),
            (CaRule::Rule3, &[2, 4, 6, 8], &[1, 3, 5, 7]),
        ];
        for (rule, survive, birth) in sets {
            for s in 0..=8 {
                assert_eq!(rule.survives(s), survive.contains(&s), "{rule:?} S{s}");
                assert_eq!(rule.born(s), birth.contains(&s), "{rule:?} B{s}");
            }
        }
        assert_eq!(CaRule::Rule2.notation(), "S1234/B4567");
    }

    #[test]
    fn rule1_blinker_oscillates_with_period_two() {
        let torus = Torus::new(5).unwrap();
        let horizontal = grid(5, &[(2, 1), (2, 2), (2, 3)]);
        let vertical = grid(5, &[(1, 2), (2, 2), (3, 2)]);
        assert_eq!(ca_step(&torus, CaRule::Rule1, &horizontal), vertical);
        assert_eq!(ca_step(&torus, CaRule::Rule1, &vertical), horizontal);
    }

    #[test]
    fn rule1_block_is_still_even_across_the_wrap() {
        let torus = Torus::new(6).unwrap();
        // A 2x2 block split over the corners of the torus.
        let block = grid(6, &[(0, 0), (0, 5), (5, 0), (5, 5)]);
        assert_eq!(ca_step(&torus, CaRule::Rule1, &block), block);
    }

    #[test]
    fn rule3_single_cell_dies_and_its_ring_is_born() {
        let torus = Torus::new(5).unwrap();
        let single = grid(5, &[(2, 2)]);
        let next = ca_step(&torus, CaRule::Rule3, &single);
        // The lone cell has 0 live neighbours (0 is not in S2468); each neighbour sees 1 (in B1357).
        let mut expected = vec![false; 25];
        for m in torus.neighbours(12) {
            expected[m] = true;
        }
        assert_eq!(next, expected);
    }

    #[test]
    fn rule2_needs_four_to_be_born() {
        let torus = Torus::new(5).unwrap();
        // Dead centre (2,2) with exactly 4 live neighbours; it must be born, and with 3 it must not.
        let four = grid(5, &[(1, 1), (1, 3), (3, 1), (3, 3)]);
        assert!(ca_step(&torus, CaRule::Rule2, &four)[12]);
        let three = grid(5, &[(1, 1), (1, 3), (3, 1)]);
        assert!(!ca_step(&torus, CaRule::Rule2, &three)[12]);
    }

    #[test]
    fn dead_grid_stays_dead_under_every_rule_and_reseed_revives_it() {
        let torus = Torus::new(4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for rule in CaRule::ALL {
            let mut alive = ca_step(&torus, rule, &[false; 16]);
            assert!(!alive.contains(&true));
            assert!(reseed_if_extinct(&torus, &mut alive, &mut rng));
            assert!(alive.contains(&true));
            let before = alive.clone();
            assert!(!reseed_if_extinct(&torus, &mut alive, &mut rng));
            assert_eq!(alive, before);
        }
    }

    #[test]
    fn random_states_always_have_a_live_cell_and_are_balanced() {
        let torus = Torus::new(3).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut live = 0;
        for _ in 0..2000 {
            let alive = random_states(&torus, &mut rng);
            assert!(alive.contains(&true));
            live += alive.iter().filter(|&&a| a).count();
        }
        let fraction = live as f64 / (2000.0 * 9.0);
        assert!((0.47..0.54).contains(&fraction), "{fraction}");
    }

    #[test]
    fn every_rule_cycles_within_a_few_generations_and_leaves_cells_dead_throughout() {
        // The measurement behind re-seeding on a repeated state: 5 x 5 torus, 200 random starts per rule.
        let torus = Torus::new(5).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for rule in CaRule::ALL {
            let (mut longest_transient, mut frozen_cells) = (0, 0);
            for _ in 0..200 {
                let mut alive = random_states(&torus, &mut rng);
                let mut history = StateHistory::default();
                let mut states = Vec::new();
                while !history.revisits(&alive) {
                    states.push(alive.clone());
                    alive = ca_step(&torus, rule, &alive);
                }
                let cycle_start = states.iter().position(|s| *s == alive).unwrap();
                longest_transient = longest_transient.max(cycle_start);
                let cycle = &states[cycle_start..];
                frozen_cells += (0..25).filter(|&c| cycle.iter().all(|s| !s[c])).count();
            }
            assert!(longest_transient < 60, "{rule:?} {longest_transient}");
            // On average at least 2 of the 25 cells never live again once the cycle is reached.
            assert!(frozen_cells >= 400, "{rule:?} {frozen_cells}");
        }
    }

    #[test]
    fn history_reports_the_first_repeat_and_forgets_on_clear() {
        let mut history = StateHistory::default();
        assert!(!history.revisits(&[true, false]));
        assert!(!history.revisits(&[false, true]));
        assert!(history.revisits(&[true, false]));
        history.clear();
        assert!(!history.revisits(&[true, false]));
    }

    #[test]
    fn rule_serialises_in_snake_case() {
        assert_eq!(serde_json::to_string(&CaRule::Rule3).unwrap(), "\"rule3\"");
        let rule: CaRule = serde_json::from_str("\"rule1\"").unwrap();
        assert_eq!(rule, CaRule::Rule1);
    }
}
