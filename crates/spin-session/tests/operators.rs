//! Each synthetic operator profile's signature behaviour (the table in
//! `spin_session::operators`), measured from the device samples an [`Operator`] produces on
//! shelf-l. The operator drives a scripted plant rather than a controller, so what is
//! measured is the operator's own doing: the tool follows the command exactly, or stays where
//! it is (a stall), or is reported moving faster than asked (an assistance that outruns it).
//! The samples are decoded through the episode's mapping, as the controller would read them.

use nalgebra::{Vector3, Vector6};
use spin_io::mapping::Mapping;
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::operators::{pre_grasp_point, profile, Operator, INPUT_RATE};
use spin_session::route::RouteMap;
use std::sync::{Arc, OnceLock};

const DT: f64 = 1.0 / INPUT_RATE;
const SEED: u64 = 4;

fn shelf_l() -> &'static (Scene, Arc<RouteMap>) {
    static CELL: OnceLock<(Scene, Arc<RouteMap>)> = OnceLock::new();
    CELL.get_or_init(|| {
        let s = Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/shelf-l.toml"
        )))
        .unwrap();
        let map = Arc::new(RouteMap::new(&s));
        (s, map)
    })
}

/// How the scripted plant answers a sample's linear velocity `v` with the tool at `p`:
/// the new position and the tool velocity the operator is shown.
#[derive(Clone, Copy)]
enum Plant {
    /// The tool moves exactly as commanded.
    Follows,
    /// The tool does not move (blocked).
    Frozen,
    /// Frozen until this time (s), then it follows.
    FrozenUntil(f64),
    /// The tool stays, reported moving at this speed (m/s) towards the grasp point.
    Moving(f64),
}

/// One sample: its time, where the tool was, and the linear deflection decoded from it
/// (`v / linear_scale`), whether a route had been planned on the map by then.
struct Step {
    t: f64,
    tool: Vector3<f64>,
    u: Vector3<f64>,
    planned: bool,
}

/// `name`'s samples over `seconds` on shelf-l (translation, 100 Hz) from the tool at `from`
/// (the scene's start if `None`), against `plant`; and the operator (its route).
fn drive(
    name: &str,
    seconds: f64,
    from: Option<Vector3<f64>>,
    plant: Plant,
) -> (Vec<Step>, Operator) {
    let (scene, map) = shelf_l();
    let mapping = Mapping::default();
    let mut op = Operator::new(
        profile(name).unwrap(),
        scene,
        map.clone(),
        ActionSpace::Translation,
        SEED,
    );
    let goal = scene.targets[scene.true_target.unwrap()].pose.trans;
    let mut pose = scene.start_tool_pose();
    if let Some(p) = from {
        pose.trans = p;
    }
    let mut twist = Vector6::zeros();
    let mut steps = Vec::new();
    for k in 0..(seconds * INPUT_RATE).round() as usize {
        let t = k as f64 * DT;
        let sample = op.act(t, &pose, &twist, DT, &mapping);
        let v: Vector3<f64> = mapping
            .twist(&sample.axes, &pose.rot)
            .fixed_rows::<3>(0)
            .into_owned();
        steps.push(Step {
            t,
            tool: pose.trans,
            u: v / mapping.linear_scale,
            planned: op.planned(),
        });
        let follows = match plant {
            Plant::Follows => true,
            Plant::FrozenUntil(until) => t >= until,
            Plant::Frozen | Plant::Moving(_) => false,
        };
        let shown = match plant {
            Plant::Moving(speed) => (goal - pose.trans).normalize() * speed,
            _ if follows => v,
            _ => Vector3::zeros(),
        };
        if follows {
            pose.trans += v * DT;
        }
        twist = Vector6::new(shown.x, shown.y, shown.z, 0.0, 0.0, 0.0);
    }
    (steps, op)
}

fn cos(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.dot(b) / (a.norm() * b.norm())
}

/// Mean |u| over the samples with `t` in `[from, to)`.
fn mean_deflection(steps: &[Step], from: f64, to: f64) -> f64 {
    let inside: Vec<f64> = steps
        .iter()
        .filter(|s| s.t >= from && s.t < to)
        .map(|s| s.u.norm())
        .collect();
    inside.iter().sum::<f64>() / inside.len() as f64
}

