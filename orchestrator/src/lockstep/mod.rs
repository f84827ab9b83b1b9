//! The lockstep loop of SPEC.md §5: at each communication point read the FMU outputs, send a
//! StepRequest, wait for the reply, set the FMU inputs, doStep.
//!
//! - [`wiring`]: which FMU output fills which state field, and which input each command drives;
//! - [`recovery`]: the failure policy's resume (checkpoint, replay, rollback);
//! - this module: the loop itself, over a [`Lockstep`] that bundles what it needs.
//!
//! On a controller failure the run either aborts (keeping the trajectory so far) or resumes: the FMU
//! is checkpointed every N steps with get/set FMU state, and after a failure the orchestrator waits
//! for a controller, rebuilds the controller's per-run state by replaying the recorded requests from
//! `seq = 0`, rolls the FMU back to its last checkpoint, drops the rows recorded after it, and
//! continues from there. The resumed trajectory is then the uninterrupted one, bit for bit, as long
//! as FMU and controller are deterministic.

pub mod recovery;
pub mod wiring;

pub use recovery::{Recovery, Resume, Supervisor};
pub use wiring::Wiring;

use crate::channel::{ChannelState, Sensor};
use crate::fmu::{Checkpoint, Slave};
use crate::link::Controller;
use crate::record::Trajectory;
use crate::scenario::{OnFailure, Scenario};
use crate::truth::TruthPublisher;
use anyhow::anyhow;
use recovery::{first_difference, Resumer};
use vsj_protocol::{PlantState, StepRequest, VERSION};

/// A controller and the wiring of its messages to the FMU.
#[derive(Clone, Copy)]
pub struct Link<'a> {
    /// the controller, over Zenoh
    pub controller: &'a Controller,
    /// the FMU variables of its state and command fields
    pub wiring: &'a Wiring,
    /// what the controller receives of the FMU outputs (`[sensing]`, [`crate::channel`])
    pub sensor: &'a Sensor,
    /// the channel's state as it is before the first step (the force sensor, the delays, the
    /// rate limit): each run, and each replay of a resume, starts from a copy
    pub channel: &'a ChannelState,
    /// hears each step's true state, before sensing (None with ideal sensing, where the request
    /// is the truth)
    pub truth: Option<&'a TruthPublisher>,
}

impl Link<'_> {
    /// The request of step `k` at time `t`, from the FMU outputs `values` read there, with its
    /// contact flag from `channel`. Recorded rows given in order, to a copy of the channel as it
    /// was at the start, give back the very requests that were sent, which is what the replay
    /// relies on.
    pub fn request(
        &self,
        run_id: &str,
        k: usize,
        t: f64,
        dt: f64,
        values: &[f64],
        channel: &mut ChannelState,
    ) -> StepRequest {
        let mut request = Self::blank_request(run_id, dt);
        // a replay re-sends recorded steps, whose truth went out when they were run
        Link {
            truth: None,
            ..*self
        }
        .fill(&mut request, k, t, values, channel);
        request
    }

    /// A request of run `run_id` with steps of `dt` (s), to be filled.
    fn blank_request(run_id: &str, dt: f64) -> StepRequest {
        StepRequest {
            version: VERSION,
            run: run_id.to_string(),
            seq: 0,
            t: 0.0,
            dt,
            contact: false,
            state: PlantState::default(),
        }
    }

    /// Rewrites `request` for step `k` at time `t` in place, reusing its vectors: as the controller
    /// receives it, sensed, its contact flag from `channel`. The true state goes to `truth` first.
    fn fill(
        &self,
        request: &mut StepRequest,
        k: usize,
        t: f64,
        values: &[f64],
        channel: &mut ChannelState,
    ) {
        self.fill_true(request, k, t, values);
        if let Some(truth) = self.truth {
            truth.publish(request);
        }
        channel.observe(request);
        self.sensor.sense(k, request);
        channel.contact(k, values, request);
    }

    /// [`Link::fill`] with the FMU's values as they are.
    fn fill_true(&self, request: &mut StepRequest, k: usize, t: f64, values: &[f64]) {
        request.seq = k as u64;
        request.t = t;
        request.contact = self.wiring.contact(values);
        self.wiring.fill_state(values, &mut request.state);
    }
}

/// One case's lockstep: the scenario's time grid, the FMU, the controller (if any) and the
/// failure policy.
pub struct Lockstep<'a> {
    /// the scenario (its experiment gives the time grid)
    pub scenario: &'a Scenario,
    /// the `{run}` of the keys
    pub run_id: &'a str,
    /// the FMU, initialized
    pub slave: &'a mut Slave,
    /// the controller; None steps the FMU alone
    pub link: Option<Link<'a>>,
    /// what a controller failure does
    pub recovery: Recovery,
}

