//! The rapier backend against the ABA plant: with no contact, the same commanded q̈ must give
//! the same joint trajectory, up to the difference of the two integrators.

use spin_scene::Scene;
use spin_sim::{Backend, DynamicSim, Mismatch, RapierSim};

/// A scene file `name` for the Panda at its home posture with `rest` (obstacles, targets)
/// appended, loaded; and the temporary folder holding it.
fn panda_scene(name: &str, rest: &str) -> (Scene, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("spin-rapier-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let robot = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda.toml");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\nrobot = \"{}\"\nstart = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.039, 0.039]\n\n{rest}",
            robot.display()
        ),
    )
    .unwrap();
    (Scene::load(&path).unwrap(), dir)
}

fn free_panda() -> (Scene, std::path::PathBuf) {
    panda_scene(
        "free",
        "[[target]]\nname = \"t\"\nxyz = [0.5, 0.0, 0.4]\nrpy = [3.141592653589793, 0, 0]\n",
    )
}

/// Max |Δq| over the 7 arm joints between rapier and the ABA plant after `t_end` seconds of
/// the same open-loop q̈ command (a different sinusoid per joint) at step `dt`.
fn divergence(scene: &Scene, dt: f64, t_end: f64) -> f64 {
    let q0 = scene.start.clone();
    let n = q0.len();
    let mut rapier = RapierSim::new(scene, q0.clone(), dt);
    let mut aba = DynamicSim::new(&scene.robot.robot, q0, dt, Mismatch::NONE);
    let mut worst = 0.0f64;
    for k in 0..(t_end / dt).round() as usize {
        let t = k as f64 * dt;
        let qdd: Vec<f64> = (0..n)
            .map(|j| 2.0 * ((1.0 + j as f64) * t * 3.0).sin() * if j >= 7 { 0.01 } else { 1.0 })
            .collect();
        rapier.step(&qdd).unwrap();
        aba.step(&qdd).unwrap();
        let e = rapier
            .q()
            .iter()
            .zip(aba.q())
            .take(7)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        worst = worst.max(e);
    }
    worst
}

#[test]
fn contact_free_torque_driven_trajectory_matches_the_aba_plant() {
    let (scene, dir) = free_panda();
    let coarse = divergence(&scene, 1e-3, 1.0);
    let fine = divergence(&scene, 5e-4, 1.0);
    eprintln!(
        "rapier vs ABA plant, 1 s torque-driven, max |Δq| (7 arm joints): {coarse:.3e} rad at 1 kHz, {fine:.3e} rad at 2 kHz"
    );
    // Both are first-order semi-implicit integrators of the same dynamics, but rapier treats
    // the Coriolis and gyroscopic terms linearly implicitly: the two differ by O(Δt). The
    // model itself (frames, axes, inertias) must therefore agree: halving Δt must halve the
    // gap (ratio ≤ 0.6 allows for the second-order remainder), and at 1 kHz it stays within
    // 2e-3 rad (|q̈| ≤ 2 rad/s², |q̇| ≤ 0.7 rad/s over 1 s).
    assert!(coarse < 2e-3, "{coarse}");
    assert!(
        fine < 0.6 * coarse,
        "{fine} vs {coarse}: not first order in Δt"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn objects_fall_onto_the_table_and_rest_there() {
    let scene = Scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/shelf-l.toml"),
    )
    .unwrap();
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let hold = vec![0.0; scene.start.len()];
    for _ in 0..1500 {
        sim.step(&hold).unwrap();
    }
    // shelf-l's objects are 0.1 m tall, centred 0.02 m above their grasp points at z = 0.07:
    // they start 4 cm above the table and must come to rest with their centre at 0.05 m.
    // Rapier keeps contacts within its allowed linear error (1 mm at the default length unit)
    // and a prediction distance: the bar is 2 mm.
    for (name, pose) in Backend::object_poses(&sim) {
        eprintln!("{name}: rests at z = {:.4} m", pose.trans.z);
        assert!(
            (pose.trans.z - 0.05).abs() < 2e-3,
            "{name}: {}",
            pose.trans.z
        );
        let start = &scene
            .targets
            .iter()
            .find(|t| t.name == name)
            .unwrap()
            .object[0]
            .pose;
        // Upright still: tilted by less than 1° (the cylinders are 32-sided prisms in rapier,
        // whose base contacts settle 0.4° out of level within their compliance, 0.2 mm over
        // the 3 cm radius), and not turned about the vertical.
        let r = pose.rot * start.rot.transpose();
        let (tilt, yaw) = (
            r[(2, 2)].clamp(-1.0, 1.0).acos(),
            r[(1, 0)].atan2(r[(0, 0)]),
        );
        eprintln!("{name}: tilt {tilt:.1e} rad, yaw {yaw:.1e} rad");
        assert!(
            tilt < 1f64.to_radians() && yaw.abs() < 1e-3,
            "{name} tipped over"
        );
    }
    // The arm held still under computed torque meanwhile (q̈ = 0 from rest).
    let moved = sim
        .q()
        .iter()
        .zip(&scene.start)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved < 1e-6, "{moved}");
}

