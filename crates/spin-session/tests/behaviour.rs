//! Closed-loop behaviour of the motion policies on the Panda at 1 kHz (kinematic backend):
//! reaching, obstacle repulsion, twist tracking and pose holding, and the shelf-l trap.
//!
//! Numbers these tests print (`cargo test -p spin-sim --release -- --nocapture`) are the
//! ones quoted in the issue notes.

use nalgebra::{Vector3, Vector6};
use spin_model::lie::so3_log;
use spin_model::sample::SplitMix64;
use spin_model::spatial::Se3;
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::Scene;
use spin_session::route::RouteMap;
use spin_sim::KinematicSim;
use std::path::{Path, PathBuf};

const DT: f64 = 1e-3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scene(name: &str) -> Scene {
    Scene::load(&repo().join(format!("scenes/{name}.toml"))).unwrap_or_else(|e| panic!("{e}"))
}

/// Writes a scene file for the bundled Panda and loads it.
fn scene_from(text: &str, tag: &str) -> Result<Scene, spin_scene::SceneError> {
    let dir = std::env::temp_dir().join(format!("spin-behaviour-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.toml"));
    let robot = repo().join("robots/panda.toml");
    std::fs::write(&path, format!("robot = \"{}\"\n{text}", robot.display())).unwrap();
    Scene::load(&path)
}