// The noise: each axis' Ornstein–Uhlenbeck deflection noise, stepped at Δt = 0.01 s as
// n ← n (1 − θΔt) + σ √Δt ξ, settles at a standard deviation σ/√(θ (2 − θΔt)): 0.0160 for
// σ = 0.05, θ = 5 (planner, direct, eager, fickle), 0.0096 for hesitant's σ = 0.03, and 0.1005
// for novice's σ = 0.2, θ = 2. A direction from one sample is then good to ~0.016 rad
// across the command, |n⊥| Rayleigh-distributed with scale 0.016: cos ≥ 0.995 (0.1 rad, six
// scales: a chance of e^{−19} a sample) holds for every sample; and a mean |u| over 0.5 s
// (2.5 noise correlation times of 0.2 s) to 0.016/√2.5 ≈ 0.01: the ±0.03 asked is three.

/// `planner` plans its route round the shelf at the very first sample and pushes along its
/// first leg, not at the mug: the leg climbs to pass over the 0.30 m board from the tool's
/// 0.19 m, far off the straight line (measured: 113° off).
#[test]
fn the_planner_plans_its_route_from_the_start() {
    let (scene, _) = shelf_l();
    let (steps, op) = drive("planner", 0.5, None, Plant::Follows);
    assert!(steps[0].planned, "no route at the first sample");
    let route = op.route().unwrap();
    let start = steps[0].tool;
    let leg = route[0] - start;
    let straight = scene.targets[0].pose.trans - start;
    eprintln!(
        "planner: {} waypoints; first leg {:.0}° off the straight line; first sample {:.4} cos to the leg",
        route.len(),
        cos(&leg, &straight).acos().to_degrees(),
        cos(&steps[0].u, &leg)
    );
    assert!(route.len() >= 3, "over the board and down: {route:?}");
    assert!(
        cos(&leg, &straight) < 0.8,
        "the first leg should leave the straight line"
    );
    assert!(cos(&steps[0].u, &leg) > 0.995);
    assert!(cos(&steps[0].u, &straight) < 0.85);
}

/// The point above the mug where an operator lines the tool up before the descent.
fn above_the_mug() -> Vector3<f64> {
    let (scene, _) = shelf_l();
    pre_grasp_point(scene, &scene.targets[0].pose)
}

/// `direct` heads straight for the point above the mug (its pre-grasp point, not the mug
/// itself: the hand comes down onto it) and plans nothing while the tool moves, nor after a
/// stall shorter than 0.5 s; it plans a detour once the tool has stalled for 0.5 s. The stall
/// clock starts at the first sample after 0.5 s into the episode (0.51 s) and the plan comes
/// at the first sample more than 0.5 s later: 1.01 or 1.02 s, as the sample times round.
#[test]
fn direct_plans_a_detour_only_after_a_half_second_stall() {
    let above = above_the_mug();
    let (moving, _) = drive("direct", 2.0, None, Plant::Follows);
    assert!(moving.iter().all(|s| !s.planned), "planned while moving");
    assert!(moving
        .iter()
        .filter(|s| (above - s.tool).norm() > 0.1)
        .all(|s| cos(&s.u, &(above - s.tool)) > 0.995));
    // Stalled 0.39 s (0.51 s to 0.9 s): not enough.
    let (short, _) = drive("direct", 2.0, None, Plant::FrozenUntil(0.9));
    assert!(
        short.iter().all(|s| !s.planned),
        "planned after a 0.39 s stall"
    );
    let (stalled, op) = drive("direct", 2.0, None, Plant::Frozen);
    let first = stalled.iter().position(|s| s.planned).expect("a detour");
    let at = stalled[first].t;
    eprintln!("direct: stalled from 0.51 s, detour planned at {at:.2} s");
    assert!((1.005..1.025).contains(&at), "planned at {at} s");
    assert!(stalled[..first]
        .iter()
        .all(|s| cos(&s.u, &(above - s.tool)) > 0.995));
    let leg = op.route().unwrap()[0] - stalled[first].tool;
    assert!(
        cos(&stalled[first].u, &leg) > 0.995,
        "the detour's first leg"
    );
}

