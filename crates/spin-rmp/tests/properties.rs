//! Invariants of the policy step over random states: never NaN, always bounded; and no heap
//! allocation per step (a counting global allocator watches).

use nalgebra::Vector6;
use proptest::prelude::*;
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::Scene;
use std::sync::OnceLock;

#[global_allocator]
static GLOBAL: spin_testkit::CountingAllocator = spin_testkit::CountingAllocator;

fn clutter() -> &'static (Scene, Policy) {
    static CELL: OnceLock<(Scene, Policy)> = OnceLock::new();
    CELL.get_or_init(|| {
        let scene = Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/clutter.toml"
        )))
        .unwrap();
        let policy = Policy::new(&scene, RmpParams::default());
        (scene, policy)
    })
}

#[test]
fn a_policy_step_allocates_nothing() {
    let (scene, policy) = clutter();
    let mut data = PolicyData::new(policy);
    let weights = LeafWeights {
        operator: 0.5,
        goals: vec![0.1; scene.targets.len()],
    };
    let twist = Some(Vector6::new(0.05, 0.0, -0.05, 0.0, 0.1, 0.0));
    // States around the start, moving: some bring spheres near the table and the clutter, so
    // the collision, self-collision and per-link gathering paths all run.
    let mut rng = spin_model::sample::SplitMix64::new(11);
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..40)
        .map(|_| {
            let dq = spin_model::sample::random_velocity(policy.robot(), &mut rng, 0.6);
            let q = scene.start.iter().zip(&dq).map(|(a, b)| a + b).collect();
            (
                q,
                spin_model::sample::random_velocity(policy.robot(), &mut rng, 1.0),
            )
        })
        .collect();
    let mut active = 0;
    // Each action space with the hand open and closed (`grasp`: the finger joints' servo
    // towards closed in place of the c-space target), and with goal points given.
    let points: Vec<_> = scene.targets.iter().map(|t| t.pose.trans).collect();
    for space in [ActionSpace::Se3, ActionSpace::Translation] {
        for (grasp, goal_points) in [
            (false, None),
            (true, None),
            (false, Some(points.as_slice())),
        ] {
            let input = StepInput {
                dt: 1e-3,
                operator_twist: twist,
                action_space: space,
                weights: &weights,
                active_target: Some(1),
                grasp,
                goal_points,
            };
            policy.step(&mut data, &scene.start, &states[0].1, &input); // warm-up: first anchoring
            let count = spin_testkit::allocations_during(|| {
                for (q, qd) in &states {
                    policy.step(&mut data, q, qd, &input);
                    active += data.report.active_pairs;
                }
            });
            assert_eq!(
                count,
                0,
                "{space:?}, grasp {grasp}, goal points {}: the step allocated",
                goal_points.is_some()
            );
        }
    }
    assert!(
        active > 100,
        "the states must exercise the collision leaves ({active} active pairs)"
    );
}

/// The clutter scene's policy with no acceleration bound (`f64::MAX`: only an overflow to ∞
/// exceeds it), else the same: its `q̈` is the resolve before the bound.
fn unbounded() -> &'static Policy {
    static CELL: OnceLock<Policy> = OnceLock::new();
    CELL.get_or_init(|| {
        let params = RmpParams {
            max_joint_acceleration: f64::MAX,
            ..RmpParams::default()
        };
        Policy::new(&clutter().0, params)
    })
}

