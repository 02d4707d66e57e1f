use super::*;
use spin_scene::Scene;

#[test]
fn an_energy_gain_no_work_explains_is_a_fault() {
    let scene = Scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/shelf-l.toml"),
    )
    .unwrap();
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let hold = vec![0.0; scene.start.len()];
    for _ in 0..10 {
        sim.step(&hold).unwrap();
    }
    // The mug spun up to 100 rad/s about its axis between two steps, its centre still:
    // only the energy check sees it, and it reports the kinetic energy given, ½ ω I ω.
    let mug = sim.objects[0].body;
    let body = &mut sim.world.bodies[mug];
    body.set_angvel(Vector::new(0.0, 0.0, 100.0), true);
    let given = body.kinetic_energy();
    let err = sim.step(&hold).unwrap_err().to_string();
    let reported: f64 = err
        .split("gained ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .expect("the gain in the message");
    // The step itself takes a little off (the mug's friction on the table).
    assert!(
        given > MAX_ENERGY_GAIN && (reported - given).abs() < 0.1 * given,
        "given {given} J: {err}"
    );
    assert!(err.contains("J in one step"), "{err}");
    eprintln!("spun-up mug: {given:.3} J given, {err}");
}

/// A link whose collision is a mesh collides in rapier through the mesh's convex hull (it
/// used to have no collider: issue 14's Z1 and SO-101 jaws passed through everything). A
/// slider carrying the test wedge (x from 0 to 0.1 m in its frame) is driven at 1 m/s² along
/// x towards a wall whose face is at x = 0.40: without a collider it passes 0.30 within 0.8 s
/// and reaches 1.1 m in 1.5 s; with the hull it stops at the wall (0.30, within the contact
/// softness).
#[test]
fn mesh_collision_geometry_collides_through_its_convex_hull() {
    let dir = std::env::temp_dir().join(format!("spin-rapier-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let wedge =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/meshes/wedge.obj");
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    write(
        "slider.urdf",
        format!(
            r#"<robot name="slider"><link name="base"/>
              <link name="slider"><inertial><mass value="1"/>
                <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
                <collision><geometry><mesh filename="{}"/></geometry></collision></link>
              <joint name="x" type="prismatic"><parent link="base"/><child link="slider"/>
                <origin xyz="0 0 0.5"/><axis xyz="1 0 0"/>
                <limit lower="-1" upper="2" effort="100" velocity="10"/></joint>
            </robot>"#,
            wedge.display()
        ),
    );
    write(
        "slider.toml",
        "urdf = \"slider.urdf\"\ntcp = \"slider\"\nhome = [0.0]\n".into(),
    );
    let scene = write(
        "wall.toml",
        "name = \"wall\"\nrobot = \"slider.toml\"\nstart = [0.0]\n[[obstacle]]\nname = \"wall\"\n\
         shape = \"box\"\nsize = [0.1, 1.0, 1.0]\nxyz = [0.45, 0.0, 0.5]\n"
            .into(),
    );
    let scene = Scene::load(&scene).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.robot.hulls.len(), 1, "the wedge's hull");
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let mut furthest: f64 = 0.0;
    for _ in 0..1500 {
        if sim.step(&[1.0]).is_err() {
            break; // a fault at the wall is a stop too; passing through is not
        }
        furthest = furthest.max(sim.state().q[0]);
    }
    assert!(furthest > 0.25, "it moved: {furthest}");
    assert!(furthest < 0.31, "it stopped at the wall: {furthest}");
}

