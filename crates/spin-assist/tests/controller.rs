//! Two rules of the controller checked against numbers worked out from the scene: which
//! target's object the gripper may approach (the approach corridor first), and the Javdani
//! likelihood's belief update.

use nalgebra::{Vector3, Vector6};
use spin_assist::{AssistParams, Attractor, Controller, Likelihood, Method, Observation, StepSize};
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::{RobotModel, Scene};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Writes and loads a Panda scene starting at home, with `body` (targets, obstacles).
fn scene(name: &str, body: &str) -> Scene {
    let home = RobotModel::load(&repo().join("robots/panda.toml"))
        .unwrap()
        .home;
    let text = format!(
        "name = \"{name}\"\nrobot = \"{}\"\nstart = {home:?}\n{body}",
        repo().join("robots/panda.toml").display()
    );
    // One file per call: the tests run in parallel threads of one process and may load a
    // scene of the same name at once.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let dir = std::env::temp_dir().join(format!("spin-assist-rules-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}-{call}.toml"));
    std::fs::write(&path, text).unwrap();
    Scene::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The tool at the Panda's home posture (base frame): (position, x axis).
fn home_tool() -> (Vector3<f64>, Vector3<f64>) {
    let s = scene(
        "probe",
        "[[target]]\nname = \"t\"\nxyz = [0.5, 0.0, 0.3]\nrpy = [3.141592653589793, 0, 0]\n",
    );
    let pose = s.start_tool_pose();
    (pose.trans, pose.rot.column(0).into())
}

/// A target grasped from above (approach axis straight down) at `at`, with shelf-l's 6 cm mug
/// (from 3 cm above the grasp point to 7 cm below it) when `mug`. Full precision: `{}` of an
/// f64 reads back to the same number.
fn target(name: &str, at: &Vector3<f64>, mug: bool) -> String {
    let object = if mug {
        "object = { shape = \"cylinder\", radius = 0.03, length = 0.1, xyz = [0, 0, 0.02] }\n"
    } else {
        ""
    };
    format!(
        "[[target]]\nname = \"{name}\"\nxyz = [{}, {}, {}]\nrpy = [3.141592653589793, 0, 0]\n{object}",
        at.x, at.y, at.z
    )
}

/// The smallest sphere clearance a policy step at `q` reports with `active` the target whose
/// object the gripper may approach: it depends on the state and `active` alone (the pairs
/// left out), not on the weights or the twist.
fn clearance(scene: &Scene, q: &[f64], active: Option<usize>) -> f64 {
    let policy = Policy::new(scene, RmpParams::default());
    let mut data = PolicyData::new(&policy);
    let weights = LeafWeights::operator_only(scene.targets.len());
    let input = StepInput {
        dt: 1e-3,
        operator_twist: None,
        action_space: ActionSpace::Translation,
        weights: &weights,
        active_target: active,
        grasp: false,
        goal_points: None,
    };
    policy.step(&mut data, q, &vec![0.0; q.len()], &input);
    data.report.min_clearance
}

/// The controller's first two steps at the start (at rest, the operator pushing along +x);
/// the smallest sphere clearance each reports.
fn controller_clearances(scene: &Scene, method: Method, oracle: Option<usize>) -> [f64; 2] {
    let mut params = AssistParams::default();
    params.guidance.attractor = Attractor::Straight; // no field: every goal has a way, fade 1
    let mut c = Controller::new(
        scene,
        method,
        ActionSpace::Translation,
        RmpParams::default(),
        params,
    )
    .with_oracle_target(oracle);
    let q = scene.start.clone();
    let qd = vec![0.0; q.len()];
    c.reset(&q);
    [0.0, 1e-3].map(|t| {
        c.step(&Observation {
            t,
            q: &q,
            qd: &qd,
            operator_twist: Some(Vector6::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0)),
            deflection: 0.33,
            grasp: false,
            select: None,
        });
        c.policy_data().report.min_clearance
    })
}

/// The active target: the one whose approach corridor the tool is in (within 2 cm of the
/// grasp's approach axis, up to 15 cm back along it), even when another grasp point is
/// nearer; outside every corridor (3 cm off the axis, or 16 cm back) the most weighted goal
/// of the last step, and with none weighted (PT; any method's first step) the nearest.
///
/// Scene: mug `a` below the tool on the approach axis (`back` along it, `off` sideways), mug
/// `b` 9 cm to the side and 6 cm down — its grasp point 10.8 cm from the tool, nearer than
/// a's (≥ 14 cm) in every case — and b's mug the nearest object to the gripper (≈ 5 cm; a's
/// ≈ 9 cm). So the clearance a step reports tells which target's object the gripper's pairs
/// were left out for: a active, it is the gripper–b gap; b active, something larger. The
/// controller's is compared with a bare policy step's at the same state for each choice, for
/// equality (the same sphere–part distances, bit for bit).
#[test]
fn the_gripper_may_approach_the_target_whose_corridor_it_is_in() {
    let (tool, x) = home_tool();
    let side = Vector3::new(x.x, x.y, 0.0).normalize();
    let down = Vector3::new(0.0, 0.0, -1.0);
    for (back, off, in_corridor) in [(0.14, 0.0, true), (0.14, 0.03, false), (0.16, 0.0, false)] {
        let a = tool + down * back - side * off;
        let b = tool + side * 0.09 + down * 0.06;
        let s = scene(
            "corridor",
            &(target("a", &a, true) + &target("b", &b, true)),
        );
        let (with_a, with_b) = (
            clearance(&s, &s.start, Some(0)),
            clearance(&s, &s.start, Some(1)),
        );
        assert!(
            with_a < with_b,
            "the scene must tell the two apart: {with_a} (a active) vs {with_b} (b active)"
        );
        assert!((b - tool).norm() < (a - tool).norm(), "b is the nearest");
        // PT weighs no goal: the corridor, else the nearest (b).
        let [pt, _] = controller_clearances(&s, Method::Pt, None);
        let expected = if in_corridor { with_a } else { with_b };
        eprintln!("back {back}, off {off}: PT step clearance {pt:.5}; a active {with_a:.5}, b active {with_b:.5}");
        assert_eq!(
            pt, expected,
            "back {back}, off {off}, in a's corridor: {in_corridor}"
        );
        // ORACLE told a: its first step weighs no goal yet (b, the nearest, outside the
        // corridor); from the second, a carries all the weight, so a is active anyway.
        let [first, second] = controller_clearances(&s, Method::Oracle, Some(0));
        assert_eq!(
            first, expected,
            "ORACLE's first step, back {back}, off {off}"
        );
        assert_eq!(
            second, with_a,
            "ORACLE's second step: a weighted, back {back}, off {off}"
        );
    }
}

