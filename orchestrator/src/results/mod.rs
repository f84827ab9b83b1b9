//! `orchestrator results`: regenerates `docs/results.md` whole, and the README's headline block,
//! from what it measures now. Nothing on the page is typed by hand: the prose lives in a template
//! (`docs/results.md.in`) whose placeholders ([`template`]) are filled from
//!
//! - the spec's experiments ([`spec`], `docs/results.toml`): a scenario, a list of policies and a
//!   table merged into the scenario, each case run through the FMU and a spawned controller
//!   ([`experiments`]);
//! - the held-out benchmark (`orchestrator benchmark`, resumed when its directory already holds
//!   finished runs);
//! - the tables built from them ([`tables`]).
//!
//! The page says, at its top, the command that wrote it.

mod check;
pub mod experiments;
pub mod spec;
pub mod tables;
pub mod template;

use crate::app::Network;
use crate::metrics::Metric;
use crate::scenario::PolicyKind;
use anyhow::{anyhow, bail, Context, Result};
use check::Check;
use experiments::Ran;
use spec::Spec;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `orchestrator results` options.
#[derive(Clone, Debug)]
pub struct ResultsOptions {
    /// concurrent cases (and benchmark workers)
    pub workers: usize,
    /// only the first N benchmark scenarios (a quick check; the page then says so)
    pub benchmark_limit: Option<usize>,
    /// the command line, quoted on the page
    pub command: String,
}

/// What the generator measured, which fills the template.
pub struct Measured<'a> {
    spec: &'a Spec,
    ran: BTreeMap<String, Ran>,
    /// benchmark.json and speed.json, by benchmark
    benchmarks: BTreeMap<String, (serde_json::Value, serde_json::Value)>,
    /// sweep.json and the wall time, by sweep
    sweeps: BTreeMap<String, (serde_json::Value, f64)>,
    command: String,
    limited: Option<usize>,
}

/// Formats a number with 3 significant digits (4 for values of 1000 or more), no exponent for
/// values of 1e-4 or more.
pub fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let magnitude = x.abs().log10().floor() as i32;
    if !(-4..6).contains(&magnitude) {
        return format!("{x:.2e}");
    }
    let decimals = (2 - magnitude).max(0) as usize;
    format!("{x:.decimals$}")
}