fn fmt(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|x| format!("{x:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

fn target_toml(name: &str, pose: &Se3, extra: &str) -> String {
    let rpy = spin_model::spatial::rpy_from_rotation(&pose.rot);
    format!(
        "\n[[target]]\nname = \"{name}\"\nxyz = {}\nrpy = {}\nsymmetric = false\n{extra}\n",
        fmt(pose.trans.as_slice()),
        fmt(&rpy)
    )
}

/// A configuration near the Panda's home posture: each joint perturbed uniformly by ±`spread`
/// (rad) and clipped to its limits — the part of the workspace in front of the robot.
fn near_home(scene: &Scene, rng: &mut SplitMix64, spread: f64) -> Vec<f64> {
    let robot = &scene.robot.robot;
    scene
        .robot
        .home
        .iter()
        .zip(robot.joints())
        .map(|(h, j)| {
            let margin = (0.25 * (j.limits.upper - j.limits.lower)).min(0.05);
            (h + rng.uniform(-spread, spread))
                .clamp(j.limits.lower + margin, j.limits.upper - margin)
        })
        .collect()
}

/// `q` clipped to `margin` inside each joint's limits (a quarter of the range for narrow joints).
fn inside_limits(scene: &Scene, q: Vec<f64>, margin: f64) -> Vec<f64> {
    q.iter()
        .zip(scene.robot.robot.joints())
        .map(|(v, j)| {
            let m = margin.min(0.25 * (j.limits.upper - j.limits.lower));
            v.clamp(j.limits.lower + m, j.limits.upper - m)
        })
        .collect()
}

fn tool_pose(scene: &Scene, q: &[f64]) -> Se3 {
    let robot = &scene.robot.robot;
    let mut data = spin_model::RobotData::new(robot);
    spin_model::forward_kinematics(robot, &mut data, q);
    spin_model::link_pose(robot, &data, scene.robot.tcp)
}

/// Outcome of one closed-loop run.
#[derive(Debug)]
struct Run {
    position_error: f64,
    rotation_error: f64,
    min_clearance: f64,
    limits_crossed: bool,
    final_speed: f64,
    /// Smallest distance between the URDF collision primitives of the moving links and the
    /// obstacles, sampled every 10 ms (∞ unless the task asks for it).
    min_primitive_clearance: f64,
}

/// Distance between the URDF collision primitives of the moving links and every obstacle.
fn primitive_clearance(scene: &Scene, q: &[f64]) -> f64 {
    let robot = &scene.robot.robot;
    let mut data = spin_model::RobotData::new(robot);
    spin_model::forward_kinematics(robot, &mut data, q);
    let mut best = f64::INFINITY;
    for (l, link) in robot
        .links()
        .iter()
        .enumerate()
        .filter(|(_, l)| l.joint.is_some())
    {
        let pose = spin_model::link_pose(robot, &data, l);
        for c in &link.collisions {
            let Some(part) = spin_scene::geometry::Part::from_urdf(&pose, c) else {
                continue;
            };
            for o in scene.obstacles.iter().flat_map(|o| o.parts.iter()) {
                if let Some(d) = part.distance_to(o) {
                    best = best.min(d);
                }
            }
        }
    }
    best
}

/// What a run asks of the policy: leaf weights, action space, the target whose object the
/// gripper may approach, and the pose errors are measured to.
#[derive(Clone, Copy)]
struct Task<'a> {
    weights: &'a LeafWeights,
    space: ActionSpace,
    active: Option<usize>,
    goal: &'a Se3,
    /// Also track the URDF primitives' clearance (slow: GJK every 10 ms).
    primitives: bool,
}

/// Runs the policy for `seconds` with the operator input given by `operator` (time, tool
/// pose → twist).
fn run(
    scene: &Scene,
    start: &[f64],
    seconds: f64,
    task: &Task,
    mut operator: impl FnMut(f64, &Se3) -> Option<Vector6<f64>>,
) -> (Run, KinematicSim) {
    let Task {
        weights,
        space,
        active,
        goal,
        primitives,
    } = *task;
    let mut min_primitive_clearance = f64::INFINITY;
    let policy = Policy::new(scene, RmpParams::default());
    let mut data = PolicyData::new(&policy);
    let mut sim = KinematicSim::new(start.to_vec(), DT);
    let robot = policy.robot();
    let mut min_clearance = f64::INFINITY;
    let mut limits_crossed = false;
    let steps = (seconds / DT).round() as usize;
    let mut pose = tool_pose(scene, start);
    for _ in 0..steps {
        let twist = operator(sim.state.t, &pose);
        let input = StepInput {
            dt: DT,
            operator_twist: twist,
            action_space: space,
            weights,
            active_target: active,
            grasp: false,
            goal_points: None,
        };
        policy.step(&mut data, &sim.state.q, &sim.state.qd, &input);
        min_clearance = min_clearance.min(data.report.min_clearance);
        pose = *data.tcp_pose();
        sim.step(data.qdd.as_slice());
        if primitives && ((sim.state.t * 1e3).round() as usize).is_multiple_of(10) {
            min_primitive_clearance =
                min_primitive_clearance.min(primitive_clearance(scene, &sim.state.q));
        }
        limits_crossed |= robot
            .joints()
            .iter()
            .zip(&sim.state.q)
            .any(|(j, q)| *q < j.limits.lower || *q > j.limits.upper);
    }
    let pose = tool_pose(scene, &sim.state.q);
    let final_speed = data.tcp_twist().fixed_rows::<3>(0).norm();
    let rotation_error = so3_log(&(goal.rot * pose.rot.transpose())).norm();
    (
        Run {
            position_error: (pose.trans - goal.trans).norm(),
            rotation_error,
            min_clearance,
            limits_crossed,
            final_speed,
            min_primitive_clearance,
        },
        sim,
    )
}

#[test]
fn attractor_alone_reaches_goals_in_free_space() {
    // 20 (start, goal) pairs near the home posture, no obstacle: ≤ 2 mm and ≤ 0.02 rad in
    // ≤ 4 s, joint limits never crossed.
    let template = scene("shelf-toy");
    let mut rng = SplitMix64::new(101);
    let (mut worst_p, mut worst_r) = (0.0f64, 0.0f64);
    let mut made = 0;
    while made < 20 {
        let start = near_home(&template, &mut rng, 0.8);
        // Goals at least 0.2 rad inside the limits: closer, the joint-limit barrier (rightly)
        // holds the tool millimetres short.
        let goal_q = inside_limits(&template, near_home(&template, &mut rng, 0.8), 0.2);
        let goal = tool_pose(&template, &goal_q);
        let text = format!(
            "name = \"free\"\nstart = {}\n{}",
            fmt(&start),
            target_toml("goal", &goal, "")
        );
        let Ok(s) = scene_from(&text, "free") else {
            continue;
        }; // self-colliding start: draw again
           // A goal posture whose own spheres nearly touch is held off by the self-collision
           // leaves (as it should be): draw goals with 5 cm of self-clearance.
        if s.nearest_contact(&goal_q)
            .is_some_and(|c| c.distance < 0.05)
        {
            continue;
        }
        made += 1;
        let (r, _) = run(
            &s,
            &start,
            4.0,
            &Task {
                weights: &LeafWeights::goal_only(1, 0),
                space: ActionSpace::Se3,
                active: Some(0),
                goal: &goal,
                primitives: false,
            },
            |_, _| None,
        );
        worst_p = worst_p.max(r.position_error);
        worst_r = worst_r.max(r.rotation_error);
        assert!(!r.limits_crossed, "run {made}: joint limits crossed");
        assert!(
            r.position_error <= 2e-3 && r.rotation_error <= 0.02,
            "run {made}: {r:?}\nstart {start:?}\ngoal {goal_q:?}"
        );
    }
    eprintln!(
        "free space: 20/20 reached; worst position error {:.2e} m, rotation {:.2e} rad",
        worst_p, worst_r
    );
}

#[test]
fn twist_tracking_and_zero_twist_hold() {
    let s = scene("shelf-toy");
    let weights = LeafWeights::operator_only(s.targets.len());
    // Away from obstacles and singularities: the home posture, tool 0.49 m above the table.
    for (label, twist, space) in [
        (
            "linear 0.1 m/s",
            Vector6::new(0.0, 0.1, 0.0, 0.0, 0.0, 0.0),
            ActionSpace::Translation,
        ),
        (
            "linear 0.1 m/s (se3)",
            Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0),
            ActionSpace::Se3,
        ),
        (
            "angular 0.3 rad/s",
            Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.3),
            ActionSpace::Se3,
        ),
    ] {
        let policy = Policy::new(&s, RmpParams::default());
        let mut data = PolicyData::new(&policy);
        let mut sim = KinematicSim::new(s.start.clone(), DT);
        let mut worst = 0.0f64;
        for k in 0..1000 {
            let input = StepInput {
                dt: DT,
                operator_twist: Some(twist),
                action_space: space,
                weights: &weights,
                active_target: None,
                grasp: false,
                goal_points: None,
            };
            policy.step(&mut data, &sim.state.q, &sim.state.qd, &input);
            if k >= 200 {
                let v = data.tcp_twist();
                let (cmd, got) = if twist[5] != 0.0 {
                    (
                        twist.fixed_rows::<3>(3).into_owned(),
                        v.fixed_rows::<3>(3).into_owned(),
                    )
                } else {
                    (
                        twist.fixed_rows::<3>(0).into_owned(),
                        v.fixed_rows::<3>(0).into_owned(),
                    )
                };
                worst = worst.max((got - cmd).norm() / cmd.norm());
            }
            sim.step(data.qdd.as_slice());
        }
        eprintln!(
            "{label}: worst relative tracking error over 0.2-1.0 s: {:.2}%",
            worst * 100.0
        );
        assert!(worst <= 0.05, "{label}: {worst}");
    }
    // Zero twist holds the pose for 5 s from a posture the c-space leaf would like to leave.
    let mut rng = SplitMix64::new(7);
    for trial in 0..3 {
        let start = near_home(&s, &mut rng, 0.5);
        let hold = tool_pose(&s, &start);
        let zero = Some(Vector6::zeros());
        let (r, _) = run(
            &s,
            &start,
            5.0,
            &Task {
                weights: &weights,
                space: ActionSpace::Se3,
                active: None,
                goal: &hold,
                primitives: false,
            },
            |_, _| zero,
        );
        eprintln!(
            "zero twist, trial {trial}: drift {:.2e} m, {:.2e} rad after 5 s",
            r.position_error, r.rotation_error
        );
        assert!(
            r.position_error <= 1e-3 && r.rotation_error <= 0.01,
            "{r:?}"
        );
    }
}

