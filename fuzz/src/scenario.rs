//! Invariants of `vsj_scenario::Scenario::parse` on arbitrary text:
//! - it never panics;
//! - every TOML error (syntax, type, unknown or missing key) names a line and a column that
//!   exist in the text;
//! - an accepted scenario is one the orchestrator can run: finite times, `step > 0`,
//!   `stop > start`, a whole and finite number of steps, a known policy and encoding, finite
//!   Real parameters, at least one joint.

use std::path::Path;
use vsj_scenario::{ParameterValue, Scenario, ScenarioError};

/// The `line L, column C (`source line`): ` prefix of a parse error, if any.
fn location(message: &str) -> Option<(usize, usize)> {
    let rest = message.strip_prefix("line ")?;
    let (line, rest) = rest.split_once(", column ")?;
    let digits = rest.find(|c: char| !c.is_ascii_digit())?;
    let (column, rest) = rest.split_at(digits);
    if !(rest.starts_with(": ") || rest.starts_with(" (`")) {
        return None;
    }
    Some((line.parse().ok()?, column.parse().ok()?))
}

pub fn check_text(text: &str) {
    let path = Path::new("fuzz.toml");
    match Scenario::parse(text, path) {
        Ok(s) => {
            let e = &s.experiment;
            assert!(e.start.is_finite() && e.stop.is_finite() && e.step.is_finite());
            assert!(e.step > 0.0 && e.stop > e.start, "{e:?}");
            let steps = s.steps();
            assert!(steps >= 1, "{e:?}: no step");
            let exact = (e.stop - e.start) / e.step;
            assert!(
                exact.is_finite(),
                "{e:?}: accepted with (stop - start) / step = {exact}"
            );
            assert!(
                (steps as f64 - exact).abs() <= 1e-6 * exact.max(1.0),
                "{e:?}: steps() = {steps}, but (stop - start) / step = {exact}"
            );
            // policy and encoding are enums: a scenario cannot hold an unknown one
            assert!(s.controller.timeout_ms > 0);
            for (name, value) in &s.parameters {
                if let ParameterValue::Real(v) = value {
                    assert!(v.is_finite(), "{name} = {v}");
                }
            }
            assert!(s.connections.joints >= 1);
        }
        Err(ScenarioError::Parse { message, .. }) => {
            let Some((line, column)) = location(&message) else {
                panic!("a TOML error without its line: {message}");
            };
            {
                let lines: Vec<&str> = text.split('\n').collect();
                assert!(
                    line >= 1 && line <= lines.len(),
                    "{message}: the text has {} lines",
                    lines.len()
                );
                assert!(
                    column >= 1 && column <= lines[line - 1].len() + 1,
                    "{message}: line {line} has {} bytes",
                    lines[line - 1].len()
                );
            }
        }
        Err(ScenarioError::Invalid { message, .. }) => {
            assert!(!message.is_empty());
            // A value error names its key's line when the key is in the text.
            if let Some(rest) = message.strip_prefix("line ") {
                let digits = rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len());
                let line: usize = rest[..digits].parse().expect("a line number");
                assert!(line >= 1 && line <= text.split('\n').count(), "{message}");
            }
        }
        Err(ScenarioError::Read { .. }) => panic!("parse never reads a file"),
    }
}