/// One state's step with the bound and without; whether the bound acted. Checks the bound's
/// rule: below (or at) the bound the bounded step is the free solve itself, bit for bit (the
/// two policies differ only in the bound, which is read only after the solve); above it, the
/// free solve times `bound/peak` — same direction, peak at the bound, to 1e-12 relative (one
/// rounding per entry in the scale and the product); a non-finite solve is zero. The step is
/// taken with `Δt = 0`, where the joint speed limits clamp nothing (they are checked by
/// [`check_speed_limits`]), so the bound's rule is all that acts after the solve.
fn check_bound(q: &[f64], qd: &[f64], input: &StepInput) -> Result<bool, TestCaseError> {
    let input = &StepInput { dt: 0.0, ..*input };
    let (_, policy) = clutter();
    let free_policy = unbounded();
    let mut data = PolicyData::new(policy);
    let mut free_data = PolicyData::new(free_policy);
    let qdd = policy.step(&mut data, q, qd, input).clone();
    let clipped = data.report.resolve.clipped;
    let free = free_policy.step(&mut free_data, q, qd, input);
    let bound = policy.params.max_joint_acceleration;
    prop_assert!(qdd.iter().all(|a| a.is_finite()));
    prop_assert!(qdd.amax() <= bound * (1.0 + 1e-12));
    if free.iter().any(|a| !a.is_finite()) {
        prop_assert!(clipped && qdd.iter().all(|a| *a == 0.0));
        return Ok(true);
    }
    let peak = free.amax();
    if peak <= bound {
        prop_assert!(!clipped, "peak {peak} ≤ {bound} reported clipped");
        prop_assert_eq!(&qdd, free, "the bound changed a solve below it");
    } else {
        prop_assert!(clipped, "peak {peak} > {bound} not reported clipped");
        let scaled = free * (bound / peak);
        prop_assert!(
            (&qdd - &scaled).amax() <= bound * 1e-12,
            "not the solve scaled to the bound: {qdd:?} vs {scaled:?}"
        );
        prop_assert!((qdd.amax() - bound).abs() <= bound * 1e-12);
    }
    Ok(clipped)
}

/// The bound acts on some states and leaves others alone — both branches of
/// [`check_bound`] run (a proptest cannot say that it did): 100 states drawn as the proptest
/// draws them (seeded), at each of its two scales. At full scale (±1.5 rad off the start,
/// ±4 rad/s, twists up to 1 m/s) every step exceeds the bound — measured: 100 of 100 — so the
/// bound alone was all the old `amax() ≤ bound` check could see; at a tenth of it most steps
/// stay below it (measured: 99 of 100; both with `Δt = 0`, as [`check_bound`] steps). At
/// least 10 each way is asked for.
#[test]
fn the_acceleration_bound_scales_only_the_steps_above_it() {
    let counts = seeded_steps(5, check_bound);
    for (scale, (clipped, free)) in [1.0, 0.1].iter().zip(counts) {
        eprintln!(
            "acceleration bound at scale {scale}: {clipped} of 100 steps clipped, {free} not"
        );
    }
    let (clipped, free) = (counts[0].0 + counts[1].0, counts[0].1 + counts[1].1);
    assert!(clipped >= 10 && free >= 10, "{clipped} clipped, {free} not");
}

/// A check of one state's step: whether what it checks acted.
type Check = fn(&[f64], &[f64], &StepInput) -> Result<bool, TestCaseError>;

/// 100 states drawn from `seed` at full scale (±1.5 rad off the clutter scene's start, joints
/// at ±4 rad/s, twists up to 1 m/s, random weights; `Δt` = 1 ms) and 100 at a tenth, each
/// given to `check`: per scale, how many it says acted and how many not (a failed check
/// panics with its message).
fn seeded_steps(seed: u64, check: Check) -> [(usize, usize); 2] {
    let (scene, _) = clutter();
    let mut rng = spin_model::sample::SplitMix64::new(seed);
    [1.0, 0.1].map(|scale| {
        let (mut acted, mut not) = (0, 0);
        for _ in 0..100 {
            let q: Vec<f64> = scene
                .start
                .iter()
                .map(|a| a + scale * rng.uniform(-1.5, 1.5))
                .collect();
            let qd: Vec<f64> = (0..q.len())
                .map(|_| scale * rng.uniform(-4.0, 4.0))
                .collect();
            let weights = LeafWeights {
                operator: rng.uniform(0.0, 1.0),
                goals: (0..5).map(|_| rng.uniform(0.0, 1.0)).collect(),
            };
            let twist = Vector6::from_fn(|_, _| scale * rng.uniform(-1.0, 1.0));
            let input = StepInput {
                dt: 1e-3,
                operator_twist: Some(twist),
                action_space: ActionSpace::Se3,
                weights: &weights,
                active_target: Some(0),
                grasp: false,
                goal_points: None,
            };
            match check(&q, &qd, &input) {
                Ok(true) => acted += 1,
                Ok(false) => not += 1,
                Err(e) => panic!("{e}"),
            }
        }
        (acted, not)
    })
}