#[test]
fn shelf_l_traps_the_attractor_and_the_operator_route_gets_out() {
    let s = scene("shelf-l");
    let mug = s.true_target.unwrap();
    let goal = s.targets[mug].pose;
    let (trapped, _) = run(
        &s,
        &s.start,
        8.0,
        &Task {
            weights: &LeafWeights::goal_only(s.targets.len(), mug),
            space: ActionSpace::Se3,
            active: Some(mug),
            goal: &goal,
            primitives: false,
        },
        |_, _| None,
    );
    eprintln!("shelf-l, attractor alone: {trapped:?}");
    assert!(
        trapped.position_error > 0.10,
        "the attractor alone should stall behind the L: {trapped:?}"
    );
    assert!(
        trapped.final_speed < 0.01,
        "…and stay there, not be on its way: {trapped:?}"
    );
    assert!(trapped.min_clearance > 0.0);

    // A person following a planned route (the synthetic operators' planner, 8 cm margin)
    // with the twist leaf (translation mode, the gripper kept pointing down): head for each
    // waypoint at up to 0.15 m/s, next one within 2 cm, the mug last.
    let route = RouteMap::new(&s)
        .plan(&s.start_tool_pose().trans, &goal.trans, 0.08)
        .expect("a way in");
    let mut next = 0;
    let follow = |_: f64, pose: &Se3| {
        while next + 1 < route.len() && (route[next] - pose.trans).norm() < 0.02 {
            next += 1;
        }
        let e = route[next] - pose.trans;
        let v = e * 2.0;
        let v = if v.norm() > 0.15 {
            v * (0.15 / v.norm())
        } else {
            v
        };
        Some(Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0))
    };
    let (out, end) = run(
        &s,
        &s.start,
        20.0,
        &Task {
            weights: &LeafWeights::operator_only(s.targets.len()),
            space: ActionSpace::Translation,
            active: Some(mug),
            goal: &goal,
            primitives: false,
        },
        follow,
    );
    eprintln!(
        "shelf-l, following the planned route: {out:?}; nearest contact at the end: {:?}",
        s.nearest_contact(&end.state.q)
    );
    assert!(out.position_error < 0.02, "{out:?}");
    assert!(out.min_clearance > 0.0 && !out.limits_crossed);
}

