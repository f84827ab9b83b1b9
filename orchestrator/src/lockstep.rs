//! The lockstep loop of SPEC.md §5: at each communication point read the FMU outputs, send a
//! StepRequest, wait for the reply, set the FMU inputs, doStep.
//!
//! On a controller failure the run either aborts (keeping the trajectory so far) or resumes: the FMU
//! is checkpointed every N steps with get/set FMU state, and after a failure the orchestrator waits
//! for a controller, rebuilds the controller's per-run state by replaying the recorded requests from
//! `seq = 0` (checking every replayed reply against the recorded command), rolls the FMU back to
//! its last checkpoint, drops the rows recorded after it, and continues from there. The resumed
//! trajectory is then the uninterrupted one, bit for bit, as long as FMU and controller are
//! deterministic; a replay that differs is an error, never a silent divergence.

use crate::fmu::{Checkpoint, Slave, VarType};
use crate::link::{Controller, LinkError};
use crate::record::{self, Trajectory};
use crate::scenario::{
    Connections, ControllerSection, OnFailure, Scenario, STATE_SCALARS, STATE_VECTORS,
};
use anyhow::{anyhow, Result};
use serde::Serialize;
use std::time::Duration;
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

/// What a controller failure does to a run: the scenario's `[controller]` `on_failure`,
/// `checkpoint_every`, `resume_wait_ms` and `max_resumes`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recovery {
    pub on_failure: OnFailure,
    /// steps between FMU checkpoints (>= 1)
    pub checkpoint_every: usize,
    /// how long to wait for a controller to return after a failure
    pub resume_wait: Duration,
    /// resumes allowed in one run
    pub max_resumes: u32,
}

impl Recovery {
    /// Today's behaviour: the first failure ends the run.
    pub fn abort() -> Self {
        Self {
            on_failure: OnFailure::Abort,
            checkpoint_every: 1,
            resume_wait: Duration::ZERO,
            max_resumes: 0,
        }
    }

    pub fn of(section: &ControllerSection) -> Self {
        Self {
            on_failure: section.on_failure,
            checkpoint_every: usize::try_from(section.checkpoint_every.get()).unwrap_or(usize::MAX),
            resume_wait: Duration::from_millis(section.resume_wait_ms),
            max_resumes: section.max_resumes,
        }
    }
}

/// One resume of a run, for the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Resume {
    /// seq of the request that failed
    pub failed_seq: u64,
    /// s
    pub failed_t: f64,
    /// lost, timeout, refused, bad reply or transport
    pub fault: &'static str,
    pub error: String,
    /// seq the run continued from (the checkpoint); the requests before it were replayed
    pub checkpoint_seq: u64,
}

/// A run that reached its stop time.
pub struct Finished {
    pub trajectory: Trajectory,
    pub resumes: Vec<Resume>,
}

/// How a run ended when it did not finish.
pub struct Aborted {
    pub trajectory: Trajectory,
    pub error: anyhow::Error,
    /// the resumes that happened before the run gave up
    pub resumes: Vec<Resume>,
}

/// The request of step `k` at time `t`, from the FMU outputs `values` read there. A recorded row
/// gives back the very request that was sent, which is what the replay relies on.
fn request_of(
    run_id: &str,
    k: usize,
    t: f64,
    dt: f64,
    wiring: &Wiring,
    values: &[f64],
) -> StepRequest {
    StepRequest {
        version: VERSION,
        run: run_id.to_string(),
        seq: k as u64,
        t,
        dt,
        contact: wiring.contact(values),
        state: wiring.state(values),
    }
}

/// The first entry where `a` and `b` differ bitwise.
fn first_difference(a: &[f64], b: &[f64]) -> Option<usize> {
    (0..a.len().max(b.len()))
        .find(|&i| a.get(i).map(|x| x.to_bits()) != b.get(i).map(|x| x.to_bits()))
}

/// Why a replay stopped.
enum ReplayError {
    /// the link failed again during the replay, at this step
    Link(LinkError, usize),
    /// the controller answered differently: resuming cannot be exact
    Diverged(anyhow::Error),
}