#[test]
fn interpenetration_ends_the_step_with_a_physics_fault() {
    // A box placed 3 cm into the table: the first step reports it instead of launching it.
    let (scene, dir) = panda_scene(
        "sunk",
        "[[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n\n[[target]]\nname = \"box\"\nxyz = [0.5, 0.3, 0.07]\nrpy = [3.141592653589793, 0, 0]\nobject = { shape = \"box\", size = [0.05, 0.05, 0.1], xyz = [0, 0, 0.05] }\n",
    );
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let err = sim.step(&vec![0.0; scene.start.len()]).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("interpenetrate by 30.0 mm") && text.contains("object 'box'"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// A table and a mug (radius 3 cm, 0.3 kg) in the open, for the grasp tests.
fn mug_on_table() -> (Scene, std::path::PathBuf) {
    panda_scene(
        "mug",
        "[[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n\n[[target]]\nname = \"mug\"\nxyz = [0.5, 0.0, 0.07]\nrpy = [3.141592653589793, 0, 0]\nobject = { shape = \"cylinder\", radius = 0.03, length = 0.1, xyz = [0, 0, 0.02] }\n",
    )
}

/// IK for `pose` from `seed` (the fingers keep the seed's values).
fn ik(scene: &Scene, pose: &spin_model::spatial::Se3, seed: &[f64]) -> Vec<f64> {
    let rm = &scene.robot;
    let solver = spin_scene::reach::ReachSolver::new(&rm.robot, rm.tcp);
    let mut rng = spin_model::sample::SplitMix64::new(1);
    solver
        .reach(pose, seed, 10, &mut rng, &rm.robot)
        .q
        .expect("reachable")
}

/// Steps `sim` for `seconds` with a joint PD servo (ω = 20 rad/s, critically damped) towards
/// `target(t)` on the arm joints; returns the first fault.
fn servo(
    sim: &mut RapierSim,
    seconds: f64,
    target: impl Fn(f64) -> Vec<f64>,
) -> Result<(), spin_sim::Fault> {
    let t0 = sim.t();
    while sim.t() - t0 < seconds - 1e-9 {
        let r = target(sim.t() - t0);
        let qdd: Vec<f64> = (0..r.len())
            .map(|j| 400.0 * (r[j] - sim.q()[j]) - 40.0 * sim.qd()[j])
            .collect();
        sim.step(&qdd)?;
    }
    Ok(())
}

#[test]
fn the_hand_grips_the_mug_by_friction_and_lifts_it() {
    let (scene, dir) = mug_on_table();
    let grasp = scene.targets[0].pose;
    let q_grasp = ik(&scene, &grasp, &scene.start);
    let mut up = grasp;
    up.trans.z += 0.08;
    let q_up = ik(&scene, &up, &q_grasp);
    let mut sim = RapierSim::new(&scene, q_grasp.clone(), 1e-3);
    servo(&mut sim, 0.3, |_| q_grasp.clone()).unwrap();
    let mug_z = |sim: &RapierSim| Backend::object_poses(sim)[0].1.trans.z;
    let rest = mug_z(&sim);
    sim.set_grasp(true);
    servo(&mut sim, 0.6, |_| q_grasp.clone()).unwrap();
    let (f1, f2) = (sim.q()[7], sim.q()[8]);
    eprintln!("closed on the mug: fingers at {f1:.5} and {f2:.5} m (mug radius 0.03)");
    // Each finger's inner face is at its joint value from the centre line: closed on a 6 cm
    // mug (a 12-sided prism in rapier: 3 cm at its edges, 3 cos 15° = 2.90 cm on its flats)
    // they stop between the two, less the contacts' compliance under the 20 N grip (0.2 mm at
    // the backend's 300 Hz contact frequency; the bar allows 1 mm), and equal to within the
    // mimic coupling's 0.1 mm under that grip (the bar: 1 mm).
    let flat = 0.03 * (std::f64::consts::PI / 12.0).cos();
    for f in [f1, f2] {
        assert!(f > flat - 1e-3 && f < 0.03 + 1e-3, "{f1} {f2}");
    }
    assert!((f1 - f2).abs() < 1e-3, "mimic broken: {f1} vs {f2}");
    assert!(!spin_session::judge::lifted(&sim, 0), "not lifted yet");
    // Lift 8 cm over 1 s (a smooth-step joint path), hold 0.5 s.
    let path = |t: f64| {
        let s = (t / 1.0).min(1.0);
        let s = s * s * (3.0 - 2.0 * s);
        (0..q_grasp.len())
            .map(|j| q_grasp[j] + s * (q_up[j] - q_grasp[j]))
            .collect::<Vec<f64>>()
    };
    servo(&mut sim, 1.5, path).unwrap();
    let risen = mug_z(&sim) - rest;
    let tool = scene.tool_pose(sim.q()).trans.z - grasp.trans.z;
    eprintln!("lifted: mug rose {risen:.4} m, tool {tool:.4} m");
    // Held by friction (μ 0.8 on the mug, 20 N a finger against 2.9 N of weight): it rises
    // with the tool, slipping less than 5 mm.
    assert!((risen - tool).abs() < 5e-3, "slipped: {risen} vs {tool}");
    assert!(spin_session::judge::lifted(&sim, 0));
    let _ = std::fs::remove_dir_all(dir);
}

/// A table with a mug and a can, 25 cm apart, the true target `truth`.
fn mug_and_can(truth: &str) -> (Scene, std::path::PathBuf) {
    panda_scene(
        &format!("two-{truth}"),
        &format!(
            "true_target = \"{truth}\"\n[[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n\n[[target]]\nname = \"mug\"\nxyz = [0.5, 0.12, 0.07]\nrpy = [3.141592653589793, 0, 0]\nobject = {{ shape = \"cylinder\", radius = 0.03, length = 0.1, xyz = [0, 0, 0.02] }}\n\n[[target]]\nname = \"can\"\nxyz = [0.5, -0.13, 0.07]\nrpy = [3.141592653589793, 0, 0]\nobject = {{ shape = \"cylinder\", radius = 0.03, length = 0.1, xyz = [0, 0, 0.02] }}\n"
        ),
    )
}

/// One rapier episode: PT, a `planner` operator who wants `wants`'s true target (it grasps:
/// the backend has the object), judged against `judge`'s.
fn pick(judge: &Scene, wants: &Scene) -> spin_session::episode::EpisodeResult {
    use spin_session::episode::{run, EpisodeConfig};
    use spin_session::operators::{profile, Operator};
    let cfg = EpisodeConfig::default();
    let mut controller = spin_assist::Controller::new(
        judge,
        spin_assist::Method::Pt,
        spin_rmp::ActionSpace::Translation,
        spin_rmp::RmpParams::default(),
        spin_assist::AssistParams::default(),
    );
    let mut backend = RapierSim::new(judge, judge.start.clone(), cfg.dt);
    let map = std::sync::Arc::new(spin_session::route::RouteMap::new(wants));
    let mut operator =
        Operator::new(profile("planner").unwrap(), wants, map, cfg.action_space, 1).grasping(true);
    run(
        judge,
        &mut controller,
        &mut operator,
        &spin_io::mapping::Mapping::default(),
        &mut backend,
        &cfg,
    )
}

#[test]
fn an_operator_picks_the_true_target_up_and_that_is_success() {
    let (scene, dir) = mug_and_can("mug");
    let result = pick(&scene, &scene);
    eprintln!("picked the mug: {:?}", result.outcome);
    assert!(
        matches!(
            result.outcome,
            spin_session::episode::Outcome::Success { .. }
        ),
        "{:?}",
        result.outcome
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn lifting_another_target_is_a_recorded_failure() {
    let (judge, dir) = mug_and_can("can");
    let (wants, dir2) = mug_and_can("mug");
    let result = pick(&judge, &wants);
    eprintln!("picked the mug, the can was wanted: {:?}", result.outcome);
    assert!(
        matches!(&result.outcome, spin_session::episode::Outcome::WrongObject { target, .. } if target == "mug"),
        "{:?}",
        result.outcome
    );
    assert_eq!(result.outcome.label(), "wrong-object");
    assert!(result
        .outcome
        .cause()
        .contains("lifted 'mug', not the true target"));
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_dir_all(dir2);
}

/// A linkage gripper on a vertical lift, over a box on a table (issue 14's xArm gripper in
/// small): each finger hangs on a knuckle (revolute, 4 cm) by a mimic joint that keeps it
/// parallel, so the fingers close on an arc and the knuckles never touch what they hold.
/// The hand's servo drives the left knuckle (the three other joints are its mimics) with at
/// most 0.8 N·m: 0.8 / (0.04 cos θ) ≈ 20 N at the pad.
fn linkage_gripper() -> (Scene, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("spin-rapier-linkage-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let inertial = |m: f64| {
        format!(
            "<inertial><mass value=\"{m}\"/><inertia ixx=\"1e-5\" iyy=\"1e-5\" izz=\"1e-5\" \
             ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>"
        )
    };
    // Every joint but the left knuckle follows it.
    const MIMIC: &str = "<mimic joint=\"left_knuckle\" multiplier=\"1\" offset=\"0\"/>";
    let knuckle = |side: &str, y: f64, axis: f64, mimic: bool| {
        // The pad's inner face is 7 mm inside the knuckle's line, 2.3 cm off the centre open.
        let pad_y = -y.signum() * 0.005;
        format!(
            r#"<link name="{side}_knuckle">{inertial_k}
                 <collision><origin xyz="0 0 -0.02"/><geometry><box size="0.01 0.01 0.04"/></geometry></collision></link>
               <joint name="{side}_knuckle" type="revolute"><parent link="carriage"/><child link="{side}_knuckle"/>
                 <origin xyz="0 {y} 0"/><axis xyz="{axis} 0 0"/>{mimic_k}
                 <limit lower="0" upper="0.8" effort="0.8" velocity="2"/></joint>
               <link name="{side}_finger">{inertial_f}
                 <collision><origin xyz="0 {pad_y} -0.03"/><geometry><box size="0.02 0.004 0.04"/></geometry></collision></link>
               <joint name="{side}_finger_joint" type="revolute"><parent link="{side}_knuckle"/><child link="{side}_finger"/>
                 <origin xyz="0 0 -0.04"/><axis xyz="{neg} 0 0"/>{mimic_f}
                 <limit lower="0" upper="0.8" effort="0.8" velocity="2"/></joint>"#,
            inertial_k = inertial(0.02),
            inertial_f = inertial(0.02),
            mimic_k = if mimic { MIMIC } else { "" },
            mimic_f = MIMIC,
            neg = -axis,
        )
    };
    let urdf = format!(
        r#"<robot name="linkage"><link name="base"/>
             <link name="carriage">{}<collision><origin xyz="0 0 0.01"/><geometry><box size="0.03 0.08 0.02"/></geometry></collision></link>
             <joint name="lift" type="prismatic"><parent link="base"/><child link="carriage"/>
               <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-0.05" upper="0.3" effort="100" velocity="1"/></joint>
             {}{}</robot>"#,
        inertial(1.0),
        knuckle("left", 0.03, -1.0, false),
        knuckle("right", -0.03, 1.0, true),
    );
    std::fs::write(dir.join("linkage.urdf"), urdf).unwrap();
    std::fs::write(
        dir.join("linkage.toml"),
        "urdf = \"linkage.urdf\"\ntcp = \"carriage\"\nhome = [0, 0, 0, 0, 0]\n\n[hand]\n\
         joints = [\"left_knuckle\", \"left_finger_joint\", \"right_knuckle\", \"right_finger_joint\"]\n\
         closed = [0.8, 0.8, 0.8, 0.8]\nspeed = 1\nforce = 0.8\n",
    )
    .unwrap();
    let path = dir.join("box.toml");
    std::fs::write(
        &path,
        "name = \"linkage-box\"\nrobot = \"linkage.toml\"\nstart = [0, 0, 0, 0, 0]\n\n\
         [[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n\n\
         [[target]]\nname = \"box\"\nxyz = [0, 0, 0.1]\nrpy = [0, 0, 0]\nobject_mass = 0.2\nobject_friction = 0.8\n\
         object = { shape = \"box\", size = [0.03, 0.03, 0.05], xyz = [0, 0, -0.075] }\n",
    )
    .unwrap();
    (Scene::load(&path).unwrap_or_else(|e| panic!("{e}")), dir)
}

/// A gripper whose fingers hang on knuckles holds what lies between its fingers (the
/// knuckles touch nothing), and the hand's servo, a motor inside the multibody two joints
/// up from the pad, squeezes hard enough to lift it. Both failed before: the grip required
/// every hand joint's body to touch the object, and with one solver iteration the xArm7's
/// fingers slid off its objects.
#[test]
fn a_linkage_gripper_holds_what_is_between_its_fingers_and_lifts_it() {
    let (scene, dir) = linkage_gripper();
    let q0 = scene.start.clone();
    let mut sim = RapierSim::new(&scene, q0.clone(), 1e-3);
    servo(&mut sim, 0.3, |_| q0.clone()).unwrap();
    let box_z = |sim: &RapierSim| Backend::object_poses(sim)[0].1.trans.z;
    let rest = box_z(&sim);
    sim.set_grasp(true);
    servo(&mut sim, 0.6, |_| q0.clone()).unwrap();
    // Closed on the 3 cm box: the pads' inner faces, 2.3 cm off the centre open, move in by
    // 0.04 sin θ, so they meet its 1.5 cm faces at θ = asin(0.008 / 0.04) = 0.201 rad, less
    // the contacts' compliance under the grip (0.2 mm at 300 Hz); the bar is 0.01 rad, 0.4 mm
    // at the pad. The four joints move as one mechanism: within 0.01 rad of each other
    // (0.4 mm at the pad; they were 0.04 apart with one solver pass).
    let linkage = &sim.q()[1..];
    eprintln!("closed on the box: linkage joints at {linkage:.4?} rad");
    for &q in linkage {
        assert!((q - 0.201).abs() < 0.01, "{linkage:?}");
    }
    let spread = linkage.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
        - linkage.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    assert!(spread < 0.01, "the mimics do not follow: {linkage:?}");
    let grip = Backend::grip(&sim, 0).unwrap();
    assert!(grip.held, "the fingers touch it from both sides: {grip:?}");
    assert!(!spin_session::judge::lifted(&sim, 0), "not lifted yet");
    // Lift 8 cm over 1 s (smooth step), hold 0.5 s.
    let lift0 = sim.q()[0];
    let path = |t: f64| {
        let s = t.min(1.0);
        let mut q = q0.clone();
        q[0] = 0.08 * s * s * (3.0 - 2.0 * s);
        q
    };
    servo(&mut sim, 1.5, path).unwrap();
    let (risen, lift) = (box_z(&sim) - rest, sim.q()[0] - lift0);
    eprintln!("lifted: the box rose {risen:.4} m, the carriage {lift:.4} m");
    // Held by friction (μ 0.8, ≈ 20 N a pad against 2 N of weight): it rises with the
    // carriage (which the servo holds 4.5 mm low under the box's unmodelled weight), slipping
    // less than 1 mm (2 mm with four solver passes).
    assert!(lift > 0.07, "the carriage rose: {lift}");
    assert!((risen - lift).abs() < 1e-3, "slipped: {risen} vs {lift}");
    assert!(spin_session::judge::lifted(&sim, 0));
    let _ = std::fs::remove_dir_all(dir);
}
