//! The `optimize-bench` tool: CDEOLOC and DE/rand/1/bin on the suite of test functions at equal budgets
//! (`cdeoloc::benchmarks`), summarised per algorithm as the median and IQR of the best fitness over seeds; and the
//! suite's definitions (values at given points, rotation matrices, shifts), so that another implementation of the
//! functions (SciPy's side of `tests/python/test_optimizer.py`) can be held to ours.

use std::path::Path;

use cdeoloc::benchmarks::{
    run_benchmark_with, Algorithm, AlgorithmConfig, BenchFunction, BenchReport, Problem,
};
use cdeoloc::{Bounds, CdeolocConfig};
use serde::Serialize;

/// What `optimize-bench` refuses.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The optimiser or the suite refused the request.
    #[error(transparent)]
    Optimizer(#[from] cdeoloc::Error),
    /// `--cdeoloc` is not a JSON object of CDEOLOC settings.
    #[error("--cdeoloc: {0}")]
    Overrides(String),
    /// The points file cannot be read or is not a list of points of the function's dimension.
    #[error("points file {path}: {reason}")]
    Points {
        /// The file.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// Parses a suite function's name for clap (the list of names in the error).
pub fn parse_function(name: &str) -> Result<BenchFunction, String> {
    BenchFunction::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = BenchFunction::ALL.iter().map(|f| f.name()).collect();
        format!("unknown function {name:?}; one of {}", names.join(", "))
    })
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
    pub function: BenchFunction,
    /// Dimension d.
    pub dim: usize,
    /// Objective calls per run.
    pub evals: u32,
    /// Seeds 0..seeds.
    pub seeds: u32,
    /// One algorithm, or both (CDEOLOC first) when `None`.
    pub algorithm: Option<AlgorithmArg>,
    /// A JSON object whose fields replace those of CDEOLOC's benchmark settings (`Algorithm::benchmark_config`).
    pub cdeoloc_overrides: Option<String>,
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
    /// CDEOLOC's settings (seed aside), when it ran.
    pub cdeoloc: Option<CdeolocConfig>,
    /// One report per algorithm.
    pub results: Vec<BenchReport>,
}

/// CDEOLOC's benchmark settings for `dim` and `evals`, with `overrides` (a JSON object) applied field by field.
pub fn cdeoloc_config(
    dim: usize,
    evals: u32,
    overrides: Option<&str>,
) -> Result<CdeolocConfig, BenchError> {
    let AlgorithmConfig::Cdeoloc(base) = Algorithm::Cdeoloc.benchmark_config(dim, evals) else {
        unreachable!("CDEOLOC's benchmark settings are CDEOLOC settings")
    };
    let Some(overrides) = overrides else {
        return Ok(base);
    };
    let overrides: serde_json::Value =
        serde_json::from_str(overrides).map_err(|e| BenchError::Overrides(e.to_string()))?;
    let serde_json::Value::Object(fields) = overrides else {
        return Err(BenchError::Overrides("expected a JSON object".into()));
    };
    let mut merged =
        serde_json::to_value(&base).map_err(|e| BenchError::Overrides(e.to_string()))?;
    for (key, value) in fields {
        merged[key] = value;
    }
    let config: CdeolocConfig =
        serde_json::from_value(merged).map_err(|e| BenchError::Overrides(e.to_string()))?;
    config.validate()?;
    Ok(config)
}

