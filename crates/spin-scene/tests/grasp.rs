//! The geometric grasp test on the bundled Panda and shelf-l's mug (a 6 cm cylinder).

use nalgebra::{Rotation3, Vector3};
use spin_model::spatial::Se3;
use spin_model::{forward_kinematics, link_pose, RobotData};
use spin_scene::{GraspTest, Scene};
use std::path::Path;

fn shelf_l() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/shelf-l.toml");
    Scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The open hand (home posture) moved rigidly so that its tool is at `tool`: the pose of
/// every link.
fn open_hand_at(scene: &Scene, tool: &Se3) -> impl Fn(usize) -> Se3 {
    let robot = &scene.robot;
    let mut data = RobotData::new(&robot.robot);
    forward_kinematics(&robot.robot, &mut data, &robot.home);
    let to_tool = tool.compose(&link_pose(&robot.robot, &data, robot.tcp).inverse());
    let model = robot.robot.clone();
    move |l| to_tool.compose(&link_pose(&model, &data, l))
}

/// The grasp pose moved by `offset` (its own frame) and turned by `turn` about its own axes.
fn moved(grasp: &Se3, offset: [f64; 3], turn: [f64; 3]) -> Se3 {
    let r = Rotation3::from_euler_angles(turn[0], turn[1], turn[2]);
    Se3::new(
        grasp.rot * r.matrix(),
        grasp.trans + grasp.rot * Vector3::from(offset),
    )
}

#[test]
fn the_open_panda_hand_clears_a_6_cm_mug_by_9_mm_a_side() {
    let scene = shelf_l();
    let mug = &scene.targets[0];
    let test = GraspTest::new(&scene.robot, mug, 0.02, 0.15, false).unwrap();
    // Each finger's inner face sits at its joint value (0.039 m open) from the centre line;
    // the mug's radius is 0.03 m; the palm ends 0.0454 m above the tool, the mug 0.03 m: the
    // fingers are nearest, 0.009 m. GJK on a box and a cylinder stops within 1e-9 m here.
    let c = test.clearance().unwrap();
    assert!((c - 0.009).abs() < 1e-9, "clearance {c}");

    let ready = |tool: &Se3| {
        let touching = test.touching(open_hand_at(&scene, tool));
        test.check(tool, touching)
    };
    assert!(ready(&mug.pose).ready);
    // Within the clearance sideways, either way, and within 2 cm along the axis.
    for offset in [[0.0085, 0.0, 0.0], [0.0, -0.0085, 0.0], [0.006, 0.006, 0.0]] {
        assert!(
            ready(&moved(&mug.pose, offset, [0.0; 3])).ready,
            "{offset:?}"
        );
    }
    assert!(ready(&moved(&mug.pose, [0.0, 0.0, -0.019], [0.0; 3])).ready);
    // Beyond it: off the axis by more than the clearance (a finger in the mug's wall: not
    // ready, and touching along the closing axis), too high, tilted.
    let off = ready(&moved(&mug.pose, [0.0, 0.0095, 0.0], [0.0; 3]));
    assert!(!off.ready && off.touching);
    assert!(!ready(&moved(&mug.pose, [0.0095, 0.0, 0.0], [0.0; 3])).ready);
    assert!(!ready(&moved(&mug.pose, [0.0, 0.0, -0.021], [0.0; 3])).ready);
    let tilted = ready(&moved(&mug.pose, [0.0; 3], [0.16, 0.0, 0.0]));
    assert!(!tilted.ready && (tilted.angle - 0.16).abs() < 1e-12);
    // A turn about the approach axis is free in translation (a cylinder looks the same).
    assert!(ready(&moved(&mug.pose, [0.0; 3], [0.0, 0.0, 0.5])).ready);
    // Lowered onto the mug: the palm meets its rim 0.0154 m down.
    assert!(!ready(&moved(&mug.pose, [0.0, 0.0, 0.0150], [0.0; 3])).touching);
    assert!(ready(&moved(&mug.pose, [0.0, 0.0, 0.0158], [0.0; 3])).touching);
}