/// `hesitant` pushes at 60 % of full deflection where `planner` (the same route: the same seed
/// draws the same margin) pushes at 100 %, both on the route's first leg over 0.3–0.8 s (the
/// planner passes it at ~0.8 s: 0.10 m seen at 0.15 m/s, plus its 0.15 s delay). The leg is
/// nearly vertical, so each profile's own deadband (planner 0.02, hesitant 0.1) zeroes its
/// small components: the expected |u| is the speed times the norm of the components
/// `speed·d_k` that clear it; ±0.03 as worked out above.
#[test]
fn hesitant_is_slower() {
    let (planner, op) = drive("planner", 0.8, None, Plant::Follows);
    let (hesitant, op_h) = drive("hesitant", 0.8, None, Plant::Follows);
    assert_eq!(op.route(), op_h.route(), "the same route");
    let leg = (op.route().unwrap()[0] - planner[0].tool).normalize();
    let expected = |speed: f64, deadband: f64| {
        speed
            * leg
                .iter()
                .filter(|d| (speed * *d).abs() >= deadband)
                .map(|d| d * d)
                .sum::<f64>()
                .sqrt()
    };
    let (p, h) = (
        mean_deflection(&planner, 0.3, 0.8),
        mean_deflection(&hesitant, 0.3, 0.8),
    );
    let (ep, eh) = (expected(1.0, 0.02), expected(0.6, 0.1));
    eprintln!("mean deflection over 0.3-0.8 s: planner {p:.3} (expected {ep:.3}), hesitant {h:.3} (expected {eh:.3}); leg {leg:?}");
    assert!((p - ep).abs() < 0.03, "planner {p}");
    assert!((h - eh).abs() < 0.03, "hesitant {h}");
    assert!((h / p - 0.6).abs() < 0.05, "hesitant/planner {}", h / p);
}

/// When the tool already moves its way faster than 1.25 × what it asks (an assistance doing
/// it for them: reported at 0.3 m/s, twice full scale), `direct` eases off to half deflection
/// and `eager` never does; at its own pace (the tool following, 0.15 m/s) `direct` does not.
#[test]
fn eager_never_eases_off() {
    let (outrun_direct, _) = drive("direct", 1.5, None, Plant::Moving(0.3));
    let (outrun_eager, _) = drive("eager", 1.5, None, Plant::Moving(0.3));
    let (own_pace, _) = drive("direct", 1.5, None, Plant::Follows);
    let (d, e, o) = (
        mean_deflection(&outrun_direct, 0.5, 1.5),
        mean_deflection(&outrun_eager, 0.5, 1.5),
        mean_deflection(&own_pace, 0.5, 1.5),
    );
    eprintln!("outrun: direct {d:.3}, eager {e:.3}; direct at its own pace {o:.3}");
    assert!((d - 0.5).abs() < 0.03, "direct outrun {d}");
    assert!((e - 1.0).abs() < 0.03, "eager outrun {e}");
    assert!((o - 1.0).abs() < 0.03, "direct at its own pace {o}");
}

/// `fickle` heads for another target (the first that is not the true one: the can) until the
/// tool it sees has covered 40 % of its start distance to the mug, then plans its route to the
/// mug from there. It sees the tool its reaction delay (0.2 s, 20 samples) late, so the switch
/// is at the sample whose position 20 samples earlier is 40 % of the way; ±2 samples of
/// travel at full speed (2 × 1.5 mm, over the 0.345 m start distance: ±0.009) for the rounding
/// of the sample times against the delay.
#[test]
fn fickle_heads_for_another_target_first_and_switches_at_40_percent() {
    let (scene, _) = shelf_l();
    let (decoy, goal) = (scene.targets[1].pose.trans, scene.targets[0].pose.trans);
    let (steps, op) = drive("fickle", 3.0, None, Plant::Follows);
    let start = steps[0].tool;
    let distance = (goal - start).norm();
    let switch = steps
        .iter()
        .position(|s| cos(&s.u, &(decoy - s.tool)) < 0.9)
        .expect("a change of mind");
    assert!(steps[..switch]
        .iter()
        .all(|s| !s.planned && cos(&s.u, &(decoy - s.tool)) > 0.995));
    let seen_at = steps[switch - 20].tool;
    let seen = (seen_at - start).norm() / distance;
    let actual = (steps[switch].tool - start).norm() / distance;
    eprintln!(
        "fickle: switched at {:.2} s, the seen tool {seen:.3} of the way (the tool itself {actual:.3})",
        steps[switch].t
    );
    assert!(
        (seen - 0.4).abs() < 2.0 * 0.15 * DT / distance,
        "switched at {seen}"
    );
    // The route from where it saw the tool, and the push along its first leg from there.
    assert!(
        steps[switch].planned,
        "a route from where it changed its mind"
    );
    let leg = op.route().unwrap()[0] - seen_at;
    assert!(cos(&steps[switch].u, &leg) > 0.995);
}

