//! A/B benchmark of the FMU through its FMI 2.0 C ABI: the 5 s paper scenario (500 doSteps of
//! 0.01 s, every Real output read before each step) on the current build and, when one is given,
//! on a baseline `.fmu`, in the same run, so that their ratio is measured under the same load.
//!
//! ```sh
//! VSJ_BASELINE_FMU=/path/to/old/vsj_space_manipulator.fmu cargo bench -p plant-fmu --bench fmu_ab
//! cargo bench -p plant-fmu --bench fmu_ab        # no baseline: the current build alone
//! ```
//!
//! The current build is this crate's own exports, linked in; the baseline is its
//! `binaries/linux64/vsj_space_manipulator.so`, unzipped to a temporary folder and opened with
//! dlopen. Both are called through the same table of FMI function pointers, and each reads the
//! value references and GUID of its own modelDescription.xml. Criterion prints the time per
//! scenario; the real-time factor is 5 s divided by it. At the end the bench prints both factors
//! and their ratio.

use criterion::{criterion_group, criterion_main, Criterion};
use fmi_sys::fmi2::*;
use std::ffi::CString;
use std::hint::black_box;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vsj_space_manipulator::exports as current;
use vsj_space_manipulator::variables::{Causality, Kind, GUID, VARIABLES};

/// Seconds simulated by one scenario.
const STOP_S: f64 = 5.0;
const STEP_S: f64 = 0.01;
const STEPS: usize = 500;

type Instantiate = unsafe extern "C" fn(
    fmi2String,
    fmi2Type,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
type Setup = unsafe extern "C" fn(
    fmi2Component,
    fmi2Boolean,
    fmi2Real,
    fmi2Real,
    fmi2Boolean,
    fmi2Real,
) -> fmi2Status;
type Mode = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
type GetReal = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *mut fmi2Real,
) -> fmi2Status;
type DoStep = unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status;
type Free = unsafe extern "C" fn(fmi2Component);

/// One FMU implementation: its entry points, GUID and output value references.
struct Fmu {
    label: String,
    instantiate: Instantiate,
    setup: Setup,
    enter_init: Mode,
    exit_init: Mode,
    get_real: GetReal,
    do_step: DoStep,
    free: Free,
    guid: CString,
    outputs: Vec<fmi2ValueReference>,
    /// Keeps a dlopen'ed library (and the folder it was unpacked to) alive.
    _library: Option<(Fmi2Binding, tempdir::Folder)>,
}

mod tempdir {
    /// A folder under the system temp dir, removed on drop.
    pub struct Folder(pub std::path::PathBuf);
    impl Folder {
        pub fn new(tag: &str) -> std::io::Result<Self> {
            let path =
                std::env::temp_dir().join(format!("vsj-fmu-ab-{tag}-{}", std::process::id()));
            std::fs::create_dir_all(&path)?;
            Ok(Self(path))
        }
    }
    impl Drop for Folder {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

impl Fmu {
    fn current() -> Self {
        Self {
            label: "current build".into(),
            instantiate: current::fmi2Instantiate,
            setup: current::fmi2SetupExperiment,
            enter_init: current::fmi2EnterInitializationMode,
            exit_init: current::fmi2ExitInitializationMode,
            get_real: current::fmi2GetReal,
            do_step: current::fmi2DoStep,
            free: current::fmi2FreeInstance,
            guid: CString::new(GUID).unwrap(),
            outputs: VARIABLES
                .iter()
                .filter(|v| v.causality == Causality::Output && v.kind == Kind::Real)
                .map(|v| v.vr)
                .collect(),
            _library: None,
        }
    }

    /// Unzips `fmu` and opens its Linux binary; the GUID and outputs come from its XML.
    fn load(fmu: &Path) -> Result<Self, String> {
        let file = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let mut archive =
            zip::ZipArchive::new(file).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let mut xml = String::new();
        archive
            .by_name("modelDescription.xml")
            .map_err(|e| format!("{}: modelDescription.xml: {e}", fmu.display()))?
            .read_to_string(&mut xml)
            .map_err(|e| e.to_string())?;
        let document = roxmltree::Document::parse(&xml).map_err(|e| e.to_string())?;
        let root = document.root_element();
        let guid = root
            .attribute("guid")
            .ok_or("modelDescription.xml has no guid")?;
        let identifier = root
            .descendants()
            .find(|n| n.has_tag_name("CoSimulation"))
            .and_then(|n| n.attribute("modelIdentifier"))
            .ok_or("modelDescription.xml has no CoSimulation modelIdentifier")?;
        let outputs = root
            .descendants()
            .filter(|n| n.has_tag_name("ScalarVariable"))
            .filter(|n| n.attribute("causality") == Some("output"))
            .filter(|n| n.children().any(|c| c.has_tag_name("Real")))
            .map(|n| {
                n.attribute("valueReference")
                    .and_then(|v| v.parse().ok())
                    .ok_or_else(|| "a ScalarVariable without valueReference".to_string())
            })
            .collect::<Result<Vec<u32>, String>>()?;
        let folder = tempdir::Folder::new("baseline").map_err(|e| e.to_string())?;
        let so = folder.0.join(format!("{identifier}.so"));
        let mut binary = archive
            .by_name(&format!("binaries/linux64/{identifier}.so"))
            .map_err(|e| format!("{}: {e}", fmu.display()))?;
        let mut out = std::fs::File::create(&so).map_err(|e| e.to_string())?;
        std::io::copy(&mut binary, &mut out).map_err(|e| e.to_string())?;
        drop(out);
        // SAFETY: the library is an FMU binary; its initialisers are plain Rust statics.
        let library =
            unsafe { Fmi2Binding::new(&so) }.map_err(|e| format!("{}: {e}", so.display()))?;
        let name = fmu.display();
        Ok(Self {
            label: format!("baseline {name}"),
            instantiate: entry(&name, "fmi2Instantiate", &library.fmi2Instantiate)?,
            setup: entry(&name, "fmi2SetupExperiment", &library.fmi2SetupExperiment)?,
            enter_init: entry(
                &name,
                "fmi2EnterInitializationMode",
                &library.fmi2EnterInitializationMode,
            )?,
            exit_init: entry(
                &name,
                "fmi2ExitInitializationMode",
                &library.fmi2ExitInitializationMode,
            )?,
            get_real: entry(&name, "fmi2GetReal", &library.fmi2GetReal)?,
            do_step: entry(&name, "fmi2DoStep", &library.fmi2DoStep)?,
            free: entry(&name, "fmi2FreeInstance", &library.fmi2FreeInstance)?,
            guid: CString::new(guid).map_err(|e| e.to_string())?,
            outputs,
            _library: Some((library, folder)),
        })
    }

