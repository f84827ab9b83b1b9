//! Soft-grasp controller algorithms for the VSJ space manipulator (SPEC.md §4; the paper's sections III.B
//! and IV):
//!
//! - [`absmc`]: adaptive backstepping sliding-mode control of the stiffness-adjustment motor, with a smooth
//!   reference prefilter;
//! - [`rollout`]: the eq. (30) fitness of a candidate stiffness, on a rollout of the controller's own copy of
//!   the plant model;
//! - [`policy`]: the [`policy::Policy`] trait, the soft-grasp policy (CDEOLOC online, warm-started) and the
//!   fixed-stiffness baseline;
//! - [`metrics`]: SPEC.md §5's closed-loop metrics over sampled time series;
//! - [`bench_cli`]: the `optimize-bench` tool behind the binary.
//!
//! What it deliberately does not do: no transport (no Zenoh, no message encoding), no files, no logging,
//! no clock except the optimiser's solve timing. The Zenoh service wraps this library.

pub mod absmc;
pub mod metrics;
