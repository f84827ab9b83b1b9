//! The one error type of the crate: every refusal happens at construction, never mid-run.

use thiserror::Error;

/// Why a configuration, a search box or a benchmark request was refused.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// The search box has no dimensions.
    #[error("bounds are empty: at least one dimension is needed")]
    EmptyBounds,
    /// `lo` and `hi` differ in length.
    #[error("bounds length mismatch: lo has {lo} entries, hi has {hi}")]
    BoundsLengthMismatch {
        /// Length of `lo`.
        lo: usize,
        /// Length of `hi`.
        hi: usize,
    },
    /// A bound is NaN or infinite.
    #[error("bound {index} is not finite: lo = {lo}, hi = {hi}")]
    NonFiniteBound {
        /// Dimension index.
        index: usize,
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
    },
    /// `lo >= hi` in some dimension.
    #[error("bound {index} is empty: lo = {lo} must be strictly less than hi = {hi}")]
    EmptyInterval {
        /// Dimension index.
        index: usize,
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
    },
    /// `hi - lo` overflows to infinity, so uniform sampling (eq. 19) is undefined.
    #[error("bound {index} is too wide: hi - lo overflows (lo = {lo}, hi = {hi})")]
    IntervalTooWide {
        /// Dimension index.
        index: usize,
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
    },
    /// The cellular grid side is below 3, so a cell has fewer than 8 distinct Moore neighbours.
    #[error("np = {0} is too small: the grid side must be at least 3 (8 distinct C9 neighbours)")]
    GridTooSmall(usize),
    /// The cellular grid side is above [`crate::MAX_NP`].
    #[error("np = {np} is too large: the grid side must be at most {max}")]
    GridTooLarge {
        /// The side given.
        np: usize,
        /// The largest side accepted.
        max: usize,
    },
    /// The DE population is below 4, so `i, r1, r2, r3` cannot be distinct.
    #[error("population = {0} is too small: DE/rand/1 needs at least 4 members")]
    PopulationTooSmall(usize),
    /// The DE population is above [`crate::de::MAX_POPULATION`].
    #[error("population = {population} is too large: at most {max} members")]
    PopulationTooLarge {
        /// The population given.
        population: usize,
        /// The largest population accepted.
        max: usize,
    },
    /// `generations` (Gmax) is zero.
    #[error("generations (Gmax) must be at least 1")]
    ZeroGenerations,
    /// The objective-evaluation budget is zero.
    #[error("the evaluation budget must be at least 1")]
    ZeroBudget,
    /// The time budget is `Some(0)`.
    #[error("the time budget, when given, must be at least 1 us")]
    ZeroTimeBudget,
    /// The scale factor `F` (or `F0`) is NaN, infinite, zero or negative.
    #[error("scale factor {0} must be finite and positive")]
    InvalidScaleFactor(f64),
    /// The crossover rate `CR` is outside `[0, 1]` or NaN.
    #[error("crossover rate {0} must lie in [0, 1]")]
    InvalidCrossoverRate(f64),
    /// A benchmark asked for zero dimensions.
    #[error("benchmark dimension must be at least 1")]
    ZeroDimension,
    /// A benchmark asked for zero seeds, so there is nothing to summarise.
    #[error("benchmark needs at least one seed")]
    ZeroSeeds,
}
