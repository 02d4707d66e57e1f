//! Sanity tests of the shared-autonomy controller in closed loop (fixed seeds; these check
//! the machinery, they are not the paper's findings).

use nalgebra::{Vector3, Vector6};
use spin_assist::{AssistParams, Controller, Method, Observation};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use spin_sim::route::RouteMap;
use spin_sim::KinematicSim;
use std::path::Path;

const DT: f64 = 1e-3;

fn repo() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `method` for `seconds` with a simulated operator `twist(t, tool position)` (speed
/// 0.15 m/s ↔ deflection 1); returns the controller and the final tool position.
fn episode(
    scene: &Scene,
    method: Method,
    seconds: f64,
    mut twist: impl FnMut(f64, &Vector3<f64>) -> Vector6<f64>,
    mut each: impl FnMut(f64, &Controller),
) -> Vector3<f64> {
    let mut c = Controller::new(
        scene,
        method,
        ActionSpace::Translation,
        RmpParams::default(),
        AssistParams::default(),
        scene.true_target,
    );
    let mut sim = KinematicSim::new(scene.start.clone(), DT);
    c.reset(&sim.q);
    let mut tool = scene.targets[0].pose.trans; // overwritten after the first step
    for k in 0..(seconds / DT) as usize {
        let v = if k == 0 {
            Vector6::zeros()
        } else {
            twist(sim.t, &tool)
        };
        let deflection = (v.fixed_rows::<3>(0).norm() / 0.15).min(1.0);
        let obs = Observation {
            t: sim.t,
            q: &sim.q,
            qd: &sim.qd,
            operator_twist: Some(v),
            deflection,
            grasp: false,
        };
        let qdd = c.step(&obs).clone();
        tool = c.policy_data().tcp_pose().trans;
        each(sim.t, &c);
        sim.step(qdd.as_slice());
    }
    tool
}

/// A person heading straight for `goal` at up to 0.15 m/s.
fn straight(goal: Vector3<f64>) -> impl FnMut(f64, &Vector3<f64>) -> Vector6<f64> {
    move |_, p| {
        let e = goal - p;
        let v = if e.norm() > 1e-9 {
            e * (0.15f64.min(2.0 * e.norm()) / e.norm())
        } else {
            e
        };
        Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0)
    }
}

#[test]
fn heading_straight_for_one_of_four_targets_makes_it_likely_within_a_second() {
    let dir = std::env::temp_dir().join(format!("spin-assist-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("four.toml");
    let mut text = format!("name = \"four\"\nrobot = \"{}\"\nstart = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398, 0.035, 0.035]\n[[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n", repo().join("robots/panda.toml").display());
    // Four targets ≥ 20 cm apart on the table, around the tool's start (0.31, 0, 0.49).
    for (i, (x, y)) in [(0.55, -0.25), (0.60, 0.0), (0.55, 0.25), (0.30, 0.35)]
        .iter()
        .enumerate()
    {
        text += &format!("[[target]]\nname = \"g{i}\"\nxyz = [{x}, {y}, 0.07]\nrpy = [3.141592653589793, 0, 0]\n");
    }
    std::fs::write(&path, text).unwrap();
    let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    for g in 0..4 {
        let goal = scene.targets[g].pose.trans;
        let mut first = None;
        episode(&scene, Method::BSpin, 1.0, straight(goal), |t, c| {
            if first.is_none() && c.belief()[1 + g] > 0.6 {
                first = Some(t);
            }
        });
        eprintln!("target g{g}: belief > 0.6 after {first:?} s");
        assert!(first.is_some_and(|t| t <= 1.0), "g{g}: {first:?}");
    }
}

#[test]
fn on_shelf_l_teleoperation_gets_in_and_the_myopic_methods_stall() {
    let scene = Scene::load(&repo().join("scenes/shelf-l.toml")).unwrap();
    let mug = scene.true_target.unwrap();
    let goal = scene.targets[mug].pose.trans;
    // The route a person would plan (the synthetic operators' planner, 8 cm margin).
    let route = RouteMap::new(&scene)
        .plan(&scene.start_tool_pose().trans, &goal, 0.08)
        .expect("a way in");
    let follower = |route: Vec<Vector3<f64>>| {
        let mut next = 0;
        move |_: f64, p: &Vector3<f64>| {
            while next + 1 < route.len() && (route[next] - p).norm() < 0.02 {
                next += 1;
            }
            let e = route[next] - p;
            let v = e * (0.15f64.min(2.0 * e.norm()) / e.norm().max(1e-9));
            Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0)
        }
    };
    for method in [Method::Pt, Method::Oracle, Method::Pa, Method::OSa] {
        let end = episode(&scene, method, 20.0, follower(route.clone()), |_, _| {});
        let d = (end - goal).norm();
        eprintln!("shelf-l, {method}: ends {:.1} cm from the mug", d * 100.0);
        if method == Method::Pt {
            assert!(d < 0.02, "{method}: {d}");
        } else {
            assert!(d > 0.10, "{method} should stall behind the L: {d}");
        }
    }
}
