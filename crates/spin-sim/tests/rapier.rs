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
            "name = \"{name}\"\nrobot = \"{}\"\nstart = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.035, 0.035]\n\n{rest}",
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
        // Upright still: its orientation is the scene's.
        let start = &scene
            .targets
            .iter()
            .find(|t| t.name == name)
            .unwrap()
            .object[0]
            .pose;
        assert!((pose.rot - start.rot).norm() < 1e-3, "{name} tipped over");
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
