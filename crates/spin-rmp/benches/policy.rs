//! `cargo bench -p spin-rmp`: one full policy evaluation + resolve (the control step's
//! geometric half) for the Panda in the `clutter` scene: all link spheres against 12
//! obstacles and 5 target objects, self-collision pairs, 5 goal attractors, the operator
//! leaf and every joint-space leaf.

use divan::{black_box, Bencher};
use nalgebra::Vector6;
use spin_model::sample::{random_velocity, SplitMix64};
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::Scene;

fn main() {
    divan::main();
}

#[divan::bench]
fn policy_step_clutter(bencher: Bencher) {
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/clutter.toml"
    )))
    .unwrap();
    let policy = Policy::new(&scene, RmpParams::default());
    let mut data = PolicyData::new(&policy);
    let weights = LeafWeights {
        operator: 0.5,
        goals: vec![0.1; scene.targets.len()],
    };
    let mut rng = SplitMix64::new(3);
    // States near the start (the arm among the clutter), with motion.
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..32)
        .map(|_| {
            let dq = random_velocity(policy.robot(), &mut rng, 0.3);
            let q: Vec<f64> = scene.start.iter().zip(&dq).map(|(a, b)| a + b).collect();
            (q, random_velocity(policy.robot(), &mut rng, 0.5))
        })
        .collect();
    let twist = Vector6::new(0.05, -0.02, -0.05, 0.0, 0.1, 0.0);
    let mut k = 0;
    bencher.bench_local(|| {
        let (q, qd) = &states[k % states.len()];
        k += 1;
        let input = StepInput {
            dt: 1e-3,
            operator_twist: Some(twist),
            action_space: ActionSpace::Se3,
            weights: &weights,
            active_target: Some(2),
            grasp: false,
            goal_points: None,
        };
        black_box(policy.step(&mut data, q, qd, &input));
    });
}