impl Measured<'_> {
    fn ran(&self, experiment: &str) -> Result<&Ran> {
        self.ran
            .get(experiment)
            .ok_or_else(|| anyhow!("no experiment {experiment:?} in the spec"))
    }

    /// `policy`'s `metric` in `experiment`.
    pub fn value(&self, experiment: &str, policy: PolicyKind, metric: Metric) -> Result<f64> {
        let case = self
            .ran(experiment)?
            .cases
            .get(&policy)
            .ok_or_else(|| anyhow!("experiment {experiment:?} does not run {policy}"))?;
        case.metrics
            .get(metric)
            .ok_or_else(|| anyhow!("{metric} is not available in {experiment:?}/{policy}"))
    }

    /// `policy`'s `metric` over fixed's, in `experiment` (fixed from its baseline when it runs none;
    /// NaN for a zero denominator).
    pub fn ratio(&self, experiment: &str, policy: PolicyKind, metric: Metric) -> Result<f64> {
        let base = match self.spec.experiment(experiment) {
            Some(e) if !e.policies.contains(&PolicyKind::Fixed) => {
                e.baseline.as_deref().unwrap_or(experiment)
            }
            _ => experiment,
        };
        let fixed = self.value(base, PolicyKind::Fixed, metric)?;
        let value = self.value(experiment, policy, metric)?;
        Ok(if fixed == 0.0 {
            f64::NAN
        } else {
            value / fixed
        })
    }

    /// `policy`'s `metric` over `against`'s, both in `experiment` (NaN for a zero denominator).
    pub fn ratio_to(
        &self,
        experiment: &str,
        policy: PolicyKind,
        against: PolicyKind,
        metric: Metric,
    ) -> Result<f64> {
        let base = self.value(experiment, against, metric)?;
        let value = self.value(experiment, policy, metric)?;
        Ok(if base == 0.0 { f64::NAN } else { value / base })
    }

    fn benchmark(&self, name: &str) -> Result<&(serde_json::Value, serde_json::Value)> {
        self.benchmarks
            .get(name)
            .ok_or_else(|| anyhow!("no benchmark {name:?} in the spec"))
    }

    /// Benchmark `name`'s median ratio to fixed of `metric` for `policy`, with its interval.
    pub fn bench_ratio(
        &self,
        name: &str,
        policy: PolicyKind,
        metric: Metric,
    ) -> Result<(f64, f64, f64)> {
        let (summary, _) = self.benchmark(name)?;
        let r = &summary["policies"][policy.name()]["ratio_to_fixed"][metric.name()];
        let get = |k: &str| {
            r[k].as_f64()
                .ok_or_else(|| anyhow!("benchmark.json has no {policy}/{metric} ratio {k}"))
        };
        Ok((get("median")?, get("lo")?, get("hi")?))
    }

    /// Benchmark `name`'s tails of `policy`'s ratios to fixed on `metric`.
    pub fn bench_tails(&self, name: &str, policy: PolicyKind, metric: Metric) -> Result<Tails> {
        let (summary, _) = self.benchmark(name)?;
        let t = &summary["policies"][policy.name()]["tails"][metric.name()];
        let get = |k: &str| {
            t[k].as_f64()
                .ok_or_else(|| anyhow!("benchmark.json has no {policy}/{metric} tail {k}"))
        };
        Ok(Tails {
            q90: get("q90")?,
            worst: get("worst")?,
            share_worse: get("share_worse")?,
            share_worse_10pct: get("share_worse_10pct")?,
        })
    }

    /// Which of benchmark `name`'s policies but fixed is best on `metric`, said as the
    /// statistics allow: the lowest median ratio is "the best" only when its interval lies
    /// wholly below every other policy's; otherwise the page says which are indistinguishable.
    pub fn best(&self, name: &str, metric: Metric) -> Result<String> {
        let mut rows: Vec<(PolicyKind, f64, f64, f64)> = vec![];
        for p in tables::benchmark_policies(self, name)? {
            if p != PolicyKind::Fixed {
                let (median, lo, hi) = self.bench_ratio(name, p, metric)?;
                rows.push((p, median, lo, hi));
            }
        }
        rows.sort_by(|a, b| a.1.total_cmp(&b.1));
        let Some(&(best, median, lo, hi)) = rows.first() else {
            bail!("benchmark {name:?} runs no policy but fixed");
        };
        let overlapping: Vec<String> = rows[1..]
            .iter()
            .filter(|(_, _, other_lo, _)| *other_lo <= hi)
            .map(|(p, m, l, h)| format!("`{p}` ({} [{}, {}])", sig(*m), sig(*l), sig(*h)))
            .collect();
        let own = format!("{} [{}, {}]", sig(median), sig(lo), sig(hi));
        Ok(if overlapping.is_empty() {
            format!(
                "`{best}` is the best on `{metric}` ({own}): its 95 % interval lies below every other policy's"
            )
        } else {
            format!(
                "`{best}` has the lowest median on `{metric}` ({own}), but its interval overlaps {}: \
                 indistinguishable on this suite",
                overlapping.join(" and ")
            )
        })
    }

    fn k_range(&self, experiment: &str, policy: PolicyKind) -> Result<(f64, f64)> {
        let ran = self.ran(experiment)?;
        let case = ran
            .cases
            .get(&policy)
            .ok_or_else(|| anyhow!("experiment {experiment:?} does not run {policy}"))?;
        let pattern = ran
            .scenario
            .connections
            .state
            .get("k")
            .ok_or_else(|| anyhow!("no FMU output is connected to k"))?;
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let joints = case.trajectory.joints.unwrap_or(0);
        for i in 0..joints {
            let name = crate::scenario::Connections::variable(pattern, i)
                .ok_or_else(|| anyhow!("bad k connection {pattern:?}"))?;
            for k in case
                .trajectory
                .column(&name)
                .ok_or_else(|| anyhow!("no column {name}"))?
            {
                lo = lo.min(k);
                hi = hi.max(k);
            }
        }
        Ok((lo, hi))
    }

    fn sweep(&self, name: &str) -> Result<&(serde_json::Value, f64)> {
        self.sweeps
            .get(name)
            .ok_or_else(|| anyhow!("no sweep {name:?} in the spec"))
    }

    fn figure(&self, experiment: &str, file: &str, alt: &str) -> Result<String> {
        let source = self.ran(experiment)?.dir.join(file);
        if !source.is_file() {
            bail!(
                "{} was not written (is plots = true for {experiment:?}?)",
                source.display()
            );
        }
        self.copy_figure(&source, &format!("{experiment}-{file}"), alt)
    }

    /// Copies `source` into the page's images as `name`; the Markdown that shows it.
    fn copy_figure(&self, source: &Path, name: &str, alt: &str) -> Result<String> {
        if !source.is_file() {
            bail!("{} was not written", source.display());
        }
        std::fs::create_dir_all(&self.spec.images)?;
        std::fs::copy(source, self.spec.images.join(name))
            .with_context(|| format!("copying {}", source.display()))?;
        let relative = relative_to(&self.spec.images, self.spec.output.parent());
        Ok(format!("![{alt}]({}/{name})", relative.display()))
    }
}