/// Re-sends the recorded requests of steps `0..upto` (the first, `seq = 0`, resets the controller's
/// run) and checks each reply against the recorded command.
fn replay(
    controller: &Controller,
    run_id: &str,
    dt: f64,
    wiring: &Wiring,
    trajectory: &Trajectory,
    upto: usize,
) -> Result<(), ReplayError> {
    for (k, row) in trajectory.rows[..upto].iter().enumerate() {
        let request = request_of(run_id, k, row.time, dt, wiring, &row.outputs);
        let reply = controller
            .step(&request, wiring.joints())
            .map_err(|e| ReplayError::Link(e, k))?;
        let recorded = row.command.as_deref().unwrap_or_default();
        let replayed = record::command_of(&reply);
        if let Some(i) = first_difference(recorded, &replayed) {
            let column = trajectory
                .command_columns()
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("command entry {i}"));
            return Err(ReplayError::Diverged(anyhow!(
                "resuming cannot be exact: the controller is not deterministic. Replaying the \
                 recorded request seq {k} (t = {}) gave {column} = {} where the run had {}",
                row.time,
                replayed.get(i).map_or("nothing".into(), |v| v.to_string()),
                recorded.get(i).map_or("nothing".into(), |v| v.to_string()),
            )));
        }
    }
    Ok(())
}

/// Refusal codes (SPEC §3) caused by the request itself: the same request would be refused again.
const REPEATABLE_REFUSALS: [&str; 5] = ["decode", "version", "run", "length", "non_finite"];

/// What the master around the loop does on controller failures.
///
/// Any `FnMut(&str)` is a supervisor that only listens; a master that started the controller
/// itself also restarts it in [`Supervisor::revive`].
pub trait Supervisor {
    /// hears about each failure and resume, one line each
    fn notify(&mut self, message: &str);
    /// Called after each controller failure under `resume`, before waiting for a controller to
    /// return. Returns what it did, if anything (for the log); an error ends the run.
    fn revive(&mut self, _failure: &LinkError) -> Result<Option<String>> {
        Ok(None)
    }
}

impl<F: FnMut(&str)> Supervisor for F {
    fn notify(&mut self, message: &str) {
        self(message)
    }
}

/// The resume loop after `failure` at step `failed`: wait for a controller, replay up to the
/// checkpoint; a failure during the replay is another resume. Returns when the controller's run is
/// rebuilt up to `checkpoint_step`, or with the error that ends the run.
#[allow(clippy::too_many_arguments)]
fn recover(
    controller: &Controller,
    recovery: &Recovery,
    run_id: &str,
    (start, dt): (f64, f64),
    wiring: &Wiring,
    trajectory: &Trajectory,
    checkpoint_step: usize,
    mut failure: LinkError,
    mut failed: usize,
    resumes: &mut Vec<Resume>,
    supervisor: &mut dyn Supervisor,
) -> Result<()> {
    // the loop's own formula, so that the times reported are the requests' times
    let time_of = |k: usize| start + k as f64 * dt;
    loop {
        let failed_t = time_of(failed);
        // A request the controller refuses for what it holds would be refused again after a
        // replay: only a lost controller, a late or bad reply, or an out-of-sequence run can resume.
        if let LinkError::Refused { code, .. } = &failure {
            if REPEATABLE_REFUSALS.contains(&code.as_str()) {
                return Err(anyhow!(
                    "the controller refused the request at seq {failed} with {code:?}, which a replay \
                     would repeat, so the run cannot resume: {failure}"
                ));
            }
        }
        if resumes.len() as u32 >= recovery.max_resumes {
            return Err(anyhow!(
                "giving up after {} resume(s) (max_resumes = {}): the controller failed{} at seq \
                 {failed} ({}): {failure}",
                resumes.len(),
                recovery.max_resumes,
                if resumes.is_empty() { "" } else { " again" },
                failure.kind()
            ));
        }
        supervisor.notify(&format!(
            "controller failure at seq {failed}, t = {failed_t} ({}): {failure}; resume {} of at \
             most {}: waiting up to {} ms for a controller",
            failure.kind(),
            resumes.len() + 1,
            recovery.max_resumes,
            recovery.resume_wait.as_millis()
        ));
        match supervisor.revive(&failure) {
            Ok(Some(done)) => {
                supervisor.notify(&done);
                controller.expect_new_controller();
            }
            Ok(None) => {}
            Err(e) => {
                return Err(e.context(format!(
                    "restarting the controller after it failed at seq {failed} ({})",
                    failure.kind()
                )))
            }
        }
        if let Err(e) = controller.wait_for_return(recovery.resume_wait) {
            return Err(anyhow!(
                "{e}, after the controller failed at seq {failed} ({}): {failure}",
                failure.kind()
            ));
        }
        resumes.push(Resume {
            failed_seq: failed as u64,
            failed_t,
            fault: failure.kind(),
            error: failure.to_string(),
            checkpoint_seq: checkpoint_step as u64,
        });
        match replay(controller, run_id, dt, wiring, trajectory, checkpoint_step) {
            Ok(()) => {
                supervisor.notify(&format!(
                    "resumed from the checkpoint at seq {checkpoint_step}, t = {}, after \
                     replaying {checkpoint_step} request(s)",
                    time_of(checkpoint_step)
                ));
                return Ok(());
            }
            Err(ReplayError::Link(e, k)) => {
                failure = e;
                failed = k;
            }
            Err(ReplayError::Diverged(e)) => return Err(e),
        }
    }
}