/// The pinch's contact normals point from the object towards the body that touches it (the
/// sign comes from the manifold's own bodies, not the broad phase's order of colliders): the
/// Panda's hand closed on a mug, each normal has a positive component along the horizontal
/// line from the mug's axis to that finger, and the two fingers pinch it.
#[test]
fn a_closed_hand_pinches_the_mug_with_normals_towards_each_finger() {
    let dir = std::env::temp_dir().join(format!("spin-rapier-pinch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let robot = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda.toml");
    let path = dir.join("mug.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"mug\"\nrobot = \"{}\"\nstart = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.039, 0.039]\n\
             [[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n\n\
             [[target]]\nname = \"mug\"\nxyz = [0.5, 0.0, 0.07]\nrpy = [3.141592653589793, 0, 0]\n\
             object = {{ shape = \"cylinder\", radius = 0.03, length = 0.1, xyz = [0, 0, 0.02] }}\n",
            robot.display()
        ),
    )
    .unwrap();
    let scene = Scene::load(&path).unwrap();
    let rm = &scene.robot;
    let solver = spin_scene::reach::ReachSolver::new(&rm.robot, rm.tcp);
    let mut rng = spin_model::sample::SplitMix64::new(1);
    let q = solver
        .reach(
            &scene.targets[0].pose,
            &scene.start,
            10,
            &mut rng,
            &rm.robot,
        )
        .q
        .expect("reachable");
    let mut sim = RapierSim::new(&scene, q.clone(), 1e-3);
    let hold = |sim: &mut RapierSim, steps: usize| {
        for _ in 0..steps {
            let qdd: Vec<f64> = (0..q.len())
                .map(|j| 400.0 * (q[j] - sim.q()[j]) - 40.0 * sim.qd()[j])
                .collect();
            sim.step(&qdd).unwrap();
        }
    };
    hold(&mut sim, 300);
    let mug = sim.objects[0].body;
    assert!(!sim.pinches(mug), "the open hand does not touch the mug");
    sim.set_grasp(true);
    hold(&mut sim, 600);
    let axis = sim.world.bodies[mug].translation();
    let mut fingers = 0;
    for (b, n) in sim.hand_contact_normals(mug) {
        let out = sim.world.bodies[b].translation() - axis;
        let out = Vector::new(out.x, out.y, 0.0).normalize();
        assert!(n.dot(out) > 0.5, "normal {n:?} against {out:?}");
        fingers += 1;
    }
    assert!(fingers >= 2, "both fingers touch it");
    assert!(sim.pinches(mug));
    let _ = std::fs::remove_dir_all(dir);
}

/// The robot's armature is the plant's as well as the model's: computed torque from a model
/// with 0.1–0.9 kg·m² on the joints (15–130× the Panda's wrist link) makes rapier's arm follow
/// a commanded q̈ as it does without armature. With rapier's armature left at 0 the same
/// torques over-drive the arm (measured: joint 1 at 0.0170 rad after 0.2 s against 0.0100).
#[test]
fn the_plant_has_the_models_armature() {
    let mut scene = Scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/shelf-l.toml"),
    )
    .unwrap();
    let n = scene.start.len();
    let fingers = scene.robot.hand.as_ref().unwrap().joints.clone();
    // A different value per joint, so that a wrong slot would show.
    let armature: Vec<f64> = (0..n).map(|j| 0.1 * (j + 1) as f64).collect();
    scene.robot.robot = scene.robot.robot.with_armature(&armature);
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let qdd: Vec<f64> = (0..n)
        .map(|j| if j % 2 == 0 { 0.5 } else { -0.5 })
        .collect();
    let steps = 200;
    for _ in 0..steps {
        sim.step(&qdd).unwrap();
    }
    let t = steps as f64 * 1e-3;
    for (j, a) in qdd.iter().enumerate().filter(|(j, _)| !fingers.contains(j)) {
        let want = scene.start[j] + 0.5 * a * t * t;
        let got = sim.state().q[j];
        // ½ a t² = 0.01 rad; the semi-implicit Euler steps add a·t·dt/2 = 5e-5 and the
        // solver's constraint softness a little more: 1e-3 is a tenth of the motion.
        assert!((got - want).abs() < 1e-3, "joint {j}: {got} vs {want}");
    }
}
