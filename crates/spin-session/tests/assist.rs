//! Sanity tests of the shared-autonomy controller in closed loop (fixed seeds; these check
//! the machinery, they are not the paper's findings).

use nalgebra::{Vector3, Vector6};
use spin_assist::{AssistParams, Attractor, Controller, Method, Observation};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use spin_session::route::RouteMap;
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
    twist: impl FnMut(f64, &Vector3<f64>) -> Vector6<f64>,
    each: impl FnMut(f64, &Controller),
) -> Vector3<f64> {
    episode_with(scene, method, AssistParams::default(), seconds, twist, each)
}

/// [`episode`] with the given assistance parameters.
fn episode_with(
    scene: &Scene,
    method: Method,
    params: AssistParams,
    seconds: f64,
    mut twist: impl FnMut(f64, &Vector3<f64>) -> Vector6<f64>,
    mut each: impl FnMut(f64, &Controller),
) -> Vector3<f64> {
    let mut c = Controller::new(
        scene,
        method,
        ActionSpace::Translation,
        RmpParams::default(),
        params,
    )
    .with_oracle_target(scene.true_target);
    let mut sim = KinematicSim::new(scene.start.clone(), DT);
    c.reset(&sim.state.q);
    let mut tool = scene.targets[0].pose.trans; // overwritten after the first step
    for k in 0..(seconds / DT) as usize {
        let v = if k == 0 {
            Vector6::zeros()
        } else {
            twist(sim.state.t, &tool)
        };
        let deflection = (v.fixed_rows::<3>(0).norm() / 0.15).min(1.0);
        let obs = Observation {
            t: sim.state.t,
            q: &sim.state.q,
            qd: &sim.state.qd,
            operator_twist: Some(v),
            deflection,
            grasp: false,
            select: None,
        };
        let qdd = c.step(&obs).clone();
        tool = c.policy_data().tcp_pose().trans;
        each(sim.state.t, &c);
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

/// Four targets ≥ 20 cm apart on the table, around the tool's start (0.31, 0, 0.49).
fn four_targets() -> Scene {
    four_targets_with("four", "")
}

/// [`four_targets`] with more obstacles (scene-file text), as scene `name`.
fn four_targets_with(name: &str, obstacles: &str) -> Scene {
    let dir = std::env::temp_dir().join(format!("spin-assist-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    let mut text = format!("name = \"{name}\"\nrobot = \"{}\"\nstart = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398, 0.035, 0.035]\n[[obstacle]]\nname = \"table\"\nshape = \"halfspace\"\nnormal = [0, 0, 1]\n{obstacles}", repo().join("robots/panda.toml").display());
    for (i, (x, y)) in [(0.55, -0.25), (0.60, 0.0), (0.55, 0.25), (0.30, 0.35)]
        .iter()
        .enumerate()
    {
        text += &format!("[[target]]\nname = \"g{i}\"\nxyz = [{x}, {y}, 0.07]\nrpy = [3.141592653589793, 0, 0]\n");
    }
    std::fs::write(&path, text).unwrap();
    Scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The take-over: an operator heading straight for one of four targets at 0.15 m/s hands
/// the lead to the assistance within 0.5 s (operator weight ≤ 0.2: `user` loses at
/// β τ = 6/s of log-odds once no deficit shows) and makes the target the leading hypothesis
/// at ≥ 0.8 within 2.5 s. Measured at β = 20/s: 0.12–0.19 s and 0.43–0.54 s; the slowest is a
/// target between two others, whose neighbours' predicted velocities are only ~30° off the
/// operator's (1 − cos = 0.13), so its log-odds against each grow at β s · 0.13 (≈ 0.7/s at
/// β = 10, 1.4/s at 20).
#[test]
fn a_clean_approach_gives_the_assistance_the_lead_and_the_goal_the_belief() {
    let scene = four_targets();
    for g in 0..4 {
        let goal = scene.targets[g].pose.trans;
        let (mut confident, mut leads) = (None, None);
        episode(&scene, Method::BSpin, 4.0, straight(goal), |t, c| {
            if confident.is_none() && c.belief()[1 + g] >= 0.8 {
                confident = Some(t);
            }
            if leads.is_none() && c.weights().operator <= 0.2 {
                leads = Some(t);
            }
        });
        eprintln!("target g{g}: belief ≥ 0.8 after {confident:?} s, operator weight ≤ 0.2 after {leads:?} s");
        assert!(confident.is_some_and(|t| t <= 2.5), "g{g}: {confident:?}");
        assert!(leads.is_some_and(|t| t <= 0.5), "g{g}: {leads:?}");
    }
}

/// A person heading for `goal` until `switch` seconds, then straight up at 0.15 m/s.
fn towards_then_up(
    goal: Vector3<f64>,
    switch: f64,
) -> impl FnMut(f64, &Vector3<f64>) -> Vector6<f64> {
    let mut towards = straight(goal);
    move |t, p| {
        if t < switch {
            towards(t, p)
        } else {
            Vector6::new(0.0, 0.0, 0.15, 0.0, 0.0, 0.0)
        }
    }
}

/// The hand-back: once the assistance leads towards g1, the operator asks for what it does not
/// do — straight up, where no target is. The command is not executed (the tracking deficit),
/// so `user` gains and the tool follows the operator again: operator weight ≥ 0.5 and the tool
/// rising at ≥ half the commanded speed within 1.0 s of the switch (measured: 0.26 s and
/// 0.15 s). The episode runs 1.5 s past the switch, so a hand-back later than the bound is seen
/// late, not missed; and the same operator without the switch keeps the assistance in the lead
/// over that second (operator weight < 0.5 throughout; measured: at most 0.027): it is the
/// ask that hands control back, not the approach to g1 by itself.
#[test]
fn asking_for_what_the_assistance_does_not_do_hands_control_back_within_a_second() {
    let scene = four_targets();
    let goal = scene.targets[1].pose.trans;
    let (switch, seconds) = (1.5, 3.0);
    let mut unswitched = 0.0f64;
    episode(
        &scene,
        Method::BSpin,
        switch + 1.0,
        towards_then_up(goal, f64::INFINITY),
        |t, c| {
            if t >= switch {
                unswitched = unswitched.max(c.weights().operator);
            }
        },
    );
    let (mut weight_back, mut moving_up, mut led, mut last) = (None, None, false, 0.0);
    episode(
        &scene,
        Method::BSpin,
        seconds,
        towards_then_up(goal, switch),
        |t, c| {
            last = t;
            if t < switch {
                led = c.weights().operator < 0.2;
                return;
            }
            if weight_back.is_none() && c.weights().operator >= 0.5 {
                weight_back = Some(t - switch);
            }
            if moving_up.is_none() && c.policy_data().tcp_twist()[2] >= 0.075 {
                moving_up = Some(t - switch);
            }
        },
    );
    eprintln!("hand-back: operator weight ≥ 0.5 after {weight_back:?} s, tool rising after {moving_up:?} s; without the switch the operator weight stays ≤ {unswitched:.3}");
    assert!(led, "the assistance should lead before the switch");
    assert!(
        last - switch > 1.0 + 0.25,
        "the episode must outlast the bound"
    );
    assert!(unswitched < 0.5, "without the ask: {unswitched}");
    assert!(weight_back.is_some_and(|t| t <= 1.0), "{weight_back:?}");
    assert!(moving_up.is_some_and(|t| t <= 1.0), "{moving_up:?}");
}

/// The stall: a wall (top 0.30 m) stands on the straight line from the start to g1. With the
/// paper's straight attractor, heading for g1 hands the lead to the assistance in free space,
/// and the attractor then drives the tool into the wall, where it stops. The operator's
/// command is not executed there (the tracking deficit), so control comes back to them:
/// operator weight ≥ 0.5 within 1.0 s of the stall (the tool no longer moving towards the wall,
/// faster than 1 cm/s, while the operator pushes on; it slides down the wall's face at
/// 4–7 cm/s; measured: 0.32 s after the stall at 0.93 s), and the operator's way up then gets
/// the tool over the wall. Control must come back before the operator changes what they ask
/// (the switch to "up" at 4 s would hand it back by itself, as the hand-back test shows), and
/// without the wall the same operator keeps the assistance in the lead over the same second
/// (operator weight < 0.5; measured: at most 0.067): it is the stall that hands control back.
#[test]
fn a_stall_at_a_wall_hands_control_back_within_a_second() {
    let wall = "[[obstacle]]\nname = \"wall\"\nshape = \"box\"\nsize = [0.02, 0.4, 0.3]\nxyz = [0.47, 0.0, 0.15]\n";
    let scene = four_targets_with("wall", wall);
    let goal = scene.targets[1].pose.trans;
    let mut params = AssistParams::default();
    params.guidance.attractor = Attractor::Straight;
    let mut no_wall = Vec::new();
    episode_with(
        &four_targets(),
        Method::BSpin,
        params,
        3.0,
        towards_then_up(goal, f64::INFINITY),
        |t, c| no_wall.push((t, c.weights().operator)),
    );
    let (mut led, mut stall, mut back) = (false, None, None);
    let switch = 4.0;
    let end = episode_with(
        &scene,
        Method::BSpin,
        params,
        7.0,
        towards_then_up(goal, switch),
        |t, c| {
            // Towards the wall (+x): the wall stops that, the tool slides down its face.
            let towards_wall = c.policy_data().tcp_twist()[0];
            if stall.is_none() {
                led |= c.weights().operator <= 0.2;
                if led && towards_wall < 0.01 {
                    stall = Some(t);
                }
            }
            if let (Some(s), None) = (stall, back) {
                if c.weights().operator >= 0.5 {
                    back = Some(t - s);
                }
            }
        },
    );
    eprintln!("wall: stall at {stall:?} s (assistance led before it: {led}), operator weight ≥ 0.5 after {back:?} s; tool ends at z = {:.3}", end.z);
    assert!(led, "the assistance should lead before the stall");
    assert!(stall.is_some_and(|t| t < switch), "{stall:?}");
    assert!(back.is_some_and(|t| t <= 1.0), "{back:?}");
    let (stall, back) = (stall.unwrap(), back.unwrap());
    assert!(
        stall + back < switch,
        "back only after the operator's switch"
    );
    let unstalled = no_wall
        .iter()
        .filter(|(t, _)| (stall..=stall + 1.0).contains(t))
        .map(|(_, w)| *w)
        .fold(0.0, f64::max);
    eprintln!("without the wall, the operator weight over the same second stays ≤ {unstalled:.3}");
    assert!(
        stall + 1.0 < 3.0 && unstalled < 0.5,
        "without the wall: {unstalled}"
    );
    assert!(
        end.z > 0.32,
        "the operator should get the tool over the wall: {end:?}"
    );
}

#[test]
fn on_shelf_l_teleoperation_gets_in_the_straight_attractors_stall_and_the_guided_one_does_not() {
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
    let mut straight_attractors = AssistParams::default();
    straight_attractors.guidance.attractor = Attractor::Straight;
    for method in [Method::Pt, Method::Oracle, Method::Pa, Method::OSa] {
        let end = episode_with(
            &scene,
            method,
            straight_attractors,
            20.0,
            follower(route.clone()),
            |_, _| {},
        );
        let d = (end - goal).norm();
        eprintln!(
            "shelf-l, {method}, straight attractor: ends {:.1} cm from the mug",
            d * 100.0
        );
        if method == Method::Pt {
            assert!(d < 0.02, "{method}: {d}");
        } else {
            assert!(d > 0.10, "{method} should stall behind the L: {d}");
        }
    }
    // The guided attractor knows the way over the board: ORACLE alone gets over it and down
    // behind it to the mug (measured: 0.6 cm from the grasp point; the success radius is
    // 2 cm), where the straight attractor stalls 30 cm away in front of the board.
    let end = episode(
        &scene,
        Method::Oracle,
        20.0,
        |_, _| Vector6::zeros(),
        |_, _| {},
    );
    let d = (end - goal).norm();
    eprintln!(
        "shelf-l, ORACLE, guided attractor: ends {:.1} cm from the mug",
        d * 100.0
    );
    assert!(
        d < 0.02,
        "the guided ORACLE should get over the board to the mug: {end:?}"
    );
}
