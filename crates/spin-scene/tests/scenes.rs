//! Every bundled scene loads; bad scenes fail with a located message.

use spin_model::Geometry;
use spin_scene::Scene;
use std::path::{Path, PathBuf};

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

#[test]
fn bundled_scenes_load() {
    for name in ["toy", "l-toy", "shelf-toy", "shelf-l", "clutter"] {
        let s = Scene::load(&scenes_dir().join(format!("{name}.toml")))
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(!s.targets.is_empty());
        let c = s.nearest_contact(&s.start);
        eprintln!("{name}: {} obstacles, {} targets, {} spheres, {} self pairs, nearest {:?}, warnings {:?}",
            s.obstacles.len(), s.targets.len(), s.robot.spheres.len(), s.robot.self_pairs.len(), c, s.robot.warnings);
    }
}

/// The sphere count of one URDF collision shape, by the generator's formula (the docs of
/// `spin_scene::spheres`): a sphere is itself; a cylinder or capsule of radius `r` and length
/// `L` gets `min(⌈L/r⌉, 15) + 1` centres on its axis; a box gets `min(⌈a/m⌉, 16) ·
/// min(⌈b/m⌉, 16)` cells on the mid-plane normal to its thinnest side `m`.
fn formula_count(g: &Geometry) -> usize {
    match g {
        Geometry::Sphere { .. } => 1,
        Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
            (length / radius).ceil().min(15.0) as usize + 1
        }
        Geometry::Box { size } => {
            let mut sides = [size.x, size.y, size.z];
            sides.sort_by(f64::total_cmp);
            let m = sides[0];
            let along = |len: f64| (len / m).ceil().clamp(1.0, 16.0) as usize;
            along(sides[1]) * along(sides[2])
        }
        Geometry::Mesh { .. } => panic!("the bundled Panda has no mesh collision"),
    }
}

/// Every link's spheres are as many as the formula gives for its collision shapes, and the
/// Panda's counts, worked out by hand from `robots/panda.urdf`, are pinned. Counts are
/// integers, so the checks are exact. The ratios that land on an integer (0.12/0.06,
/// 0.14/0.07, 0.2/0.05, 0.02/0.02) are exact in floating point too (numerator = 2^k times
/// denominator, and scaling by 2^k commutes with rounding), so `⌈·⌉` cannot round them up.
#[test]
fn sphere_counts() {
    let s = Scene::load(&scenes_dir().join("clutter.toml")).unwrap();
    let links = s.robot.robot.links();
    let mut counts = std::collections::BTreeMap::new();
    for sp in &s.robot.spheres {
        *counts.entry(links[sp.link].name.as_str()).or_insert(0usize) += 1;
    }
    eprintln!("{counts:?}");
    for link in links {
        let expected: usize = link
            .collisions
            .iter()
            .map(|c| formula_count(&c.geometry))
            .sum();
        let got = counts.get(link.name.as_str()).copied().unwrap_or(0);
        assert_eq!(got, expected, "link {}", link.name);
    }
    // By hand: cylinder (r, L) → ⌈L/r⌉ + 1, sphere → 1, box → cells.
    let by_hand = [
        ("panda_link0", 3),         // cyl 0.07×0.14: ⌈2⌉+1
        ("panda_link1", 5 + 1),     // cyl 0.06×0.2: ⌈3.33⌉+1; sphere
        ("panda_link2", 3 + 4),     // cyl 0.06×0.12: ⌈2⌉+1; cyl 0.06×0.14: ⌈2.33⌉+1
        ("panda_link3", 4 + 1),     // cyl 0.06×0.15: ⌈2.5⌉+1; sphere
        ("panda_link4", 3 + 3),     // two cyl 0.06×0.12
        ("panda_link5", 4 + 2 * 4), // cyl 0.06×0.14; box 0.05×0.07×0.16: ⌈1.4⌉·⌈3.2⌉
        ("panda_link6", 3 + 1),     // cyl 0.05×0.08: ⌈1.6⌉+1; sphere
        ("panda_link7", 4),         // cyl 0.045×0.1: ⌈2.22⌉+1
        ("panda_hand", 4 * 2),      // box 0.05×0.2×0.058: ⌈4⌉·⌈1.16⌉
        ("panda_leftfinger", 3),    // box 0.02×0.02×0.05: ⌈1⌉·⌈2.5⌉
        ("panda_rightfinger", 3),
    ];
    for (name, n) in by_hand {
        assert_eq!(counts.get(name).copied(), Some(n), "link {name}");
    }
    assert_eq!(
        s.robot.spheres.len(),
        by_hand.iter().map(|(_, n)| n).sum::<usize>(),
        "no other link has spheres"
    );
}