/// A `fickle` operator's change of mind is for good: once the tool it sees has covered 40 %
/// of the way, it heads for the mug, and a tool brought back to the start (its distance from
/// the start under 40 % again: on shelf-l the way round to the mug passes near it on other
/// arms) does not send it back to the decoy. Before, it flipped between the two for the
/// whole episode (the FR3's, the UR5e's and the SO-101's l-shelf: every method timed out).
#[test]
fn a_fickle_operator_keeps_its_changed_mind_when_the_tool_comes_back() {
    let (scene, map) = shelf_l();
    let mapping = Mapping::default();
    let mut op = Operator::new(
        profile("fickle").unwrap(),
        scene,
        map.clone(),
        ActionSpace::Translation,
        SEED,
    );
    let (decoy, goal) = (scene.targets[1].pose.trans, scene.targets[0].pose.trans);
    let start = scene.start_tool_pose();
    let twist = Vector6::zeros();
    let push = |op: &mut Operator, t: f64, at: &Vector3<f64>| {
        let pose = spin_model::spatial::Se3::new(start.rot, *at);
        let sample = op.act(t, &pose, &twist, DT, &mapping);
        let v: Vector3<f64> = mapping
            .twist(&sample.axes, &pose.rot)
            .fixed_rows::<3>(0)
            .into_owned();
        v
    };
    // Held at the start for 1 s: heading for the decoy.
    let mut t = 0.0;
    while t < 1.0 {
        let v = push(&mut op, t, &start.trans);
        assert!(cos(&v, &(decoy - start.trans)) > 0.995, "at {t} s");
        t += DT;
    }
    // Half the way to the mug for 1 s (longer than the 0.2 s delay): it changes its mind.
    let halfway = start.trans + (goal - start.trans) * 0.5;
    while t < 2.0 {
        push(&mut op, t, &halfway);
        t += DT;
    }
    assert!(
        op.planned(),
        "a route to the mug from where it changed its mind"
    );
    // Back at the start for 1 s: still the mug, never the decoy again.
    while t < 3.0 {
        let v = push(&mut op, t, &start.trans);
        assert!(
            t < 2.3 || cos(&v, &(decoy - start.trans)) < 0.9,
            "the decoy again at {t} s"
        );
        t += DT;
    }
}

/// `hesitant`, whose deadband (0.1) is wider than its proportional push near a waypoint
/// (gain 2 at 0.15 m/s: under 0.1 within 7.5 mm), nudges where it wants the tool to move:
/// started above the mug 6 mm off the approach axis (under `LINE_UP`, 7 mm: the descent's
/// stage, centring 6/7 of the way to stopped), where its sideways push (0.08) and its
/// descent (0.3 × 1/7) are both under the deadband, it brings the tool within `LINE_UP` of
/// the grasp point. Before, it stood there until the timeout (the FR3's l-shelf).
#[test]
fn hesitant_nudges_where_its_proportional_push_falls_under_its_deadband() {
    use spin_session::operators::LINE_UP;
    let (scene, _) = shelf_l();
    let grasp = scene.targets[0].pose.trans;
    let off = above_the_mug() + Vector3::new(0.006, 0.0, 0.0);
    let (steps, _) = drive("hesitant", 30.0, Some(off), Plant::Follows);
    let arrived = steps
        .iter()
        .position(|s| (s.tool - grasp).norm() < LINE_UP)
        .map(|k| steps[k].t);
    let moved = steps.iter().filter(|s| s.u.norm() > 0.0).count();
    eprintln!(
        "hesitant from 6 mm off: within LINE_UP of the grasp point at {arrived:?} s, {moved} of {} samples push",
        steps.len()
    );
    assert!(arrived.is_some(), "never got down to the grasp point");
}

