//! The FMU's variables: one table (from `variables_table.rs`, held identical to
//! modelDescription.xml by a test) and the mapping of each row onto the physics types.

use vsj_dynamics::plant::{Inputs, Outputs};
use vsj_dynamics::{Params, StiffnessMode};

include!("variables_table.rs");

/// FMI base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// fmi2Real (f64)
    Real,
    /// fmi2Integer (i32)
    Integer,
    /// fmi2Boolean
    Boolean,
}

/// A variable's `causality`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// set by the master before initialization ends
    Parameter,
    /// set by the master between steps
    Input,
    /// calculated by the plant
    Output,
}

/// A variable's `variability`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// never changes after initialization (every parameter)
    Fixed,
    /// changes at any time (the Real inputs and outputs)
    Continuous,
    /// changes only at communication points (the Boolean inputs and outputs)
    Discrete,
}

/// One row of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    /// its name in modelDescription.xml
    pub name: &'static str,
    /// its value reference
    pub vr: u32,
    /// its FMI base type
    pub kind: Kind,
    /// who sets it
    pub causality: Causality,
    /// when it may change
    pub variability: Variability,
    /// its unit in modelDescription.xml (`None`: dimensionless, Integer or Boolean)
    pub unit: Option<&'static str>,
    /// where its value lives
    pub slot: Slot,
}

/// Where a variable's value lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// a field of [`Params`]
    Param(Param),
    /// a field of [`Inputs`]
    Input(Input),
    /// a field of [`Outputs`]
    Output(Output),
}

/// Parameters; the index is the 0-based joint or link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// `base.m`: base mass, kg
    BaseM,
    /// `base.J`: base moment of inertia about its centre of mass, kg.m2
    BaseJ,
    /// `base.l0`: distance from the base centre of mass to joint 1 along the base x axis, m
    BaseL0,
    /// `link[i].m`: mass of link i, kg
    LinkM(usize),
    /// `link[i].J`: moment of inertia of link i about its centre of mass, kg.m2
    LinkJ(usize),
    /// `link[i].a`: joint i to the centre of mass of link i, m
    LinkA(usize),
    /// `link[i].b`: centre of mass of link i to the next joint (or the tip), m
    LinkB(usize),
    /// `joint[i].N`: main-motor reduction ratio of joint i (dimensionless)
    JointN(usize),
    /// `joint[i].Jd`: main-motor rotor inertia of joint i, kg.m2
    JointJd(usize),
    /// `joint[i].phid`: main-motor viscous damping of joint i, N.m.s/rad
    JointPhid(usize),
    /// `joint[i].Jr`: adjustment-motor rotor inertia of joint i, kg.m2
    JointJr(usize),
    /// `joint[i].phir`: adjustment-motor viscous damping of joint i, N.m.s/rad
    JointPhir(usize),
    /// `joint[i].tau_r_max`: adjustment-motor peak torque of joint i, at which `tau_r[i]` is
    /// saturated, N.m
    JointTauRMax(usize),
    /// `vsj.L`: lever length of the stiffness mechanism, m
    VsjL,
    /// `vsj.ks`: spring stiffness at the lever end, N/m
    VsjKs,
    /// `vsj.lead`: lead of the ball screw that moves the lever pivot, m/rev
    VsjLead,
    /// `vsj.k_min`: lower stiffness stop (at `theta_r = 0`), N.m/rad
    VsjKMin,
    /// `vsj.k_max`: upper stiffness stop, N.m/rad
    VsjKMax,
    /// `impact.t0`: start time of the scheduled impact, s
    ImpactT0,
    /// `impact.duration`: duration of the scheduled impact, s
    ImpactDuration,
    /// `impact.Fx`: impact force at the tip, inertial x, N
    ImpactFx,
    /// `impact.Fy`: impact force at the tip, inertial y, N
    ImpactFy,
    /// `init.k[i]`: initial stiffness of joint i, N.m/rad
    InitK(usize),
    /// `init.q[i]`: initial angle of joint i, rad
    InitQ(usize),
    /// `init.base_theta`: initial base angle, rad
    InitBaseTheta,
    /// `stiffness_mode` (Integer): 0 = motor (`k` follows `theta_r`), 1 = direct (`k` is the
    /// clamped `k_cmd`)
    StiffnessMode,
    /// `solver.max_step`: largest integrator substep inside a communication step, s
    SolverMaxStep,
}

