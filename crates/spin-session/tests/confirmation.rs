//! E-SPIN's explicit selection in closed loop on the bundled Panda in `clutter` (kinematic
//! backend, 1 kHz): a `confirm` press is evidence for the target pointed at, B-SPIN ignores
//! it, and an operator who moves away overrides it.
//!
//! Numbers these tests print (`cargo test -p spin-session --test confirmation -- --nocapture`)
//! are the ones quoted in the issue notes.

use nalgebra::{Vector3, Vector6};
use spin_assist::{AssistParams, Controller, Method, Observation, Selection};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use spin_sim::KinematicSim;
use std::path::Path;

const DT: f64 = 1e-3;

fn clutter() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/clutter.toml");
    Scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// What a run saw at the end, and when (if ever) the tool came within 3 cm of `towards`.
struct Run {
    belief: Vec<f64>,
    operator_weight: f64,
    selection: Option<(usize, f64)>,
    pointed_at_press: Option<usize>,
    arrived: Option<f64>,
}

/// `method` from the start for `seconds`: `confirm` pressed at 10 ms, then from `push_from` on
/// the operator pushing at 0.1 m/s (deflection 2/3) towards the point 10 cm above target
/// `towards` (none before: the press points along the tool's approach axis).
fn run(method: Method, params: AssistParams, seconds: f64, push_from: f64, towards: usize) -> Run {
    let scene = clutter();
    let mut c = Controller::new(
        &scene,
        method,
        ActionSpace::Translation,
        RmpParams::default(),
        params,
    );
    c.reset(&scene.start);
    let mut sim = KinematicSim::new(scene.start.clone(), DT);
    let aim = scene.targets[towards].pose.trans + Vector3::new(0.0, 0.0, 0.1);
    let (mut pointed_at_press, mut arrived) = (None, None);
    let steps = (seconds / DT).round() as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let tool = c.policy_data().tcp_pose().trans;
        if arrived.is_none() && (aim - tool).norm() < 0.03 {
            arrived = Some(t);
        }
        let pushing = t >= push_from;
        let twist = pushing.then(|| {
            let v = (aim - tool).cap_magnitude(0.1);
            Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0)
        });
        let press = k == 10;
        let obs = Observation {
            t,
            q: &sim.state.q,
            qd: &sim.state.qd,
            operator_twist: twist,
            deflection: twist.map_or(0.0, |w| w.norm() / 0.15),
            grasp: false,
            select: press.then_some(Selection::Confirm),
        };
        let qdd = c.step(&obs).clone();
        if press {
            pointed_at_press = c.pointed_target();
        }
        assert!(qdd.iter().all(|a| a.is_finite()), "{method}: NaN at {t}");
        sim.step(qdd.as_slice());
    }
    Run {
        belief: c.belief().to_vec(),
        operator_weight: c.weights().operator,
        selection: c.selection(),
        pointed_at_press,
        arrived,
    }
}