/// A run that reached its stop time, or the time at which the FMU asked to end it.
pub struct Finished {
    /// every communication point, and the FMU's end if it asked to end early
    pub trajectory: Trajectory,
    /// the controller failures the run resumed from
    pub resumes: Vec<Resume>,
    /// s: when the FMU asked to end the simulation (FMI 2.0's Discard with `fmi2Terminated`, FMI
    /// 3.0's `terminateSimulation`): the time it reached, which is the last row's. A normal end.
    pub ended_by_fmu: Option<f64>,
}

/// How a run ended when it did not finish.
pub struct Aborted {
    /// the rows up to the failure
    pub trajectory: Trajectory,
    /// why it stopped
    pub error: anyhow::Error,
    /// the resumes that happened before the run gave up
    pub resumes: Vec<Resume>,
}

impl Lockstep<'_> {
    /// Runs the scenario in lockstep; on failure returns the trajectory up to the failure.
    /// `progress` hears the number of steps done; `supervisor` hears about each failure and
    /// resume, and may restart the controller.
    pub fn run(
        self,
        mut progress: impl FnMut(usize),
        supervisor: &mut dyn Supervisor,
    ) -> Result<Finished, Box<Aborted>> {
        let Lockstep {
            scenario,
            run_id,
            slave,
            link,
            recovery,
        } = self;
        let e = &scenario.experiment;
        let steps = scenario.steps();
        let outputs: Vec<String> = slave.outputs().iter().map(|v| v.name.clone()).collect();
        let mut trajectory = Trajectory::new(outputs, link.map(|l| l.wiring.joints()));
        let mut values = vec![0.0; slave.outputs().len()];
        let resuming = recovery.on_failure == OnFailure::Resume && link.is_some();
        let every = recovery.checkpoint_every.max(1);
        let mut checkpoint = Checkpoint::default();
        let mut checkpoint_step = 0;
        // the outputs recorded at the checkpoint, checked after a rollback
        let mut restored: Option<Vec<f64>> = None;
        let mut resumer = link.map(|link| Resumer {
            link,
            recovery,
            run_id,
            start: e.start,
            dt: e.step,
            resumes: vec![],
        });
        let mut delays = link.map(|l| l.channel.clone()).unwrap_or_default();
        let mut request = link.map(|_| Link::blank_request(run_id, e.step));
        macro_rules! abort {
            ($error:expr) => {{
                let error = $error;
                return Err(Box::new(Aborted {
                    trajectory,
                    error,
                    resumes: resumer.map(|r| r.resumes).unwrap_or_default(),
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
            let reply = match (link, request.as_mut()) {
                (Some(link), Some(request)) => {
                    link.fill(request, k, t, &values, &mut delays);
                    match link.controller.step(request, link.wiring.joints()) {
                        Ok(reply) => Some(reply),
                        Err(err) if resuming => {
                            let recovered = resumer
                                .as_mut()
                                .expect("a link has a resumer")
                                .recover(&trajectory, checkpoint_step, err, k, supervisor);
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
                _ => None,
            };
            trajectory.push(t, &values, reply.as_ref());
            let stepped = match (link, reply.as_ref()) {
                (Some(link), Some(reply)) if !delays.is_stateful() => {
                    link.wiring.apply(slave, reply)
                }
                (Some(link), Some(reply)) => match delays.actuate(reply) {
                    Some(command) => link.wiring.apply(slave, &command),
                    None => Ok(()),
                },
                _ => Ok(()),
            }
            .and_then(|_| slave.do_step(t, e.step));
            match stepped {
                Err(error) => abort!(error),
                Ok(None) => {}
                Ok(Some(end)) => {
                    // The FMU ended its own simulation at `end`: its outputs there are the last
                    // row (none is added when it made no progress), and the run ends as a success.
                    if let Err(error) = slave.read_outputs(&mut values) {
                        abort!(error.context(format!(
                            "reading the outputs at t = {end}, where the FMU asked to end the \
                             simulation"
                        )));
                    }
                    if end > t {
                        trajectory.push(end, &values, None);
                    }
                    slave.terminate();
                    progress(steps);
                    return Ok(Finished {
                        trajectory,
                        resumes: resumer.map(|r| r.resumes).unwrap_or_default(),
                        ended_by_fmu: Some(end),
                    });
                }
            }
            k += 1;
            progress(k);
        }
        slave.terminate();
        Ok(Finished {
            trajectory,
            resumes: resumer.map(|r| r.resumes).unwrap_or_default(),
            ended_by_fmu: None,
        })
    }
}
