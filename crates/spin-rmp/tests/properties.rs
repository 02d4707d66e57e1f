//! Invariants of the policy step over random states: never NaN, always bounded; and no heap
//! allocation per step (a counting global allocator watches).

use nalgebra::Vector6;
use proptest::prelude::*;
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::Scene;
use std::sync::OnceLock;

#[global_allocator]
static GLOBAL: spin_testkit::CountingAllocator = spin_testkit::CountingAllocator;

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
    let twist = Some(Vector6::new(0.05, 0.0, -0.05, 0.0, 0.1, 0.0));
    // States around the start, moving: some bring spheres near the table and the clutter, so
    // the collision, self-collision and per-link gathering paths all run.
    let mut rng = spin_model::sample::SplitMix64::new(11);
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..40)
        .map(|_| {
            let dq = spin_model::sample::random_velocity(policy.robot(), &mut rng, 0.6);
            let q = scene.start.iter().zip(&dq).map(|(a, b)| a + b).collect();
            (
                q,
                spin_model::sample::random_velocity(policy.robot(), &mut rng, 1.0),
            )
        })
        .collect();
    let mut active = 0;
    for space in [ActionSpace::Se3, ActionSpace::Translation] {
        let input = StepInput {
            dt: 1e-3,
            operator_twist: twist,
            action_space: space,
            weights: &weights,
            active_target: Some(1),
            grasp: false,
            goal_points: None,
        };
        policy.step(&mut data, &scene.start, &states[0].1, &input); // warm-up: first anchoring
        let count = spin_testkit::allocations_during(|| {
            for (q, qd) in &states {
                policy.step(&mut data, q, qd, &input);
                active += data.report.active_pairs;
            }
        });
        assert_eq!(count, 0, "{space:?}: the step allocated");
    }
    assert!(
        active > 100,
        "the states must exercise the collision leaves ({active} active pairs)"
    );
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
        let input = StepInput { dt: 1e-3, operator_twist: Some(Vector6::from_column_slice(&twist)), action_space: space, weights: &weights, active_target: Some(0), grasp: false , goal_points: None};
        let qdd = policy.step(&mut data, &q, &qd, &input);
        prop_assert!(qdd.iter().all(|a| a.is_finite()));
        prop_assert!(qdd.amax() <= policy.params.max_joint_acceleration * (1.0 + 1e-12));
    }
}
