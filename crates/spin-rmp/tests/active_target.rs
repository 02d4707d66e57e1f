//! The active-target rule of the collision leaves ([`StepInput::active_target`]): the
//! gripper's spheres may approach the active target's object — the fingers must straddle it
//! to grasp — and only that one; the other targets' objects still repel, and with no active
//! target every object does.

use nalgebra::Vector3;
use spin_model::spatial::{rpy_from_rotation, Se3};
use spin_model::{forward_kinematics, link_pose, RobotData};
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::{RobotModel, Scene};
use std::path::{Path, PathBuf};

const DT: f64 = 1e-3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The Panda's home posture and its tool pose there.
fn home() -> (Vec<f64>, Se3) {
    let model = RobotModel::load(&repo().join("robots/panda.toml")).unwrap();
    let mut data = RobotData::new(&model.robot);
    forward_kinematics(&model.robot, &mut data, &model.home);
    let tool = link_pose(&model.robot, &data, model.tcp);
    (model.home.clone(), tool)
}

/// Two 6 cm mugs (shelf-l's: radius 0.03, 0.1 long, from 3 cm above the grasp point to 7 cm
/// below it), grasped with the tool's home orientation: `a` 0.10 m straight ahead of the
/// tool along its approach axis (the tool starts in its approach corridor, fingers open),
/// `b` 0.3 m to the side, out of the way. Start: home.
fn two_mugs() -> (Scene, Vec<f64>) {
    let (start, tool) = home();
    let axis: Vector3<f64> = tool.rot.column(2).into();
    let side: Vector3<f64> = tool.rot.column(0).into();
    let rpy = rpy_from_rotation(&tool.rot);
    let mug = |name: &str, at: Vector3<f64>| {
        format!(
            "[[target]]\nname = \"{name}\"\nxyz = [{}, {}, {}]\nrpy = [{}, {}, {}]\nsymmetric = false\nobject = {{ shape = \"cylinder\", radius = 0.03, length = 0.1, xyz = [0, 0, 0.02] }}\n",
            at.x, at.y, at.z, rpy[0], rpy[1], rpy[2]
        )
    };
    let text = format!(
        "name = \"two-mugs\"\nrobot = \"{}\"\nstart = {start:?}\n{}{}",
        repo().join("robots/panda.toml").display(),
        mug("a", tool.trans + axis * 0.10),
        mug("b", tool.trans + axis * 0.10 + side * 0.3),
    );
    let dir = std::env::temp_dir().join(format!("spin-rmp-active-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("two-mugs.toml");
    std::fs::write(&path, text).unwrap();
    (Scene::load(&path).unwrap_or_else(|e| panic!("{e}")), start)
}

/// The attractor of target `a` alone for 3 s at 1 kHz (kinematic plant, semi-implicit
/// Euler), the gripper allowed at `active`'s object: the final state, the smallest sphere
/// clearance seen and the final distance from `a`'s grasp point.
fn reach_a(scene: &Scene, policy: &Policy, active: Option<usize>) -> (Vec<f64>, f64, f64) {
    let mut data = PolicyData::new(policy);
    let weights = LeafWeights::goal_only(2, 0);
    let (mut q, mut qd) = (scene.start.clone(), vec![0.0; scene.start.len()]);
    let mut min_clearance = f64::INFINITY;
    for _ in 0..3000 {
        let input = goal_input(&weights, active);
        policy.step(&mut data, &q, &qd, &input);
        min_clearance = min_clearance.min(data.report.min_clearance);
        for i in 0..q.len() {
            qd[i] += DT * data.qdd[i];
            q[i] += DT * qd[i];
        }
    }
    let error = (scene.tool_pose(&q).trans - scene.targets[0].pose.trans).norm();
    (q, min_clearance, error)
}

/// How deep the palm's spheres sit in a grasped mug (robots/panda.urdf): the hand's box
/// (0.05 × 0.2 × 0.058, centred 0.029 along the hand's z; the tool at 0.1034) gets 4 × 2
/// spheres of radius √(0.025² + 0.025² + 0.0145²) = 0.0382 centred at 0.0145 and 0.0435, so
/// the lowest reach to 0.1034 − 0.0435 − 0.0382 = 0.0217 m short of the tool, and a mug's top
/// is 0.03 m short of its grasp point: at the grasp the two palm spheres 0.025 m off the axis
/// (inside the mug's 0.03 m radius) are 8.3 mm into it (World::nearest_contact measures
/// 8.25 mm). Held off, with no sphere in the mug, the tool stays at least that far short.
const PALM_INTO_MUG: f64 = 0.03 - 0.0217;

#[test]
fn the_gripper_enters_only_the_active_targets_object() {
    let (scene, _) = two_mugs();
    let policy = Policy::new(&scene, RmpParams::default());

    // Active: a's object does not repel the gripper; the tool reaches the grasp point (the
    // attractor alone settles within 2 mm in free space, behaviour.rs) and the palm's spheres
    // sit inside the mug, as a grasp needs.
    let (grasped, seen, error) = reach_a(&scene, &policy, Some(0));
    let contact = scene.nearest_contact(&grasped).unwrap();
    eprintln!("active a: {error:.4} m from the grasp point; nearest {contact:?}; min clearance seen (a's gripper pairs excluded) {seen:.4} m");
    assert!(error < 2e-3, "active a: {error} m from the grasp point");
    assert!(
        contact.obstacle_name == "target:a"
            && contact.distance < -0.5 * PALM_INTO_MUG
            && ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
                .contains(&contact.link_name.as_str()),
        "the gripper should be in a's object: {contact:?}"
    );
    assert!(seen > 0.0, "no other pair penetrated: {seen}");

    // Not active (b is, or none is): a's object repels the gripper as any obstacle — no sphere
    // penetrates, so the tool stops at least PALM_INTO_MUG short of the grasp point.
    for active in [Some(1), None] {
        let (held, seen, error) = reach_a(&scene, &policy, active);
        let contact = scene.nearest_contact(&held).unwrap();
        eprintln!("active {active:?}: held {error:.4} m from a's grasp point; nearest {contact:?}; min clearance {seen:.4} m");
        assert!(
            seen > 0.0,
            "active {active:?}: a sphere penetrated ({seen} m)"
        );
        assert!(contact.distance > 0.0, "{contact:?}");
        assert!(
            error > PALM_INTO_MUG,
            "active {active:?}: the tool got {error} m from a's grasp point"
        );
    }

    // The rule at one state, the grasp: the report's nearest pair leaves out exactly the
    // gripper's pairs with the active target's object. Active a: the palm-in-mug pairs are
    // not leaves (clearance positive); active b or none: they are, the nearest at the contact
    // depth World::nearest_contact measures (the same sphere and part, to rounding).
    let mut data = PolicyData::new(&policy);
    let weights = LeafWeights::goal_only(2, 0);
    let qd = vec![0.0; grasped.len()];
    let mut clearance = |active| {
        let input = goal_input(&weights, active);
        policy.step(&mut data, &grasped, &qd, &input);
        data.report.min_clearance
    };
    let (with_a, with_b, with_none) = (clearance(Some(0)), clearance(Some(1)), clearance(None));
    eprintln!("at the grasp: min clearance {with_a:.4} (a active), {with_b:.4} (b), {with_none:.4} (none)");
    assert!(with_a > 0.0, "{with_a}");
    for c in [with_b, with_none] {
        assert!((c - contact.distance).abs() < 1e-9, "{c} vs {contact:?}");
    }
}

/// A step of the goal leaves alone (no operator), `active` the target whose object the
/// gripper may approach.
fn goal_input(weights: &LeafWeights, active: Option<usize>) -> StepInput<'_> {
    StepInput {
        dt: DT,
        operator_twist: None,
        action_space: ActionSpace::Se3,
        weights,
        active_target: active,
        grasp: false,
        goal_points: None,
    }
}