    /// Instantiates, initialises and runs the scenario, reading every output before each step.
    /// Returns the sum of the last outputs read (kept from being optimised away).
    fn scenario(&self, values: &mut [f64]) -> f64 {
        let functions = fmi2CallbackFunctions {
            logger: Some(logger::callback_logger_handler),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        // SAFETY: the FMI 2.0 calling sequence of a co-simulation master, with valid buffers.
        unsafe {
            let c = (self.instantiate)(
                c"bench".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                self.guid.as_ptr(),
                std::ptr::null(),
                &functions,
                0,
                0,
            );
            assert!(!c.is_null(), "{}: fmi2Instantiate failed", self.label);
            assert_eq!((self.setup)(c, 0, 0.0, 0.0, 1, STOP_S), fmi2Status_fmi2OK);
            assert_eq!((self.enter_init)(c), fmi2Status_fmi2OK);
            assert_eq!((self.exit_init)(c), fmi2Status_fmi2OK);
            for k in 0..STEPS {
                let status = (self.get_real)(
                    c,
                    self.outputs.as_ptr(),
                    self.outputs.len(),
                    values.as_mut_ptr(),
                );
                assert_eq!(status, fmi2Status_fmi2OK);
                let status = (self.do_step)(c, k as f64 * STEP_S, STEP_S, 1);
                assert_eq!(status, fmi2Status_fmi2OK, "{}: doStep {k}", self.label);
            }
            (self.free)(c);
        }
        values.iter().sum()
    }
}

/// A symbol the library resolved, or why not.
fn entry<T: Copy, E: std::fmt::Display>(
    fmu: &impl std::fmt::Display,
    name: &str,
    symbol: &Result<T, E>,
) -> Result<T, String> {
    symbol
        .as_ref()
        .copied()
        .map_err(|e| format!("{fmu}: {name}: {e}"))
}

fn baseline_path() -> Option<PathBuf> {
    std::env::var_os("VSJ_BASELINE_FMU")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
}

/// Mean time of `runs` scenarios, interleaved between the implementations so that both see the
/// same load; used for the summary line only (criterion's figures are the measurement).
fn interleaved_means(fmus: &[Fmu], runs: usize) -> Vec<Duration> {
    let mut totals = vec![Duration::ZERO; fmus.len()];
    let mut values: Vec<Vec<f64>> = fmus.iter().map(|f| vec![0.0; f.outputs.len()]).collect();
    for _ in 0..runs {
        for (i, fmu) in fmus.iter().enumerate() {
            let start = Instant::now();
            black_box(fmu.scenario(&mut values[i]));
            totals[i] += start.elapsed();
        }
    }
    totals.into_iter().map(|t| t / runs as u32).collect()
}

fn fmu_ab(c: &mut Criterion) {
    let mut fmus = vec![Fmu::current()];
    match baseline_path() {
        Some(path) => match Fmu::load(&path) {
            Ok(fmu) => fmus.push(fmu),
            Err(e) => panic!("VSJ_BASELINE_FMU: {e}"),
        },
        None => eprintln!(
            "fmu_ab: no VSJ_BASELINE_FMU given, benching the current build only \
             (set it to a .fmu to compare)"
        ),
    }
    let mut group = c.benchmark_group("fmu_ab paper scenario 5 s (500 doSteps, all outputs read)");
    group.sample_size(30);
    for (name, fmu) in ["current", "baseline"].iter().zip(&fmus) {
        let mut values = vec![0.0; fmu.outputs.len()];
        group.bench_function(*name, |b| b.iter(|| black_box(fmu.scenario(&mut values))));
    }
    group.finish();

    // `cargo test --benches` runs each bench once without `--bench`: skip the summary there.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let means = interleaved_means(&fmus, 100);
    for (fmu, mean) in fmus.iter().zip(&means) {
        eprintln!(
            "fmu_ab: {}: {:.3} ms per scenario, {:.0}x real time (100 runs, interleaved)",
            fmu.label,
            mean.as_secs_f64() * 1e3,
            STOP_S / mean.as_secs_f64()
        );
    }
    if let [current, baseline] = means[..] {
        eprintln!(
            "fmu_ab: current / baseline time = {:.3}",
            current.as_secs_f64() / baseline.as_secs_f64()
        );
    }
}

criterion_group!(benches, fmu_ab);
criterion_main!(benches);
