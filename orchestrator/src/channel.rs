//! The channel between the FMU and the controller: the scenario's `[sensing]` (what the controller
//! receives) and `[actuation]` (what reaches the FMU). Off by default, and then an ideal channel:
//! the request carries the FMU's outputs bit for bit and every command is applied at the next step.
//!
//! - [`Sensor`] (no state, a function of the step and the FMU outputs, so that a resumed run's
//!   replay rebuilds the very requests that were sent):
//!   - Gaussian noise on each state field given a standard deviation, drawn per (seed, step,
//!     field, joint) by a counter-based generator ([`gaussian`]), so that a draw depends on
//!     neither the order of the runs nor how a suite is sharded;
//!   - the contact flag from the FMU's schedule, or from the tip force sensor (`ee.Fx`, `ee.Fy`)
//!     above a threshold.
//! - [`Delays`] (state carried from step to step): the contact flag delayed by whole steps; each
//!   command applied `command_delay_steps` late (the FMU holds its inputs until the first one
//!   arrives); `k_cmd` rate-limited to `k_rate_limit` N m/rad per s from the FMU's own stiffness at
//!   the start (direct mode: the plant ignores `k_cmd` in motor mode).
//!
//! The FMU's outputs, the trajectory and the metrics stay the true values; `cmd.*` in
//! trajectory.csv records what the controller sent, before the actuation delay and limit.

use crate::fmu::Slave;
use crate::scenario::{ContactSource, Scenario};
use anyhow::{bail, Result};
use std::collections::VecDeque;
use vsj_protocol::schema::Access;
use vsj_protocol::{StepReply, StepRequest, STATE_FIELDS};

