//! A controller step — belief updates included — allocates nothing after setup: every method
//! with every likelihood, the hand open and closed.

use nalgebra::Vector6;
use spin_assist::{AssistParams, Controller, Likelihood, Method, Observation, Selection};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use std::sync::Arc;
#[global_allocator]
static GLOBAL: spin_testkit::CountingAllocator = spin_testkit::CountingAllocator;

#[test]
fn controller_steps_allocate_nothing() {
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/clutter.toml"
    )))
    .unwrap();
    // One geodesic field for every controller (the default guided attractor and the geodesic
    // likelihood need it; it depends on the scene and the guidance parameters alone).
    let field = Arc::new(Controller::geodesic_field(
        &scene,
        &scene.start_tool_pose().trans,
        &AssistParams::default(),
    ));
    let qd = vec![0.1; scene.start.len()];
    let twist = Some(Vector6::new(0.05, 0.02, -0.05, 0.0, 0.0, 0.1));
    for &likelihood in Likelihood::ALL {
        for &method in Method::ALL {
            let params = AssistParams {
                likelihood,
                ..AssistParams::default()
            };
            let mut c = Controller::new(
                &scene,
                method,
                ActionSpace::Se3,
                RmpParams::default(),
                params,
            )
            .with_geodesic_field(field.clone())
            .with_oracle_target(Some(2));
            c.reset(&scene.start);
            let obs = |t: f64, grasp: bool, select: Option<Selection>| Observation {
                t,
                q: &scene.start,
                qd: &qd,
                operator_twist: twist,
                deflection: 0.5,
                grasp,
                select,
            };
            c.step(&obs(0.0, false, None));
            // 50 ms open (five belief updates), the hand closing (the operator's hold
            // re-anchored, the target held), 50 ms closed, and open again.
            let count = spin_testkit::allocations_during(|| {
                for k in 1..=150 {
                    let grasp = (51..=100).contains(&k);
                    // A confirm and two cycle presses (E-SPIN's selections).
                    let select = match k {
                        20 => Some(Selection::Confirm),
                        110 | 120 => Some(Selection::Cycle),
                        _ => None,
                    };
                    c.step(&obs(k as f64 * 1e-3, grasp, select));
                }
            });
            assert_eq!(count, 0, "{method}, {} likelihood", likelihood.name());
        }
    }
}
