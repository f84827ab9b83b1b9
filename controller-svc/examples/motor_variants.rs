//! Runs policy variants on `scenarios/paper-motor.toml` in process (the physics crate as the plant, no
//! transport, as `tests/closed_loop.rs`) and prints each one's SPEC §5 metrics as ratios to fixed
//! stiffness, softest and motor-bang-bang: the variants table of docs/motor-policies.md.
//!
//! ```sh
//! cargo run --release -p controller-svc --example motor_variants -- POLICY ['TOML override'] ...
//! cargo run --release -p controller-svc --example motor_variants -- motor-bang-bang 'motor.bang_bang.lead_s = 0.1'
//! ```
//!
//! Each argument after the policy is a TOML snippet (dotted keys welcome) merged over the scenario's
//! `[controller.settings]`; each one is a variant, run on its own, and without any the shipped settings
//! run. The scenario's `[parameters]` are the reference set's own values, so the plant is `Params::default()`
//! in motor mode.

use controller::metrics::{Metric, Metrics};
use controller::service::Settings;
use controller::simulation::{run_closed_loop, trajectory};
use vsj_dynamics::{Params, StiffnessMode};
use vsj_protocol::PolicyKind;

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

fn run(settings: &Settings, kind: PolicyKind) -> anyhow::Result<(Metrics, f64, f64)> {
    let params = Params {
        stiffness_mode: StiffnessMode::Motor,
        ..Params::default()
    };
    let (t0, duration) = (params.impact.t0, params.impact.duration);
    let mut policy = settings.policy(kind)?;
    let samples = run_closed_loop(policy.as_mut(), params, 500, 0.01)?;
    let tau_max = samples
        .iter()
        .filter_map(|s| s.command.as_ref())
        .flat_map(|c| c.tau_r.iter().map(|t| t.abs()))
        .fold(0.0, f64::max);
    let k_min = samples
        .iter()
        .flat_map(|s| s.outputs.k.iter().copied())
        .fold(f64::INFINITY, f64::min);
    Ok((
        Metrics::compute(&trajectory(&samples), t0, duration),
        tau_max,
        k_min,
    ))
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let kind: PolicyKind = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("usage: motor_variants POLICY ['TOML override'] ..."))?
        .parse()
        .map_err(|e: String| anyhow::anyhow!(e))?;
    let overrides: Vec<String> = args.collect();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper-motor.toml");
    let scenario: toml::Table = toml::from_str(&std::fs::read_to_string(path)?)?;
    let base = scenario["controller"]["settings"]
        .as_table()
        .cloned()
        .unwrap_or_default();
    let shipped: Settings = toml::Value::Table(base.clone()).try_into()?;
    let reference = |k| run(&shipped, k).map(|r| r.0);
    let fixed = reference(PolicyKind::Fixed)?;
    let softest = reference(PolicyKind::Softest)?;
    let bang = reference(PolicyKind::MotorBangBang)?;
    let metrics = [
        Metric::BaseRateP2p,
        Metric::JointRateRms,
        Metric::ResidualBaseOsc,
        Metric::PeakBaseRate,
    ];
    let variants = if overrides.is_empty() {
        vec![String::new()]
    } else {
        overrides
    };
    println!(
        "| policy | variant | {} (/ fixed, / softest, / bang-bang) | max abs(tau_r) | min k |",
        metrics.map(|m| m.name()).join(" | ")
    );
    for variant in variants {
        let mut table = base.clone();
        merge(&mut table, toml::from_str(&variant)?);
        let settings: Settings = toml::Value::Table(table).try_into()?;
        settings.check()?;
        let (m, tau, k) = run(&settings, kind)?;
        let cells: Vec<String> = metrics
            .iter()
            .map(|&metric| {
                let v = m.get(metric);
                format!(
                    "{:.3} / {:.3} / {:.3}",
                    v / fixed.get(metric),
                    v / softest.get(metric),
                    v / bang.get(metric)
                )
            })
            .collect();
        let label = if variant.is_empty() {
            "shipped"
        } else {
            &variant
        };
        println!(
            "| {kind} | `{label}` | {} | {tau:.1} | {k:.0} |",
            cells.join(" | ")
        );
    }
    Ok(())
}