/// Runs the request.
pub fn run(request: &BenchRequest) -> Result<BenchOutput, BenchError> {
    let algorithms: Vec<Algorithm> = match request.algorithm {
        Some(a) => vec![a.into()],
        None => vec![Algorithm::Cdeoloc, Algorithm::De],
    };
    let cdeoloc = algorithms
        .contains(&Algorithm::Cdeoloc)
        .then(|| {
            cdeoloc_config(
                request.dim,
                request.evals,
                request.cdeoloc_overrides.as_deref(),
            )
        })
        .transpose()?;
    let results = algorithms
        .into_iter()
        .map(|a| {
            let config = match (a, &cdeoloc) {
                (Algorithm::Cdeoloc, Some(c)) => AlgorithmConfig::Cdeoloc(c.clone()),
                _ => a.benchmark_config(request.dim, request.evals),
            };
            run_benchmark_with(request.function, request.dim, request.seeds, &config)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(BenchOutput {
        function: request.function.name(),
        dim: request.dim,
        evals: request.evals,
        seeds: request.seeds,
        cdeoloc,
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

/// One suite function's definition in one dimension, and its values at given points.
#[derive(Clone, Debug, Serialize)]
pub struct Definition {
    /// Test function name.
    pub function: &'static str,
    /// Dimension d.
    pub dim: usize,
    /// The search box.
    pub bounds: Bounds,
    /// The rotation `M` of `z = M (x - o)`, row by row (rotated functions only).
    pub rotation: Option<Vec<Vec<f64>>>,
    /// The shift `o` (rotated functions only).
    pub shift: Option<Vec<f64>>,
    /// The global minimiser.
    pub optimum: Vec<f64>,
    /// The points, as read.
    pub points: Vec<Vec<f64>>,
    /// The function's value at each point.
    pub values: Vec<f64>,
}

/// Reads a JSON list of points (each a list of `dim` numbers) from `path`.
pub fn read_points(path: &Path, dim: usize) -> Result<Vec<Vec<f64>>, BenchError> {
    let error = |reason: String| BenchError::Points {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| error(e.to_string()))?;
    let points: Vec<Vec<f64>> = serde_json::from_str(&text).map_err(|e| error(e.to_string()))?;
    if let Some((k, p)) = points.iter().enumerate().find(|(_, p)| p.len() != dim) {
        return Err(error(format!(
            "point {k} has {} components, expected {dim}",
            p.len()
        )));
    }
    Ok(points)
}

/// `function`'s definition in `dim` dimensions, with its values at `points` (each of length `dim`).
pub fn define(
    function: BenchFunction,
    dim: usize,
    points: Vec<Vec<f64>>,
) -> Result<Definition, BenchError> {
    let problem = Problem::new(function, dim)?;
    let values = points.iter().map(|x| problem.value(x)).collect();
    Ok(Definition {
        function: function.name(),
        dim,
        bounds: problem.bounds().clone(),
        rotation: problem.rotation().map(|m| m.rows().to_vec()),
        shift: problem.shift().map(<[f64]>::to_vec),
        optimum: problem.optimum(),
        points,
        values,
    })
}

/// One function of the suite, as `optimize-bench --suite` lists it.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteEntry {
    /// Name.
    pub name: &'static str,
    /// Fixed number (the transform's seed is `1000 code + d`).
    pub code: u64,
    /// Per-dimension interval `[lo, hi]`.
    pub interval: [f64; 2],
    /// Whether it is of `z = M (x - o)`.
    pub rotated: bool,
    /// Whether it is separable.
    pub separable: bool,
}

/// Every function of the suite.
pub fn suite() -> Vec<SuiteEntry> {
    BenchFunction::ALL
        .iter()
        .map(|&f| {
            let (lo, hi) = f.interval();
            SuiteEntry {
                name: f.name(),
                code: f.code(),
                interval: [lo, hi],
                rotated: f.rotated(),
                separable: f.separable(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request() -> BenchRequest {
        BenchRequest {
            function: BenchFunction::Sphere,
            dim: 2,
            evals: 300,
            seeds: 3,
            algorithm: None,
            cdeoloc_overrides: None,
        }
    }

    #[test]
    fn both_algorithms_by_default_and_refusals_are_typed() {
        let output = run(&request()).unwrap();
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
            ..request()
        };
        assert!(matches!(
            run(&zero_seeds),
            Err(BenchError::Optimizer(cdeoloc::Error::ZeroSeeds))
        ));
        let zero_dim = BenchRequest {
            dim: 0,
            ..request()
        };
        assert!(run(&zero_dim).is_err());
    }

    #[test]
    fn overrides_replace_fields_and_bad_ones_are_refused() {
        let base = cdeoloc_config(10, 20_000, None).unwrap();
        let changed =
            cdeoloc_config(10, 20_000, Some(r#"{"f0": 0.5, "ca_rule": "rule1"}"#)).unwrap();
        assert_eq!(
            changed,
            CdeolocConfig {
                f0: 0.5,
                ca_rule: cdeoloc::CaRule::Rule1,
                ..base
            }
        );
        for bad in [r#"{"f00": 0.5}"#, "[1]", "{", r#"{"np": 2}"#] {
            assert!(cdeoloc_config(10, 20_000, Some(bad)).is_err(), "{bad}");
        }
        let with = BenchRequest {
            cdeoloc_overrides: Some(r#"{"np": 3}"#.into()),
            ..request()
        };
        assert_eq!(run(&with).unwrap().cdeoloc.unwrap().np, 3);
    }

    #[test]
    fn definitions_give_values_and_the_transform() {
        let definition = define(
            BenchFunction::RotatedRastrigin,
            3,
            vec![vec![0.0; 3], vec![1.0, 2.0, 3.0]],
        )
        .unwrap();
        let problem = Problem::new(BenchFunction::RotatedRastrigin, 3).unwrap();
        assert_eq!(definition.values[1], problem.value(&[1.0, 2.0, 3.0]));
        assert_eq!(definition.rotation.unwrap().len(), 3);
        assert_eq!(definition.shift.unwrap(), problem.shift().unwrap());
        let plain = define(BenchFunction::Sphere, 2, vec![vec![1.0, 2.0]]).unwrap();
        assert!(plain.rotation.is_none() && plain.values == [5.0]);
        assert_eq!(suite().len(), BenchFunction::ALL.len());
        assert!(parse_function("nope")
            .unwrap_err()
            .contains("rotated_rastrigin"));
    }
}
