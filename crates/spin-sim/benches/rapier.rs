//! `cargo bench -p spin-sim`: the rapier backend on `clutter` (the Panda, 5 objects on the
//! table, 11 obstacles) at 1 kHz — one physics step alone (`rapier_step`), and one closed-loop
//! control step (`closed_loop_step`: B-SPIN's controller step, then the physics step, the
//! operator moving the tool in a slow circle). Issue 6 asks for ≥ 20× real time on one
//! core: a closed-loop step within 50 µs.

use divan::{black_box, Bencher};
use nalgebra::Vector6;
use spin_assist::{AssistParams, Controller, Method, Observation};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use spin_sim::{Backend, RapierSim};

fn main() {
    divan::main();
}

fn clutter() -> Scene {
    Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/clutter.toml"
    )))
    .unwrap()
}

#[divan::bench]
fn rapier_step(bencher: Bencher) {
    let scene = clutter();
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let n = scene.start.len();
    bencher.bench_local(|| {
        // Hold the start posture (a PD on q̈) so the state stays put however long it runs.
        let qdd: Vec<f64> = (0..n)
            .map(|j| 100.0 * (scene.start[j] - sim.q()[j]) - 20.0 * sim.qd()[j])
            .collect();
        black_box(sim.step(&qdd)).unwrap();
    });
}

#[divan::bench]
fn closed_loop_step(bencher: Bencher) {
    let scene = clutter();
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let mut c = Controller::new(
        &scene,
        Method::BSpin,
        ActionSpace::Translation,
        RmpParams::default(),
        AssistParams::default(),
    );
    c.reset(&scene.start);
    let mut qdd = vec![0.0; scene.start.len()];
    bencher.bench_local(|| {
        let t = sim.t();
        let (s, co) = (t * 0.5).sin_cos();
        let twist = Vector6::new(0.05 * co, 0.05 * s, 0.0, 0.0, 0.0, 0.0);
        let obs = Observation {
            t,
            q: sim.q(),
            qd: sim.qd(),
            operator_twist: Some(twist),
            deflection: 0.33,
            grasp: false,
            select: None,
        };
        qdd.copy_from_slice(c.step(&obs).as_slice());
        black_box(sim.step(&qdd)).unwrap();
    });
}
