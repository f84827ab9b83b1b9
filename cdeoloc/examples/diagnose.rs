//! Where a CDEOLOC benchmark run's budget goes: traces every generation (`Cdeoloc::set_tracing`) of each seed
//! and prints the medians over seeds of the live-cell share, the evaluations per operator, the replacement rate
//! per evaluation of each operator, the `F` actually used, the population's spread and the best value along the
//! run, next to DE/rand/1/bin's result at the same budget.
//!
//! `cargo run --release -p cdeoloc --example diagnose -- FUNCTION DIM EVALS SEEDS ['{"json": "overrides"}']`
//!
//! The optional JSON object overrides fields of the benchmark's `CdeolocConfig` (`Algorithm::benchmark_config`),
//! e.g. `'{"f0": 0.5}'` or `'{"ca_rule": "rule1"}'`.

use cdeoloc::benchmarks::{quantile, run_benchmark, Algorithm, AlgorithmConfig, BenchFunction};
use cdeoloc::{Cdeoloc, CdeolocConfig, GenerationTrace, Solution};

/// What one seed's run came to.
struct RunSummary {
    best: f64,
    generations: f64,
    gmax: f64,
    live_share: f64,
    never_alive_share: f64,
    longest_dead_streak: f64,
    reseeds: f64,
    cycle_reseeds: f64,
    init_share: f64,
    unspent_share: f64,
    row_share: f64,
    prediction_share: f64,
    row_success: f64,
    prediction_success: f64,
    pure_mutant_share: f64,
    skipped_predictions: f64,
    f_first: f64,
    f_mid: f64,
    f_last: f64,
    diversity: [f64; 4],
    best_at: [f64; 4],
}

fn summarise(trace: &[GenerationTrace], config: &CdeolocConfig, solution: &Solution) -> RunSummary {
    let best = solution.fitness;
    let cells = config.population();
    let generations = trace.len();
    let evals = |t: &GenerationTrace| f64::from(t.row_evaluations + t.prediction_evaluations);
    let budget = f64::from(config.eval_budget);
    let rows: f64 = trace.iter().map(|t| f64::from(t.row_evaluations)).sum();
    let predictions: f64 = trace
        .iter()
        .map(|t| f64::from(t.prediction_evaluations))
        .sum();
    let row_wins: f64 = trace.iter().map(|t| f64::from(t.replaced_by_row)).sum();
    let prediction_wins: f64 = trace
        .iter()
        .map(|t| f64::from(t.replaced_by_prediction))
        .sum();
    let pure_mutant_wins: f64 = trace
        .iter()
        .map(|t| f64::from(t.replaced_by_pure_mutant))
        .sum();
    let live: f64 = trace
        .iter()
        .map(|t| t.alive.iter().filter(|&&a| a).count() as f64)
        .sum();
    let mut never_alive = 0;
    let mut longest = 0usize;
    for cell in 0..cells {
        let mut streak = 0;
        let mut cell_longest = 0;
        let mut ever = false;
        for t in trace {
            if t.alive[cell] {
                ever = true;
                streak = 0;
            } else {
                streak += 1;
                cell_longest = cell_longest.max(streak);
            }
        }
        never_alive += usize::from(!ever);
        longest = longest.max(cell_longest);
    }
    // Progress points by evaluations spent (after initialisation).
    let mut cumulative = Vec::with_capacity(generations);
    let init = f64::from(solution.evaluations) - rows - predictions;
    let mut spent = init;
    for t in trace {
        spent += evals(t);
        cumulative.push(spent);
    }
    let at = |fraction: f64| {
        let target = fraction * budget;
        cumulative
            .iter()
            .position(|&c| c >= target)
            .unwrap_or(generations.saturating_sub(1))
    };
    let points = [0.25, 0.5, 0.75, 1.0].map(at);
    RunSummary {
        best,
        generations: generations as f64,
        gmax: f64::from(config.generations),
        live_share: live / (generations * cells) as f64,
        never_alive_share: never_alive as f64 / cells as f64,
        longest_dead_streak: longest as f64,
        reseeds: trace.iter().filter(|t| t.reseeded).count() as f64,
        cycle_reseeds: trace.iter().filter(|t| t.cycle_reseeded).count() as f64,
        init_share: init / budget,
        unspent_share: 1.0 - f64::from(solution.evaluations) / budget,
        row_share: rows / budget,
        prediction_share: predictions / budget,
        row_success: row_wins / rows.max(1.0),
        prediction_success: prediction_wins / predictions.max(1.0),
        pure_mutant_share: pure_mutant_wins / (row_wins + prediction_wins).max(1.0),
        skipped_predictions: trace.iter().map(|t| f64::from(t.predictions_skipped)).sum(),
        f_first: trace.first().map_or(f64::NAN, |t| t.f),
        f_mid: trace.get(generations / 2).map_or(f64::NAN, |t| t.f),
        f_last: trace.last().map_or(f64::NAN, |t| t.f),
        diversity: points.map(|g| trace[g].diversity),
        best_at: points.map(|g| trace[g].best_fitness),
    }
}

