//! The heap a run holds in the service, and that freeing gives all of it back, measured by a counting
//! allocator (so without the allocator's and the OS's noise that an RSS reading carries). The load
//! test's RSS bound rests on the per-run size printed here (`--nocapture`).

use controller::service::{Answer, PolicyKind, Service, Settings};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::{Duration, Instant};
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{PlantState, StepRequest, VERSION};

struct Counting;

/// Bytes allocated and not yet freed, by every thread of this test binary.
static LIVE: AtomicIsize = AtomicIsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(
            new_size as isize - layout.size() as isize,
            Ordering::Relaxed,
        );
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

const RUNS: usize = 100;
/// Waves of new run ids after the warm-up.
const WAVES: usize = 5;
/// Steps per run: a contact at steps 2-4, then the optimiser on every step.
const STEPS: u64 = 12;

/// Runs `{prefix}-0..RUNS` through STEPS steps each, interleaved, and leaves them holding state.
fn wave(service: &mut Service, prefix: &str, now: Instant) {
    for seq in 0..STEPS {
        for i in 0..RUNS {
            let run = format!("{prefix}-{i}");
            let mut state = PlantState::zeros(2);
            state.q = vec![0.001 * i as f64, 0.0];
            state.qd = vec![0.01, -0.02];
            state.deflection = vec![0.001, 0.002];
            state.k = vec![3000.0, 3000.0];
            let request = StepRequest {
                version: VERSION,
                run: run.clone(),
                seq,
                t: seq as f64 * 0.01,
                dt: 0.01,
                contact: (2..5).contains(&seq),
                state,
            };
            let bytes = codec::encode(&request, Encoding::Bincode).unwrap();
            match service.handle_at(&run, &bytes, Encoding::Bincode, now) {
                Answer::Reply(_) => {}
                Answer::Refuse(refusal) => panic!("{run} seq {seq}: {}", refusal.error),
            }
        }
    }
}

/// Ends every run of the wave through its orchestrator token, and frees them.
fn end(service: &mut Service, prefix: &str, now: Instant) {
    for i in 0..RUNS {
        service.run_ended(&format!("{prefix}-{i}"), now);
    }
    let freed = service.expire(now + service.limits().end_grace);
    assert_eq!(freed.ended, RUNS);
    assert_eq!(service.active_runs(), 0);
}

fn live() -> isize {
    LIVE.load(Ordering::Relaxed)
}

#[test]
fn freed_runs_give_back_their_heap_and_a_second_wave_adds_nothing() {
    let mut service = Service::new(Settings::default(), PolicyKind::SoftGrasp).unwrap();
    let now = Instant::now();
    // A first wave grows the run table to its working size and runs any one-off initialisation.
    wave(&mut service, "warm", now);
    end(&mut service, "warm", now);
    let baseline = live();

    wave(&mut service, "a", now);
    let held = live() - baseline;
    end(&mut service, "a", now);
    let mut left = vec![live() - baseline];
    for k in 1..WAVES {
        let later = now + Duration::from_secs(k as u64);
        let prefix = format!("wave{k}");
        wave(&mut service, &prefix, later);
        end(&mut service, &prefix, later);
        left.push(live() - baseline);
    }
    println!(
        "{RUNS} soft-grasp runs hold {held} B ({} B each); left after each of {WAVES} waves of new run ids: {left:?} B",
        held / RUNS as isize
    );
    assert!(
        held > 1000 * RUNS as isize,
        "the measurement saw no run state: {held} B"
    );
    // What may stay is the run table's capacity: hash slots for up to twice the peak number of runs
    // at once, about 140 B each, grown once when deletions leave too many tombstones. Keeping even 3
    // runs of each wave would leave 5 x 3 x 5.7 KB, over this bound by the last wave.
    let bound = held / 20;
    for (k, bytes) in left.iter().enumerate() {
        assert!(
            *bytes < bound,
            "after wave {k}, {bytes} B of run state stayed (bound {bound} B, a wave holds {held} B)"
        );
    }
}
