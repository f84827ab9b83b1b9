//! The FMU's variables: one table (from `variables_table.rs`, held identical to
//! modelDescription.xml by a test) and the mapping of each row onto the physics types.

use vsj_dynamics::plant::{Inputs, Outputs};
use vsj_dynamics::{Params, StiffnessMode};

include!("variables_table.rs");

/// FMI base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Continuous,
    Discrete,
}

/// One row of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    pub name: &'static str,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: Option<&'static str>,
    pub slot: Slot,
}

/// Where a variable's value lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    Param(Param),
    Input(Input),
    Output(Output),
}

/// Parameters; the index is the 0-based joint or link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    BaseM,
    BaseJ,
    BaseL0,
    LinkM(usize),
    LinkJ(usize),
    LinkA(usize),
    LinkB(usize),
    JointN(usize),
    JointJd(usize),
    JointPhid(usize),
    JointJr(usize),
    JointPhir(usize),
    JointTauRMax(usize),
    VsjL,
    VsjKs,
    VsjLead,
    VsjKMin,
    VsjKMax,
    ImpactT0,
    ImpactDuration,
    ImpactFx,
    ImpactFy,
    InitK(usize),
    InitQ(usize),
    InitBaseTheta,
    StiffnessMode,
    SolverMaxStep,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    TauD(usize),
    TauR(usize),
    KCmd(usize),
    Brake(usize),
    FExt(usize),
    TauBase,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    BaseX,
    BaseY,
    BaseTheta,
    BaseVx,
    BaseVy,
    BaseOmega,
    Q(usize),
    Qd(usize),
    ThetaD(usize),
    ThetaDDot(usize),
    ThetaR(usize),
    ThetaRDot(usize),
    K(usize),
    Deflection(usize),
    TauSpring(usize),
    TauR(usize),
    EeX,
    EeY,
    EeVx,
    EeVy,
    /// the tip force sensor: the external force on the tip, N
    EeFx,
    EeFy,
    MomentumPx,
    MomentumPy,
    MomentumL,
    Energy,
    Contact,
}

/// The row of value reference `vr`: the row of that index, or after a gap the one found by a
/// binary search (the table is in value-reference order).
pub fn lookup(vr: u32) -> Option<&'static Variable> {
    VARIABLES
        .get(vr as usize)
        .filter(|v| v.vr == vr)
        .or_else(|| {
            let at = VARIABLES.binary_search_by_key(&vr, |v| v.vr).ok()?;
            Some(&VARIABLES[at])
        })
}

impl Param {
    /// Mutable access to a Real parameter inside `Params`.
    pub fn real_mut(self, p: &mut Params) -> Option<&mut f64> {
        Some(match self {
            Param::BaseM => &mut p.base.m,
            Param::BaseJ => &mut p.base.j,
            Param::BaseL0 => &mut p.base.l0,
            Param::LinkM(i) => &mut p.links[i].m,
            Param::LinkJ(i) => &mut p.links[i].j,
            Param::LinkA(i) => &mut p.links[i].a,
            Param::LinkB(i) => &mut p.links[i].b,
            Param::JointN(i) => &mut p.joints[i].n,
            Param::JointJd(i) => &mut p.joints[i].jd,
            Param::JointPhid(i) => &mut p.joints[i].phid,
            Param::JointJr(i) => &mut p.joints[i].jr,
            Param::JointPhir(i) => &mut p.joints[i].phir,
            Param::JointTauRMax(i) => &mut p.joints[i].tau_r_max,
            Param::VsjL => &mut p.vsj.l,
            Param::VsjKs => &mut p.vsj.ks,
            Param::VsjLead => &mut p.vsj.lead,
            Param::VsjKMin => &mut p.vsj.k_min,
            Param::VsjKMax => &mut p.vsj.k_max,
            Param::ImpactT0 => &mut p.impact.t0,
            Param::ImpactDuration => &mut p.impact.duration,
            Param::ImpactFx => &mut p.impact.fx,
            Param::ImpactFy => &mut p.impact.fy,
            Param::InitK(i) => &mut p.init.k[i],
            Param::InitQ(i) => &mut p.init.q[i],
            Param::InitBaseTheta => &mut p.init.base_theta,
            Param::SolverMaxStep => &mut p.solver.max_step,
            Param::StiffnessMode => return None,
        })
    }

    pub fn real(self, p: &Params) -> Option<f64> {
        let mut copy = p.clone();
        self.real_mut(&mut copy).map(|v| *v)
    }

    pub fn integer(self, p: &Params) -> Option<i32> {
        (self == Param::StiffnessMode).then(|| p.stiffness_mode.code())
    }

    pub fn set_integer(self, p: &mut Params, value: i32) -> Result<(), String> {
        if self != Param::StiffnessMode {
            return Err("is not an Integer".into());
        }
        p.stiffness_mode = StiffnessMode::from_code(value)
            .ok_or_else(|| format!("must be 0 (motor) or 1 (direct), got {value}"))?;
        Ok(())
    }
}

