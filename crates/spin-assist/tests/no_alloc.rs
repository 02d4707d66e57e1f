//! A controller step — belief updates included — allocates nothing after setup.

use nalgebra::Vector6;
use spin_assist::{AssistParams, Controller, Method, Observation};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn controller_steps_allocate_nothing() {
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/clutter.toml"
    )))
    .unwrap();
    for method in Method::ALL {
        let mut c = Controller::new(
            &scene,
            method,
            ActionSpace::Se3,
            RmpParams::default(),
            AssistParams::default(),
            Some(2),
        );
        c.reset(&scene.start);
        let qd = vec![0.1; scene.start.len()];
        let twist = Some(Vector6::new(0.05, 0.02, -0.05, 0.0, 0.0, 0.1));
        let obs = |t: f64| Observation {
            t,
            q: &scene.start,
            qd: &qd,
            operator_twist: twist,
            deflection: 0.5,
        };
        c.step(&obs(0.0));
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for k in 1..=50 {
            c.step(&obs(k as f64 * 1e-3)); // 50 ms: five belief updates
        }
        assert_eq!(ALLOCATIONS.load(Ordering::SeqCst) - before, 0, "{method}");
    }
}
