//! Invariants of the policy step over random states: never NaN, always bounded; and no heap
//! allocation per step (a counting global allocator watches).

use nalgebra::Vector6;
use proptest::prelude::*;
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::Scene;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

/// Counts allocations made by threads that asked to be watched (the proptest below runs
/// on another thread at the same time and allocates freely).
struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static WATCHED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count_if_watched() {
    if WATCHED.with(|w| w.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_if_watched();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_if_watched();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn clutter() -> &'static (Scene, Policy) {
    static CELL: OnceLock<(Scene, Policy)> = OnceLock::new();
    CELL.get_or_init(|| {
        let scene = Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/clutter.toml"
        )))
        .unwrap();
        let policy = Policy::new(&scene, RmpParams::default());
        (scene, policy)
    })
}

#[test]
fn a_policy_step_allocates_nothing() {
    let (scene, policy) = clutter();
    let mut data = PolicyData::new(policy);
    let weights = LeafWeights {
        operator: 0.5,
        goals: vec![0.1; scene.targets.len()],
    };
    let qd = vec![0.3; scene.start.len()];
    let twist = Some(Vector6::new(0.05, 0.0, -0.05, 0.0, 0.1, 0.0));
    for space in [ActionSpace::Se3, ActionSpace::Translation] {
        let input = StepInput {
            dt: 1e-3,
            operator_twist: twist,
            action_space: space,
            weights: &weights,
            active_target: Some(1),
        };
        policy.step(&mut data, &scene.start, &qd, &input); // warm-up: first anchoring
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        WATCHED.with(|w| w.set(true));
        for _ in 0..20 {
            policy.step(&mut data, &scene.start, &qd, &input);
        }
        WATCHED.with(|w| w.set(false));
        assert_eq!(
            ALLOCATIONS.load(Ordering::SeqCst) - before,
            0,
            "{space:?}: the step allocated"
        );
        // The counter does count on this thread.
        WATCHED.with(|w| w.set(true));
        drop(Vec::<u8>::with_capacity(16));
        WATCHED.with(|w| w.set(false));
        assert!(ALLOCATIONS.load(Ordering::SeqCst) > before);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Any joint state — inside or outside the limits, in penetration, fast — and any weights
    /// give a finite q̈ within the configured bound.
    #[test]
    fn the_step_is_finite_and_bounded(
        dq in prop::collection::vec(-1.5..1.5f64, 9),
        qd in prop::collection::vec(-4.0..4.0f64, 9),
        w_op in 0.0..1.0f64,
        w_goals in prop::collection::vec(0.0..1.0f64, 5),
        twist in prop::collection::vec(-1.0..1.0f64, 6),
        translation in any::<bool>(),
    ) {
        let (scene, policy) = clutter();
        let mut data = PolicyData::new(policy);
        let q: Vec<f64> = scene.start.iter().zip(&dq).map(|(a, b)| a + b).collect();
        let weights = LeafWeights { operator: w_op, goals: w_goals };
        let space = if translation { ActionSpace::Translation } else { ActionSpace::Se3 };
        let input = StepInput { dt: 1e-3, operator_twist: Some(Vector6::from_column_slice(&twist)), action_space: space, weights: &weights, active_target: Some(0) };
        let qdd = policy.step(&mut data, &q, &qd, &input);
        prop_assert!(qdd.iter().all(|a| a.is_finite()));
        prop_assert!(qdd.amax() <= policy.params.max_joint_acceleration * (1.0 + 1e-12));
    }
}