/// How long the noise is sampled (s), after 2 s of settling.
const SECONDS: f64 = 202.0;

/// `novice` is noisier: the deflection noise across its command (the two directions normal to
/// it, pure noise as long as no axis clips or falls in the deadband — the command is along
/// (1, 1, −1)/√3, 0.577 a component, over 4 novice standard deviations from either) has the
/// standard deviation worked out above: 0.1005 for novice, 0.0160 for direct. Sampled for
/// 200 s after 2 s of settling (novice's noise forgets its zero start as e^{−θt} = e^{−4}):
/// the sample variance of this AR(1), coefficient ρ = 1 − θΔt, over N samples has a relative
/// spread √((2/N)(1 + ρ²)/(1 − ρ²)); pooled over the two directions (independent: orthogonal
/// projections of independent axes, N = 40000) that is 5.0 % for novice (ρ = 0.98) and 3.1 %
/// for direct (ρ = 0.95), half that for the standard deviation: ±10 % and ±6 % are four of
/// those. (Both profiles draw the same normal numbers — one seed — so their errors go
/// together.)
#[test]
fn novice_is_noisier() {
    let along = Vector3::new(1.0, 1.0, -1.0).normalize();
    // Commanding towards the point above the mug, 0.3 m away.
    let from = above_the_mug() - along * 0.3;
    let a = along.cross(&Vector3::z()).normalize();
    let b = along.cross(&a);
    let spread = |name: &str| {
        // Reported moving 0.05 m/s its way: no stall (≥ 0.01 m/s), no easing off (< 0.1875).
        let (steps, _) = drive(name, SECONDS, Some(from), Plant::Moving(0.05));
        let across: Vec<f64> = steps
            .iter()
            .filter(|s| s.t >= 2.0)
            .flat_map(|s| [s.u.dot(&a), s.u.dot(&b)])
            .collect();
        let mean = across.iter().sum::<f64>() / across.len() as f64;
        (across.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / across.len() as f64).sqrt()
    };
    let (novice, direct) = (spread("novice"), spread("direct"));
    eprintln!("deflection noise across the command: novice {novice:.4}, direct {direct:.4}");
    let expected = |sigma: f64, theta: f64| sigma / (theta * (2.0 - theta * DT)).sqrt();
    assert!(
        (novice / expected(0.2, 2.0) - 1.0).abs() < 0.10,
        "novice {novice}"
    );
    assert!(
        (direct / expected(0.05, 5.0) - 1.0).abs() < 0.06,
        "direct {direct}"
    );
}

