//! Key expressions under `vsj/{run}`.

/// Every run's step queryable, for a controller that serves many runs.
pub const STEP_ALL_RUNS: &str = "vsj/*/controller/step";

/// The default run id.
pub const DEFAULT_RUN: &str = "default";

/// Checks that `run` is one non-empty key-expression chunk without wildcards or separators.
pub fn validate_run(run: &str) -> Result<(), String> {
    if run.is_empty() {
        return Err("run id must not be empty".into());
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
        assert_eq!(stiffness("default"), "vsj/default/stiffness");
        assert_eq!(telemetry("x"), "vsj/x/telemetry");
        assert_eq!(optimizer("x"), "vsj/x/optimizer");
        assert_eq!(run_of("vsj/abc/controller/step"), Some("abc"));
        assert_eq!(run_of("other/abc/controller/step"), None);
    }

    #[test]
    fn run_ids_are_single_chunks() {
        assert!(validate_run("sweep-17").is_ok());
        for bad in ["", "a/b", "*", "a$b", "a b", "x?", "#"] {
            assert!(validate_run(bad).is_err(), "{bad:?}");
        }
    }
}
