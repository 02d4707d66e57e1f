use spin_rmp::*;
use spin_scene::Scene;
use spin_sim::KinematicSim;
use std::path::Path;

#[test]
fn probe() {
    for (scene_name, target) in [("shelf-toy", 2usize), ("shelf-l", 0), ("clutter", 2)] {
        let scene = Scene::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenes/{scene_name}.toml")),
        )
        .unwrap();
        let policy = Policy::new(&scene, RmpParams::default());
        let mut data = PolicyData::new(&policy);
        let mut sim = KinematicSim::new(scene.start.clone(), 1e-3);
        let w = LeafWeights::goal_only(scene.targets.len(), target);
        let goal = scene.targets[target].pose.trans;
        let mut minc = f64::INFINITY;
        let t0 = std::time::Instant::now();
        for k in 0..6000 {
            let input = StepInput {
                dt: 1e-3,
                operator_twist: None,
                action_space: ActionSpace::Se3,
                weights: &w,
                active_target: Some(target),
            };
            let qdd = policy.step(&mut data, &sim.q, &sim.qd, &input).clone();
            minc = minc.min(data.report.min_clearance);
            sim.step(qdd.as_slice());
            if k % 1000 == 0 {
                let p = data.tcp_pose().trans;
                eprintln!(
                    "{scene_name} t={:.1} err={:.4} minc={:.4} reg={:.1e} clip={} pairs={}",
                    sim.t,
                    (p - goal).norm(),
                    minc,
                    data.report.resolve.regularization,
                    data.report.resolve.clipped,
                    data.report.active_pairs
                );
            }
        }
        let p = data.tcp_pose().trans;
        eprintln!(
            "{scene_name} final err {:.4} min clearance {:.4} ({:?} per step)",
            (p - goal).norm(),
            minc,
            t0.elapsed() / 6000
        );
    }
}
