//! `cargo bench -p spin-assist`: one 1 kHz `controller_step` of B-SPIN for the Panda in
//! `clutter` (5 targets, myopic likelihoods from one resolve per goal at 100 Hz input, so
//! amortised over 10 steps, then the assisted resolve); and the same on the bundled mesh
//! arms' clutter scenes (`controller_step_bundled`: UR5e, FR3 with the Franka Hand), whose
//! collision spheres are fitted to their meshes.

use divan::{black_box, Bencher};
use nalgebra::Vector6;
use spin_assist::{AssistParams, Controller, Method, Observation};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;

fn main() {
    divan::main();
}

#[divan::bench]
fn controller_step_clutter(bencher: Bencher) {
    step(bencher, "clutter");
}

#[divan::bench(args = ["ur5e-clutter", "fr3-clutter"])]
fn controller_step_bundled(bencher: Bencher, scene: &str) {
    step(bencher, scene);
}

/// Times B-SPIN's step in the bundled scene `name`.
fn step(bencher: Bencher, name: &str) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(format!("{name}.toml"));
    let scene = Scene::load(&path).unwrap();
    let mut c = Controller::new(
        &scene,
        Method::BSpin,
        ActionSpace::Se3,
        RmpParams::default(),
        AssistParams::default(),
    );
    c.reset(&scene.start);
    let qd = vec![0.1; scene.start.len()];
    let twist = Some(Vector6::new(0.05, 0.02, -0.05, 0.0, 0.0, 0.1));
    let mut t = 0.0;
    bencher.bench_local(|| {
        t += 1e-3;
        let obs = Observation {
            t,
            q: &scene.start,
            qd: &qd,
            operator_twist: twist,
            deflection: 0.5,
            grasp: false,
            select: None,
        };
        black_box(c.step(&obs));
    });
}
