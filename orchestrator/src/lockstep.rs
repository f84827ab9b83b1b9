//! The lockstep loop of SPEC.md §5: at each communication point read the FMU outputs, send a
//! StepRequest, wait for the reply, set the FMU inputs, doStep.

use crate::fmu::{Slave, VarType};
use crate::link::Controller;
use crate::record::Trajectory;
use crate::scenario::{Connections, Scenario, STATE_SCALARS, STATE_VECTORS};
use anyhow::{anyhow, Result};
use vsj_protocol::{PlantState, StepReply, StepRequest, VERSION};

/// Where each message field comes from, resolved once against the FMU.
pub struct Wiring {
    joints: usize,
    scalars: Vec<(&'static str, Option<usize>)>,
    vectors: Vec<(&'static str, Vec<Option<usize>>)>,
    contact: Option<usize>,
    /// (field, per-joint input vr)
    reals: Vec<(&'static str, Vec<Option<u32>>)>,
    brake: Vec<Option<u32>>,
}

fn output_slot(slave: &Slave, name: &str) -> Result<usize> {
    slave
        .outputs()
        .iter()
        .position(|v| v.name == name)
        .ok_or_else(|| anyhow!("connection: the FMU has no output {name:?}"))
}

impl Wiring {
    pub fn resolve(slave: &Slave, c: &Connections) -> Result<Self> {
        let n = c.joints;
        let pattern = |field: &str| c.state.get(field).cloned().unwrap_or_default();
        let scalars = STATE_SCALARS
            .iter()
            .map(|(field, _)| {
                Ok((
                    *field,
                    Connections::variable(&pattern(field), 0)
                        .map(|v| output_slot(slave, &v))
                        .transpose()?,
                ))
            })
            .collect::<Result<_>>()?;
        let vectors = STATE_VECTORS
            .iter()
            .map(|field| {
                let slots = (0..n)
                    .map(|i| {
                        Connections::variable(&pattern(field), i)
                            .map(|v| output_slot(slave, &v))
                            .transpose()
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok((*field, slots))
            })
            .collect::<Result<_>>()?;
        let contact = Connections::variable(&c.contact, 0)
            .map(|v| output_slot(slave, &v))
            .transpose()?;
        let input = |field: &str, kind: VarType| -> Result<Vec<Option<u32>>> {
            let p = c.command.get(field).cloned().unwrap_or_default();
            (0..n)
                .map(|i| {
                    Connections::variable(&p, i)
                        .map(|name| {
                            let var = slave.variable(&name).ok_or_else(|| {
                                anyhow!("connection: the FMU has no input {name:?}")
                            })?;
                            if var.kind != kind {
                                return Err(anyhow!(
                                    "connection: {name} is {:?}, {field} needs {kind:?}",
                                    var.kind
                                ));
                            }
                            Ok(var.vr)
                        })
                        .transpose()
                })
                .collect()
        };
        let reals = ["tau_d", "tau_r", "k_cmd"]
            .into_iter()
            .map(|f| Ok((f, input(f, VarType::Real)?)))
            .collect::<Result<_>>()?;
        let brake = input("brake", VarType::Boolean)?;
        Ok(Self {
            joints: n,
            scalars,
            vectors,
            contact,
            reals,
            brake,
        })
    }

    pub fn joints(&self) -> usize {
        self.joints
    }

    /// The PlantState of the output vector `values`.
    pub fn state(&self, values: &[f64]) -> PlantState {
        let mut s = PlantState::zeros(self.joints);
        let get = |slot: &Option<usize>| slot.map_or(0.0, |i| values[i]);
        for (field, slot) in &self.scalars {
            let v = get(slot);
            match *field {
                "base_x" => s.base_x = v,
                "base_y" => s.base_y = v,
                "base_theta" => s.base_theta = v,
                "base_vx" => s.base_vx = v,
                "base_vy" => s.base_vy = v,
                "base_omega" => s.base_omega = v,
                "ee_x" => s.ee_x = v,
                "ee_y" => s.ee_y = v,
                "ee_vx" => s.ee_vx = v,
                "ee_vy" => s.ee_vy = v,
                "momentum_px" => s.momentum_px = v,
                "momentum_py" => s.momentum_py = v,
                "momentum_l" => s.momentum_l = v,
                "energy" => s.energy = v,
                _ => unreachable!("STATE_SCALARS"),
            }
        }
        for (field, slots) in &self.vectors {
            let v: Vec<f64> = slots.iter().map(get).collect();
            match *field {
                "q" => s.q = v,
                "qd" => s.qd = v,
                "theta_d" => s.theta_d = v,
                "theta_d_dot" => s.theta_d_dot = v,
                "theta_r" => s.theta_r = v,
                "theta_r_dot" => s.theta_r_dot = v,
                "k" => s.k = v,
                "deflection" => s.deflection = v,
                "tau_spring" => s.tau_spring = v,
                "tau_R" => s.tau_R = v,
                _ => unreachable!("STATE_VECTORS"),
            }
        }
        s
    }

    pub fn contact(&self, values: &[f64]) -> bool {
        self.contact.is_some_and(|i| values[i] != 0.0)
    }

    /// Applies a command to the FMU.
    pub fn apply(&self, slave: &mut Slave, reply: &StepReply) -> Result<()> {
        let (mut vrs, mut values) = (vec![], vec![]);
        for (field, inputs) in &self.reals {
            let source = match *field {
                "tau_d" => &reply.tau_d,
                "tau_r" => &reply.tau_r,
                _ => &reply.k_cmd,
            };
            for (vr, v) in inputs.iter().zip(source) {
                if let Some(vr) = vr {
                    vrs.push(*vr);
                    values.push(*v);
                }
            }
        }
        slave.set_reals(&vrs, &values)?;
        let (bvrs, bvalues): (Vec<u32>, Vec<bool>) = self
            .brake
            .iter()
            .zip(&reply.brake)
            .filter_map(|(vr, b)| vr.map(|vr| (vr, *b)))
            .unzip();
        slave.set_booleans(&bvrs, &bvalues)
    }
}

/// How a run ended when it did not finish.
pub struct Aborted {
    pub trajectory: Trajectory,
    pub error: anyhow::Error,
}

/// Runs the scenario in lockstep; on failure returns the trajectory up to the failure.
pub fn run(
    scenario: &Scenario,
    run_id: &str,
    slave: &mut Slave,
    wiring: &Wiring,
    controller: Option<&Controller>,
    mut progress: impl FnMut(usize),
) -> Result<Trajectory, Box<Aborted>> {
    let e = &scenario.experiment;
    let steps = scenario.steps();
    let outputs: Vec<String> = slave.outputs().iter().map(|v| v.name.clone()).collect();
    let mut trajectory = Trajectory::new(outputs, controller.is_some().then_some(wiring.joints()));
    let mut values = vec![0.0; slave.outputs().len()];
    for k in 0..=steps {
        let t = e.start + k as f64 * e.step;
        if let Err(error) = slave.read_outputs(&mut values) {
            return Err(Box::new(Aborted { trajectory, error }));
        }
        if k == steps {
            trajectory.push(t, &values, None);
            break;
        }
        let reply = match controller {
            None => None,
            Some(c) => {
                let request = StepRequest {
                    version: VERSION,
                    run: run_id.to_string(),
                    seq: k as u64,
                    t,
                    dt: e.step,
                    contact: wiring.contact(&values),
                    state: wiring.state(&values),
                };
                match c.step(&request, wiring.joints()) {
                    Ok(reply) => Some(reply),
                    Err(err) => {
                        trajectory.push(t, &values, None);
                        return Err(Box::new(Aborted {
                            trajectory,
                            error: err.into(),
                        }));
                    }
                }
            }
        };
        trajectory.push(t, &values, reply.as_ref());
        let stepped = reply
            .as_ref()
            .map_or(Ok(()), |r| wiring.apply(slave, r))
            .and_then(|_| slave.do_step(t, e.step));
        if let Err(error) = stepped {
            return Err(Box::new(Aborted { trajectory, error }));
        }
        progress(k + 1);
    }
    slave.terminate();
    Ok(trajectory)
}