/// SplitMix64's finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A standard normal draw for the key (seed, step, field, joint): Box-Muller on two uniforms taken
/// from the mixed key. A pure function of its arguments.
pub fn gaussian(seed: u64, step: u64, field: u64, joint: u64) -> f64 {
    let key = mix(mix(mix(mix(seed) ^ step) ^ field) ^ joint);
    let unit = |bits: u64| (bits >> 11) as f64 / (1u64 << 53) as f64;
    let u1 = unit(key) + 0.5 / (1u64 << 53) as f64; // in (0, 1): ln(u1) is finite
    let u2 = unit(mix(key));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The stateless part of the channel: noise and the contact source.
#[derive(Clone, Debug, Default)]
pub struct Sensor {
    seed: u64,
    /// (index in STATE_FIELDS, standard deviation), the zero ones left out
    noise: Vec<(usize, f64)>,
    /// the output indices of ee.Fx and ee.Fy, with contact = "force"
    force: Option<(usize, usize)>,
    /// N
    threshold: f64,
}

impl Sensor {
    /// The sensor of `scenario` for the FMU `slave`; refuses `contact = "force"` on an FMU without
    /// the tip force sensor.
    pub fn new(scenario: &Scenario, slave: &Slave) -> Result<Self> {
        let s = &scenario.sensing;
        let noise = STATE_FIELDS
            .iter()
            .enumerate()
            .filter_map(|(i, f)| Some((i, *s.noise.get(f.wire)?)))
            .filter(|(_, std)| *std > 0.0)
            .collect();
        let force = match s.contact {
            ContactSource::Schedule => None,
            ContactSource::Force => {
                let index = |name: &str| slave.outputs().iter().position(|v| v.name == name);
                match (index("ee.Fx"), index("ee.Fy")) {
                    (Some(x), Some(y)) => Some((x, y)),
                    _ => bail!(
                        "sensing.contact = \"force\" needs the FMU outputs ee.Fx and ee.Fy (the tip \
                         force sensor), and {} has not both",
                        scenario.fmu.path.display()
                    ),
                }
            }
        };
        Ok(Self {
            seed: scenario.experiment.seed,
            noise,
            force,
            threshold: s.force_threshold,
        })
    }

    /// Turns the true request of step `k` (filled from the FMU outputs `values`) into what the
    /// controller receives: the contact from its source, the noise added.
    pub fn sense(&self, k: usize, values: &[f64], request: &mut StepRequest) {
        if let Some((x, y)) = self.force {
            request.contact = values[x].hypot(values[y]) > self.threshold;
        }
        for &(field, std) in &self.noise {
            let draw =
                |joint: usize| std * gaussian(self.seed, k as u64, field as u64, joint as u64);
            match STATE_FIELDS[field].access {
                Access::Scalar { set, .. } => *set(&mut request.state) += draw(0),
                Access::PerJoint { set, .. } => {
                    for (j, v) in set(&mut request.state).iter_mut().enumerate() {
                        *v += draw(j);
                    }
                }
            }
        }
    }
}

/// The stateful part of the channel: the contact and command delays and the stiffness rate limit.
#[derive(Clone, Debug, Default)]
pub struct Delays {
    contact_delay: usize,
    /// the contact flags as sensed, by step
    contacts: Vec<bool>,
    command_delay: usize,
    /// the commands sent and not yet applied
    queue: VecDeque<StepReply>,
    /// N m/rad per s, 0 = off
    k_rate_limit: f64,
    /// s
    dt: f64,
    /// the k_cmd last applied (or the FMU's stiffness at the start), N m/rad
    k_applied: Option<Vec<f64>>,
}

impl Delays {
    /// The delays of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            contact_delay: scenario.sensing.contact_delay_steps as usize,
            command_delay: scenario.actuation.command_delay_steps as usize,
            k_rate_limit: scenario.actuation.k_rate_limit,
            dt: scenario.experiment.step,
            ..Self::default()
        }
    }

    /// Whether the channel carries state from step to step (which a resume could not rebuild).
    pub fn is_stateful(&self) -> bool {
        self.contact_delay > 0 || self.command_delay > 0 || self.k_rate_limit > 0.0
    }

    /// Step `k`'s request, its state true (before [`Sensor::sense`]): the rate limit starts from
    /// the FMU's own stiffness.
    pub fn observe(&mut self, request: &StepRequest) {
        if self.k_rate_limit > 0.0 && self.k_applied.is_none() {
            self.k_applied = Some(request.state.k.clone());
        }
    }

    /// Delays the sensed contact flag of step `k` (`request.contact`) by the contact delay.
    pub fn delay_contact(&mut self, k: usize, request: &mut StepRequest) {
        self.contacts.truncate(k);
        self.contacts.push(request.contact);
        request.contact = k
            .checked_sub(self.contact_delay)
            .is_some_and(|j| self.contacts[j]);
    }

    /// The command to apply at this step, given the one the controller just sent: the one sent
    /// `command_delay_steps` ago (None before the first arrives: the FMU holds its inputs), with
    /// its `k_cmd` rate-limited.
    pub fn actuate(&mut self, reply: &StepReply) -> Option<StepReply> {
        self.queue.push_back(reply.clone());
        if self.queue.len() <= self.command_delay {
            return None;
        }
        let mut command = self.queue.pop_front()?;
        if self.k_rate_limit > 0.0 {
            let step = self.k_rate_limit * self.dt;
            let applied = self.k_applied.get_or_insert_with(|| command.k_cmd.clone());
            for (k, last) in command.k_cmd.iter_mut().zip(applied.iter_mut()) {
                *k = *last + (*k - *last).clamp(-step, step);
                *last = *k;
            }
        }
        Some(command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn the_noise_is_standard_normal_and_a_pure_function_of_its_key() {
        let draws: Vec<f64> = (0..20_000).map(|k| gaussian(7, k, 3, 1)).collect();
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / draws.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.04,
            "{mean} {var}"
        );
        let tails = draws.iter().filter(|x| x.abs() > 1.96).count() as f64 / 20_000.0;
        assert!((tails - 0.05).abs() < 0.01, "{tails}");
        // the same key, the same draw, whatever was drawn before; any other key, another one
        assert_eq!(gaussian(7, 5, 3, 1), draws[5]);
        for other in [
            gaussian(8, 5, 3, 1),
            gaussian(7, 6, 3, 1),
            gaussian(7, 5, 4, 1),
            gaussian(7, 5, 3, 0),
        ] {
            assert_ne!(other, draws[5]);
        }
    }

    fn scenario(extra: &str) -> Scenario {
        let text =
            format!("[experiment]\nstop = 1.0\nstep = 0.01\n[fmu]\npath = \"x.fmu\"\n{extra}");
        Scenario::parse(&text, Path::new("x.toml")).unwrap()
    }

    fn request(contact: bool) -> StepRequest {
        StepRequest {
            version: vsj_protocol::VERSION,
            run: "r".into(),
            seq: 0,
            t: 0.0,
            dt: 0.01,
            contact,
            state: vsj_protocol::PlantState::default(),
        }
    }

    #[test]
    fn a_contact_delay_of_one_shifts_the_flag_by_one_step() {
        let flags = [false, false, true, true, true, false, false];
        for delay in [0usize, 1, 3] {
            let mut delays = Delays::new(&scenario(&format!(
                "[sensing]\ncontact_delay_steps = {delay}\n"
            )));
            let seen: Vec<bool> = flags
                .iter()
                .enumerate()
                .map(|(k, &c)| {
                    let mut r = request(c);
                    delays.delay_contact(k, &mut r);
                    r.contact
                })
                .collect();
            let expected: Vec<bool> = (0..flags.len())
                .map(|k| k >= delay && flags[k - delay])
                .collect();
            assert_eq!(seen, expected, "delay {delay}");
        }
    }

    fn reply(k_cmd: f64, seq: u64) -> StepReply {
        StepReply {
            version: vsj_protocol::VERSION,
            seq,
            tau_d: vec![0.0; 2],
            brake: vec![false; 2],
            tau_r: vec![0.0; 2],
            k_cmd: vec![k_cmd; 2],
            k_desired: vec![k_cmd; 2],
            theta_r_desired: vec![0.0; 2],
            stats: None,
        }
    }

    #[test]
    fn commands_arrive_late_and_the_stiffness_rate_is_bounded() {
        let mut delays = Delays::new(&scenario("[actuation]\ncommand_delay_steps = 2\n"));
        assert!(delays.actuate(&reply(1.0, 0)).is_none());
        assert!(delays.actuate(&reply(2.0, 1)).is_none());
        assert_eq!(delays.actuate(&reply(3.0, 2)).unwrap().seq, 0);
        assert_eq!(delays.actuate(&reply(4.0, 3)).unwrap().seq, 1);

        // 1000 N m/rad per s at 10 ms steps: at most 10 per step, from the FMU's 3000.
        let mut delays = Delays::new(&scenario("[actuation]\nk_rate_limit = 1000.0\n"));
        let mut start = request(false);
        start.state.k = vec![3000.0, 3000.0];
        delays.observe(&start);
        let wanted = [500.0, 500.0, 2990.0, 3000.0, 3000.0, 1000.0];
        let applied: Vec<f64> = wanted
            .iter()
            .map(|&k| delays.actuate(&reply(k, 0)).unwrap().k_cmd[0])
            .collect();
        assert_eq!(applied, [2990.0, 2980.0, 2990.0, 3000.0, 3000.0, 2990.0]);
        // off: every command as sent, at once
        let mut ideal = Delays::new(&scenario(""));
        assert!(!ideal.is_stateful());
        assert_eq!(ideal.actuate(&reply(500.0, 9)).unwrap(), reply(500.0, 9));
    }
}