/// Javdani et al.'s likelihood scores each goal by how much the operator's motion reduces its
/// Euclidean cost-to-go: `J_g = s (1 − cos∠(v_h, g − x))` ([`Likelihood::Javdani`]). Three
/// bare goals 15 cm from the tool — ahead along +x, at 60° and at 90° — and the operator
/// pushing along +x at full deflection (s = 1): J = (0, ½, 1). With the step size fixed at 1,
/// no switching (λ = 0) and the floor not reached, each update multiplies the belief by
/// `e^{−β Δt J}`, so after N updates at Δt = 1/64 s (exact in binary) from uniform
/// `b_g ∝ e^{−N β Δt J_g}`: for N = 10, β = 20/s, `∝ (1, e^{−1.5625}, e^{−3.125})` =
/// (1, 0.2096, 0.0439), normalised (0.7977, 0.1672, 0.0351). Checked to 1e-12: the goal
/// positions are written at full precision, so the cosines are 1, ½ and 0 to a few ulp, and
/// the rest is the rounding of a few hundred operations (measured: 1.4e-16). A wall between
/// the tool and the goal ahead changes nothing: the Euclidean cost-to-go ignores obstacles
/// (and the robot) — where the myopic likelihood, whose predicted velocities are resolves
/// with the wall's collision leaves, does change.
#[test]
fn the_javdani_likelihood_favours_the_goal_whose_distance_the_motion_reduces_most() {
    let (tool, _) = home_tool();
    let (c60, s60) = (0.5, 3f64.sqrt() / 2.0);
    let goals = [
        tool + Vector3::new(0.15, 0.0, 0.0),
        tool + Vector3::new(0.15 * c60, 0.15 * s60, 0.0),
        tool + Vector3::new(0.0, 0.15, 0.0),
    ];
    let body: String = goals
        .iter()
        .enumerate()
        .map(|(i, g)| target(&format!("g{i}"), g, false))
        .collect();
    let wall = format!(
        "[[obstacle]]\nname = \"wall\"\nshape = \"box\"\nsize = [0.01, 0.2, 0.2]\nxyz = [{}, {}, {}]\n",
        tool.x + 0.10,
        tool.y,
        tool.z
    );
    let mut params = AssistParams::default();
    params.guidance.attractor = Attractor::Straight;
    params.belief.step = StepSize::Fixed(1.0);
    params.belief.switch_rate = 0.0;
    params.update_period = 1.0 / 64.0;
    let beta = params.belief.beta;
    let n = 10;
    let costs = [0.0, 1.0 - c60, 1.0];
    let weights = costs.map(|j| (-(n as f64) * beta / 64.0 * j).exp());
    let sum: f64 = weights.iter().sum();
    let expected = weights.map(|w| w / sum);
    assert!(expected.iter().all(|&b| b > params.belief.floor));
    // The belief after the N updates in `s` with `likelihood`.
    let belief = |s: &Scene, likelihood: Likelihood| {
        let mut c = Controller::new(
            s,
            Method::OSa, // goals only: no `user` hypothesis in the belief
            ActionSpace::Translation,
            RmpParams::default(),
            AssistParams {
                likelihood,
                ..params
            },
        );
        let q = s.start.clone();
        let qd = vec![0.0; q.len()];
        c.reset(&q);
        for k in 0..n {
            c.step(&Observation {
                t: k as f64 / 64.0,
                q: &q,
                qd: &qd,
                operator_twist: Some(Vector6::new(0.15, 0.0, 0.0, 0.0, 0.0, 0.0)),
                deflection: 1.0,
                grasp: false,
                select: None,
            });
        }
        c.belief().to_vec()
    };
    let mut myopic = Vec::new();
    for (name, extra) in [("javdani", String::new()), ("javdani-wall", wall)] {
        let s = scene(name, &(body.clone() + &extra));
        let b = belief(&s, Likelihood::Javdani);
        myopic.push(belief(&s, Likelihood::Myopic));
        eprintln!(
            "{name}: belief {b:?}, expected {expected:?}; myopic {:?}",
            myopic.last().unwrap()
        );
        for g in 0..3 {
            assert!(
                (b[g] - expected[g]).abs() < 1e-12,
                "{name}: goal {g}: {} vs {}",
                b[g],
                expected[g]
            );
        }
        assert!(b[0] > b[1] && b[1] > b[2]);
    }
    // The wall is no decoration: it moves the myopic belief (measured: by 0.077, on the
    // goal at 90°; asked: more than 1e-3, far above rounding).
    let moved = (0..3)
        .map(|g| (myopic[0][g] - myopic[1][g]).abs())
        .fold(0.0, f64::max);
    assert!(
        moved > 1e-3,
        "the wall should change the myopic belief: {myopic:?}"
    );
}