/// Writes `text` (after a robot line) to a scene file and returns the load error message.
fn error_of(tag: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("spin-scene-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.toml"));
    let robot = scenes_dir().join("../robots/planar-r2.toml");
    std::fs::write(&path, format!("robot = \"{}\"\n{text}", robot.display())).unwrap();
    Scene::load(&path).map(|_| ()).unwrap_err().to_string()
}

const OK: &str =
    "name = \"t\"\nstart = [0.0, -0.5]\n[[target]]\nname = \"g\"\nxyz = [0.5, 0.5, 0.0]\n";

#[test]
fn bad_scenes_are_refused_with_file_line_and_reason() {
    assert!(error_of(
        "ok",
        &format!("{OK}\n[[obstacle]]\nname = \"bad\"\nshape = \"pyramid\"\nsize = [1, 1, 1]\n")
    )
    .contains("unknown variant `pyramid`"));
    let e = error_of(
        "neg",
        &format!("{OK}\n[[obstacle]]\nname = \"b\"\nshape = \"box\"\nsize = [0.1, -0.2, 0.1]\n"),
    );
    assert!(
        e.contains("neg.toml:") && e.contains("expected a size"),
        "{e}"
    );
    let e = error_of("nan", &format!("{OK}\n[[obstacle]]\nname = \"b\"\nshape = \"sphere\"\nradius = 0.1\nxyz = [nan, 0, 0]\n"));
    assert!(e.contains("expected a finite number"), "{e}");
    // A grasp point inside an obstacle: IK alone called it reachable.
    let e = error_of(
        "inside",
        &format!("{OK}[[obstacle]]\nname = \"block\"\nshape = \"box\"\nsize = [0.2, 0.2, 0.2]\nxyz = [0.5, 0.5, 0.0]\n"),
    );
    assert!(
        e.contains("inside.toml:4:") && e.contains("inside obstacle 'block' (100.0 mm deep)"),
        "{e}"
    );
    // Huge but finite: a target at 5e307 m made the IK loop forever in its SVD; a base too.
    let e = error_of(
        "huge_target",
        "name = \"t\"\nstart = [0.0, -0.5]\n[[target]]\nname = \"g\"\nxyz = [5e307, 0.5, 0.0]\n",
    );
    assert!(
        e.contains("huge_target.toml:6:") && e.contains("magnitude at most 1e6"),
        "{e}"
    );
    let e = error_of("huge_base", &format!("{OK}[base]\nxyz = [0, -1e300, 0]\n"));
    assert!(
        e.contains("huge_base.toml:8:") && e.contains("found -1e300"),
        "{e}"
    );
    let e = error_of("unknown_key", &format!("colour = \"red\"\n{OK}"));
    assert!(
        e.contains("unknown_key.toml:2:1") && e.contains("unknown field `colour`"),
        "{e}"
    );
    let e = error_of("unknown_target_key", &format!("{OK}colour = \"red\"\n"));
    assert!(
        e.contains("unknown_target_key.toml:7:1")
            && e.contains("unknown field `colour`, expected one of `name`"),
        "{e}"
    );
    let e = error_of(
        "dup",
        &format!("{OK}\n[[target]]\nname = \"g\"\nxyz = [0.1, 0.1, 0.0]\n"),
    );
    assert!(
        e.contains("dup.toml:8:1") && e.contains("a second target is named 'g'"),
        "{e}"
    );
    let e = error_of("limits", "name = \"t\"\nstart = [0.0, -1.5]\n");
    assert!(
        e.contains("limits.toml:3:9") && e.contains("joint 'y' = -1.5 is outside its limits"),
        "{e}"
    );
    let e = error_of("length", "name = \"t\"\nstart = [0.0]\n");
    assert!(
        e.contains("1 values for a robot with 2 degrees of freedom"),
        "{e}"
    );
    let e = error_of("collide", &format!("{OK}\n[[obstacle]]\nname = \"wall\"\nshape = \"box\"\nsize = [0.2, 0.2, 0.2]\nxyz = [0.0, -0.5, 0.0]\n"));
    assert!(
        e.contains("start configuration is in collision: ee penetrates wall"),
        "{e}"
    );
    let e = error_of(
        "far",
        "name = \"t\"\nstart = [0.0, -0.5]\n[[target]]\nname = \"moon\"\nxyz = [3.0, 0.0, 0.0]\n",
    );
    assert!(
        e.contains("far.toml:4:1") && e.contains("target 'moon' is not reachable"),
        "{e}"
    );
    let e = error_of("truth", &format!("true_target = \"nope\"\n{OK}"));
    assert!(
        e.contains("true_target 'nope' is not one of the targets (g)"),
        "{e}"
    );
    let e = error_of("norobot", "name = \"t\"\nstart = [0.0]\nrobot = 3\n");
    assert!(e.contains("norobot.toml:"), "{e}");
}