/// Runs the scenario in lockstep; on failure returns the trajectory up to the failure.
pub fn run(
    scenario: &Scenario,
    run_id: &str,
    slave: &mut Slave,
    wiring: &Wiring,
    controller: Option<&Controller>,
    progress: impl FnMut(usize),
) -> Result<Trajectory, Box<Aborted>> {
    run_with(
        scenario,
        run_id,
        slave,
        wiring,
        controller,
        &Recovery::abort(),
        progress,
        &mut |_: &str| {},
    )
    .map(|finished| finished.trajectory)
}

/// [`run`] with a failure policy. `supervisor` hears about each failure and resume, and may
/// restart the controller.
#[allow(clippy::too_many_arguments)]
pub fn run_with(
    scenario: &Scenario,
    run_id: &str,
    slave: &mut Slave,
    wiring: &Wiring,
    controller: Option<&Controller>,
    recovery: &Recovery,
    mut progress: impl FnMut(usize),
    supervisor: &mut dyn Supervisor,
) -> Result<Finished, Box<Aborted>> {
    let e = &scenario.experiment;
    let steps = scenario.steps();
    let outputs: Vec<String> = slave.outputs().iter().map(|v| v.name.clone()).collect();
    let mut trajectory = Trajectory::new(outputs, controller.is_some().then_some(wiring.joints()));
    let mut values = vec![0.0; slave.outputs().len()];
    let resuming = recovery.on_failure == OnFailure::Resume && controller.is_some();
    let every = recovery.checkpoint_every.max(1);
    let mut checkpoint = Checkpoint::default();
    let mut checkpoint_step = 0;
    // the outputs recorded at the checkpoint, checked after a rollback
    let mut restored: Option<Vec<f64>> = None;
    let mut resumes = vec![];
    macro_rules! abort {
        ($error:expr) => {{
            let error = $error;
            return Err(Box::new(Aborted {
                trajectory,
                error,
                resumes,
            }));
        }};
    }
    let mut k = 0;
    while k <= steps {
        let t = e.start + k as f64 * e.step;
        if let Err(error) = slave.read_outputs(&mut values) {
            abort!(error);
        }
        if let Some(expected) = restored.take() {
            if let Some(i) = first_difference(&expected, &values) {
                abort!(anyhow!(
                    "rolling the FMU back to its checkpoint at t = {t} did not restore its \
                     outputs exactly ({}: {} recorded, {} after fmi2SetFMUstate), so the run \
                     cannot resume exactly",
                    trajectory.outputs[i],
                    expected[i],
                    values[i]
                ));
            }
        }
        if resuming && k % every == 0 && k < steps {
            if let Err(error) = slave.save_state(&mut checkpoint) {
                abort!(error);
            }
            checkpoint_step = k;
        }
        if k == steps {
            trajectory.push(t, &values, None);
            break;
        }
        let reply = match controller {
            None => None,
            Some(c) => {
                let request = request_of(run_id, k, t, e.step, wiring, &values);
                match c.step(&request, wiring.joints()) {
                    Ok(reply) => Some(reply),
                    Err(err) if resuming => {
                        let recovered = recover(
                            c,
                            recovery,
                            run_id,
                            (e.start, e.step),
                            wiring,
                            &trajectory,
                            checkpoint_step,
                            err,
                            k,
                            &mut resumes,
                            supervisor,
                        );
                        if let Err(error) = recovered {
                            trajectory.push(t, &values, None);
                            abort!(error);
                        }
                        if let Err(error) = slave.restore_state(&checkpoint) {
                            abort!(error);
                        }
                        restored = Some(match trajectory.rows.get(checkpoint_step) {
                            Some(row) => row.outputs.clone(),
                            None => values.clone(),
                        });
                        trajectory.rows.truncate(checkpoint_step);
                        k = checkpoint_step;
                        progress(k);
                        continue;
                    }
                    Err(err) => {
                        trajectory.push(t, &values, None);
                        abort!(anyhow!(
                            "{err} (on_failure = \"abort\"; \"resume\" would continue from an \
                             FMU checkpoint)"
                        ));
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
            abort!(error);
        }
        k += 1;
        progress(k);
    }
    slave.terminate();
    Ok(Finished {
        trajectory,
        resumes,
    })
}
