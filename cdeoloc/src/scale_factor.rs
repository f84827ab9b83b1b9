//! The scale factor `F` of eq. (20), held constant or adapted over the generations (paper step bii).

use serde::{Deserialize, Serialize};

/// How `F` changes with the generation index `G`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FSchedule {
    /// `F = F0 * 2^lambda`, `lambda = exp(1 - Gmax / (Gmax + 1 - G))`: about `2 F0` at `G = 0`, falling towards
    /// `F0` as `G` nears a large `Gmax`, so that early generations explore and late ones refine.
    #[default]
    Adaptive,
    /// `F = F0` in every generation.
    Constant,
}

/// `F` at generation `generation` (0-based) of `max_generations` (`Gmax >= 1`).
///
/// A `generation` past the last one (`Gmax - 1`) is treated as the last one.
pub fn scale_factor(schedule: FSchedule, f0: f64, generation: u32, max_generations: u32) -> f64 {
    match schedule {
        FSchedule::Constant => f0,
        FSchedule::Adaptive => {
            let gmax = f64::from(max_generations.max(1));
            let g = f64::from(generation.min(max_generations.saturating_sub(1)));
            let lambda = (1.0 - gmax / (gmax + 1.0 - g)).exp();
            f0 * lambda.exp2()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_schedule_is_f0_everywhere() {
        for g in 0..10 {
            assert_eq!(scale_factor(FSchedule::Constant, 0.7, g, 10), 0.7);
        }
    }

    #[test]
    fn adaptive_schedule_matches_the_formula_at_hand_computed_points() {
        // Gmax = 1, G = 0: lambda = exp(1 - 1/2) = e^0.5, F = F0 * 2^(e^0.5).
        let f = scale_factor(FSchedule::Adaptive, 0.5, 0, 1);
        assert!((f - 0.5 * 2f64.powf(0.5f64.exp())).abs() < 1e-15);
        // Gmax = 3, G = 2: lambda = exp(1 - 3/2) = e^-0.5.
        let f = scale_factor(FSchedule::Adaptive, 0.4, 2, 3);
        assert!((f - 0.4 * 2f64.powf((-0.5f64).exp())).abs() < 1e-15);
    }

    #[test]
    fn adaptive_schedule_falls_from_about_2f0_to_about_f0() {
        let gmax = 1000;
        let first = scale_factor(FSchedule::Adaptive, 0.5, 0, gmax);
        let last = scale_factor(FSchedule::Adaptive, 0.5, gmax - 1, gmax);
        assert!((first - 1.0).abs() < 1e-3, "{first}");
        assert!((last - 0.5).abs() < 1e-6, "{last}");
        let mut previous = f64::INFINITY;
        for g in 0..gmax {
            let f = scale_factor(FSchedule::Adaptive, 0.5, g, gmax);
            assert!(f <= previous && f >= 0.5);
            previous = f;
        }
    }

    #[test]
    fn generation_past_the_end_is_the_last_generation() {
        let last = scale_factor(FSchedule::Adaptive, 0.5, 4, 5);
        for g in [5, 6, 100, u32::MAX] {
            assert_eq!(scale_factor(FSchedule::Adaptive, 0.5, g, 5), last);
        }
        assert!(scale_factor(FSchedule::Adaptive, 0.5, 0, 0).is_finite());
    }
}
