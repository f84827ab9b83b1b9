//! The hot path allocates nothing: `Model::derivatives` and a DOPRI5 integration over a held drive
//! run on the preallocated `Workspace` and solver buffers (the mass matrix is factorised in its own
//! storage). Checked with a global allocator that counts the allocations of the calling thread
//! (the test harness's own threads allocate meanwhile).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use vsj_dynamics::integrator::{Dopri5, Events, OdeSystem, Tolerance};
use vsj_dynamics::nalgebra::Vector2;
use vsj_dynamics::{Drive, Model, Params, StiffnessMode, Workspace};

struct Counting;

thread_local! {
    // const-initialised and without destructor: reading it never allocates.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

struct Held<'a> {
    model: &'a Model,
    ws: &'a mut Workspace,
    drive: &'a Drive,
}

impl OdeSystem for Held<'_> {
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        self.model.derivatives(self.ws, y, self.drive, dy);
    }
}

impl Events for Held<'_> {
    fn event_count(&self) -> usize {
        self.model.event_count()
    }
    fn event_functions(&mut self, _t: f64, y: &[f64], g: &mut [f64]) {
        self.model.event_functions(y, self.drive, g);
    }
}

#[test]
fn derivatives_and_integration_allocate_nothing() {
    // The counter sees this thread's allocations.
    let before = allocations();
    let boxed = std::hint::black_box(Box::new([0u8; 64]));
    assert_eq!(allocations(), before + 1);
    drop(boxed);
    for (mode, n) in [(StiffnessMode::Motor, 2), (StiffnessMode::Direct, 3)] {
        let mut params = Params::reference(n);
        params.stiffness_mode = mode;
        params.init.k = vec![1500.0; n];
        let model = Model::new(&params).unwrap();
        let mut ws = Workspace::new(&model);
        let mut y = model.initial_state(&params);
        for (i, v) in y.iter_mut().enumerate() {
            *v += 0.01 * i as f64;
        }
        let mut drive = Drive::idle(n, 2000.0);
        drive.tip_force = Vector2::new(30.0, 40.0);
        drive.tau_r.fill(1.0);
        let mut dy = vec![0.0; y.len()];
        let mut solver = Dopri5::new(y.len());
        let tolerance = Tolerance {
            rtol: 3e-9,
            atol: 1e-10,
            max_step: 0.01,
        };

        // The first call sizes the event buffers.
        let mut system = Held {
            model: &model,
            ws: &mut ws,
            drive: &drive,
        };
        solver
            .integrate_to_event(&mut system, &mut y.clone(), 0.0, 1e-3, &tolerance)
            .unwrap();

        let before = allocations();
        for _ in 0..1000 {
            model.derivatives(&mut ws, &y, &drive, &mut dy);
        }
        let mut system = Held {
            model: &model,
            ws: &mut ws,
            drive: &drive,
        };
        let mut stats = solver
            .integrate(&mut system, &mut y, 0.0, 0.2, &tolerance)
            .unwrap();
        let (work, event) = solver
            .integrate_to_event(&mut system, &mut y, 0.2, 0.4, &tolerance)
            .unwrap();
        stats += work;
        let allocated = allocations() - before;
        assert_eq!(event, None, "free motors between their stops");

        assert!(dy.iter().all(|v| v.is_finite()) && dy.iter().any(|v| *v != 0.0));
        assert!(stats.evaluations > 20, "{stats:?}");
        assert_eq!(
            allocated, 0,
            "{mode:?}, n = {n}: 1000 derivative calls and an integration of {} evaluations allocated {allocated} times",
            stats.evaluations
        );
    }
}
