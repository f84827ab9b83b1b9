//! Key expressions under `vsj/{run}`.

/// Every run's step queryable, for a controller that serves many runs.
pub const STEP_ALL_RUNS: &str = "vsj/*/controller/step";

/// The status queryable of every controller-svc: JSON with its active runs, pending settings and
/// counters. `@service` is a verbatim chunk: no `vsj/*/...` expression matches it, and no run id can
/// be it (see [`validate_run`]).
pub const SERVICE_STATUS: &str = "vsj/@service/status";

/// The default run id.
pub const DEFAULT_RUN: &str = "default";

/// Checks that `run` is one non-empty key-expression chunk without wildcards or separators.
pub fn validate_run(run: &str) -> Result<(), String> {
    if run.is_empty() {
        return Err("run id must not be empty".into());
    }
    if run.starts_with('@') {
        return Err(format!(
            "run id {run:?} starts with '@', which makes a verbatim chunk that vsj/*/... keys do not match"
        ));
    }
    if let Some(c) = run
        .chars()
        .find(|c| matches!(c, '/' | '*' | '$' | '?' | '#') || c.is_whitespace() || c.is_control())
    {
        return Err(format!(
            "run id {run:?} contains {c:?}, which a key-expression chunk cannot hold"
        ));
    }
    Ok(())
}

pub fn step(run: &str) -> String {
    format!("vsj/{run}/controller/step")
}

pub fn alive(run: &str) -> String {
    format!("vsj/{run}/controller/alive")
}

/// The liveliness token an orchestrator holds while its run goes on (additive to SPEC §3): when it
/// goes away, the controller frees the run's state.
pub fn orchestrator_alive(run: &str) -> String {
    format!("vsj/{run}/orchestrator/alive")
}

/// The orchestrator's announcement of each case's start and end (additive to SPEC §3):
/// a [`crate::CaseAnnouncement`].
pub fn case(run: &str) -> String {
    format!("vsj/{run}/orchestrator/case")
}

/// Every run's case announcements, for a viewer of all runs.
pub const CASE_ALL_RUNS: &str = "vsj/*/orchestrator/case";
/// Every run's stiffness samples.
pub const STIFFNESS_ALL_RUNS: &str = "vsj/*/stiffness";
/// Every run's telemetry.
pub const TELEMETRY_ALL_RUNS: &str = "vsj/*/telemetry";
/// Every run's optimiser samples.
pub const OPTIMIZER_ALL_RUNS: &str = "vsj/*/optimizer";

pub fn stiffness(run: &str) -> String {
    format!("vsj/{run}/stiffness")
}

pub fn telemetry(run: &str) -> String {
    format!("vsj/{run}/telemetry")
}

pub fn optimizer(run: &str) -> String {
    format!("vsj/{run}/optimizer")
}

/// The `{run}` of a concrete `vsj/{run}/...` key.
pub fn run_of(key: &str) -> Option<&str> {
    let rest = key.strip_prefix("vsj/")?;
    let (run, _) = rest.split_once('/')?;
    (!run.is_empty()).then_some(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_spec() {
        assert_eq!(step("r1"), "vsj/r1/controller/step");
        assert_eq!(alive("r1"), "vsj/r1/controller/alive");
        assert_eq!(orchestrator_alive("r1"), "vsj/r1/orchestrator/alive");
        assert_eq!(stiffness("default"), "vsj/default/stiffness");
        assert_eq!(telemetry("x"), "vsj/x/telemetry");
        assert_eq!(optimizer("x"), "vsj/x/optimizer");
        assert_eq!(case("x"), "vsj/x/orchestrator/case");
        assert_eq!(run_of("vsj/abc/controller/step"), Some("abc"));
        assert_eq!(run_of("other/abc/controller/step"), None);
    }

    #[test]
    fn run_ids_are_single_chunks() {
        assert!(validate_run("sweep-17").is_ok());
        for bad in ["", "a/b", "*", "a$b", "a b", "x?", "#", "@service", "@x"] {
            assert!(validate_run(bad).is_err(), "{bad:?}");
        }
    }
}
