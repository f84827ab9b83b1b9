//! The `optimize-bench` tool: CDEOLOC and DE/rand/1/bin on the standard test functions at equal budgets
//! (`cdeoloc::benchmarks`), summarised per algorithm as the median and IQR of the best fitness over seeds.

use cdeoloc::benchmarks::{run_benchmark, Algorithm, BenchFunction, BenchReport};
use serde::Serialize;

/// Test function, as named on the command line (definitions and bounds: `cdeoloc::benchmarks`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FunctionArg {
    /// sum x^2 on [-5.12, 5.12]^d
    Sphere,
    /// Rosenbrock's valley on [-2.048, 2.048]^d
    Rosenbrock,
    /// Rastrigin on [-5.12, 5.12]^d
    Rastrigin,
    /// Ackley on [-32.768, 32.768]^d
    Ackley,
    /// Griewank on [-600, 600]^d
    Griewank,
}

impl From<FunctionArg> for BenchFunction {
    fn from(f: FunctionArg) -> Self {
        match f {
            FunctionArg::Sphere => BenchFunction::Sphere,
            FunctionArg::Rosenbrock => BenchFunction::Rosenbrock,
            FunctionArg::Rastrigin => BenchFunction::Rastrigin,
            FunctionArg::Ackley => BenchFunction::Ackley,
            FunctionArg::Griewank => BenchFunction::Griewank,
        }
    }
}

/// Optimiser, as named on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AlgorithmArg {
    /// CDEOLOC
    Cdeoloc,
    /// DE/rand/1/bin
    De,
}

impl From<AlgorithmArg> for Algorithm {
    fn from(a: AlgorithmArg) -> Self {
        match a {
            AlgorithmArg::Cdeoloc => Algorithm::Cdeoloc,
            AlgorithmArg::De => Algorithm::De,
        }
    }
}

/// One `optimize-bench` request.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchRequest {
    /// Test function.
    pub function: FunctionArg,
    /// Dimension d.
    pub dim: usize,
    /// Objective calls per run.
    pub evals: u32,
    /// Seeds 0..seeds.
    pub seeds: u32,
    /// One algorithm, or both (CDEOLOC first) when `None`.
    pub algorithm: Option<AlgorithmArg>,
}

/// The JSON document `optimize-bench --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct BenchOutput {
    /// Test function name.
    pub function: &'static str,
    /// Dimension d.
    pub dim: usize,
    /// Objective calls allowed per run.
    pub evals: u32,
    /// Number of seeds.
    pub seeds: u32,
    /// One report per algorithm.
    pub results: Vec<BenchReport>,
}

/// Runs the request.
pub fn run(request: &BenchRequest) -> Result<BenchOutput, cdeoloc::Error> {
    let algorithms: Vec<Algorithm> = match request.algorithm {
        Some(a) => vec![a.into()],
        None => vec![Algorithm::Cdeoloc, Algorithm::De],
    };
    let function: BenchFunction = request.function.into();
    let results = algorithms
        .into_iter()
        .map(|a| run_benchmark(function, request.dim, request.evals, request.seeds, a))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(BenchOutput {
        function: function.name(),
        dim: request.dim,
        evals: request.evals,
        seeds: request.seeds,
        results,
    })
}

/// A plain-text table of `output`.
pub fn table(output: &BenchOutput) -> String {
    let mut text = format!(
        "{} d = {}, {} evaluations per run, {} seeds\n{:<16} {:>14} {:>14} {:>14} {:>14} {:>12}\n",
        output.function,
        output.dim,
        output.evals,
        output.seeds,
        "algorithm",
        "median best",
        "IQR",
        "q25",
        "q75",
        "mean evals"
    );
    for r in &output.results {
        text.push_str(&format!(
            "{:<16} {:>14.6e} {:>14.6e} {:>14.6e} {:>14.6e} {:>12.1}\n",
            r.algorithm, r.median, r.iqr, r.q25, r.q75, r.mean_evaluations
        ));
    }
    text.push_str("IQR = q75 - q25; quantiles by linear interpolation (Hyndman & Fan type 7)\n");
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_algorithms_by_default_and_refusals_are_typed() {
        let request = BenchRequest {
            function: FunctionArg::Sphere,
            dim: 2,
            evals: 300,
            seeds: 3,
            algorithm: None,
        };
        let output = run(&request).unwrap();
        assert_eq!(output.results.len(), 2);
        assert_eq!(output.results[0].algorithm, "CDEOLOC");
        assert!(output
            .results
            .iter()
            .all(|r| r.median < 1.0 && r.mean_evaluations <= 300.0));
        let text = table(&output);
        assert!(text.contains("DE/rand/1/bin") && text.contains("IQR"));
        let zero_seeds = BenchRequest {
            seeds: 0,
            ..request.clone()
        };
        assert_eq!(run(&zero_seeds).unwrap_err(), cdeoloc::Error::ZeroSeeds);
        let zero_dim = BenchRequest { dim: 0, ..request };
        assert!(run(&zero_dim).is_err());
    }
}
