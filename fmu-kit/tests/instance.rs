//! One instance of the kit, in safe Rust, on the test models: internal steps, refusals, the
//! Initialization Mode preview and saved states.

use fmu_kit::instance::Instance;
use fmu_kit::logger::Logger;
use fmu_kit::model::{Model, Type, Value};
use test_fmu_models::{dahlquist, oscillator, stair, Dahlquist, Oscillator, Stair2};

fn silent() -> Logger {
    Logger::Fmi3 {
        callback: None,
        environment: std::ptr::null_mut(),
    }
}

fn stepping<M: Model>() -> Instance<M> {
    let mut inst = Instance::<M>::new(silent(), false);
    inst.setup_experiment(0.0, Some(10.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

#[test]
fn a_step_and_the_same_step_plus_an_ulp_give_the_same_state() {
    let mut a = stepping::<Dahlquist>();
    let mut b = stepping::<Dahlquist>();
    let h = 0.1;
    a.do_step(0.0, h).unwrap();
    b.do_step(0.0, f64::from_bits(h.to_bits() + 1)).unwrap();
    assert_eq!(
        a.get(dahlquist::X, Type::Float64),
        b.get(dahlquist::X, Type::Float64)
    );
    assert_eq!(
        a.get(dahlquist::STEPS, Type::UInt64),
        Ok(Value::UInt64(100))
    );
}

#[test]
fn a_step_that_is_not_a_multiple_ends_with_a_short_internal_step() {
    let mut inst = stepping::<Dahlquist>();
    inst.do_step(0.0, 0.0105).unwrap();
    assert_eq!(
        inst.get(dahlquist::STEPS, Type::UInt64),
        Ok(Value::UInt64(11))
    );
    let Ok(Value::Float64(x)) = inst.get(dahlquist::X, Type::Float64) else {
        unreachable!()
    };
    assert!((x - (-0.0105f64).exp()).abs() < 1e-15);
    assert_eq!(
        inst.get(dahlquist::TIME, Type::Float64),
        Ok(Value::Float64(0.0105))
    );
}

#[test]
fn refusals_name_the_problem() {
    let mut inst = stepping::<Oscillator>();
    let e = inst.set(oscillator::MASS, Value::Float64(2.0)).unwrap_err();
    assert!(e.message.contains("fixed parameter"), "{}", e.message);
    let e = inst
        .set(oscillator::POSITION, Value::Float64(2.0))
        .unwrap_err();
    assert!(e.message.contains("an output"), "{}", e.message);
    let e = inst
        .set(oscillator::FORCE, Value::Float64(f64::NAN))
        .unwrap_err();
    assert!(e.message.contains("NaN"), "{}", e.message);
    let e = inst.get(oscillator::CROSSINGS, Type::Float64).unwrap_err();
    assert!(e.message.contains("is Integer, not Real"), "{}", e.message);
    assert!(inst.get(99, Type::Float64).is_err());
    assert!(inst.do_step(0.5, 0.01).is_err(), "not at the FMU's time");
    assert!(inst.do_step(0.0, -0.01).is_err());
    assert!(inst.do_step(0.0, 1e9).is_err(), "too many internal steps");
    // tunable parameters and inputs may change while stepping
    inst.set(oscillator::THRESHOLD, Value::Float64(2.0))
        .unwrap();
    assert_eq!(
        inst.get(oscillator::ABOVE, Type::Boolean),
        Ok(Value::Boolean(false))
    );
    inst.set(oscillator::FORCE, Value::Float64(1.0)).unwrap();
    inst.do_step(0.0, 0.01).unwrap();
}

#[test]
fn outputs_in_initialization_mode_follow_the_parameters() {
    let mut inst = Instance::<Oscillator>::new(silent(), false);
    inst.setup_experiment(0.0, None).unwrap();
    inst.set(oscillator::X0, Value::Float64(0.25)).unwrap();
    inst.enter_initialization_mode().unwrap();
    assert_eq!(
        inst.get(oscillator::POSITION, Type::Float64),
        Ok(Value::Float64(0.25))
    );
}

#[test]
fn a_restored_snapshot_repeats_the_steps_exactly() {
    let mut inst = stepping::<Dahlquist>();
    inst.do_step(0.0, 0.1).unwrap();
    let saved = inst.snapshot();
    inst.do_step(0.1, 0.1).unwrap();
    let first = inst.get(dahlquist::X, Type::Float64);
    inst.restore(&saved);
    inst.do_step(0.1, 0.1).unwrap();
    assert_eq!(inst.get(dahlquist::X, Type::Float64), first);
    assert!(stepping::<Oscillator>().check_state_capability().is_err());
    assert!(inst.check_state_capability().is_ok());
}

#[test]
fn a_model_that_asks_to_end_stops_the_step_there_and_refuses_the_next() {
    let mut inst = Instance::<Stair2>::new(silent(), false);
    inst.set(stair::END_TIME, Value::Float64(0.3)).unwrap();
    inst.setup_experiment(0.0, Some(10.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    assert_eq!(inst.do_step(0.0, 0.2), Ok(None));
    let saved = inst.snapshot();
    // the end lies inside this step: the instance stops there
    assert_eq!(inst.do_step(0.2, 0.2), Ok(Some(0.3)));
    assert_eq!(inst.time(), 0.3);
    assert_eq!(inst.end_requested(), Some(0.3));
    assert_eq!(
        inst.get(stair::ELAPSED, Type::Float64),
        Ok(Value::Float64(300.0 * 1e-3))
    );
    let refused = inst.do_step(0.3, 0.2).unwrap_err();
    assert!(
        refused
            .message
            .contains("asked to end the simulation at t = 0.3"),
        "{refused:?}"
    );
    // a state saved before the end steps on
    inst.restore(&saved);
    assert_eq!(inst.end_requested(), None);
    assert_eq!(inst.do_step(0.2, 0.05), Ok(None));
}
