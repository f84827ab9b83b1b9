//! Regression tests for what the `scenario` fuzz target's checks found (docs/fuzzing.md). Each
//! input is also in fuzz/corpus/scenario/.

use std::path::Path;
use vsj_scenario::{Scenario, MAX_STEPS};

fn parse(text: &str) -> Result<Scenario, String> {
    Scenario::parse(text, Path::new("x.toml")).map_err(|e| e.to_string())
}

fn experiment(start: &str, stop: &str, step: &str) -> String {
    format!(
        "[experiment]\nstart = {start}\nstop = {stop}\nstep = {step}\n[fmu]\npath = \"x.fmu\"\n"
    )
}

/// fuzz/corpus/scenario/infinite-step-count.toml: (stop - start) / step overflowed to inf, the
/// whole-number test then compared NaN and passed, and steps() returned usize::MAX.
#[test]
fn a_step_count_that_overflows_is_refused() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fuzz/corpus/scenario/infinite-step-count.toml"
    ))
    .unwrap();
    let err = parse(&text).unwrap_err();
    assert!(err.contains("exceeds the limit"), "{err}");
}

/// A finite but absurd step count was accepted too, and steps() saturated.
#[test]
fn more_steps_than_the_limit_are_refused_and_the_limit_itself_is_accepted() {
    let err = parse(&experiment("0.0", "1e300", "0.01")).unwrap_err();
    assert!(err.contains("exceeds the limit"), "{err}");
    let err = parse(&experiment("0.0", "5.0", "1e-300")).unwrap_err();
    assert!(err.contains("exceeds the limit"), "{err}");
    let at_limit = parse(&experiment("0.0", &format!("{MAX_STEPS}.0"), "1.0")).unwrap();
    assert_eq!(at_limit.steps() as u64, MAX_STEPS);
    // and an ordinary scenario still parses
    assert_eq!(
        parse(&experiment("0.0", "5.0", "0.01")).unwrap().steps(),
        500
    );
}
