//! Running the spec's experiments: each (experiment, policy) is one `run_case` with a controller of
//! its own (spawned on a free loopback port, under a run id of its own), several at a time.

use super::spec::Experiment;
use crate::app::{self, Case, ControllerMode, Network};
use crate::scenario::{PolicyKind, Scenario};
use anyhow::{anyhow, Context, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// An experiment's cases, by policy, and its scenario as run.
pub struct Ran {
    /// the scenario after `set`
    pub scenario: Scenario,
    /// the cases, by policy
    pub cases: BTreeMap<PolicyKind, Case>,
    /// where its cases and summary are
    pub dir: PathBuf,
}

/// `base` with `set` merged in: tables recursively, any other value replaced.
pub fn merge(base: &mut toml::Table, set: &toml::Table) {
    for (key, value) in set {
        match (base.get_mut(key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(s)) => merge(b, s),
            _ => {
                base.insert(key.clone(), value.clone());
            }
        }
    }
}

/// The experiment's scenario: its file with `set` merged in, parsed as if it were that file (so
/// that relative paths keep their meaning and errors name it).
pub fn scenario_of(e: &Experiment) -> Result<Scenario> {
    let path = &e.scenario;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
    merge(&mut table, &e.set);
    let merged = toml::to_string(&table)?;
    let scenario =
        Scenario::parse(&merged, path).map_err(|err| anyhow!("experiment {:?}: {err}", e.name))?;
    crate::controller_settings::for_run(&scenario, &BTreeMap::new())
        .with_context(|| format!("experiment {:?}", e.name))?;
    Ok(scenario)
}

/// Runs every experiment's policies, `workers` at a time, into `runs/<experiment>/<policy>/`, and
/// writes each experiment's `summary.json` (and plots when asked). `progress` gets a line per
/// finished case. The first failure stops the generator: a results page is written whole or not.
pub fn run_all(
    experiments: &[Experiment],
    runs: &Path,
    workers: usize,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<BTreeMap<String, Ran>> {
    let scenarios: Vec<Scenario> = experiments.iter().map(scenario_of).collect::<Result<_>>()?;
    let jobs: Vec<(usize, PolicyKind)> = experiments
        .iter()
        .enumerate()
        .flat_map(|(i, e)| e.policies.iter().map(move |p| (i, *p)))
        .collect();
    let total = jobs.len();
    let queue = Mutex::new(jobs.into_iter());
    let done: Mutex<Vec<(usize, PolicyKind, Result<Case>)>> = Mutex::new(vec![]);
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1) {
            scope.spawn(|| loop {
                let Some((i, policy)) = queue.lock().ok().and_then(|mut q| q.next()) else {
                    return;
                };
                let e = &experiments[i];
                let net = Network {
                    run: format!("results-{}-{policy}", e.name),
                    ..Network::default()
                };
                let dir = runs.join(&e.name).join(policy.name());
                let case = app::run_case(
                    &scenarios[i],
                    policy.name(),
                    ControllerMode::Spawn,
                    &net,
                    &dir,
                    false,
                )
                .with_context(|| format!("experiment {:?}, {policy}", e.name));
                if let Ok(mut d) = done.lock() {
                    progress(&format!(
                        "[{}/{total}] {}/{policy} {}",
                        d.len() + 1,
                        e.name,
                        if case.is_ok() { "ok" } else { "FAILED" }
                    ));
                    d.push((i, policy, case));
                }
            });
        }
    });
    let mut by_experiment: BTreeMap<usize, BTreeMap<PolicyKind, Case>> = BTreeMap::new();
    for (i, policy, case) in done
        .into_inner()
        .map_err(|_| anyhow!("a worker panicked"))?
    {
        by_experiment.entry(i).or_default().insert(policy, case?);
    }
    let mut out = BTreeMap::new();
    for (i, (e, scenario)) in experiments.iter().zip(scenarios).enumerate() {
        let cases = by_experiment.remove(&i).unwrap_or_default();
        let dir = runs.join(&e.name);
        let ordered: Vec<&Case> = e.policies.iter().filter_map(|p| cases.get(p)).collect();
        app::write_summary(&dir.join("summary.json"), &ordered)?;
        if e.plots {
            let pairs: Vec<(&str, &crate::record::Trajectory)> = ordered
                .iter()
                .map(|c| (c.name.as_str(), &c.trajectory))
                .collect();
            crate::plots::write_all(&dir, &pairs, &scenario.connections)?;
        }
        out.insert(
            e.name.clone(),
            Ran {
                scenario,
                cases,
                dir,
            },
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_recurses_into_tables_and_replaces_values() {
        let mut base: toml::Table =
            toml::from_str("a = 1\n[t]\nx = 1\ny = 2\n[t.u]\nz = 3\n").unwrap();
        let set: toml::Table = toml::from_str("b = 2\n[t]\ny = 5\n[t.u]\nw = 4\n").unwrap();
        merge(&mut base, &set);
        let want: toml::Table =
            toml::from_str("a = 1\nb = 2\n[t]\nx = 1\ny = 5\n[t.u]\nz = 3\nw = 4\n").unwrap();
        assert_eq!(base, want);
    }
}
