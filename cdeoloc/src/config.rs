//! CDEOLOC settings, checked once at construction so that nothing is refused mid-run.

use serde::{Deserialize, Serialize};

use crate::orthogonal_crossover::FirstLevel;
use crate::{CaRule, Error, FSchedule};

/// The largest grid side accepted (`NP = 4096`), far above anything a control period can afford.
pub const MAX_NP: usize = 64;

/// CDEOLOC settings. Unknown keys are refused and missing ones take the defaults below.
///
/// The defaults are sized for one call per 10 ms control step on a cheap objective, with the population kept
/// between calls:
/// - `np = 4` (`NP = 16`): the smallest grid whose C9 neighbourhoods are not the whole population (at `np = 3`
///   every cell neighbours every other), so the cellular structure still slows takeover by the best member;
/// - `generations = 5`: with the population warm-started, a few generations per step track a slowly moving
///   optimum; for `d = 3` (`Q = 4` rows and up to one prediction) and about half the cells alive that is about
///   16 + 5 x 8 x 5 = 216 calls;
/// - `eval_budget = 400`: a hard cap on objective calls per `solve`, so that a larger `d` (`Q` grows with `d`)
///   cannot overrun the period;
/// - `f0 = 0.3` with the adaptive schedule: `F = F0 2^lambda` runs from 2-2.3 `F0` in a call's first generation
///   down to 1-1.2 `F0` in its last (2.27 to 1.17 for `Gmax = 5`), so `F` stays in DE's usual 0.3-0.7 band,
///   larger early (explore) and smaller late (refine);
/// - `ca_rule = Rule3` (S2468/B1357): on a 4 x 4 torus it keeps a changing, roughly half-live grid, where
///   S23/B3 mostly freezes into still lifes or dies (see the crate's `bench_table` example for the comparison);
/// - `first_level = Mutant`: the orthogonal array's first level takes the mutant's components, as the paper's
///   "respectively" says, so that the pure mutant is one of the trials; `Parent`, the earlier reading, never tries
///   it, and lost to DE on non-separable functions (issue 11; `docs/optimizer.md`);
/// - `factor_analysis = true`: one extra, predicted-best trial per cell (see [`crate::orthogonal_crossover`]);
/// - `reseed_on_cycle = false`: every rule falls into a cycle within a few generations on these small grids, and
///   the cells dead throughout it never evolve again (2 of 25 on a 5 x 5 torus in the median run). Re-seeding the
///   grid when it repeats a state lets every cell evolve and converges much faster on most static benchmarks, but
///   the population then collapses and can no longer follow a moving optimum: the frozen cells' old members were
///   the diversity that online use lives on. With it on, the closed-loop joint-rate RMS went from 0.010 to 0.035
///   of fixed stiffness, so it is off by default (`docs/optimizer.md`);
/// - `time_budget_us = None`: a wall-clock limit breaks bit-for-bit determinism, so it is opt-in;
/// - `parallel = false`: with 16 cells and a microsecond objective, rayon's hand-off costs more than it saves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CdeolocConfig {
    /// Grid side `np`; the population is `NP = np x np` cells on a torus. At least 3.
    pub np: usize,
    /// Generations per `solve` call (`Gmax`). At least 1.
    pub generations: u32,
    /// Base scale factor `F0` (finite, positive).
    pub f0: f64,
    /// How `F` follows the generation index.
    pub f_schedule: FSchedule,
    /// Which life rule decides the live cells.
    pub ca_rule: CaRule,
    /// Which vector the orthogonal array's first level takes components from (see
    /// [`crate::orthogonal_crossover`]).
    pub first_level: FirstLevel,
    /// Whether orthogonal crossover adds the factor-analysis-predicted best combination as an extra trial.
    pub factor_analysis: bool,
    /// Whether the live/dead grid is re-seeded at random when it comes back to a state it had since it was last
    /// seeded (a cycle, in which the cells dead throughout would never evolve again); `false` re-seeds only a grid
    /// that died out (see [`CdeolocConfig`]'s notes on the defaults).
    pub reseed_on_cycle: bool,
    /// Seed of the `ChaCha8Rng` that drives every random draw.
    pub seed: u64,
    /// Most objective calls per `solve` call, initialisation or re-evaluation included. At least 1.
    pub eval_budget: u32,
    /// Optional wall-clock limit per `solve` call, checked before each generation, us.
    pub time_budget_us: Option<u64>,
    /// Evaluate each generation's trials on rayon's thread pool (same results as serial).
    pub parallel: bool,
}

