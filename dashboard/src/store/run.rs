//! One run id: its cases in the order they opened, and its bad samples; which case a sample or an
//! announcement belongs to.

use super::{Case, ATTACH_US, LIVE_US};
use serde::Serialize;
use serde_json::json;
use std::collections::BTreeMap;
use vsj_protocol::{CaseAnnouncement, CasePhase};

/// Bad samples of a run, by reason.
#[derive(Clone, Debug, Default, Serialize)]
pub struct BadSamples {
    /// bad samples of the run
    pub total: u64,
    /// the count per reason (the wire error code)
    pub by_reason: BTreeMap<&'static str, u64>,
    /// the last one's message
    pub last: Option<String>,
}

impl BadSamples {
    pub(super) fn count(&mut self, reason: &'static str, message: String) {
        self.total += 1;
        *self.by_reason.entry(reason).or_default() += 1;
        self.last = Some(message);
    }
}

/// One run id.
#[derive(Debug)]
pub struct Run {
    /// the run id ({run} of vsj/{run}/...)
    pub id: String,
    pub(super) cases: Vec<Case>,
    first_us: u64,
    pub(super) last_us: u64,
    pub(super) bad: BadSamples,
}

impl Run {
    pub(super) fn new(id: &str, now_us: u64) -> Self {
        Self {
            id: id.to_string(),
            cases: vec![],
            first_us: now_us,
            last_us: now_us,
            bad: BadSamples::default(),
        }
    }

    /// live, finished, failed or idle
    pub fn state(&self, now_us: u64) -> &'static str {
        match self.cases.last() {
            Some(c) if c.ended() => c.phase(),
            _ if now_us.saturating_sub(self.last_us) < LIVE_US => "live",
            _ => "idle",
        }
    }

    pub(super) fn is_live(&self, now_us: u64) -> bool {
        self.state(now_us) == "live"
    }

    /// Display labels: the case's name, numbered when a name repeats ("fixed", "fixed (2)");
    /// "case N" for unannounced cases.
    pub(super) fn labels(&self) -> Vec<String> {
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        self.cases
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let base = c
                    .name()
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("case {}", i + 1));
                let n = seen.entry(base.clone()).or_default();
                *n += 1;
                if *n == 1 {
                    base
                } else {
                    format!("{base} ({n})")
                }
            })
            .collect()
    }

    pub(super) fn summary(&self, now_us: u64) -> serde_json::Value {
        let labels = self.labels();
        json!({
            "id": self.id,
            "state": self.state(now_us),
            "first_us": self.first_us,
            "last_us": self.last_us,
            "bad": self.bad,
            "cases": self.cases.iter().enumerate().map(|(i, c)| c.summary(i, &labels[i])).collect::<Vec<_>>(),
        })
    }

    /// The run as the status lists it: no geometry, states or samples.
    pub(super) fn brief(&self, now_us: u64) -> serde_json::Value {
        let labels = self.labels();
        json!({
            "id": self.id,
            "state": self.state(now_us),
            "last_us": self.last_us,
            "bad": self.bad.total,
            "cases": self.cases.iter().zip(&labels).map(|(c, label)| json!({
                "label": label,
                "name": c.name(),
                "phase": c.phase(),
                "samples": c.telemetry.len(),
                "last_seq": c.telemetry.last_key(),
            })).collect::<Vec<_>>(),
        })
    }

    /// The case a sample of `seq` belongs to, opening one if the sample starts a case.
    ///
    /// The end announcement comes from the orchestrator and the samples from the controller, by
    /// other links: the case's last samples may arrive after its end. A sample that is not a
    /// case's first (`seq > 0`, within the case's steps), or an optimiser sample, that arrives
    /// within 2 s of the end belongs to the ended case.
    pub(super) fn case_for(&mut self, seq: Option<u64>, now_us: u64) -> usize {
        let opens = match (self.cases.last_mut(), seq) {
            (None, _) => true,
            (Some(c), _) if c.ended() => {
                let steps = c.description().map_or(0, |a| a.steps);
                let late = now_us.saturating_sub(c.ended_us) < ATTACH_US
                    && seq.is_none_or(|s| s > 0 && s < steps);
                !late
            }
            (Some(c), Some(0)) if c.seq_high.is_some_and(|h| h > 0) => {
                if c.announced() {
                    c.restarts += 1;
                    false
                } else {
                    true
                }
            }
            _ => false,
        };
        if opens {
            self.cases.push(Case::new(now_us));
        }
        self.cases.len() - 1
    }

    /// The case an announcement belongs to, opening one if needed.
    pub(super) fn case_for_announcement(&mut self, a: &CaseAnnouncement, now_us: u64) -> usize {
        match a.phase {
            CasePhase::Start => {
                let attach = self.cases.last().is_some_and(|c| {
                    !c.announced() && !c.ended() && now_us.saturating_sub(c.opened_us) < ATTACH_US
                });
                if !attach {
                    self.cases.push(Case::new(now_us));
                }
            }
            CasePhase::Finished | CasePhase::Failed => {
                let open = self
                    .cases
                    .iter()
                    .rposition(|c| !c.ended() && c.name().is_none_or(|name| name == a.case));
                match open {
                    Some(i) => return i,
                    None => self.cases.push(Case::new(now_us)),
                }
            }
        }
        self.cases.len() - 1
    }
}
