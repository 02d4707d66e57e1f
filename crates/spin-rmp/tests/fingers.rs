//! The fingers are not coordinates of the geometry leaves: an obstacle beside a finger moves
//! the arm, never the finger, whose acceleration is its servo's alone (the joint leaves of
//! its own joint and its mimic relation). (Before, a barrier on a finger sphere also pushed
//! the finger: passing a wall, the Kinova JACO2's open fingers were pushed nearly closed.)

use nalgebra::Vector3;
use spin_model::spatial::rpy_from_rotation;
use spin_model::{forward_kinematics, link_pose, RobotData};
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::{RobotModel, Scene};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The Panda at home with one target far from the hand and, if `wall`, a 4 cm cube under
/// the open left finger: 5 to 9 cm past the tool along its approach axis, centred 4 cm off
/// it along the fingers' sliding axis, so the finger's spheres (1.6 cm) are inside the
/// barrier's reach, clear of the cube, and nearer to it than the palm's.
fn scene(wall: bool) -> Scene {
    let robot_file = repo().join("robots/panda.toml");
    let model = RobotModel::load(&robot_file).unwrap();
    let mut data = RobotData::new(&model.robot);
    forward_kinematics(&model.robot, &mut data, &model.home);
    let tool = link_pose(&model.robot, &data, model.tcp);
    let slide: Vector3<f64> = tool.rot.column(1).into();
    let approach: Vector3<f64> = tool.rot.column(2).into();
    let cube = tool.trans + approach * 0.07 + slide * 0.04;
    let target = tool.trans + Vector3::new(0.0, -0.4, -0.2);
    let rpy = rpy_from_rotation(&tool.rot);
    let obstacle = if wall {
        format!(
            "[[obstacle]]\nname = \"cube\"\nshape = \"box\"\nsize = [0.04, 0.04, 0.04]\nxyz = [{}, {}, {}]\n",
            cube.x, cube.y, cube.z
        )
    } else {
        String::new()
    };
    let text = format!(
        "name = \"finger-wall\"\nrobot = \"{}\"\nstart = {:?}\n{obstacle}[[target]]\nname = \"far\"\nxyz = [{}, {}, {}]\nrpy = [{}, {}, {}]\n",
        robot_file.display(),
        model.home,
        target.x,
        target.y,
        target.z,
        rpy[0],
        rpy[1],
        rpy[2],
    );
    let dir = std::env::temp_dir().join(format!("spin-rmp-fingers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("finger-wall-{wall}.toml"));
    std::fs::write(&path, text).unwrap();
    Scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// One step at home, moving (so the barrier's velocity terms act too), the operator pushing
/// the tool towards the cube at 5 cm/s; the fingers moving at `finger_speed` (m/s, each).
fn step(scene: &Scene, grasp: bool, finger_speed: f64) -> (Vec<f64>, f64) {
    let policy = Policy::new(scene, RmpParams::default());
    let mut data = PolicyData::new(&policy);
    let weights = LeafWeights::operator_only(scene.targets.len());
    let q = scene.start.clone();
    let fingers = &scene.robot.hand.as_ref().unwrap().joints;
    let qd: Vec<f64> = (0..q.len())
        .map(|i| {
            if fingers.contains(&i) {
                finger_speed
            } else {
                0.01 * (i as f64 + 1.0).sin()
            }
        })
        .collect();
    let twist = nalgebra::Vector6::new(0.0, 0.05, 0.0, 0.0, 0.0, 0.0);
    let input = StepInput {
        dt: 1e-3,
        operator_twist: Some(twist),
        action_space: ActionSpace::Translation,
        weights: &weights,
        active_target: None,
        grasp,
        goal_points: None,
    };
    policy.step(&mut data, &q, &qd, &input);
    assert!(!data.report.resolve.clipped, "the acceleration bound acted");
    (
        data.qdd.iter().copied().collect(),
        data.report.min_clearance,
    )
}

#[test]
fn an_obstacle_beside_a_finger_moves_the_arm_and_not_the_finger() {
    let (with, without) = (scene(true), scene(false));
    let fingers = with.robot.hand.as_ref().unwrap().joints.clone();
    let contact = with.nearest_contact(&with.start).unwrap();
    eprintln!("nearest at home: {contact:?}");
    assert!(
        contact.obstacle_name == "cube"
            && contact.link_name.contains("finger")
            && contact.distance > 0.0,
        "the cube should be nearest to a finger, clear of it: {contact:?}"
    );
    for grasp in [false, true] {
        let (qdd_wall, clearance) = step(&with, grasp, 0.0);
        let (qdd_free, _) = step(&without, grasp, 0.0);
        assert!(
            clearance < RmpParams::default().collision.radius,
            "the barrier acts: clearance {clearance}"
        );
        for &f in &fingers {
            assert_eq!(
                qdd_wall[f], qdd_free[f],
                "grasp {grasp}: finger joint {f}'s q̈ changed with the cube"
            );
        }
        let arm_change = (0..7)
            .map(|j| (qdd_wall[j] - qdd_free[j]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "grasp {grasp}: finger q̈ {:?}; the arm's q̈ changed by up to {arm_change:.3e} rad/s²",
            fingers.iter().map(|&f| qdd_wall[f]).collect::<Vec<_>>()
        );
        assert!(
            arm_change > 1e-3,
            "grasp {grasp}: the cube should push the arm (q̈ changed by {arm_change:e})"
        );
    }
    // The fingers' motion still counts in the barrier's rate: the same state with the
    // fingers opening towards the cube's side at 5 cm/s moves the arm otherwise (with the
    // finger columns dropped from the link twist too, it would not).
    let (still, _) = step(&with, false, 0.0);
    let (opening, _) = step(&with, false, 0.05);
    let change = (0..7)
        .map(|j| (still[j] - opening[j]).abs())
        .fold(0.0, f64::max);
    eprintln!("the fingers opening changed the arm's q̈ by up to {change:.3e} rad/s²");
    assert!(
        change > 1e-3,
        "the fingers' motion should count: {change:e}"
    );
}