#[test]
fn obstacle_repulsion_in_200_random_scenes() {
    // The attractor pulls the tool towards a goal with 1-3 random obstacles placed on the
    // straight line to it: the link spheres never penetrate. Also reports how close the URDF
    // collision primitives themselves came (the sphere model's gaps).
    let template = scene("shelf-toy");
    let mut rng = SplitMix64::new(202);
    let mut made = 0;
    let mut worst_sphere = f64::INFINITY;
    let mut worst_primitive = f64::INFINITY;
    let mut reached = 0;
    while made < 200 {
        let start = near_home(&template, &mut rng, 0.6);
        let goal_q = near_home(&template, &mut rng, 0.6);
        let (a, goal) = (tool_pose(&template, &start), tool_pose(&template, &goal_q));
        let mut obstacles = String::new();
        for o in 0..1 + (rng.next_u64() % 3) as usize {
            let t = rng.uniform(0.3, 0.7);
            let c = a.trans
                + (goal.trans - a.trans) * t
                + Vector3::new(
                    rng.uniform(-0.05, 0.05),
                    rng.uniform(-0.05, 0.05),
                    rng.uniform(-0.05, 0.05),
                );
            let shape = match rng.next_u64() % 3 {
                0 => format!(
                    "shape = \"sphere\"\nradius = {:.3}",
                    rng.uniform(0.03, 0.07)
                ),
                1 => format!(
                    "shape = \"box\"\nsize = [{:.3}, {:.3}, {:.3}]\nrpy = [0, 0, {:.3}]",
                    rng.uniform(0.03, 0.1),
                    rng.uniform(0.03, 0.1),
                    rng.uniform(0.03, 0.1),
                    rng.uniform(-1.5, 1.5)
                ),
                _ => format!(
                    "shape = \"cylinder\"\nradius = {:.3}\nlength = {:.3}\nrpy = [{:.3}, 0, 0]",
                    rng.uniform(0.02, 0.05),
                    rng.uniform(0.05, 0.2),
                    rng.uniform(-1.5, 1.5)
                ),
            };
            obstacles += &format!(
                "\n[[obstacle]]\nname = \"o{o}\"\n{shape}\nxyz = {}\n",
                fmt(c.as_slice())
            );
        }
        let text = format!(
            "name = \"random\"\nstart = {}\n{obstacles}{}",
            fmt(&start),
            target_toml("goal", &goal, "")
        );
        let Ok(s) = scene_from(&text, "random") else {
            continue;
        }; // start in collision: draw again
        made += 1;
        let (r, _) = run(
            &s,
            &start,
            3.0,
            &Task {
                weights: &LeafWeights::goal_only(1, 0),
                space: ActionSpace::Se3,
                active: Some(0),
                goal: &goal,
                primitives: true,
            },
            |_, _| None,
        );
        worst_sphere = worst_sphere.min(r.min_clearance);
        worst_primitive = worst_primitive.min(r.min_primitive_clearance);
        // The spheres enclose the primitives: a primitive is never nearer than its spheres, up
        // to the termination tolerance of parry's GJK on curved shapes (1.7e-6 m seen): 1e-5.
        assert!(
            r.min_primitive_clearance >= r.min_clearance - 1e-5,
            "scene {made}: primitive {} < sphere {}",
            r.min_primitive_clearance,
            r.min_clearance
        );
        reached += usize::from(r.position_error < 0.02);
        assert!(
            r.min_clearance > 0.0,
            "scene {made}: spheres penetrated by {:.2} mm\n{text}",
            -r.min_clearance * 1e3
        );
    }
    eprintln!(
        "200 random scenes: minimum URDF-primitive clearance {:.2} mm",
        worst_primitive * 1e3
    );
    eprintln!("200 random scenes: minimum sphere clearance {:.2} mm; the goal (2 cm) reached in {reached}/200 (the others are blocked by the obstacles: a stall, not a penetration)", worst_sphere * 1e3);
}