#[test]
fn in_se3_the_whole_rotation_counts_and_a_symmetric_grasp_either_way() {
    let scene = shelf_l();
    let mug = &scene.targets[0];
    let test = GraspTest::new(&scene.robot, mug, 0.02, 0.15, true).unwrap();
    let state = |tool: &Se3| test.check(tool, false);
    assert!(!state(&moved(&mug.pose, [0.0; 3], [0.0, 0.0, 0.5])).ready);
    let flipped = state(&moved(
        &mug.pose,
        [0.0; 3],
        [0.0, 0.0, std::f64::consts::PI],
    ));
    assert!(flipped.ready && flipped.angle < 1e-12);
}

#[test]
fn an_object_wider_than_the_open_hand_is_refused_with_its_name() {
    let mut scene = shelf_l();
    let mug = &mut scene.world.targets[0];
    mug.object = vec![spin_scene::geometry::Part::new(
        mug.pose,
        spin_scene::geometry::Shape::Cylinder(parry3d_f64::shape::Cylinder::new(0.05, 0.045)),
    )];
    let e = GraspTest::new(&scene.robot, &scene.targets[0], 0.02, 0.15, false).unwrap_err();
    assert!(e.contains("'mug'") && e.contains("open fingers"), "{e}");
}

/// A gripper whose collision geometry is meshes (the bundled xArm7's) has a clearance round
/// the object, measured on the meshes' convex pieces: before, no URDF primitive gave one, the
/// clearance was infinite and a tool anywhere off the axis passed.
#[test]
fn a_gripper_of_meshes_has_a_finite_clearance_and_off_axis_fails() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/xarm7-l-shelf.toml");
    let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let target = &scene.targets[scene.true_target.unwrap()];
    let test = GraspTest::new(&scene.robot, target, 0.02, 0.15, false).unwrap();
    let c = test.clearance().expect("the object is measured");
    assert!(c > 0.0 && c < 0.03, "{c}");
    let grasp = target.pose;
    let on_axis = test.check(&grasp, false);
    assert!(on_axis.ready, "{on_axis:?}");
    let off = test.check(&moved(&grasp, [c + 0.005, 0.0, 0.0], [0.0; 3]), false);
    assert!(!off.ready && off.lateral > c, "{off:?}");
    // The open hand at the grasp pose does not touch the object; 3 cm towards a finger (the
    // grasp frame's y, beyond the 1.4 cm clearance) it does.
    assert!(!test.touching(open_hand_at(&scene, &grasp)));
    let towards_finger = moved(&grasp, [0.0, 0.03, 0.0], [0.0; 3]);
    assert!(test.touching(open_hand_at(&scene, &towards_finger)));
}

/// The clearance is measured beside the object: on the bundled FR3 the hand body ends 3.8 mm
/// above a 6 cm mug's rim at the grasp pose, its fingers 14.3 mm from the mug's side. Before,
/// the clearance was the smallest distance of any gripper part (3.8 mm, the palm above the
/// rim), so a tool 4 mm off the axis, which touches nothing, failed the test.
#[test]
fn the_clearance_is_the_hands_beside_the_object_not_the_palms_above_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/fr3-shelf.toml");
    let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let target = &scene.targets[scene.true_target.unwrap()];
    let test = GraspTest::new(&scene.robot, target, 0.02, 0.15, false).unwrap();
    let c = test.clearance().unwrap();
    assert!((c - 0.0143).abs() < 5e-5, "clearance {c}");
    let ready = |tool: &Se3| {
        let touching = test.touching(open_hand_at(&scene, tool));
        test.check(tool, touching)
    };
    // 1 cm off the axis either way, at the grasp depth: beside the mug, touching nothing.
    for offset in [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, -0.01, 0.0]] {
        let state = ready(&moved(&target.pose, offset, [0.0; 3]));
        assert!(state.ready && !state.touching, "{offset:?}: {state:?}");
    }
    // The palm 3.8 mm above the rim: 3.5 mm deeper it is clear, 4.1 mm deeper it is on it.
    assert!(!ready(&moved(&target.pose, [0.0, 0.0, 0.0035], [0.0; 3])).touching);
    assert!(ready(&moved(&target.pose, [0.0, 0.0, 0.0041], [0.0; 3])).touching);
    // Past the clearance towards a finger it touches.
    assert!(ready(&moved(&target.pose, [0.0, c + 0.0005, 0.0], [0.0; 3])).touching);
}