/// The tails of a policy's ratios to fixed on one metric of a benchmark.
pub struct Tails {
    /// the 0.9 quantile
    pub q90: f64,
    /// the largest ratio
    pub worst: f64,
    /// the share of scenarios worse than fixed
    pub share_worse: f64,
    /// the share worse by more than 10 %
    pub share_worse_10pct: f64,
}

/// A row per point of a sweep: its axis values and `policy`'s ratio to fixed of `metric`.
fn sweep_ratios(json: &serde_json::Value, policy: PolicyKind, metric: Metric) -> Result<String> {
    let axes: Vec<String> = json["axes"]
        .as_array()
        .ok_or_else(|| anyhow!("sweep.json has no axes"))?
        .iter()
        .map(|a| a["column"].as_str().unwrap_or("?").to_string())
        .collect();
    let mut out = format!(
        "| {} | `{metric}` / fixed |\n|{}\n",
        axes.join(" | "),
        "---|".repeat(axes.len() + 1)
    );
    for point in json["points"]
        .as_array()
        .ok_or_else(|| anyhow!("sweep.json has no points"))?
    {
        let values: Vec<String> = point["values"]
            .as_array()
            .ok_or_else(|| anyhow!("a sweep point has no values"))?
            .iter()
            .map(|v| v.as_f64().map(sig).unwrap_or_else(|| v.to_string()))
            .collect();
        let ratio = point["ratio"][policy.name()][metric.name()]
            .as_f64()
            .map(sig)
            .unwrap_or_else(|| "-".into());
        out.push_str(&format!("| {} | {ratio} |\n", values.join(" | ")));
    }
    Ok(out)
}

/// `path` relative to `dir` when it lies under it.
/// Where a benchmark writes: `out`, or beside it `OUT-limitN` when only its first N scenarios run
/// (`--benchmark-limit`), so that a check never mixes with the full run's records.
fn limited_out(out: &Path, limit: Option<usize>) -> PathBuf {
    match limit {
        Some(n) => out.with_file_name(format!(
            "{}-limit{n}",
            out.file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("benchmark")
        )),
        None => out.to_path_buf(),
    }
}

fn relative_to(path: &Path, dir: Option<&Path>) -> PathBuf {
    dir.and_then(|d| path.strip_prefix(d).ok())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| path.to_path_buf())
}

fn policy(word: &str) -> Result<PolicyKind> {
    word.parse().map_err(|e: String| anyhow!(e))
}

fn metric(word: &str) -> Result<Metric> {
    word.parse().map_err(|e: String| anyhow!(e))
}