#[test]
fn attractor_alone_in_clutter_success_rate() {
    // 20 random collision-free starts per target: the rate is reported, each failure
    // explained (where it stalled, the nearest contact there); a penetration fails the test.
    let s = scene("clutter");
    let mut rng = SplitMix64::new(303);
    let mut total = 0;
    for (g, target) in s.targets.iter().enumerate() {
        let mut reached = 0;
        let mut made = 0;
        while made < 20 {
            let start = near_home(&s, &mut rng, 0.6);
            if s.nearest_contact(&start).is_none_or(|c| c.distance < 0.01) {
                continue;
            }
            made += 1;
            let (r, end) = run(
                &s,
                &start,
                6.0,
                &Task {
                    weights: &LeafWeights::goal_only(s.targets.len(), g),
                    space: ActionSpace::Se3,
                    active: Some(g),
                    goal: &target.pose,
                    primitives: false,
                },
                |_, _| None,
            );
            assert!(
                r.min_clearance > 0.0,
                "{}: start {start:?}: spheres penetrated by {:.2} mm",
                target.name,
                -r.min_clearance * 1e3
            );
            assert!(!r.limits_crossed);
            if r.position_error < 0.02 {
                reached += 1;
            } else {
                let tool = tool_pose(&s, &end.state.q).trans;
                eprintln!(
                    "  {} from start {made}: stopped {:.1} cm short at ({:.2}, {:.2}, {:.2}), speed {:.1e} m/s; nearest contact {:?}",
                    target.name,
                    r.position_error * 100.0,
                    tool.x,
                    tool.y,
                    tool.z,
                    r.final_speed,
                    s.nearest_contact(&end.state.q)
                );
            }
        }
        total += reached;
        eprintln!(
            "clutter, target {}: {reached}/20 reached within 2 cm in 6 s",
            target.name
        );
    }
    eprintln!("clutter, all targets: {total}/100");
}

/// MoveIt Servo's collision rule (`threshold_distance`, its default): below the proximity
/// threshold `θ` the command is scaled by `exp(−ln(0.001)/θ · (d − θ))`, whichever way it
/// points (moveit2 `collision_monitor.cpp`; scene threshold `θ` = 0.02 m by default).
fn servo_collision_scale(d: f64, threshold: f64) -> f64 {
    if d >= threshold {
        1.0
    } else {
        ((0.001f64).ln().abs() / threshold * (d - threshold)).exp()
    }
}