/// One state's step (`Δt` as given); whether the speed limits clamped it. Checks: `q̈` finite
/// and within the acceleration bound, and every arm joint's velocity after the step,
/// `q̇ + q̈ Δt`, within its limit `±v` (to 1e-12 relative: one rounding in the clamp and one in
/// the sum) — or, for a joint already past it, slowing at the bound.
fn check_speed_limits(q: &[f64], qd: &[f64], input: &StepInput) -> Result<bool, TestCaseError> {
    let (scene, policy) = clutter();
    let mut data = PolicyData::new(policy);
    let qdd = policy.step(&mut data, q, qd, input);
    let bound = policy.params.max_joint_acceleration;
    prop_assert!(qdd.iter().all(|a| a.is_finite()));
    prop_assert!(qdd.amax() <= bound * (1.0 + 1e-12));
    let hand = scene.robot.hand.as_ref().map_or(&[][..], |h| &h.joints[..]);
    for (i, joint) in policy.robot().joints().iter().enumerate() {
        let v = joint.limits.velocity;
        if hand.contains(&i) || !v.is_finite() {
            continue;
        }
        let next = qd[i] + qdd[i] * input.dt;
        if qd[i].abs() <= v {
            prop_assert!(
                next.abs() <= v * (1.0 + 1e-12),
                "joint {i}: {} -> {next} past {v}",
                qd[i]
            );
        } else {
            let braking = (qdd[i] + bound * qd[i].signum()).abs() <= bound * 1e-12;
            prop_assert!(
                braking || next.abs() <= v * (1.0 + 1e-12),
                "joint {i} at {} past {v}: q̈ {}",
                qd[i],
                qdd[i]
            );
        }
    }
    Ok(data.report.resolve.speed_limited)
}

/// The speed limits act on some steps and leave others alone (both branches of
/// [`check_speed_limits`] run): 100 seeded states at full scale, where nearly every state has
/// an arm joint already past its limit (±4 rad/s against the Panda's 2.175–2.61; measured:
/// 100 of 100 clamped), and 100 at a tenth, where none comes near one (0 of 100). The clamp's
/// own cases — within and binding, landing on the limit, braking — are unit tests of
/// `speed_limited` in `policy/step.rs`. At least 10 each way is asked for.
#[test]
fn the_speed_limits_clamp_only_the_steps_that_would_pass_them() {
    let counts = seeded_steps(7, check_speed_limits);
    let (limited, free) = (counts[0].0 + counts[1].0, counts[0].1 + counts[1].1);
    eprintln!("speed limits: {limited} of 200 steps clamped, {free} not (per scale {counts:?})");
    assert!(limited >= 10 && free >= 10, "{limited} clamped, {free} not");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Any joint state — inside or outside the limits, in penetration, fast — and any weights
    /// give a finite q̈ within the configured bound, which is the resolve itself when that is
    /// within the bound and the resolve scaled down to it when not ([`check_bound`]), and
    /// no step commands an arm joint past its velocity limit ([`check_speed_limits`]). Drawn
    /// at full scale and at a tenth (slow, near the start), so that both happen.
    #[test]
    fn the_step_is_finite_bounded_and_within_the_speed_limits(
        dq in prop::collection::vec(-1.5..1.5f64, 9),
        qd in prop::collection::vec(-4.0..4.0f64, 9),
        w_op in 0.0..1.0f64,
        w_goals in prop::collection::vec(0.0..1.0f64, 5),
        twist in prop::collection::vec(-1.0..1.0f64, 6),
        translation in any::<bool>(),
        scale in prop_oneof![Just(1.0), Just(0.1)],
    ) {
        let (scene, _) = clutter();
        let q: Vec<f64> = scene.start.iter().zip(&dq).map(|(a, b)| a + scale * b).collect();
        let qd: Vec<f64> = qd.iter().map(|v| scale * v).collect();
        let twist = Vector6::from_column_slice(&twist) * scale;
        let weights = LeafWeights { operator: w_op, goals: w_goals };
        let space = if translation { ActionSpace::Translation } else { ActionSpace::Se3 };
        let input = StepInput { dt: 1e-3, operator_twist: Some(twist), action_space: space, weights: &weights, active_target: Some(0), grasp: false , goal_points: None};
        check_bound(&q, &qd, &input)?;
        check_speed_limits(&q, &qd, &input)?;
    }
}
