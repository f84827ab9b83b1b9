//! The FMU's parameter names on [`Params`]: `base.m`, `link[2].J`, `joint[1].N`, `vsj.ks`,
//! `impact.Fx`, `init.q[1]`, `stiffness_mode`, `solver.max_step`, ... (SPEC.md §2; the names of
//! modelDescription.xml, whose every parameter a test maps and round-trips). The orchestrator and the
//! controller use them to give a controller the plant's parameters and a model mismatch by name.

use thiserror::Error;

use crate::params::{Params, StiffnessMode};

/// Why a parameter name or value was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum NameError {
    /// No parameter of that name (for this number of links).
    #[error(
        "no plant parameter {0:?} (names as the FMU's: base.m, link[i].J, joint[i].N, vsj.ks, ...)"
    )]
    Unknown(String),
    /// `stiffness_mode` takes 0 (motor) or 1 (direct).
    #[error("stiffness_mode must be 0 (motor) or 1 (direct), got {0}")]
    Mode(f64),
}

/// The physical parameters (masses, inertias, lengths, motors, stiffness map): the names that start
/// with `base.`, `link[`, `joint[` or `vsj.`, but for the adjustment motor's torque limit
/// `joint[i].tau_r_max` (a saturation the FMU applies to its input, not part of the dynamics a
/// controller's model predicts; off by default). The others set the scenario (impact, initial
/// state), the mode or the integrator.
pub fn is_physical(name: &str) -> bool {
    ["base.", "link[", "joint[", "vsj."]
        .iter()
        .any(|prefix| name.starts_with(prefix))
        && !name.ends_with(".tau_r_max")
}

/// `prefix[i].rest` with a 1-based `i` within `1..=n`, as `(i - 1, rest)`.
fn indexed<'a>(name: &'a str, prefix: &str, n: usize) -> Option<(usize, &'a str)> {
    let tail = name.strip_prefix(prefix)?.strip_prefix('[')?;
    let (index, rest) = tail.split_once(']')?;
    let i: usize = index.parse().ok()?;
    let canonical = !index.starts_with('0') && !index.starts_with('+');
    ((1..=n).contains(&i) && canonical).then(|| (i - 1, rest))
}

impl Params {
    /// The Real parameter `name`, mutably (None for `stiffness_mode` and unknown names).
    fn real_slot(&mut self, name: &str) -> Option<&mut f64> {
        let n = self.links.len();
        Some(match name {
            "base.m" => &mut self.base.m,
            "base.J" => &mut self.base.j,
            "base.l0" => &mut self.base.l0,
            "vsj.L" => &mut self.vsj.l,
            "vsj.ks" => &mut self.vsj.ks,
            "vsj.lead" => &mut self.vsj.lead,
            "vsj.k_min" => &mut self.vsj.k_min,
            "vsj.k_max" => &mut self.vsj.k_max,
            "impact.t0" => &mut self.impact.t0,
            "impact.duration" => &mut self.impact.duration,
            "impact.Fx" => &mut self.impact.fx,
            "impact.Fy" => &mut self.impact.fy,
            "init.base_theta" => &mut self.init.base_theta,
            "solver.max_step" => &mut self.solver.max_step,
            _ => {
                if let Some((i, rest)) = indexed(name, "link", n) {
                    let link = &mut self.links[i];
                    match rest {
                        ".m" => &mut link.m,
                        ".J" => &mut link.j,
                        ".a" => &mut link.a,
                        ".b" => &mut link.b,
                        _ => return None,
                    }
                } else if let Some((i, rest)) = indexed(name, "joint", self.joints.len()) {
                    let joint = &mut self.joints[i];
                    match rest {
                        ".N" => &mut joint.n,
                        ".Jd" => &mut joint.jd,
                        ".phid" => &mut joint.phid,
                        ".Jr" => &mut joint.jr,
                        ".phir" => &mut joint.phir,
                        ".tau_r_max" => &mut joint.tau_r_max,
                        _ => return None,
                    }
                } else if let Some((i, "")) = indexed(name, "init.k", self.init.k.len()) {
                    &mut self.init.k[i]
                } else if let Some((i, "")) = indexed(name, "init.q", self.init.q.len()) {
                    &mut self.init.q[i]
                } else {
                    return None;
                }
            }
        })
    }

