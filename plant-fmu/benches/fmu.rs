//! The FMU through its C ABI (in-process, the same code as the packaged .so): one doStep of
//! 0.01 s after the impact, and the whole 5 s paper scenario with outputs read every step.
//! The scenario time is reported as a real-time factor by `cargo bench` output: RTF = 5 s / time.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use fmi_sys::fmi2::*;
use std::hint::black_box;
use vsj_space_manipulator::exports::*;
use vsj_space_manipulator::variables::{Causality, GUID, VARIABLES};

/// Frees the instance when criterion drops a batch output (outside the timed region).
struct Owned(fmi2Component);

impl Drop for Owned {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.0) };
    }
}

fn instantiate() -> fmi2Component {
    let functions = fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let guid = std::ffi::CString::new(GUID).unwrap();
    unsafe {
        let c = fmi2Instantiate(
            c"bench".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 5.0),
            fmi2Status_fmi2OK
        );
        assert_eq!(fmi2EnterInitializationMode(c), fmi2Status_fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2Status_fmi2OK);
        c
    }
}

fn output_refs() -> Vec<u32> {
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output && v.name != "contact")
        .map(|v| v.vr)
        .collect()
}

/// The master's loop: read every output, step.
fn run(c: fmi2Component, from: usize, to: usize, refs: &[u32], values: &mut [f64]) {
    for k in from..to {
        unsafe {
            assert_eq!(
                fmi2GetReal(c, refs.as_ptr(), refs.len(), values.as_mut_ptr()),
                fmi2Status_fmi2OK
            );
            assert_eq!(fmi2DoStep(c, k as f64 * 0.01, 0.01, 1), fmi2Status_fmi2OK);
        }
    }
}

fn fmu(c: &mut Criterion) {
    let refs = output_refs();
    let mut values = vec![0.0; refs.len()];
    let mut group = c.benchmark_group("fmu");
    group.sample_size(30);
    group.bench_function("doStep 0.01 s after the impact (default max step)", |b| {
        b.iter_batched(
            || {
                let c = instantiate();
                run(c, 0, 215, &refs, &mut vec![0.0; refs.len()]);
                Owned(c)
            },
            |c| {
                unsafe { assert_eq!(fmi2DoStep(c.0, 2.15, 0.01, 1), fmi2Status_fmi2OK) };
                c
            },
            BatchSize::PerIteration,
        )
    });
    group.bench_function("paper scenario 5 s (500 doSteps, all outputs read)", |b| {
        b.iter(|| {
            let c = instantiate();
            run(c, 0, 500, &refs, &mut values);
            unsafe { fmi2FreeInstance(c) };
            black_box(values[0])
        })
    });
    group.finish();
}

criterion_group!(benches, fmu);
criterion_main!(benches);