impl template::Fill for Measured<'_> {
    fn fill(&mut self, kind: &str, args: &[&str]) -> Result<String> {
        let want = |n: usize, usage: &str| -> Result<()> {
            if args.len() != n {
                bail!("usage: {{{{{kind} {usage}}}}}");
            }
            Ok(())
        };
        Ok(match kind {
            "table" => {
                want(1, "NAME")?;
                tables::render(self, args[0])?
            }
            "value" => {
                want(3, "EXPERIMENT POLICY METRIC")?;
                sig(self.value(args[0], policy(args[1])?, metric(args[2])?)?)
            }
            "ratio" => {
                want(3, "EXPERIMENT POLICY METRIC")?;
                sig(self.ratio(args[0], policy(args[1])?, metric(args[2])?)?)
            }
            "reduction" => {
                want(3, "EXPERIMENT POLICY METRIC")?;
                let r = self.ratio(args[0], policy(args[1])?, metric(args[2])?)?;
                format!("{:.0} %", (1.0 - r) * 100.0)
            }
            "krange" => {
                want(2, "EXPERIMENT POLICY")?;
                let (lo, hi) = self.k_range(args[0], policy(args[1])?)?;
                format!("[{}, {}]", sig(lo), sig(hi))
            }
            "bench" => {
                want(3, "BENCHMARK POLICY METRIC")?;
                let (m, lo, hi) = self.bench_ratio(args[0], policy(args[1])?, metric(args[2])?)?;
                format!("{} [{}, {}]", sig(m), sig(lo), sig(hi))
            }
            "best" => {
                want(2, "BENCHMARK METRIC")?;
                self.best(args[0], metric(args[1])?)?
            }
            "verdict" => {
                want(5, "BENCHMARK POLICY METRIC median|worst|share_worse LIMIT")?;
                let (p, m) = (policy(args[1])?, metric(args[2])?);
                let limit: f64 = args[4]
                    .parse()
                    .map_err(|_| anyhow!("limit {:?} is not a number", args[4]))?;
                let value = match args[3] {
                    "median" => self.bench_ratio(args[0], p, m)?.0,
                    "worst" => self.bench_tails(args[0], p, m)?.worst,
                    "share_worse" => self.bench_tails(args[0], p, m)?.share_worse,
                    other => bail!("no statistic {other:?}: median, worst or share_worse"),
                };
                if value <= limit { "met" } else { "**missed**" }.to_string()
            }
            "tail" => {
                want(
                    4,
                    "BENCHMARK POLICY METRIC q90|worst|share_worse|share_worse_10pct",
                )?;
                let t = self.bench_tails(args[0], policy(args[1])?, metric(args[2])?)?;
                match args[3] {
                    "q90" => sig(t.q90),
                    "worst" => sig(t.worst),
                    "share_worse" => tables::percent(t.share_worse),
                    "share_worse_10pct" => tables::percent(t.share_worse_10pct),
                    other => {
                        bail!("no tail {other:?}: q90, worst, share_worse or share_worse_10pct")
                    }
                }
            }
            "offset" => {
                want(3, "BENCHMARK POLICY share_within_20pct|worst|median")?;
                let (summary, _) = self.benchmark(args[0])?;
                let o = &summary["policies"][policy(args[1])?.name()]["estimation"]
                    ["offset_error_after_1s"];
                let v = o[args[2]].as_f64().ok_or_else(|| {
                    anyhow!("benchmark {:?} has no offset {:?}", args[0], args[2])
                })?;
                match args[2] {
                    "share_within_20pct" => tables::percent(v),
                    _ => sig(v),
                }
            }
            "bench-scenarios" => {
                want(1, "BENCHMARK")?;
                let (summary, _) = self.benchmark(args[0])?;
                summary["scenarios"].to_string()
            }
            "bench-speed" => {
                want(2, "BENCHMARK KEY")?;
                let (_, speed) = self.benchmark(args[0])?;
                let v = &speed[args[1]];
                v.as_f64()
                    .map(sig)
                    .ok_or_else(|| anyhow!("speed.json has no number {:?}", args[1]))?
            }
            "figure" => {
                if args.len() < 3 {
                    bail!("usage: {{{{figure EXPERIMENT FILE ALT TEXT}}}}");
                }
                self.figure(args[0], args[1], &args[2..].join(" "))?
            }
            "frontier" => {
                want(3, "SWEEP METRIC THRESHOLD")?;
                let (json, _) = self.sweep(args[0])?;
                let threshold: f64 = args[2]
                    .parse()
                    .map_err(|_| anyhow!("threshold {:?} is not a number", args[2]))?;
                crate::sweep::frontier_table(json, args[1], threshold)?
            }
            "sweep-figure" => {
                if args.len() < 3 {
                    bail!("usage: {{{{sweep-figure SWEEP FILE ALT TEXT}}}}");
                }
                let w = self
                    .spec
                    .sweep(args[0])
                    .ok_or_else(|| anyhow!("no sweep {:?} in the spec", args[0]))?;
                self.copy_figure(
                    &w.out.join(args[1]),
                    &format!("sweep-{}-{}", args[0], args[1]),
                    &args[2..].join(" "),
                )?
            }
            "bench-figure" => {
                if args.len() < 3 {
                    bail!("usage: {{{{bench-figure BENCHMARK FILE ALT TEXT}}}}");
                }
                let b = self
                    .spec
                    .benchmark(args[0])
                    .ok_or_else(|| anyhow!("no benchmark {:?} in the spec", args[0]))?;
                let dir = limited_out(&b.out, self.limited);
                self.copy_figure(
                    &dir.join(args[1]),
                    &format!("bench-{}-{}", args[0], args[1]),
                    &args[2..].join(" "),
                )?
            }
            "sweep-ratios" => {
                want(3, "SWEEP POLICY METRIC")?;
                let (json, _) = self.sweep(args[0])?;
                sweep_ratios(json, policy(args[1])?, metric(args[2])?)?
            }
            "sweep-wall" => {
                want(1, "SWEEP")?;
                format!("{:.1} s", self.sweep(args[0])?.1)
            }
            "fig9" => {
                want(3, "EXPERIMENT POLICY FROM_S")?;
                let from: f64 = args[2]
                    .parse()
                    .map_err(|_| anyhow!("from {:?} is not a number", args[2]))?;
                let p = policy(args[1])?;
                let ran = self.ran(args[0])?;
                let case = ran
                    .cases
                    .get(&p)
                    .ok_or_else(|| anyhow!("experiment {:?} does not run {p}", args[0]))?;
                let bandwidth = crate::fig9::reference_bandwidth(&ran.scenario, p)?;
                let fig = crate::fig9::fig9(&case.trajectory, from, bandwidth)?;
                let plot = ran.dir.join(format!("fig9-{p}.png"));
                fig.plot(&plot)?;
                let image = self.copy_figure(
                    &plot,
                    &format!("{}-fig9-{p}.png", args[0]),
                    "adjustment-motor tracking, error and torque (fig. 9)",
                )?;
                format!("{}\n{image}", fig.table().trim_end())
            }
            "command" => {
                want(0, "")?;
                let limited = match self.limited {
                    Some(n) => format!(
                        " (benchmark limited to its first {n} scenarios: a check run, not the published figures)"
                    ),
                    None => String::new(),
                };
                format!("`{}`{limited}", self.command)
            }
            other => bail!("unknown placeholder {other:?}"),
        })
    }
}

