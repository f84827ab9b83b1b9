//! CDEOLOC: cellular differential evolution with opposition-based learning and orthogonal crossover
//! (the soft-grasp paper's section III.A, eqs. 18-29), and a classic DE/rand/1/bin baseline, both minimising any
//! objective `f: &[f64] -> f64` over a box.
//!
//! The population lives on an `np x np` torus; each live cell (a life-like cellular automaton decides which)
//! mutates with three of its C9 neighbours, crosses with its mutant on a two-level orthogonal array, and keeps
//! the better of parent and offspring. Initialisation is opposition-based. Every operator is its own function in
//! its own module, named as the literature names it, so that each can be tested and swapped.
//!
//! [`Cdeoloc::set_tracing`] records what each generation did ([`GenerationTrace`]), to explain a run without changing
//! it; [`benchmarks`] has the test suite (separable and rotated functions) that `controller-svc optimize-bench` and
//! `docs/optimizer.md` use.
//!
//! For online use, [`Cdeoloc`] keeps its population between calls: the controller calls [`Cdeoloc::solve`] once
//! per control step with the step's objective and bounds. [`minimize`] and [`de::minimize`] are one-shot.
//! Runs are bit-for-bit reproducible from the seed, serial or parallel, unless a wall-clock budget cuts them.
//!
//! What this crate deliberately does not do: no I/O, no logging, no clock except the optional time budget, and
//! no knowledge of the plant, the stiffness model or the controller. The objective (eq. 30's rollout, say) is
//! the caller's.
//!
//! ```
//! use cdeoloc::{minimize, Bounds, CdeolocConfig};
//!
//! let bounds = Bounds::uniform(2, -5.0, 5.0)?;
//! let objective = |x: &[f64]| (x[0] - 1.0).powi(2) + (x[1] + 2.0).powi(2);
//! let config = CdeolocConfig { generations: 200, eval_budget: 2000, ..CdeolocConfig::default() };
//! let solution = minimize(&objective, &bounds, &config)?;
//! assert!(solution.fitness < 1e-6);
//! # Ok::<(), cdeoloc::Error>(())
//! ```

#![warn(missing_docs)]

pub mod benchmarks;
pub mod binomial_crossover;
pub mod bounds;
pub mod cellular_automaton;
pub mod config;
pub mod de;
mod error;
mod evaluation;
pub mod grid;
pub mod mutation;
pub mod opposition;
pub mod orthogonal_crossover;
mod population;
pub mod scale_factor;
pub mod selection;
mod solver;
pub mod trace;

pub use bounds::Bounds;
pub use cellular_automaton::CaRule;
pub use config::{CdeolocConfig, MAX_NP};
pub use de::{DeConfig, DifferentialEvolution};
pub use error::Error;
pub use population::Solution;
pub use scale_factor::FSchedule;
pub use solver::{minimize, Cdeoloc};
pub use trace::GenerationTrace;

/// A function to minimise over a box.
///
/// It must be a pure function of its argument for runs to be reproducible, and `Sync` because a parallel run
/// evaluates it from several threads. NaN is accepted and counts as worse than every number, `+inf` included.
pub trait Objective: Sync {
    /// The objective value at `x` (`x.len()` is the bounds' dimension).
    fn evaluate(&self, x: &[f64]) -> f64;
}

impl<F> Objective for F
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    fn evaluate(&self, x: &[f64]) -> f64 {
        self(x)
    }
}