#[test]
fn convex_mesh_obstacles_and_sphere_overrides_load() {
    let dir = std::env::temp_dir().join(format!("spin-scene-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let repo = scenes_dir().join("..");
    let robot = dir.join("r2.toml");
    std::fs::write(&robot, format!("urdf = \"{}\"\ntcp = \"ee\"\nlink_spheres = [{{ link = \"ee\", spheres = [[0.0, 0.0, 0.0, 0.05], [0.02, 0.0, 0.0, 0.04]] }}]\n", repo.join("robots/planar-r2.urdf").display())).unwrap();
    let scene = dir.join("mesh.toml");
    std::fs::write(
        &scene,
        format!(
            "name = \"m\"\nrobot = \"r2.toml\"\nstart = [0.0, -0.5]\n[[obstacle]]\nname = \"wedge\"\nshape = \"mesh\"\nfile = \"{}\"\nscale = [2.0, 2.0, 2.0]\nxyz = [0.3, 0.0, -0.05]\n[[target]]\nname = \"g\"\nxyz = [0.5, 0.5, 0.0]\n",
            repo.join("tests/meshes/wedge.obj").display()
        ),
    )
    .unwrap();
    let s = Scene::load(&scene).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.robot.spheres.len(),
        2,
        "the override replaces the generated sphere"
    );
    // The wedge (scaled ×2: 0.2 long and wide, 0.16 tall, its x = 0.3 face towards the robot),
    // with the tool at (0, −0.1, 0): the spheres at x = 0 (r 0.05) and x = 0.02 (r 0.04) are
    // 0.25 and 0.24 from that face, through parry's convex hull.
    let c = s.nearest_contact(&[0.0, -0.1]).unwrap();
    assert_eq!(c.obstacle_name, "wedge");
    assert!((c.distance - 0.24).abs() < 1e-9, "{c:?}");
    let bad = dir.join("badmesh.toml");
    std::fs::write(&bad, "name = \"m\"\nrobot = \"r2.toml\"\nstart = [0.0, -0.5]\n[[obstacle]]\nname = \"w\"\nshape = \"mesh\"\nfile = \"nowhere.obj\"\n").unwrap();
    let e = Scene::load(&bad).unwrap_err().to_string();
    assert!(
        e.contains("badmesh.toml:4:1") && e.contains("nowhere.obj"),
        "{e}"
    );
}

#[test]
fn random_variants_move_things_and_stay_valid() {
    let s = Scene::load(&scenes_dir().join("shelf-l.toml")).unwrap();
    let v = s.randomized(3, 0.03, 0.1).expect("a valid variant");
    assert_eq!(v.name, "shelf-l~3");
    let moved = (v.targets[0].pose.trans - s.targets[0].pose.trans).norm();
    assert!(
        moved > 0.0 && moved <= 0.03 * 2f64.sqrt() + 1e-12,
        "{moved}"
    );
    assert!(v.nearest_contact(&v.start).unwrap().distance > 0.0);
    assert_eq!(
        v.obstacles[0].parts[0].pose, s.obstacles[0].parts[0].pose,
        "the table (a half-space) stays"
    );
    // Reproducible: the same k gives the same variant.
    assert_eq!(s.randomized(3, 0.03, 0.1).unwrap().start, v.start);
    // The posture moved but not the tool's orientation (within the IK tolerance, 5e-3 rad),
    // and the hand is as open as at the start.
    let (a, b) = (s.start_tool_pose(), v.start_tool_pose());
    assert!(v.start[..7] != s.start[..7]);
    let turn = spin_model::lie::so3_log(&(a.rot * b.rot.transpose())).norm();
    assert!(turn < 5e-3, "{turn}");
    assert_eq!(v.start[7..], s.start[7..]);
}

#[test]
fn reachability_solves_for_the_whole_grasp_pose_even_a_half_turn() {
    // Every bundled grasp points the tool down: a half turn from the base frame, which an
    // iterative rotation fit started at the identity gets wrong (the tool came out up).
    let s = Scene::load(&scenes_dir().join("shelf-l.toml")).unwrap();
    let rm = &s.robot;
    let solver = spin_scene::reach::ReachSolver::new(&rm.robot, rm.tcp);
    let mut rng = spin_model::sample::SplitMix64::new(1);
    for t in &s.targets {
        let q = solver
            .reach(&t.pose, &rm.home, 30, &mut rng, &rm.robot)
            .q
            .expect("reachable");
        let at = s.tool_pose(&q);
        // The solver's tolerances: 1e-3 m, 5e-3 rad.
        assert!((at.trans - t.pose.trans).norm() < 1e-3, "{}", t.name);
        let turn = spin_model::lie::so3_log(&(at.rot * t.pose.rot.transpose())).norm();
        assert!(turn < 5e-3, "{}: {turn}", t.name);
    }
}

#[test]
fn the_panda_hand_loads_and_bad_hands_are_refused_with_the_place() {
    let s = Scene::load(&scenes_dir().join("shelf-l.toml")).unwrap();
    let hand = s.robot.hand.as_ref().expect("panda.toml declares its hand");
    let names: Vec<&str> = hand
        .joints
        .iter()
        .map(|&j| s.robot.robot.joints()[j].name.as_str())
        .collect();
    assert_eq!(names, ["panda_finger_joint1", "panda_finger_joint2"]);
    assert_eq!(
        (hand.open.clone(), hand.closed.clone()),
        (vec![0.039; 2], vec![0.0; 2])
    );
    assert_eq!((hand.speed, hand.force), (0.05, 20.0));

    // The bundled robot file with its [hand] replaced.
    let dir = std::env::temp_dir().join(format!("spin-scene-hand-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let repo = scenes_dir().join("..");
    let original = std::fs::read_to_string(repo.join("robots/panda.toml")).unwrap();
    let head = &original[..original.find("[hand]").unwrap()];
    let head = head.replace(
        "urdf = \"panda.urdf\"",
        &format!("urdf = \"{}\"", repo.join("robots/panda.urdf").display()),
    );
    let refuse = |tag: &str, hand: &str| {
        let path = dir.join(format!("{tag}.toml"));
        std::fs::write(&path, format!("{head}[hand]\n{hand}")).unwrap();
        spin_scene::RobotModel::load(&path).unwrap_err().to_string()
    };
    let base = "speed = 0.05\nforce = 20.0\n";
    let e = refuse(
        "ghost",
        &format!("joints = [\"panda_finger_joint9\"]\nclosed = [0.0]\n{base}"),
    );
    assert!(
        e.contains("ghost.toml:") && e.contains("unknown movable joint 'panda_finger_joint9'"),
        "{e}"
    );
    let e = refuse("wide", &format!("joints = [\"panda_finger_joint1\", \"panda_finger_joint2\"]\nclosed = [0.05, 0.05]\n{base}"));
    assert!(e.contains("outside its limits [0, 0.04]"), "{e}");
    let e = refuse("skew", &format!("joints = [\"panda_finger_joint1\", \"panda_finger_joint2\"]\nclosed = [0.0, 0.01]\n{base}"));
    assert!(
        e.contains("breaks its mimic of 'panda_finger_joint1'"),
        "{e}"
    );
    let e = refuse(
        "alone",
        &format!("joints = [\"panda_finger_joint2\"]\nclosed = [0.0]\n{base}"),
    );
    assert!(
        e.contains("mimics 'panda_finger_joint1', which the hand must list too"),
        "{e}"
    );
    let e = refuse(
        "count",
        &format!(
            "joints = [\"panda_finger_joint1\", \"panda_finger_joint2\"]\nclosed = [0.0]\n{base}"
        ),
    );
    assert!(e.contains("1 closed values for 2 joints"), "{e}");
    let e = refuse(
        "still",
        &format!("joints = [\"panda_finger_joint1\", \"panda_finger_joint2\"]\nclosed = [0.039, 0.039]\n{base}"),
    );
    assert!(e.contains("is its open (home) value"), "{e}");
    let e = refuse("weak", "joints = [\"panda_finger_joint1\", \"panda_finger_joint2\"]\nclosed = [0.0, 0.0]\nspeed = 0.05\nforce = 0.0\n");
    assert!(e.contains("speed and force must be > 0"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

/// A collision mesh that cannot be read is an error naming the link and the mesh (it used to
/// give the link no spheres with only a warning: issue 14's Kinova forearm passed 72 mm into
/// a beam); `allow_missing_collision` loads it with the hole said in a warning; `package://`
/// names resolve through the robot file's `package_dirs`.
#[test]
fn unreadable_collision_meshes_are_errors_and_package_dirs_resolve() {
    let dir = std::env::temp_dir().join(format!("spin-scene-meshes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let repo = scenes_dir().join("..");
    let urdf = |mesh: &str| {
        format!(
            r#"<robot name="m"><link name="base"/><link name="arm"><collision>
              <geometry><mesh filename="{mesh}"/></geometry></collision></link>
              <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
                <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
            </robot>"#
        )
    };
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    write(
        "missing.urdf",
        &urdf("package://spin_meshes/meshes/nowhere.dae"),
    );
    let robot = write("missing.toml", "urdf = \"missing.urdf\"\ntcp = \"arm\"\n");
    let e = spin_scene::RobotModel::load(&robot)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("missing.toml:1:")
            && e.contains("link 'arm'")
            && e.contains("nowhere.dae")
            && e.contains("allow_missing_collision"),
        "{e}"
    );
    let lenient = write(
        "lenient.toml",
        "urdf = \"missing.urdf\"\ntcp = \"arm\"\nallow_missing_collision = true\n",
    );
    let m = spin_scene::RobotModel::load(&lenient).unwrap();
    assert!(m.spheres.is_empty());
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("link 'arm'") && w.contains("nowhere.dae")),
        "{:?}",
        m.warnings
    );
    // The bundled wedge as package `tests` (the directory named like the package is the
    // package itself): found through package_dirs.
    write("pkg.urdf", &urdf("package://tests/meshes/wedge.obj"));
    let pkg = write(
        "pkg.toml",
        &format!(
            "urdf = \"pkg.urdf\"\ntcp = \"arm\"\npackage_dirs = [\"{}\"]\n",
            repo.join("tests").display()
        ),
    );
    let m = spin_scene::RobotModel::load(&pkg).unwrap_or_else(|e| panic!("{e}"));
    assert!(!m.spheres.is_empty() && m.warnings.iter().all(|w| !w.contains("mesh")));
}

/// Issue 14's first bug: a tool-down grasp at (0.75, 0, 0.07) in front of the Panda was
/// reachable at yaw 0 and 0.5 but refused at −π/2, 1.0, 2.0 and 3.10. Every yaw loads now.
#[test]
fn tool_down_grasps_in_front_of_the_panda_are_reachable_at_every_yaw() {
    let dir = std::env::temp_dir().join(format!("spin-scene-yaws-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let robot = scenes_dir().join("../robots/panda.toml");
    for yaw in [0.0, 0.5, -std::f64::consts::FRAC_PI_2, 1.0, 2.0, 3.10] {
        let path = dir.join(format!("yaw{yaw}.toml"));
        std::fs::write(
            &path,
            format!(
                "name = \"yaw\"\nrobot = \"{}\"\nstart = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398, 0.039, 0.039]\n\
                 [[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n\
                 [[target]]\nname = \"g\"\nxyz = [0.75, 0.0, 0.07]\nrpy = [3.141592653589793, 0, {yaw}]\n",
                robot.display()
            ),
        )
        .unwrap();
        Scene::load(&path).unwrap_or_else(|e| panic!("yaw {yaw}: {e}"));
    }
}

/// `armature`: one number for every joint or a table by name; it reaches the model's joints
/// (so M, the computed torque and the plants); a negative value or an unknown joint is refused
/// with the place.
#[test]
fn armature_is_read_per_joint_and_bad_values_are_refused_with_the_place() {
    let dir = std::env::temp_dir().join(format!("spin-scene-armature-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let repo = scenes_dir().join("..");
    let head = format!(
        "urdf = \"{}\"\ntcp = \"ee\"\n",
        repo.join("robots/planar-r2.urdf").display()
    );
    let load = |tag: &str, armature: &str| {
        let path = dir.join(format!("{tag}.toml"));
        std::fs::write(&path, format!("{head}armature = {armature}\n")).unwrap();
        spin_scene::RobotModel::load(&path)
    };
    let of = |m: spin_scene::RobotModel| -> Vec<f64> {
        m.robot.joints().iter().map(|j| j.armature).collect()
    };
    assert_eq!(of(load("all", "0.028").unwrap()), [0.028, 0.028]);
    assert_eq!(of(load("one", "{ y = 0.5 }").unwrap()), [0.0, 0.5]);
    let unset = spin_scene::RobotModel::load(&{
        let path = dir.join("unset.toml");
        std::fs::write(&path, &head).unwrap();
        path
    });
    assert_eq!(of(unset.unwrap()), [0.0, 0.0]);
    let e = load("negative", "-0.1").unwrap_err().to_string();
    assert!(
        e.contains("negative.toml:3:") && e.contains("armature must be ≥ 0"),
        "{e}"
    );
    let e = load("minus", "{ y = -0.5 }").unwrap_err().to_string();
    assert!(
        e.contains("minus.toml:3:18") && e.contains("armature of 'y' must be ≥ 0"),
        "{e}"
    );
    // A table of its own: the entry's line.
    let path = dir.join("section.toml");
    std::fs::write(&path, format!("{head}\n[armature]\nx = 0.1\nelbow = 0.2\n")).unwrap();
    let e = spin_scene::RobotModel::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("section.toml:6:9") && e.contains("unknown joint 'elbow'"),
        "{e}"
    );
    let e = load("ghost", "{ x = 0.1, elbow = 0.1 }")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ghost.toml:3:31") && e.contains("unknown joint 'elbow'") && e.contains("x, y"),
        "{e}"
    );
    // One number leaves the mimic followers at 0: the Panda's second finger follows the first.
    let original = std::fs::read_to_string(repo.join("robots/panda.toml")).unwrap();
    let panda = dir.join("panda.toml");
    std::fs::write(
        &panda,
        original.replacen(
            "urdf = \"panda.urdf\"",
            &format!(
                "urdf = \"{}\"\narmature = 0.03",
                repo.join("robots/panda.urdf").display()
            ),
            1,
        ),
    )
    .unwrap();
    let panda = of(spin_scene::RobotModel::load(&panda).unwrap());
    assert_eq!(panda[..8], [0.03; 8]);
    assert_eq!(
        panda[8], 0.0,
        "panda_finger_joint2 mimics panda_finger_joint1"
    );
    let e = load("word", "\"lots\"").unwrap_err().to_string();
    assert!(
        e.contains("word.toml:3:") && e.contains("a number (every joint's armature"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
