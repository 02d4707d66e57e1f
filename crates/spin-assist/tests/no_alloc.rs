//! A controller step — belief updates included — allocates nothing after setup.

use nalgebra::Vector6;
use spin_assist::{AssistParams, Controller, Method, Observation};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
#[global_allocator]
static GLOBAL: spin_testkit::CountingAllocator = spin_testkit::CountingAllocator;

#[test]
fn controller_steps_allocate_nothing() {
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/clutter.toml"
    )))
    .unwrap();
    for method in Method::ALL {
        let mut c = Controller::new(
            &scene,
            method,
            ActionSpace::Se3,
            RmpParams::default(),
            AssistParams::default(),
        )
        .with_oracle_target(Some(2));
        c.reset(&scene.start);
        let qd = vec![0.1; scene.start.len()];
        let twist = Some(Vector6::new(0.05, 0.02, -0.05, 0.0, 0.0, 0.1));
        let obs = |t: f64| Observation {
            t,
            q: &scene.start,
            qd: &qd,
            operator_twist: twist,
            deflection: 0.5,
            grasp: false,
        };
        c.step(&obs(0.0));
        let count = spin_testkit::allocations_during(|| {
            for k in 1..=50 {
                c.step(&obs(k as f64 * 1e-3)); // 50 ms: five belief updates
            }
        });
        assert_eq!(count, 0, "{method}");
    }
}