impl Input {
    pub fn real_mut(self, u: &mut Inputs) -> Option<&mut f64> {
        Some(match self {
            Input::TauD(i) => &mut u.tau_d[i],
            Input::TauR(i) => &mut u.tau_r[i],
            Input::KCmd(i) => &mut u.k_cmd[i],
            Input::FExt(i) => &mut u.f_ext[i],
            Input::TauBase => &mut u.tau_base,
            Input::Brake(_) => return None,
        })
    }

    pub fn real(self, u: &Inputs) -> Option<f64> {
        match self {
            Input::TauD(i) => Some(u.tau_d[i]),
            Input::TauR(i) => Some(u.tau_r[i]),
            Input::KCmd(i) => Some(u.k_cmd[i]),
            Input::FExt(i) => Some(u.f_ext[i]),
            Input::TauBase => Some(u.tau_base),
            Input::Brake(_) => None,
        }
    }

    pub fn boolean_mut(self, u: &mut Inputs) -> Option<&mut bool> {
        match self {
            Input::Brake(i) => Some(&mut u.brake[i]),
            _ => None,
        }
    }
}

impl Output {
    pub fn real(self, o: &Outputs) -> Option<f64> {
        Some(match self {
            Output::BaseX => o.base_x,
            Output::BaseY => o.base_y,
            Output::BaseTheta => o.base_theta,
            Output::BaseVx => o.base_vx,
            Output::BaseVy => o.base_vy,
            Output::BaseOmega => o.base_omega,
            Output::Q(i) => o.q[i],
            Output::Qd(i) => o.qd[i],
            Output::ThetaD(i) => o.theta_d[i],
            Output::ThetaDDot(i) => o.theta_d_dot[i],
            Output::ThetaR(i) => o.theta_r[i],
            Output::ThetaRDot(i) => o.theta_r_dot[i],
            Output::K(i) => o.k[i],
            Output::Deflection(i) => o.deflection[i],
            Output::TauSpring(i) => o.tau_spring[i],
            Output::TauR(i) => o.tau_R[i],
            Output::EeX => o.ee_x,
            Output::EeY => o.ee_y,
            Output::EeVx => o.ee_vx,
            Output::EeVy => o.ee_vy,
            Output::EeFx => o.ee_fx,
            Output::EeFy => o.ee_fy,
            Output::MomentumPx => o.momentum_px,
            Output::MomentumPy => o.momentum_py,
            Output::MomentumL => o.momentum_l,
            Output::Energy => o.energy,
            Output::Contact => return None,
        })
    }

    pub fn boolean(self, o: &Outputs) -> Option<bool> {
        (self == Output::Contact).then_some(o.contact)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_increasing_and_found_and_names_unique() {
        let mut names = std::collections::HashSet::new();
        for (i, v) in VARIABLES.iter().enumerate() {
            assert!(v.vr as usize >= i);
            if i > 0 {
                assert!(v.vr > VARIABLES[i - 1].vr, "{} out of order", v.name);
            }
            assert!(names.insert(v.name), "duplicate {}", v.name);
            assert_eq!(lookup(v.vr), Some(v));
        }
        let last = VARIABLES.last().unwrap().vr;
        let gaps = (0..=last).filter(|vr| VARIABLES.iter().all(|v| v.vr != *vr));
        for vr in gaps.chain([last + 1, u32::MAX]) {
            assert_eq!(lookup(vr), None, "{vr}");
        }
    }

    #[test]
    fn every_slot_has_a_value_of_its_kind() {
        let p = Params::default();
        let u = Inputs::start(2);
        let o = Outputs {
            q: vec![0.0; 2],
            qd: vec![0.0; 2],
            theta_d: vec![0.0; 2],
            theta_d_dot: vec![0.0; 2],
            theta_r: vec![0.0; 2],
            theta_r_dot: vec![0.0; 2],
            k: vec![0.0; 2],
            deflection: vec![0.0; 2],
            tau_spring: vec![0.0; 2],
            tau_R: vec![0.0; 2],
            ..Outputs::default()
        };
        for v in VARIABLES {
            let ok = match (v.kind, v.slot) {
                (Kind::Real, Slot::Param(s)) => s.real(&p).is_some(),
                (Kind::Integer, Slot::Param(s)) => s.integer(&p).is_some(),
                (Kind::Real, Slot::Input(s)) => s.real(&u).is_some(),
                (Kind::Boolean, Slot::Input(s)) => s.boolean_mut(&mut u.clone()).is_some(),
                (Kind::Real, Slot::Output(s)) => s.real(&o).is_some(),
                (Kind::Boolean, Slot::Output(s)) => s.boolean(&o).is_some(),
                _ => false,
            };
            assert!(ok, "{} has no {:?} value", v.name, v.kind);
        }
    }
}
