//! Episodes end with a recorded cause, on both backends; faults never panic.

use spin_assist::{AssistParams, Controller, Method};
use spin_io::mapping::Mapping;
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use spin_session::episode::{run, EpisodeConfig, Outcome};
use spin_session::operators::{profile, Operator, PROFILES};
use spin_session::route::RouteMap;
use spin_sim::{Backend, DynamicSim, Fault, KinematicSim, Mismatch};
use std::sync::Arc;

fn shelf_l() -> Scene {
    Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/shelf-l.toml"
    )))
    .unwrap()
}

fn episode(
    scene: &Scene,
    method: Method,
    operator: &str,
    seed: u64,
    backend: &mut dyn Backend,
) -> spin_session::episode::EpisodeResult {
    let cfg = EpisodeConfig {
        timeout: 30.0,
        ..EpisodeConfig::default()
    };
    let mut c = Controller::new(
        scene,
        method,
        ActionSpace::Translation,
        RmpParams::default(),
        AssistParams::default(),
    )
    .with_oracle_target(scene.true_target);
    let map = Arc::new(RouteMap::new(scene));
    let mut op = Operator::new(
        profile(operator).unwrap(),
        scene,
        map,
        ActionSpace::Translation,
        seed,
    );
    run(scene, &mut c, &mut op, &Mapping::default(), backend, &cfg)
}

#[test]
fn teleoperation_with_a_route_planner_succeeds_on_both_backends() {
    let s = shelf_l();
    let mut kin = KinematicSim::new(s.start.clone(), 1e-3);
    let a = episode(&s, Method::Pt, "planner", 3, &mut kin);
    let mut dynamic = DynamicSim::new(
        &s.robot.robot,
        s.start.clone(),
        1e-3,
        Mismatch {
            inertia_scale: 1.05,
            viscous: 0.05,
            coulomb: 0.02,
        },
    );
    let b = episode(&s, Method::Pt, "planner", 3, &mut dynamic);
    eprintln!(
        "kinematic: {:?} {:?}\ndynamic: {:?} {:?}",
        a.outcome, a.metrics, b.outcome, b.metrics
    );
    assert!(
        matches!(a.outcome, Outcome::Success { .. }),
        "{:?}",
        a.outcome
    );
    assert!(
        matches!(b.outcome, Outcome::Success { .. }),
        "{:?}",
        b.outcome
    );
    // The mismatched plant is not the kinematic backend in disguise.
    assert_ne!(a.metrics.tct, b.metrics.tct);
    assert!(a.metrics.min_clearance > 0.0 && b.metrics.min_clearance > 0.0);
}

#[test]
fn same_seed_same_episode_other_seed_other_episode() {
    let s = shelf_l();
    let go = |seed| {
        let mut kin = KinematicSim::new(s.start.clone(), 1e-3);
        episode(&s, Method::BSpin, "novice", seed, &mut kin)
    };
    let (a, b, c) = (go(5), go(5), go(6));
    assert_eq!(a.outcome, b.outcome);
    assert_eq!(a.metrics, b.metrics);
    assert_ne!(a.metrics, c.metrics);
}

/// A backend whose state turns NaN after 0.1 s.
struct Diverging(KinematicSim);

impl Backend for Diverging {
    fn state(&self) -> &spin_sim::JointState {
        &self.0.state
    }
    fn step(&mut self, qdd: &[f64]) -> Result<(), Fault> {
        self.0.step(qdd);
        if self.0.state.t > 0.1 {
            self.0.state.qd[3] = f64::NAN;
            return Err(Fault::NonFinite);
        }
        Ok(())
    }
}

#[test]
fn a_diverging_simulation_ends_as_a_recorded_failure() {
    let s = shelf_l();
    let mut b = Diverging(KinematicSim::new(s.start.clone(), 1e-3));
    let r = episode(&s, Method::BSpin, "direct", 1, &mut b);
    match r.outcome {
        Outcome::Fault { time, cause } => assert!(
            time > 0.1 && time < 0.11 && cause.contains("non-finite"),
            "{time} {cause}"
        ),
        other => panic!("{other:?}"),
    }
}

#[test]
fn unknown_profiles_list_the_valid_ones() {
    let e = profile("expert").unwrap_err();
    for p in PROFILES {
        assert!(e.contains(p.name), "{e}");
    }
    assert!(
        PROFILES.len() >= 6
            && PROFILES.iter().any(|p| !p.eases_off)
            && PROFILES.iter().any(|p| p.changes_mind_at.is_some())
    );
}