fn bundled(name: &str) -> Scene {
    Scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenes/{name}.toml")),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// On every bundled arm scene with objects, and on the three random variants of each Panda
/// scene that the README's rapier grid uses, the arm reaches the point 10 cm back from every
/// grasp (times the arm's `length_scale`: 9.35 cm on the xArm7), so the operators line up
/// there: the lowering below changes none of the measured results.
#[test]
fn on_the_bundled_arms_the_pre_grasp_point_stays_10_cm_back() {
    use spin_session::operators::{pre_grasp_point, APPROACH};
    let with_variants = |name: &str| {
        let scene = bundled(name);
        let variants: Vec<Scene> = (0..3)
            .map(|k| scene.randomized(k, 0.03, 0.1).unwrap())
            .collect();
        std::iter::once(scene).chain(variants).collect::<Vec<_>>()
    };
    let scenes = ["shelf-toy", "shelf-l", "clutter"]
        .into_iter()
        .flat_map(with_variants)
        .chain(
            [
                "fr3-shelf",
                "fr3-clutter",
                "xarm7-shelf",
                "xarm7-clutter",
                "xarm7-l-shelf",
            ]
            .map(bundled),
        );
    for s in scenes {
        for t in s.targets.iter().filter(|t| !t.object.is_empty()) {
            let g = t.pose;
            let want = g.trans - g.rot.column(2) * (APPROACH * s.robot.length_scale);
            let got = pre_grasp_point(&s, &g);
            assert!(
                (got - want).norm() < 1e-12,
                "{} {}: {got:?}",
                s.name,
                t.name
            );
        }
    }
}

/// Where the arm cannot put the tool 10 cm back from a grasp, the operator lines up at the
/// highest point below that, in 1 cm steps, that it can: the Panda, tool down at x = 0.5 m,
/// with the grasp 3 cm under the highest point it reaches there.
#[test]
fn an_arm_that_cannot_reach_10_cm_back_lines_up_lower() {
    use spin_session::operators::{pre_grasp_point, APPROACH, APPROACH_MIN};
    let scene = bundled("clutter");
    let rm = &scene.robot;
    let solver = spin_scene::reach::ReachSolver::new(&rm.robot, rm.tcp);
    let down = |z: f64| {
        spin_model::spatial::Se3::from_xyz_rpy([0.5, 0.0, z], [std::f64::consts::PI, 0.0, 0.0])
    };
    let reaches = |z: f64| {
        let mut rng = spin_model::sample::SplitMix64::new(1);
        solver
            .reach(&down(z), &scene.start, 10, &mut rng, &rm.robot)
            .q
            .is_some()
    };
    let top = (0..100)
        .map(|k| 0.5 + 0.01 * k as f64)
        .take_while(|&z| reaches(z))
        .last()
        .expect("the Panda reaches 0.5 m tool down");
    assert!(top < 1.4, "a highest tool-down point: {top}");
    let grasp = down(top - 0.03);
    let lined_up = pre_grasp_point(&scene, &grasp);
    let back = lined_up.z - grasp.trans.z;
    eprintln!("highest tool-down point at x = 0.5: z = {top:.2} m; lined up {back:.3} m back");
    // The highest reachable point is 3 cm back (the grasp is 3 cm under it, and 1 cm higher
    // the search from 0.5 m stopped).
    assert!((back - 0.03).abs() < 1e-9, "{back}");
    assert!((APPROACH_MIN..APPROACH).contains(&back));
    assert!((lined_up.x - 0.5).abs() < 1e-12 && lined_up.y.abs() < 1e-12);
    assert!(reaches(lined_up.z), "the arm reaches where it lines up");
}

/// A grasping operator closes the hand with the tool on the grasp's approach axis, from
/// `GRASP_DEPTH` short of the grasp point (where an arm that keeps its jaws off the table
/// stops) to `GRASP_RADIUS` past it; not beside it, not higher, not deeper.
#[test]
fn an_operator_closes_the_hand_on_the_approach_axis_up_to_2_cm_short_of_the_grasp() {
    use spin_session::operators::{placed_for_grasp, GRASP_DEPTH, GRASP_RADIUS};
    // Tool down, turned about the vertical: the approach axis is −z.
    let grasp =
        spin_model::spatial::Se3::from_xyz_rpy([0.5, -0.1, 0.07], [std::f64::consts::PI, 0.0, 0.7]);
    let at = |lateral: f64, up: f64| grasp.trans + Vector3::new(lateral, 0.0, up);
    assert!(placed_for_grasp(&grasp, &at(0.0, 0.0)));
    assert!(placed_for_grasp(&grasp, &at(0.0, GRASP_DEPTH - 1e-4)));
    assert!(placed_for_grasp(&grasp, &at(GRASP_RADIUS - 1e-4, 0.015)));
    assert!(placed_for_grasp(&grasp, &at(0.0, -(GRASP_RADIUS - 1e-4))));
    assert!(!placed_for_grasp(&grasp, &at(0.0, GRASP_DEPTH + 1e-4)));
    assert!(!placed_for_grasp(&grasp, &at(GRASP_RADIUS + 1e-4, 0.0)));
    assert!(!placed_for_grasp(&grasp, &at(0.0, -(GRASP_RADIUS + 1e-4))));
}
