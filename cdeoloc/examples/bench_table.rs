//! Prints CDEOLOC against DE/rand/1/bin on the standard functions as a markdown table: median and IQR of the best
//! value over seeds, with each algorithm's benchmark settings (`Algorithm::benchmark_config`).
//!
//! `cargo run --release -p cdeoloc --example bench_table -- [dim] [evals] [seeds]` (defaults 10, 20000, 11).

use cdeoloc::benchmarks::{run_benchmark, Algorithm, BenchFunction, QUANTILE_METHOD};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dim: usize = args.next().map_or(Ok(10), |a| a.parse())?;
    let evals: u32 = args.next().map_or(Ok(20_000), |a| a.parse())?;
    let seeds: u32 = args.next().map_or(Ok(11), |a| a.parse())?;

    println!(
        "d = {dim}, {evals} evaluations per run, seeds 0..{seeds}; quantiles: {QUANTILE_METHOD}.\n"
    );
    println!("| function | CDEOLOC median | CDEOLOC IQR | DE median | DE IQR | mean evals used (CDEOLOC / DE) |");
    println!("|---|---|---|---|---|---|");
    for function in BenchFunction::ALL {
        let cdeoloc = run_benchmark(function, dim, evals, seeds, Algorithm::Cdeoloc)?;
        let de = run_benchmark(function, dim, evals, seeds, Algorithm::De)?;
        let (lo, hi) = function.interval();
        println!(
            "| {} [{lo}, {hi}] | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {} / {} |",
            function.name(),
            cdeoloc.median,
            cdeoloc.iqr,
            de.median,
            de.iqr,
            cdeoloc.mean_evaluations,
            de.mean_evaluations
        );
    }
    Ok(())
}