/// The collision leaves slow only motion *into* an obstacle: PT (the operator's twist alone)
/// with the Panda's hand 10, 20 or 40 mm above a slab, commanding 0.1 m/s away from it, along
/// it and into it. Away and along run at full speed where Servo's proximity rule scales all
/// three alike (to 3 % at 10 mm); into it the tool slows to a stop short of the slab and never
/// touches it. The table the test prints is the README's.
#[test]
fn the_collision_slowdown_is_direction_aware_unlike_servos_proximity_rule() {
    let template = scene("shelf-toy");
    let tool = tool_pose(&template, &template.start).trans;
    // A slab 20 × 20 cm under the hand, its top at `h`.
    let floor = |h: f64| {
        format!(
            "name = \"floor\"\nstart = {}\n[[obstacle]]\nname = \"floor\"\nshape = \"box\"\nsize = [0.2, 0.2, 0.02]\nxyz = [{}, {}, {}]\n",
            fmt(&template.start),
            tool.x,
            tool.y,
            h - 0.01
        )
    };
    let weights = LeafWeights::operator_only(0);
    let clearance = |s: &Scene| {
        let policy = Policy::new(s, RmpParams::default());
        let mut data = PolicyData::new(&policy);
        let input = StepInput {
            dt: DT,
            operator_twist: None,
            action_space: ActionSpace::Translation,
            weights: &weights,
            active_target: None,
            grasp: false,
            goal_points: None,
        };
        policy.step(&mut data, &s.start, &vec![0.0; s.start.len()], &input);
        data.report.min_clearance
    };
    let speed = 0.1;
    println!("collision slowdown, PT, 0.1 m/s commanded; share of the commanded distance in the first 0.3 s (SPIN) against Servo's proximity scale (threshold 20 mm), and the closest approach:");
    println!("| hand above the slab | away | along | into | into: closest approach | Servo, any direction |");
    println!("|---|---|---|---|---|---|");
    for gap in [0.01, 0.02, 0.04] {
        // Raise the slab until the hand's nearest sphere is `gap` above it (a few steps: the
        // sphere nearest the slab changes as it rises).
        let mut top = tool.z - 0.1;
        let mut s = scene_from(&floor(top), "floor").unwrap();
        for _ in 0..10 {
            top += clearance(&s) - gap;
            s = scene_from(&floor(top), "floor").unwrap();
        }
        assert!((clearance(&s) - gap).abs() < 1e-9, "{}", clearance(&s));
        let goal = tool_pose(&s, &s.start);
        let task = Task {
            weights: &weights,
            space: ActionSpace::Translation,
            active: None,
            goal: &goal,
            primitives: false,
        };
        let mut row = Vec::new();
        let mut stop = 0.0;
        for (label, dir) in [
            ("away", Vector3::z()),
            ("along", Vector3::y()),
            ("into", -Vector3::z()),
        ] {
            let twist = Vector6::new(dir.x, dir.y, dir.z, 0.0, 0.0, 0.0) * speed;
            let (_, sim) = run(&s, &s.start, 0.3, &task, |_, _| Some(twist));
            let moved = (tool_pose(&s, &sim.state.q).trans - goal.trans).dot(&dir);
            let share = moved / (speed * 0.3);
            let (long, _) = run(&s, &s.start, 2.0, &task, |_, _| Some(twist));
            row.push(format!("{:.0} %", share * 100.0));
            if label == "into" {
                // It stops short of the slab and never touches it.
                assert!(
                    long.final_speed < 0.01,
                    "into at {gap}: {}",
                    long.final_speed
                );
                assert!(
                    long.min_clearance > 0.0,
                    "into at {gap}: {}",
                    long.min_clearance
                );
                assert!(share < 0.75, "into at {gap}: {share}");
                stop = long.min_clearance;
            } else {
                // Only the operator leaf's own rise is lost (critically damped at 30 rad/s:
                // about 2/ω = 0.07 s of 0.3 s).
                assert!(share > 0.75, "{label} at {gap}: {share}");
                assert!(
                    long.final_speed > 0.095,
                    "{label} at {gap}: {}",
                    long.final_speed
                );
            }
        }
        println!(
            "| {:.0} mm | {} | {:.1} mm | {:.0} % |",
            gap * 1e3,
            row.join(" | "),
            stop * 1e3,
            servo_collision_scale(gap, 0.02) * 100.0
        );
    }
}

/// MoveIt Servo's singularity rule (its defaults): full speed below a condition number of
/// `lower` = 17, scaled linearly to zero at `hard_stop` = 30 (moving towards the singularity).
fn servo_singularity_scale(condition: f64, lower: f64, hard_stop: f64) -> f64 {
    ((hard_stop - condition) / (hard_stop - lower)).clamp(0.0, 1.0)
}

