//! What an axis value does to one run: each target of each axis checked once against the FMU and
//! the scenario before any run ([`check`]), then applied to the run's copy of the scenario
//! ([`apply`]): an FMU start value into `[parameters]`, a setting into `[controller.settings]`, a
//! mismatch factor into the run's factors.

use super::axes::{Axis, AxisKind, SweepError};
use crate::fmu::{VarType, VariableInfo};
use crate::scenario::{ParameterValue, Scenario};
use anyhow::{anyhow, bail, Result};
use std::collections::{BTreeMap, BTreeSet};

/// The FMU type of each swept FMU variable, learned by [`check`].
pub type PlantKinds = BTreeMap<String, VarType>;

/// The FMU start value of a swept number, typed like the FMU variable.
pub fn typed(kind: VarType, name: &str, value: f64) -> Result<ParameterValue> {
    Ok(match kind {
        VarType::Real => ParameterValue::Real(value),
        VarType::Integer if value.fract() == 0.0 => ParameterValue::Integer(value as i64),
        VarType::Boolean if value == 0.0 || value == 1.0 => ParameterValue::Boolean(value == 1.0),
        _ => bail!("{name} is an FMU {kind:?}: {value} does not fit it"),
    })
}

/// The number at dotted `path` of the settings table, if there is one.
fn setting<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut keys = path.split('.');
    let mut value = table.get(keys.next()?)?;
    for key in keys {
        value = value.as_table()?.get(key)?;
    }
    matches!(value, toml::Value::Float(_) | toml::Value::Integer(_)).then_some(value)
}

/// The setting's new value: an integer setting stays an integer (and refuses a fraction).
fn setting_value(old: &toml::Value, path: &str, value: f64) -> Result<toml::Value> {
    match old {
        toml::Value::Integer(_) if value.fract() == 0.0 && value.abs() < 9.0e15 => {
            Ok(toml::Value::Integer(value as i64))
        }
        toml::Value::Integer(_) => {
            bail!("setting {path} is an integer in the scenario: {value} does not fit it")
        }
        _ => Ok(toml::Value::Float(value)),
    }
}

/// Checks every target of `axes` before any run: no target swept twice (nor two axes with one
/// column); each FMU name a variable of the FMU that takes every value of its axis; each setting
/// path a number already written in the scenario's `[controller.settings]` (so that a misspelt
/// path cannot reach the controller as a new key). Returns the FMU types of the swept variables.
pub fn check(axes: &[Axis], scenario: &Scenario, variables: &[VariableInfo]) -> Result<PlantKinds> {
    if axes.is_empty() {
        return Err(SweepError::Empty.into());
    }
    let mut columns = BTreeSet::new();
    let mut targets = BTreeSet::new();
    for a in axes {
        if !columns.insert(a.column()) {
            return Err(SweepError::Duplicate { name: a.column() }.into());
        }
        for t in &a.targets {
            if !targets.insert((t.kind, t.name.clone())) {
                return Err(SweepError::Duplicate {
                    name: format!("{}:{}", t.kind.prefix(), t.name),
                }
                .into());
            }
        }
    }
    let by_name: BTreeMap<&str, &VariableInfo> =
        variables.iter().map(|v| (v.name.as_str(), v)).collect();
    let mut kinds = PlantKinds::new();
    for a in axes {
        for t in &a.targets {
            match t.kind {
                AxisKind::Plant => {
                    let var = by_name.get(t.name.as_str()).ok_or_else(|| {
                        anyhow!("--param {}: the FMU has no variable of that name", t.name)
                    })?;
                    let kind = var.kind.ok_or_else(|| {
                        anyhow!(
                            "--param {}: the FMU's {} cannot be set from a number",
                            t.name,
                            var.fmi_type
                        )
                    })?;
                    for v in a.grid() {
                        typed(kind, &t.name, t.value(v))?;
                    }
                    kinds.insert(t.name.clone(), kind);
                }
                AxisKind::Setting => {
                    let old = setting(&scenario.controller.settings, &t.name).ok_or_else(|| {
                        anyhow!(
                            "--setting {}: the scenario's [controller.settings] has no number at \
                             {0}; a swept setting must be written in the scenario file (with its \
                             base value), so that a misspelt path is caught here",
                            t.name
                        )
                    })?;
                    for v in a.grid() {
                        setting_value(old, &t.name, t.value(v))?;
                    }
                }
                AxisKind::Mismatch => {}
            }
        }
    }
    Ok(kinds)
}

/// Applies one point (`values`, one per axis) to `case`, the run's copy of the scenario; returns
/// the run's mismatch factors (by mismatch name).
pub fn apply(
    case: &mut Scenario,
    axes: &[Axis],
    values: &[f64],
    kinds: &PlantKinds,
) -> Result<BTreeMap<String, f64>> {
    let mut factors = BTreeMap::new();
    for (axis, value) in axes.iter().zip(values) {
        for t in &axis.targets {
            let v = t.value(*value);
            match t.kind {
                AxisKind::Plant => {
                    let kind = kinds
                        .get(&t.name)
                        .ok_or_else(|| anyhow!("{} was not checked", t.name))?;
                    case.parameters
                        .insert(t.name.clone(), typed(*kind, &t.name, v)?);
                }
                AxisKind::Setting => set_setting(&mut case.controller.settings, &t.name, v)?,
                AxisKind::Mismatch => {
                    factors.insert(t.name.clone(), v);
                }
            }
        }
    }
    Ok(factors)
}