    /// The value of the FMU parameter `name` (`stiffness_mode` as its code, 0 or 1).
    pub fn get(&self, name: &str) -> Result<f64, NameError> {
        if name == "stiffness_mode" {
            return Ok(f64::from(self.stiffness_mode.code()));
        }
        let mut copy = self.clone();
        copy.real_slot(name)
            .map(|v| *v)
            .ok_or_else(|| NameError::Unknown(name.into()))
    }

    /// Sets the FMU parameter `name`; the value is not range-checked here ([`Params::validate`] is).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), NameError> {
        if name == "stiffness_mode" {
            let code = (value.fract() == 0.0 && value.abs() <= 1.0).then_some(value as i32);
            self.stiffness_mode = code
                .and_then(StiffnessMode::from_code)
                .ok_or(NameError::Mode(value))?;
            return Ok(());
        }
        *self
            .real_slot(name)
            .ok_or_else(|| NameError::Unknown(name.into()))? = value;
        Ok(())
    }

    /// Every parameter name of these parameters, in the FMU's order.
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = vec!["base.m".into(), "base.J".into(), "base.l0".into()];
        for i in 1..=self.links.len() {
            names.extend(["m", "J", "a", "b"].map(|f| format!("link[{i}].{f}")));
        }
        for i in 1..=self.joints.len() {
            names.extend(["N", "Jd", "phid", "Jr", "phir"].map(|f| format!("joint[{i}].{f}")));
        }
        names.extend(["vsj.L", "vsj.ks", "vsj.lead", "vsj.k_min", "vsj.k_max"].map(String::from));
        names.extend(["impact.t0", "impact.duration", "impact.Fx", "impact.Fy"].map(String::from));
        names.extend((1..=self.init.k.len()).map(|i| format!("init.k[{i}]")));
        names.extend((1..=self.init.q.len()).map(|i| format!("init.q[{i}]")));
        names.extend(["init.base_theta", "stiffness_mode", "solver.max_step"].map(String::from));
        // Added after the others (value references 83-84), so the older references keep their order.
        names.extend((1..=self.joints.len()).map(|i| format!("joint[{i}].tau_r_max")));
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parameter names of modelDescription.xml, read with a plain scan (no FMI code here).
    fn fmu_parameter_names() -> Vec<String> {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../modelDescription/modelDescription.xml"
        );
        let text = std::fs::read_to_string(path).unwrap();
        text.split("<ScalarVariable")
            .skip(1)
            .filter(|v| v.contains("causality=\"parameter\""))
            .map(|v| {
                let start = v.find("name=\"").unwrap() + 6;
                v[start..start + v[start..].find('"').unwrap()].to_string()
            })
            .collect()
    }

    #[test]
    fn every_fmu_parameter_maps_and_round_trips() {
        let names = fmu_parameter_names();
        assert!(names.len() > 30, "{names:?}");
        let reference = Params::default();
        assert_eq!(reference.names(), names, "Params::names is the FMU's list");
        for (j, name) in names.iter().enumerate() {
            let mut p = reference.clone();
            let before = p.get(name).unwrap_or_else(|e| panic!("{e}"));
            let value = if name == "stiffness_mode" {
                1.0 - before
            } else {
                before * 1.5 + 0.25 + j as f64
            };
            p.set(name, value).unwrap();
            assert_eq!(p.get(name).unwrap(), value, "{name}");
            assert_ne!(p, reference, "{name} changes the parameters");
            // ...and nothing else.
            for other in names.iter().filter(|o| *o != name) {
                assert_eq!(p.get(other), reference.get(other), "{name} moved {other}");
            }
        }
    }

    #[test]
    fn bad_names_and_modes_are_refused() {
        let mut p = Params::default();
        for bad in [
            "link[3].m",
            "link[0].m",
            "link[01].m",
            "link[1].x",
            "link.m",
            "joint[1]",
            "vsj.K",
            "init.k[3]",
            "",
            "base.m ",
        ] {
            assert_eq!(p.get(bad), Err(NameError::Unknown(bad.into())), "{bad}");
            assert!(p.set(bad, 1.0).is_err(), "{bad}");
        }
        assert_eq!(p.set("stiffness_mode", 2.0), Err(NameError::Mode(2.0)));
        assert_eq!(p.set("stiffness_mode", 0.5), Err(NameError::Mode(0.5)));
        assert_eq!(p, Params::default(), "a refusal changes nothing");
        assert!(is_physical("vsj.ks") && is_physical("link[2].J") && is_physical("joint[1].N"));
        assert!(!is_physical("impact.Fx") && !is_physical("init.q[1]"));
    }
}