/// Inputs; the index is the 0-based joint (or, for `F_ext`, the axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    /// `tau_d[i]`: main-motor torque of joint i, N.m
    TauD(usize),
    /// `tau_r[i]`: adjustment-motor torque of joint i, N.m
    TauR(usize),
    /// `k_cmd[i]`: commanded stiffness of joint i (direct mode), N.m/rad
    KCmd(usize),
    /// `brake[i]` (Boolean): main-motor brake of joint i
    Brake(usize),
    /// `F_ext[1]`, `F_ext[2]`: external force at the tip, inertial x (index 0) and y (index 1),
    /// added to the impact, N
    FExt(usize),
    /// `tau_base`: torque on the base (reaction wheels), N.m
    TauBase,
}

/// Outputs; the index is the 0-based joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// `base.x`: base centre of mass x, inertial, m
    BaseX,
    /// `base.y`: base centre of mass y, inertial, m
    BaseY,
    /// `base.theta`: base angle, absolute, rad
    BaseTheta,
    /// `base.vx`: base centre-of-mass velocity x, inertial, m/s
    BaseVx,
    /// `base.vy`: base centre-of-mass velocity y, inertial, m/s
    BaseVy,
    /// `base.omega`: base angular velocity, rad/s
    BaseOmega,
    /// `q[i]`: link-side angle of joint i, rad
    Q(usize),
    /// `qd[i]`: link-side rate of joint i, rad/s
    Qd(usize),
    /// `theta_d[i]`: main-motor rotor angle of joint i, rad
    ThetaD(usize),
    /// `theta_d_dot[i]`: main-motor rotor rate of joint i, rad/s
    ThetaDDot(usize),
    /// `theta_r[i]`: adjustment-motor angle of joint i (0 at `k_min`), rad
    ThetaR(usize),
    /// `theta_r_dot[i]`: adjustment-motor rate of joint i, rad/s
    ThetaRDot(usize),
    /// `k[i]`: stiffness of joint i, N.m/rad
    K(usize),
    /// `deflection[i]`: spring deflection `q - theta_d/N` of joint i, rad
    Deflection(usize),
    /// `tau_spring[i]`: spring torque `-k (q - theta_d/N)` on link i, N.m
    TauSpring(usize),
    /// `tau_R[i]`: resistance torque on adjustment motor i, N.m
    TauR(usize),
    /// `ee.x`: end-effector tip x, inertial, m
    EeX,
    /// `ee.y`: end-effector tip y, inertial, m
    EeY,
    /// `ee.vx`: end-effector tip velocity x, inertial, m/s
    EeVx,
    /// `ee.vy`: end-effector tip velocity y, inertial, m/s
    EeVy,
    /// `ee.Fx`: the tip force sensor (the external force on the tip), inertial x, N
    EeFx,
    /// `ee.Fy`: the tip force sensor (the external force on the tip), inertial y, N
    EeFy,
    /// `momentum.Px`: linear momentum x of the bodies, N.s
    MomentumPx,
    /// `momentum.Py`: linear momentum y of the bodies, N.s
    MomentumPy,
    /// `momentum.L`: angular momentum of the bodies about the system centre of mass (rotor spin
    /// excluded), N.m.s
    MomentumL,
    /// `energy`: total mechanical energy (bodies, rotor spin and springs), J
    Energy,
    /// `contact` (Boolean): true while the scheduled impact force acts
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

    /// The value of a Real parameter in `p` (`None` for the Integer one).
    pub fn real(self, p: &Params) -> Option<f64> {
        let mut copy = p.clone();
        self.real_mut(&mut copy).map(|v| *v)
    }

    /// The value of the Integer parameter (`stiffness_mode`) in `p`; `None` for the Real ones.
    pub fn integer(self, p: &Params) -> Option<i32> {
        (self == Param::StiffnessMode).then(|| p.stiffness_mode.code())
    }

    /// Sets the Integer parameter (`stiffness_mode`) in `p`, refusing a code it does not know.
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
    /// Mutable access to a Real input inside `Inputs` (`None` for the Boolean ones).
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

    /// The value of a Real input in `u` (`None` for the Boolean ones).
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

    /// Mutable access to a Boolean input (`brake[i]`) inside `Inputs`; `None` for the Real ones.
    pub fn boolean_mut(self, u: &mut Inputs) -> Option<&mut bool> {
        match self {
            Input::Brake(i) => Some(&mut u.brake[i]),
            _ => None,
        }
    }
}

impl Output {
    /// The value of a Real output in `o` (`None` for `contact`).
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

    /// The value of the Boolean output (`contact`) in `o`; `None` for the Real ones.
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