fn set_setting(table: &mut toml::Table, path: &str, value: f64) -> Result<()> {
    let (parents, leaf) = path.rsplit_once('.').map_or(("", path), |(p, l)| (p, l));
    let mut at = table;
    for key in parents.split('.').filter(|k| !k.is_empty()) {
        at = at
            .get_mut(key)
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| anyhow!("setting {path}: {key} is not a table"))?;
    }
    let old = at
        .get(leaf)
        .ok_or_else(|| anyhow!("setting {path} is not in the scenario"))?;
    let new = setting_value(old, path, value)?;
    at.insert(leaf.to_string(), new);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario() -> Scenario {
        let text = "[experiment]\nstop = 1.0\nstep = 0.01\n[fmu]\npath = \"x.fmu\"\n\
                    [controller.settings.soft_grasp.motor_limits]\ntau_max = 20.0\nv_max = 40\n\
                    [controller.settings.soft_grasp.absmc]\ntau_max = 20.0\n";
        Scenario::parse(text, Path::new("s.toml")).unwrap()
    }

    fn vars() -> Vec<VariableInfo> {
        ["joint[1].tau_r_max", "joint[2].tau_r_max"]
            .iter()
            .enumerate()
            .map(|(i, n)| VariableInfo {
                name: n.to_string(),
                vr: 83 + i as u32,
                fmi_type: "Real".into(),
                kind: Some(VarType::Real),
                causality: crate::fmu::Causality::Parameter,
                variability: "fixed".into(),
                description: String::new(),
                dimensions: vec![],
                access: None,
            })
            .collect()
    }

    #[test]
    fn a_tied_value_reaches_every_target_with_its_factor() {
        let axes = [
            Axis::parse(
                "T@joint[1].tau_r_max+joint[2].tau_r_max+setting:soft_grasp.motor_limits.tau_max+setting:soft_grasp.absmc.tau_max*0.5=10:30:10",
                AxisKind::Plant,
            )
            .unwrap(),
            Axis::parse("soft_grasp.motor_limits.v_max=20,80", AxisKind::Setting).unwrap(),
        ];
        let s = scenario();
        let kinds = check(&axes, &s, &vars()).unwrap();
        let mut case = s.clone();
        let factors = apply(&mut case, &axes, &[30.0, 80.0], &kinds).unwrap();
        assert!(factors.is_empty());
        assert_eq!(
            case.parameters["joint[2].tau_r_max"],
            ParameterValue::Real(30.0)
        );
        let soft = &case.controller.settings["soft_grasp"];
        assert_eq!(soft["motor_limits"]["tau_max"].as_float(), Some(30.0));
        assert_eq!(soft["absmc"]["tau_max"].as_float(), Some(15.0));
        // v_max was written as an integer: it stays one.
        assert_eq!(soft["motor_limits"]["v_max"].as_integer(), Some(80));
        // The scenario itself is untouched.
        assert_eq!(
            s.controller.settings["soft_grasp"]["motor_limits"]["tau_max"].as_float(),
            Some(20.0)
        );
    }

    #[test]
    fn unknown_targets_and_unfit_values_are_refused_before_any_run() {
        let s = scenario();
        for (spec, kind, needle) in [
            (
                "soft_grasp.motor_limits.tau_mx=1",
                AxisKind::Setting,
                "no number at soft_grasp.motor_limits.tau_mx",
            ),
            (
                "soft_grasp.motor_limits=1",
                AxisKind::Setting,
                "no number at",
            ),
            (
                "soft_grasp.absmc.j_hat=1",
                AxisKind::Setting,
                "must be written in the scenario",
            ),
            (
                "soft_grasp.motor_limits.v_max=20.5",
                AxisKind::Setting,
                "integer",
            ),
            ("joint[3].tau_r_max=1", AxisKind::Plant, "no variable"),
            (
                "joint[1].tau_r_max+joint[1].tau_r_max=1",
                AxisKind::Plant,
                "swept twice",
            ),
        ] {
            let axes = [Axis::parse(spec, kind).unwrap()];
            let err = format!("{:#}", check(&axes, &s, &vars()).unwrap_err());
            assert!(err.contains(needle), "{spec}: {err}");
        }
        let twice = [
            Axis::parse("joint[1].tau_r_max=1", AxisKind::Plant).unwrap(),
            Axis::parse("x@joint[1].tau_r_max+joint[2].tau_r_max=1", AxisKind::Plant).unwrap(),
        ];
        assert!(format!("{:#}", check(&twice, &s, &vars()).unwrap_err()).contains("twice"));
        assert!(check(&[], &s, &vars()).is_err());
    }
}