fn median(values: impl Iterator<Item = f64>) -> f64 {
    quantile(&values.collect::<Vec<_>>(), 0.5).unwrap_or(f64::NAN)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: diagnose FUNCTION DIM EVALS SEEDS ['{json overrides}']";
    let [name, dim, evals, seeds, rest @ ..] = args.as_slice() else {
        return Err(usage.into());
    };
    let function = BenchFunction::from_name(name).ok_or_else(|| format!("no function {name}"))?;
    let (dim, evals, seeds): (usize, u32, u32) = (dim.parse()?, evals.parse()?, seeds.parse()?);
    let AlgorithmConfig::Cdeoloc(base) = Algorithm::Cdeoloc.benchmark_config(dim, evals) else {
        unreachable!("CDEOLOC's benchmark settings are CDEOLOC settings")
    };
    let mut merged = serde_json::to_value(&base)?;
    if let Some(overrides) = rest.first() {
        let overrides: serde_json::Value = serde_json::from_str(overrides)?;
        for (key, value) in overrides
            .as_object()
            .ok_or("overrides must be a JSON object")?
        {
            merged[key] = value.clone();
        }
    }
    let config: CdeolocConfig = serde_json::from_value(merged)?;
    let problem = function.problem(dim)?;

    let runs: Vec<RunSummary> = (0..u64::from(seeds))
        .map(|seed| {
            let config = CdeolocConfig {
                seed,
                ..config.clone()
            };
            let mut solver = Cdeoloc::new(config.clone(), problem.bounds())?;
            solver.set_tracing(true);
            let solution = solver.solve(&problem, problem.bounds());
            Ok(summarise(solver.trace(), &config, &solution))
        })
        .collect::<Result<_, cdeoloc::Error>>()?;
    let de = run_benchmark(function, dim, evals, seeds, Algorithm::De)?;

    let m = |pick: fn(&RunSummary) -> f64| median(runs.iter().map(pick));
    println!("{name} d = {dim}, {evals} evaluations, {seeds} seeds; medians over seeds");
    println!(
        "config: np {} Gmax {} f0 {} {:?} {:?} factor_analysis {} reseed_on_cycle {}",
        config.np,
        config.generations,
        config.f0,
        config.f_schedule,
        config.ca_rule,
        config.factor_analysis,
        config.reseed_on_cycle
    );
    println!("best: CDEOLOC {:.3e}   DE {:.3e}", m(|r| r.best), de.median);
    println!(
        "generations run {:.0} of Gmax {:.0}; live share {:.3}; cells never alive {:.3}; longest dead streak {:.0}; reseeds {:.0} (extinct) {:.0} (cycle)",
        m(|r| r.generations),
        m(|r| r.gmax),
        m(|r| r.live_share),
        m(|r| r.never_alive_share),
        m(|r| r.longest_dead_streak),
        m(|r| r.reseeds),
        m(|r| r.cycle_reseeds)
    );
    println!(
        "budget: init {:.3}, rows {:.3}, predictions {:.3} (skipped {:.0}), unspent {:.3}",
        m(|r| r.init_share),
        m(|r| r.row_share),
        m(|r| r.prediction_share),
        m(|r| r.skipped_predictions),
        m(|r| r.unspent_share)
    );
    println!(
        "replacements per evaluation: rows {:.4}, predictions {:.4}; share of replacements by the pure mutant {:.3}",
        m(|r| r.row_success),
        m(|r| r.prediction_success),
        m(|r| r.pure_mutant_share)
    );
    println!(
        "F: first {:.3}, middle {:.3}, last {:.3}",
        m(|r| r.f_first),
        m(|r| r.f_mid),
        m(|r| r.f_last)
    );
    println!(
        "at 25/50/75/100 % of the budget: diversity {:.2e} {:.2e} {:.2e} {:.2e}; best {:.2e} {:.2e} {:.2e} {:.2e}",
        m(|r| r.diversity[0]),
        m(|r| r.diversity[1]),
        m(|r| r.diversity[2]),
        m(|r| r.diversity[3]),
        m(|r| r.best_at[0]),
        m(|r| r.best_at[1]),
        m(|r| r.best_at[2]),
        m(|r| r.best_at[3])
    );
    Ok(())
}
