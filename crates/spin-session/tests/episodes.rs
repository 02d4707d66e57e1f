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

/// A bundled scene by name.
fn bundled(name: &str) -> Scene {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Scene::load(&repo.join(format!("scenes/{name}.toml"))).unwrap_or_else(|e| panic!("{e}"))
}

fn shelf_l() -> Scene {
    bundled("shelf-l")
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
            viscous_rate: 0.2,
            coulomb_accel: 0.05,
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
    // That the mismatched plant is not the kinematic backend in disguise is measured, sign
    // and size, by `the_mismatched_plant_lags_and_sags_as_its_inertia_scale_predicts`.
    assert!(a.metrics.min_clearance > 0.0 && b.metrics.min_clearance > 0.0);
}

/// The dynamic backend's plant is this episode's mismatch: 5 % heavier than the controller's
/// model (every mass, first moment and rotational inertia × 1.05, so M = 1.05 M̂ and
/// h = 1.05 ĥ) with joint friction. From rest the friction is zero (b_j q̇ and
/// c_j tanh(q̇/0.01) at q̇ = 0) and h = g, so computed torque τ = M̂ q̈* + ĝ gives the plant
/// `q̈ = M⁻¹(τ − h) = q̈*/1.05 − (0.05/1.05) M̂⁻¹ ĝ`, where the kinematic backend executes
/// q̈* itself: the difference, `−(0.05/1.05)(q̈* + M̂⁻¹ ĝ)`, is the plant lagging the command
/// by 4.76 % and sagging under 4.76 % of the gravity the model compensates. Measured from
/// one 1 ms step of each backend (q̇ = Δt q̈ exactly, semi-implicit Euler from rest) against
/// that formula with M̂ and ĝ from CRBA and RNEA, to 1e-11 relative: the plant's ABA and a
/// Cholesky solve of the CRBA matrix are two roundings of the same numbers (measured:
/// 2e-14 on accelerations of ~1 rad/s²), where the effect measured is 5e-2 of them.
#[test]
fn the_mismatched_plant_lags_and_sags_as_its_inertia_scale_predicts() {
    let s = shelf_l();
    let robot = &s.robot.robot;
    let dt = 1e-3;
    let mismatch = Mismatch {
        inertia_scale: 1.05,
        viscous_rate: 0.2,
        coulomb_accel: 0.05,
    };
    let mut data = spin_model::RobotData::new(robot);
    let m = spin_model::crba(robot, &mut data, &s.start).clone();
    let g = spin_model::gravity(robot, &mut data, &s.start).clone();
    let free_fall = -m.clone().cholesky().unwrap().solve(&g); // M̂⁻¹(−ĝ)
    let n = s.start.len();
    // Commanded accelerations: none, and 1 rad/s² on the shoulder and the elbow.
    let mut lift = nalgebra::DVector::zeros(n);
    lift[1] = 1.0;
    lift[3] = -1.0;
    for qdd_star in [nalgebra::DVector::zeros(n), lift] {
        let mut kin = KinematicSim::new(s.start.clone(), dt);
        kin.step(qdd_star.as_slice());
        let mut dynamic = DynamicSim::new(robot, s.start.clone(), dt, mismatch);
        dynamic.step(qdd_star.as_slice()).unwrap();
        let executed = |qd: &[f64]| nalgebra::DVector::from_column_slice(qd) / dt;
        let difference = executed(&dynamic.state().qd) - executed(&kin.state.qd);
        let predicted = (&qdd_star - &free_fall) * (-0.05 / 1.05);
        let err = (&difference - &predicted).amax();
        eprintln!(
            "q̈* = {:?}: dynamic − kinematic q̈ = {:.4?}, predicted {:.4?} (error {err:.1e})",
            qdd_star.as_slice(),
            difference.as_slice(),
            predicted.as_slice()
        );
        assert!(err <= 1e-11 * (1.0 + predicted.amax()), "{err}");
        assert!(predicted.amax() > 1e-3, "a difference to measure");
    }
    // The sag's sign, in the task: with nothing commanded the tool starts to fall (its height
    // after two steps, Δz ≈ 3 Δt² (J q̈)_z, below the start) where the kinematic backend's
    // stays exactly put.
    let mut dynamic = DynamicSim::new(robot, s.start.clone(), dt, mismatch);
    for _ in 0..2 {
        dynamic.step(&vec![0.0; n]).unwrap();
    }
    let dz = s.tool_pose(&dynamic.state().q).trans.z - s.start_tool_pose().trans.z;
    eprintln!("tool height after 2 ms, nothing commanded: {dz:.3e} m");
    assert!(dz < 0.0, "the heavier plant should sag: {dz}");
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

/// The bundled shelf-toy: the Panda at its ready pose, the tool in free space above the objects.
fn shelf_toy() -> Scene {
    bundled("shelf-toy")
}

/// The trace of a PT session of `scene` played from `log` through `mapping` (kinematic).
fn pt_session(
    scene: &Scene,
    log: &spin_io::log::InputLog,
    mapping: &Mapping,
    cfg: &EpisodeConfig,
) -> spin_session::episode::Trace {
    let mut c = Controller::new(
        scene,
        Method::Pt,
        ActionSpace::Translation,
        RmpParams::default(),
        AssistParams::default(),
    );
    let mut backend = KinematicSim::new(scene.start.clone(), cfg.dt);
    let mut input = spin_session::input::LogInput::new(log, 0.0);
    let r = run(scene, &mut c, &mut input, mapping, &mut backend, cfg);
    r.trace.expect("recorded")
}

/// The clutch (a dead-man button): with the `spin-clutch` preset, a second of the cap pushed
/// away with the clutch released moves nothing, the same push with it held moves the tool
/// forward; and the view frame turns that push with the operator's view.
#[test]
fn the_clutch_passes_the_cap_only_while_held_and_the_view_frame_turns_it() {
    use spin_io::log::{InputLog, Sample};
    let scene = shelf_toy();
    let clutch = 1 << 1;
    let push = |t: f64, buttons: u32| Sample {
        t,
        axes: [0.0, -0.6, 0.0, 0.0, 0.0, 0.0],
        buttons,
    };
    // 1 s released, then 1 s held, at 100 Hz; and the same with the cap let go in the first.
    let log = InputLog {
        samples: (0..200)
            .map(|k| push(k as f64 * 0.01, if k < 100 { 0 } else { clutch }))
            .collect(),
        ..InputLog::default()
    };
    let mut let_go = log.clone();
    for s in &mut let_go.samples[..100] {
        s.axes = [0.0; 6];
    }
    let cfg = EpisodeConfig {
        timeout: 2.0,
        record_trace: true,
        ..EpisodeConfig::default()
    };
    let tool_moves = |mapping: &Mapping, log: &InputLog| {
        let tool = pt_session(&scene, log, mapping, &cfg).tool;
        let at = |k: usize| nalgebra::Vector3::from(tool[k]);
        (at(99) - at(0), at(199) - at(100))
    };
    let m = spin_io::mapping::preset("spin-clutch").unwrap();
    let (released, held) = tool_moves(&m, &log);
    // Released, the push is no input at all: the arm does what it does with the cap let go
    // (PT's hold settling the start posture by a few mm), to the bit.
    let (no_input, _) = tool_moves(&m, &let_go);
    assert_eq!(released, no_input);
    assert!(released.norm() < 0.005, "released: moved {released:?}");
    assert!(held.x > 0.05 && held.y.abs() < 0.01, "held: moved {held:?}");
    // The same push through the view of an operator on the robot's left (+y) facing it: the
    // tool moves along −y, away from them.
    let view = *nalgebra::Rotation3::from_axis_angle(
        &nalgebra::Vector3::z_axis(),
        -std::f64::consts::FRAC_PI_2,
    )
    .matrix();
    let mut m = m.with_view(view);
    m.frame = spin_io::mapping::Frame::View;
    let (_, held) = tool_moves(&m, &log);
    assert!(
        -held.y > 0.05 && held.x.abs() < 0.01,
        "view frame: moved {held:?}"
    );
}

/// A scene's `[view]` is the operator's view frame, in the base frame; a mapping in the view
/// frame is refused, saying how to add one, for a scene without it.
#[test]
fn a_scenes_view_sets_the_view_frame_and_a_view_mapping_needs_one() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(repo.join("scenes/shelf-toy.toml")).unwrap();
    let robot = repo.join("robots/panda.toml");
    let text = text.replace(
        "\"../robots/panda.toml\"",
        &format!("\"{}\"", robot.display()),
    ) + "\n[view]\nrpy = [0.0, 0.0, -1.5707963267948966]\n";
    let dir = std::env::temp_dir().join(format!("spin-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("viewed.toml");
    std::fs::write(&path, text).unwrap();
    let viewed = Scene::load(&path).unwrap();
    let view = viewed.view.expect("the scene's view");
    // x (away from the operator) is the base's −y, z is up.
    let away = view * nalgebra::Vector3::x();
    assert!(
        (away - nalgebra::Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12,
        "{away}"
    );
    assert!((view * nalgebra::Vector3::z() - nalgebra::Vector3::z()).norm() < 1e-12);
    let m = spin_io::mapping::preset("spin-view").unwrap();
    assert_eq!(
        spin_session::spec::for_world(&m, &viewed).unwrap().view,
        view
    );
    let plain = shelf_l();
    let e = spin_session::spec::for_world(&m, &plain)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'spin-view'") && e.contains("[view]") && e.contains("shelf-l"),
        "{e}"
    );
    // A base-frame mapping needs no view.
    assert!(spin_session::spec::for_world(&Mapping::default(), &plain).is_ok());
    std::fs::remove_dir_all(&dir).ok();
}

/// A mapping's command smoothing reaches the controller: with `spin-smooth` (τ = 0.05 s) a
/// step of the cap gives the controller a twist that rises without a jump and settles on the
/// mapped one; the log's twist is the smoothed one. Without smoothing it is the mapped twist.
#[test]
fn the_mappings_command_smoothing_is_the_twist_the_controller_is_given() {
    use spin_io::log::{InputLog, Sample};
    let scene = shelf_toy();
    // The cap pushed away at 100 Hz for 1 s.
    let log = InputLog {
        samples: (0..100)
            .map(|k| Sample {
                t: k as f64 * 0.01,
                axes: [0.0, -0.6, 0.0, 0.0, 0.0, 0.0],
                buttons: 0,
            })
            .collect(),
        ..InputLog::default()
    };
    let cfg = EpisodeConfig {
        timeout: 1.0,
        record_trace: true,
        ..EpisodeConfig::default()
    };
    let given = |mapping: &Mapping| {
        let states = pt_session(&scene, &log, mapping, &cfg).states;
        states.iter().map(|s| s.twist[0]).collect::<Vec<f64>>()
    };
    let mapped = Mapping::default().twist(&log.samples[0].axes, &nalgebra::Matrix3::identity())[0];
    let raw = given(&Mapping::default());
    assert!(
        raw.iter().all(|&v| v == mapped),
        "without smoothing: the mapped twist"
    );
    let smooth = given(&spin_io::mapping::preset("spin-smooth").unwrap());
    // At the first sample (one control period in) it has barely moved; after 0.05 s (τ) it
    // is at 1 − 2/e = 26 % of the step; after 0.5 s (10 τ) within 0.1 %.
    assert!(
        smooth[0] > 0.0 && smooth[0] < 0.01 * mapped,
        "{}",
        smooth[0]
    );
    assert!(
        (smooth[5] / mapped - (1.0 - 2.0 / std::f64::consts::E)).abs() < 0.05,
        "{}",
        smooth[5] / mapped
    );
    assert!(
        (smooth[50] / mapped - 1.0).abs() < 1e-3,
        "{}",
        smooth[50] / mapped
    );
    assert!(
        smooth.windows(2).all(|w| w[1] >= w[0]),
        "rises monotonically"
    );
}