/// The page and each block's file with its block replaced, rendered by `fill`.
fn render_all(
    spec: &Spec,
    template_text: &str,
    blocks: &[(String, String)],
    fill: &mut dyn template::Fill,
) -> Result<(String, Vec<(PathBuf, String)>)> {
    let page = template::render(&spec.template.display().to_string(), template_text, fill)?;
    let mut block_texts = vec![];
    for (b, (name, text)) in spec.blocks.iter().zip(blocks) {
        let body = template::render(&b.template.display().to_string(), text, fill)?;
        let file = std::fs::read_to_string(&b.file)
            .with_context(|| format!("reading {}", b.file.display()))?;
        let replaced = template::replace_block(&file, name, &body)
            .with_context(|| format!("{}", b.file.display()))?;
        block_texts.push((b.file.clone(), replaced));
    }
    Ok((page, block_texts))
}

/// Runs everything `spec_path` asks for and writes the page and the blocks. Returns the page.
pub fn run(spec_path: &Path, options: &ResultsOptions) -> Result<PathBuf> {
    let spec = Spec::load(spec_path)?;
    let template_text = std::fs::read_to_string(&spec.template)
        .with_context(|| format!("reading {}", spec.template.display()))?;
    let blocks: Vec<(String, String)> = spec
        .blocks
        .iter()
        .map(|b| {
            std::fs::read_to_string(&b.template)
                .map(|t| (b.name.clone(), t))
                .with_context(|| format!("reading {}", b.template.display()))
        })
        .collect::<Result<_>>()?;
    // Every scenario, placeholder and block marker checked before the first run.
    let scenarios = spec
        .experiments
        .iter()
        .map(experiments::scenario_of)
        .collect::<Result<Vec<_>>>()?;
    render_all(&spec, &template_text, &blocks, &mut Check(&spec))?;
    let progress = |line: &str| eprintln!("{line}");
    let ran = experiments::run_all(
        &spec.experiments,
        scenarios,
        &spec.runs,
        options.workers,
        &progress,
    )?;
    let mut benchmarks = BTreeMap::new();
    for b in &spec.benchmarks {
        let limit = match (b.limit, options.benchmark_limit) {
            (Some(a), Some(c)) => Some(a.min(c)),
            (a, c) => a.or(c),
        };
        let out = limited_out(&b.out, options.benchmark_limit);
        eprintln!("benchmark {:?} into {}", b.name, out.display());
        let outcome = crate::benchmark::run(
            &b.suite,
            &crate::benchmark::BenchmarkOptions {
                policies: b.policies.clone(),
                out,
                shard: crate::shard::Shard::ALL,
                limit,
                workers: Some(options.workers),
                net: Network::default(),
                show_progress: false,
                base_set: b.set.clone(),
            },
        )
        .with_context(|| format!("benchmark {:?}", b.name))?;
        if outcome.failed > 0 {
            bail!(
                "benchmark {:?}: {} runs failed (their errors are in its benchmark.csv); rerun to retry them, finished runs are kept",
                b.name,
                outcome.failed
            );
        }
        let summary = outcome
            .summary
            .ok_or_else(|| anyhow!("benchmark {:?} wrote no summary", b.name))?;
        benchmarks.insert(b.name.clone(), (summary, outcome.speed));
    }
    let mut sweeps = BTreeMap::new();
    for w in &spec.sweeps {
        use crate::sweep::{Axis, AxisKind};
        let mut axes = vec![];
        for p in &w.params {
            axes.push(Axis::parse(p, AxisKind::Plant)?);
        }
        for p in &w.settings {
            axes.push(Axis::parse(p, AxisKind::Setting)?);
        }
        eprintln!("sweep {:?} into {}", w.name, w.out.display());
        let outcome = crate::sweep::run(
            &w.scenario,
            &crate::sweep::SweepOptions {
                axes,
                samples: None,
                seed: None,
                policies: w.policies.clone(),
                workers: Some(options.workers),
                net: Network::default(),
                out: w.out.clone(),
                show_progress: false,
                shard: crate::shard::Shard::ALL,
            },
        )
        .with_context(|| format!("sweep {:?}", w.name))?;
        sweeps.insert(w.name.clone(), (outcome.summary, outcome.wall_s));
    }
    let mut measured = Measured {
        spec: &spec,
        ran,
        benchmarks,
        sweeps,
        command: options.command.clone(),
        limited: options.benchmark_limit,
    };
    let (page, block_texts) = render_all(&spec, &template_text, &blocks, &mut measured)?;
    // Everything rendered: only now write, so that a failure leaves the old page whole.
    std::fs::write(&spec.output, page)
        .with_context(|| format!("writing {}", spec.output.display()))?;
    for (file, text) in block_texts {
        std::fs::write(&file, text).with_context(|| format!("writing {}", file.display()))?;
    }
    Ok(spec.output.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sig_keeps_three_significant_digits() {
        assert_eq!(sig(0.47312), "0.473");
        assert_eq!(sig(0.0010412), "0.00104");
        assert_eq!(sig(1.0), "1.00");
        assert_eq!(sig(13.9), "13.9");
        assert_eq!(sig(3000.0), "3000");
        assert_eq!(sig(245812.0), "245812");
        assert_eq!(sig(2.5e-6), "2.50e-6");
        assert_eq!(sig(f64::NAN), "-");
        assert_eq!(sig(0.0), "0");
        assert_eq!(sig(-0.4091), "-0.409");
    }
}