fn show(b: &[f64]) -> String {
    b.iter()
        .map(|x| format!("{x:.3}"))
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn a_confirmation_is_evidence_for_the_target_pointed_at_and_b_spin_ignores_it() {
    // At rest the press points along the tool's approach axis, straight down from home:
    // t3 (index 2) is the target nearest that ray (22.6° off it; t1 35°).
    let scene = clutter();
    let t3 = scene.targets.iter().position(|t| t.name == "t3").unwrap();
    // Without the sticky prediction (switch_rate 0: it mixes towards uniform, 0.1/s of the
    // mass) the press alone moves the belief, by the documented amount.
    let mut still = AssistParams::default();
    still.belief.switch_rate = 0.0;
    let (strength, decay) = (still.confirmation.strength, still.confirmation.decay);
    let e = run(Method::ESpin, still, 0.9, f64::INFINITY, t3);
    println!(
        "E-SPIN after 0.9 s: belief (user, t1…t5) {}",
        show(&e.belief)
    );
    assert_eq!(e.pointed_at_press, Some(t3));
    assert_eq!(e.selection, Some((t3, 0.01)));
    let (user, goals) = (e.belief[0], &e.belief[1..]);
    // The press says which target, not who drives: P(user) stays 1/6 (up to the rounding of
    // 90 normalisations, ~1e-16 each).
    assert!((user - 1.0 / 6.0).abs() < 1e-13, "user {user}");
    // Each other goal lost S (1 − e^{−(t_u − 0.01)/T}) nats against t3, t_u the last belief
    // update: every 10 ms, so between 0.85 and 0.9 s (4.70 and 4.74 of S = 5 nats); the
    // floor (0.001) does not bind: (5/6) e^{−4.74}/(1 + 4 e^{−4.74}) = 0.0070.
    let given = |t: f64| strength * (1.0 - (-(t - 0.01) / decay).exp());
    for (i, &g) in goals.iter().enumerate().filter(|&(i, _)| i != t3) {
        let log_odds = (goals[t3] / g).ln();
        assert!(
            given(0.85) - 1e-12 <= log_odds && log_odds <= given(0.9) + 1e-12,
            "goal {i}: log-odds {log_odds} outside [{}, {}]",
            given(0.85),
            given(0.9)
        );
    }
    // With the bundled switching the same press still leaves t3 ahead of each other goal by
    // more than ×40 (the prediction gives every hypothesis back up to λ t / 6 = 0.015).
    let e = run(
        Method::ESpin,
        AssistParams::default(),
        0.9,
        f64::INFINITY,
        t3,
    );
    println!("E-SPIN, bundled parameters: belief {}", show(&e.belief));
    assert!(e.belief[1..]
        .iter()
        .enumerate()
        .all(|(i, &g)| i == t3 || e.belief[1 + t3] > 40.0 * g));
    // B-SPIN sees the same press and ignores it: without input its belief stays uniform.
    let b = run(
        Method::BSpin,
        AssistParams::default(),
        0.9,
        f64::INFINITY,
        t3,
    );
    println!("B-SPIN after 0.9 s: belief {}", show(&b.belief));
    assert_eq!(b.selection, None);
    assert!(b.belief.iter().all(|&x| (x - 1.0 / 6.0).abs() < 1e-12));
}

#[test]
fn an_operator_who_moves_away_overrides_a_confirmation() {
    // t3 confirmed at rest; from 0.5 s the operator pushes towards t5 instead, and keeps
    // pushing. The press is evidence, not a mode: the motion's own evidence (t5's goal cost
    // low, t3's high; `user` gaining on the tracking deficit) takes the belief over, at the
    // KL bound's pace, and the tool gets there.
    let scene = clutter();
    let (t3, t5) = (
        scene.targets.iter().position(|t| t.name == "t3").unwrap(),
        scene.targets.iter().position(|t| t.name == "t5").unwrap(),
    );
    let p = AssistParams::default;
    let e = run(Method::ESpin, p(), 8.0, 0.5, t5);
    let b = run(Method::BSpin, p(), 8.0, 0.5, t5);
    let pt = run(Method::Pt, p(), 8.0, 0.5, t5);
    println!(
        "towards t5 after confirming t3: E-SPIN arrives at {:?} s (belief {}, w_c {:.2}); \
         B-SPIN (press ignored) at {:?} s; PT at {:?} s",
        e.arrived,
        show(&e.belief),
        e.operator_weight,
        b.arrived,
        pt.arrived
    );
    assert_eq!(e.selection.map(|s| s.0), Some(t3));
    let arrived = e
        .arrived
        .expect("E-SPIN reaches the target the operator heads for");
    // PT, the operator alone, needs `pt` seconds; the overridden confirmation may cost time,
    // not the target: within 8 s.
    assert!(arrived < 8.0);
    let goals = &e.belief[1..];
    let lead = (0..goals.len())
        .max_by(|&x, &y| goals[x].total_cmp(&goals[y]))
        .unwrap();
    assert_eq!(
        lead,
        t5,
        "the belief follows the motion: {}",
        show(&e.belief)
    );
    assert!(goals[t3] < goals[t5]);
}