impl Default for CdeolocConfig {
    fn default() -> Self {
        Self {
            np: 4,
            generations: 5,
            f0: 0.3,
            f_schedule: FSchedule::Adaptive,
            ca_rule: CaRule::Rule3,
            first_level: FirstLevel::Mutant,
            factor_analysis: true,
            reseed_on_cycle: false,
            seed: 0,
            eval_budget: 400,
            time_budget_us: None,
            parallel: false,
        }
    }
}

impl CdeolocConfig {
    /// Checks every setting; the first problem found is returned.
    pub fn validate(&self) -> Result<(), Error> {
        if self.np < 3 {
            return Err(Error::GridTooSmall(self.np));
        }
        if self.np > MAX_NP {
            return Err(Error::GridTooLarge {
                np: self.np,
                max: MAX_NP,
            });
        }
        if self.generations == 0 {
            return Err(Error::ZeroGenerations);
        }
        validate_scale_factor(self.f0)?;
        validate_budgets(self.eval_budget, self.time_budget_us)
    }

    /// Population size `NP = np x np`.
    pub fn population(&self) -> usize {
        self.np * self.np
    }
}

/// `F` must be finite and positive.
pub(crate) fn validate_scale_factor(f: f64) -> Result<(), Error> {
    if f.is_finite() && f > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidScaleFactor(f))
    }
}

/// The evaluation budget must be positive, and so must a time budget when there is one.
pub(crate) fn validate_budgets(eval_budget: u32, time_budget_us: Option<u64>) -> Result<(), Error> {
    if eval_budget == 0 {
        return Err(Error::ZeroBudget);
    }
    if time_budget_us == Some(0) {
        return Err(Error::ZeroTimeBudget);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_sized_for_a_control_step() {
        let config = CdeolocConfig::default();
        assert_eq!(config.validate(), Ok(()));
        assert_eq!(config.population(), 16);
    }

    #[test]
    fn each_bad_setting_has_its_own_error() {
        let base = CdeolocConfig::default();
        let cases: Vec<(CdeolocConfig, Error)> = vec![
            (
                CdeolocConfig {
                    np: 2,
                    ..base.clone()
                },
                Error::GridTooSmall(2),
            ),
            (
                CdeolocConfig {
                    np: 0,
                    ..base.clone()
                },
                Error::GridTooSmall(0),
            ),
            (
                CdeolocConfig {
                    np: MAX_NP + 1,
                    ..base.clone()
                },
                Error::GridTooLarge {
                    np: MAX_NP + 1,
                    max: MAX_NP,
                },
            ),
            (
                CdeolocConfig {
                    generations: 0,
                    ..base.clone()
                },
                Error::ZeroGenerations,
            ),
            (
                CdeolocConfig {
                    eval_budget: 0,
                    ..base.clone()
                },
                Error::ZeroBudget,
            ),
            (
                CdeolocConfig {
                    time_budget_us: Some(0),
                    ..base.clone()
                },
                Error::ZeroTimeBudget,
            ),
            (
                CdeolocConfig {
                    f0: 0.0,
                    ..base.clone()
                },
                Error::InvalidScaleFactor(0.0),
            ),
            (
                CdeolocConfig {
                    f0: -0.5,
                    ..base.clone()
                },
                Error::InvalidScaleFactor(-0.5),
            ),
            (
                CdeolocConfig {
                    f0: f64::INFINITY,
                    ..base.clone()
                },
                Error::InvalidScaleFactor(f64::INFINITY),
            ),
        ];
        for (config, expected) in cases {
            assert_eq!(config.validate(), Err(expected));
        }
        assert!(matches!(
            CdeolocConfig { f0: f64::NAN, ..base.clone() }.validate(),
            Err(Error::InvalidScaleFactor(f)) if f.is_nan()
        ));
        assert_eq!(CdeolocConfig { np: 3, ..base }.validate(), Ok(()));
    }

    #[test]
    fn serde_fills_defaults_and_refuses_unknown_keys() {
        let config: CdeolocConfig =
            serde_json::from_str(r#"{"np": 5, "ca_rule": "rule1", "f_schedule": "constant"}"#)
                .unwrap();
        assert_eq!(config.np, 5);
        assert_eq!(config.ca_rule, CaRule::Rule1);
        assert_eq!(config.f_schedule, FSchedule::Constant);
        assert_eq!(config.generations, CdeolocConfig::default().generations);
        assert!(serde_json::from_str::<CdeolocConfig>(r#"{"np": 5, "npp": 4}"#).is_err());
        let round_trip: CdeolocConfig =
            serde_json::from_str(&serde_json::to_string(&config).unwrap()).unwrap();
        assert_eq!(round_trip, config);
    }
}