/// Through a singularity under a constant twist: PT with the operator pushing the Panda's
/// tool outward (+x, 0.1 m/s) for 8 s from its ready pose, until the arm stretches to the end
/// of its reach (the arm straight: the condition number κ of the tool Jacobian grows to
/// thousands). The resolve stays bounded — every joint within its speed limit, no NaN — the
/// tool never goes faster than commanded, and it slows down smoothly (its speed changes by
/// under 1 m/s² anywhere) to a crawl along the boundary of its reach. The table it prints is
/// the README's: the tool's speed against κ, with Servo's 17/30 rule beside it.
#[test]
fn a_constant_twist_into_the_reach_boundary_slows_smoothly_with_bounded_joint_speed() {
    let s = scene("shelf-toy");
    let weights = LeafWeights::operator_only(s.targets.len());
    let policy = Policy::new(&s, RmpParams::default());
    let mut data = PolicyData::new(&policy);
    let mut sim = KinematicSim::new(s.start.clone(), DT);
    let robot = policy.robot();
    let twist = Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut rows = Vec::new();
    let mut worst_joint = 0.0f64;
    for k in 0..8000 {
        let input = StepInput {
            dt: DT,
            operator_twist: Some(twist),
            action_space: ActionSpace::Translation,
            weights: &weights,
            active_target: None,
            grasp: false,
            goal_points: None,
        };
        policy.step(&mut data, &sim.state.q, &sim.state.qd, &input);
        assert!(data.qdd.iter().all(|x| x.is_finite()), "NaN at {k}");
        sim.step(data.qdd.as_slice());
        for (j, v) in robot.joints().iter().zip(&sim.state.qd) {
            worst_joint = worst_joint.max(v.abs() / j.limits.velocity);
        }
        let sing = data.singularity();
        let speed = data.tcp_twist().fixed_rows::<3>(0).norm();
        rows.push((sim.state.t, data.tcp_pose().trans.x, speed, sing));
    }
    println!("| t (s) | tool x (m) | speed (m/s) | manipulability | κ | Servo's scale at that κ |");
    println!("|---|---|---|---|---|---|");
    for &(t, x, v, sing) in rows.iter().step_by(500) {
        println!(
            "| {t:.1} | {x:.3} | {v:.3} | {:.4} | {:.1} | {:.2} |",
            sing.manipulability,
            sing.condition,
            servo_singularity_scale(sing.condition, 17.0, 30.0)
        );
    }
    // The tool's deceleration along the way (after the operator leaf's rise, 0.2 s).
    let worst_change = rows
        .windows(2)
        .filter(|w| w[0].0 > 0.2)
        .map(|w| (w[1].2 - w[0].2).abs() / DT)
        .fold(0.0f64, f64::max);
    // The fastest the tool goes after the operator leaf's rise (whose own overshoot, 13 %
    // at 0.07 s, is the tracking's, not the singularity's).
    let top = rows
        .iter()
        .filter(|r| r.0 > 0.2)
        .max_by(|a, b| a.2.total_cmp(&b.2))
        .expect("rows");
    let last = rows.last().expect("rows");
    println!(
        "fastest joint: {:.0} % of its limit; fastest change of the tool's speed after 0.2 s: {worst_change:.2} m/s²; top speed {:.3} m/s at {:.2} s (κ {:.1}); κ at the end {:.0}",
        worst_joint * 100.0,
        top.2,
        top.0,
        top.3.condition,
        last.3.condition
    );
    let top = top.2;
    assert!(
        worst_joint <= 1.0,
        "a joint past its speed limit: {worst_joint}"
    );
    // Within the tracking's own settling (1.2 % after 0.2 s: params/spin.toml, [rmp.operator]).
    assert!(top <= 0.1 * 1.012, "faster than commanded: {top}");
    // Smooth: the tool's speed changes by at most 1 m/s² anywhere on the way (a step from
    // 0.1 m/s to rest within 0.1 s would be 1 m/s²).
    assert!(worst_change < 1.0, "{worst_change}");
    // The singularity is reached (κ past Servo's hard stop by far) and the arm is held there.
    assert!(last.3.condition > 100.0, "{}", last.3.condition);
}
