//! Leaf policies in their task spaces: each returns a desired acceleration `a` and a metric
//! `M` (the natural form is `f = M a`). Task maps, Jacobians and `J̇q̇` are in
//! [`crate::Policy`]; these are the formulas alone, so each can be read and tested by itself.
//!
//! References: Ratliff et al., "Riemannian Motion Policies", arXiv:1801.02854 (2018); Cheng
//! et al., "RMPflow", WAFR 2018 / T-ASE 2021 (collision and joint-limit leaves, §VI); the
//! Franka configuration of Isaac Sim's RMPflow (`franka_rmpflow_common.yaml`) for the
//! shapes of the metrics and the starting gains.

use crate::params::*;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Logistic function `σ(x) = 1/(1 + e^{−x})`.
#[inline]
pub fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Operator twist tracking in the tool's tangent space (rows `[linear; angular]`, base frame
/// at the tool): `a = K_v (V_h − V_ee) + K_p e`; metric `diag(μ_v I₃, μ_ω I₃)`.
///
/// `e = [p_ref − p; log(R_ref R_eeᵀ)]` is the error to the caller's reference pose, integrated
/// from the operator's twist and never ahead of the tool along it, so zero input holds the
/// pose (DESIGN §5).
pub fn operator_twist(
    p: &OperatorParams,
    error: &Vector6<f64>,
    v_ee: &Vector6<f64>,
    v_h: &Vector6<f64>,
) -> (Vector6<f64>, Matrix6<f64>) {
    let a = (v_h - v_ee) * p.kv + error * p.kp;
    let mut m = Matrix6::zeros();
    for k in 0..3 {
        m[(k, k)] = p.metric_linear;
        m[(k + 3, k + 3)] = p.metric_angular;
    }
    (a, m)
}

/// Axis target on a unit axis `n` of the tool: `n̈ = kp (n₀ − n) − kd ṅ`, metric `μ I₃` scaled
/// by `scale` (1 for the orientation-hold leaf; the goal leaves' boost near the goal).
pub fn axis_target(
    kp: f64,
    kd: f64,
    metric: f64,
    n: &Vector3<f64>,
    n_dot: &Vector3<f64>,
    n_goal: &Vector3<f64>,
) -> (Vector3<f64>, Matrix3<f64>) {
    ((n_goal - n) * kp - n_dot * kd, Matrix3::identity() * metric)
}

/// Goal attractor on the tool position: `ẍ = kp (x₀ − x)/(‖x₀ − x‖ + ε) − kd ẋ` with
/// `M = [β b + (1 − β)] [α μ_near I + (1 − α) μ_far n nᵀ]`, `n = (x₀ − x)/‖x₀ − x‖`,
/// `α = (1 − α_min) e^{−d²/2σ_a²} + α_min`, `β = e^{−d²/2σ_b²}`, `d = ‖x₀ − x‖`.
///
/// Far from the goal the metric is directional (`n nᵀ`): the attractor insists only along
/// the line to the goal and leaves the other directions to the collision leaves, so the arm
/// does not drag along obstacles; near it the metric is isotropic for a precise stop. With
/// `directional = false` the far part is isotropic too (`n nᵀ` → `I`): for a guided
/// attractor, whose look-ahead point already goes round the obstacles, so that it holds
/// the tool on its way (across it as well as along it) against the collision leaves of links
/// passing an edge.
pub fn goal_position(
    p: &GoalPositionParams,
    x: &Vector3<f64>,
    x_dot: &Vector3<f64>,
    goal: &Vector3<f64>,
    directional: bool,
) -> (Vector3<f64>, Matrix3<f64>) {
    let diff = goal - x;
    let d = diff.norm();
    let a = diff * (p.kp / (d + p.epsilon)) - x_dot * p.kd;
    let alpha =
        (1.0 - p.alpha_min) * (-d * d / (2.0 * p.sigma_alpha * p.sigma_alpha)).exp() + p.alpha_min;
    let beta = (-d * d / (2.0 * p.sigma_boost * p.sigma_boost)).exp();
    let n = if d > 1e-12 {
        diff / d
    } else {
        Vector3::zeros()
    };
    let far = if directional {
        n * n.transpose()
    } else {
        Matrix3::identity()
    };
    let m = (Matrix3::identity() * (alpha * p.metric_near) + far * ((1.0 - alpha) * p.metric_far))
        * (beta * p.boost + 1.0 - beta);
    (a, m)
}

/// The boost of the goal orientation metric at position error `d`: `β b + (1 − β)`,
/// `β = e^{−d²/2σ_b²}` — orientation matters most as the tool arrives.
pub fn goal_orientation_scale(p: &GoalOrientationParams, d: f64) -> f64 {
    let beta = (-d * d / (2.0 * p.sigma_boost * p.sigma_boost)).exp();
    beta * p.boost + 1.0 - beta
}

/// Distance barrier (collision, self-collision) on `x = max(d, d_min)` with rate `ẋ`:
/// `ẍ = kp e^{−x/ℓ_p} − kd (1 − σ(ẋ/v_d)) ẋ/(x/ℓ_d + ε_d)`,
/// `m = (1 − σ(ẋ/v_d)) g(x) μ/(x/ℓ_m + ε_m)`, `g(x) = x²/r² − 2x/r + 1` for `x ≤ r`, else 0.
///
/// The gate `1 − σ(ẋ/v_d)` switches the metric off when moving away; evaluating at
/// `max(d, d_min)` keeps it finite and positive in penetration. Returns `(0, 0)` beyond `r`.
pub fn barrier(p: &BarrierParams, d: f64, d_dot: f64) -> (f64, f64) {
    let x = d.max(p.distance_min);
    if x >= p.radius {
        return (0.0, 0.0);
    }
    let gate = 1.0 - sigmoid(d_dot / p.velocity_gate);
    let a = p.kp * (-x / p.length_p).exp() - p.kd * gate * d_dot / (x / p.length_d + p.epsilon_d);
    let g = x * x / (p.radius * p.radius) - 2.0 * x / p.radius + 1.0;
    let m = gate * g * p.metric / (x / p.length_m + p.epsilon_m);
    (a, m)
}

/// One side of a joint limit, on the normalised distance `x ∈ [0, 1]` to the limit with rate
/// `ẋ`: `ẍ = kp/(x²/ℓ_p² + ε_p) − kd ẋ`, `m = (1 − σ(ẋ/v_m)) μ/(x/ℓ_m + ε_m)`
/// (RMPflow's joint-limit form as configured for the Franka).
pub fn joint_limit(p: &JointLimitParams, x: f64, x_dot: f64) -> (f64, f64) {
    let x = x.max(0.0);
    let a = p.kp / (x * x / (p.length_p * p.length_p) + p.epsilon_p) - p.kd * x_dot;
    let m = (1.0 - sigmoid(x_dot / p.velocity_gate)) * p.metric / (x / p.length_m + p.epsilon_m);
    (a, m)
}

/// Joint velocity cap: above `v_max − margin`, `ẍ = −kd (|q̇| − (v_max − margin)) sign q̇` with
/// `m = μ s²/(1 − s + ε)`, `s = (|q̇| − (v_max − margin))/margin ∈ [0, 1]`; zero below.
pub fn velocity_cap(p: &VelocityCapParams, qd: f64, v_max: f64) -> (f64, f64) {
    let start = v_max - p.margin;
    let excess = qd.abs() - start;
    if !v_max.is_finite() || excess <= 0.0 {
        return (0.0, 0.0);
    }
    let s = (excess / p.margin).min(1.0);
    (
        -p.kd * excess * qd.signum(),
        p.metric * s * s / (1.0 - s + p.epsilon),
    )
}

/// C-space target: `ẍ = kp clip(q₀ − q, θ_cap) − kd q̇` per joint (the clip bounds the whole
/// error vector's norm, applied by the caller's `scale`), metric `μ`.
pub fn cspace(p: &CspaceParams, error: f64, qd: f64) -> (f64, f64) {
    (p.kp * error - p.kd * qd, p.metric)
}

/// A finger joint's servo towards `target` (open or closed): `v* = clip(kp (q* − q), ±speed)`,
/// `ẍ = kv (v* − q̇)`, metric `μ` — the hand moving at its own speed.
pub fn hand(p: &HandParams, target: f64, q: f64, qd: f64, speed: f64) -> (f64, f64) {
    let v = (p.kp * (target - q)).clamp(-speed, speed);
    (p.kv * (v - qd), p.metric)
}

/// Nonlinear damping: `ẍ = −kd |q̇| q̇`, `m = μ |q̇|`.
pub fn damping(p: &DampingParams, qd: f64) -> (f64, f64) {
    (-p.kd * qd.abs() * qd, p.metric * qd.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn params() -> RmpParams {
        RmpParams::default()
    }

    #[test]
    fn barrier_vanishes_beyond_its_radius_and_pushes_inside() {
        let p = params().collision;
        assert_eq!(barrier(&p, p.radius + 1e-9, -1.0), (0.0, 0.0));
        let (a, m) = barrier(&p, 0.01, -0.1);
        assert!(a > 0.0 && m > 0.0);
        // Moving away quickly: the gate switches the metric (nearly) off.
        assert!(barrier(&p, 0.01, 1.0).1 < 1e-20 * m.max(1.0) + 1e-10);
    }

    proptest! {
        /// `BarrierParams::scaled`: the barrier of an arm `s` times the size, at `s` times
        /// the distance and rate, pushes `s` times as hard with `1/s²` the metric — the same
        /// metric once pulled back through a Jacobian `s` times the Panda's (up to rounding:
        /// a few ulps of each term).
        #[test]
        fn a_scaled_barrier_is_the_same_barrier_at_the_scaled_distance(
            s in 0.04..20.0f64,
            d in -0.01..0.3f64,
            d_dot in -0.5..0.5f64,
        ) {
            for p in [params().collision, params().self_collision] {
                let (a, m) = barrier(&p, d, d_dot);
                let (a_s, m_s) = barrier(&p.scaled(s), s * d, s * d_dot);
                let scale = p.kp + p.kd * d_dot.abs() / p.epsilon_d;
                prop_assert!((a_s - s * a).abs() <= 1e-12 * s * scale, "{a_s} vs {}", s * a);
                let pulled = m_s * s * s;
                prop_assert!((pulled - m).abs() <= 1e-12 * p.metric / p.epsilon_m, "{pulled} vs {m}");
            }
        }

        /// `GoalPositionParams::scaled`: the attractor of an arm `s` times the size, `s` times
        /// as far from its goal and moving as fast, pulls as hard with `1/s²` the metric, the
        /// same once pulled back (its pull `kp·e/(‖e‖ + ε)` and its metric's Gaussians depend
        /// on `e/ε` and `e/σ` alone; up to rounding: a few ulps of `kp + kd‖ẋ‖` and of the
        /// largest metric).
        #[test]
        fn a_scaled_goal_attractor_is_the_same_attractor_at_the_scaled_distance(
            s in 0.04..20.0f64,
            e in proptest::array::uniform3(-0.5..0.5f64),
            v in proptest::array::uniform3(-0.5..0.5f64),
            directional: bool,
        ) {
            let p = params().goal_position;
            let (e, v) = (Vector3::from(e), Vector3::from(v));
            let goal = Vector3::new(0.3, -0.2, 0.4);
            let (a, m) = goal_position(&p, &(goal - e), &v, &goal, directional);
            let (a_s, m_s) = goal_position(&p.scaled(s), &(goal * s - e * s), &v, &(goal * s), directional);
            let scale = p.kp + p.kd * v.norm();
            let metric = p.metric_near.max(p.metric_far) * p.boost;
            prop_assert!((a_s - a).norm() <= 1e-12 * scale, "{a_s} vs {a}");
            let pulled = m_s * (s * s);
            prop_assert!((pulled - m).norm() <= 1e-12 * metric, "{pulled} vs {m}");
        }
    }

    #[test]
    fn goal_metric_is_directional_far_and_isotropic_near() {
        let p = params().goal_position;
        let (_, far) = goal_position(
            &p,
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Vector3::new(1.0, 0.0, 0.0),
            true,
        );
        // 1 m away α = α_min: along the line α_min μ_near + (1 − α_min) μ_far, across it
        // α_min μ_near — a ratio of 25.75 with the bundled values.
        assert!(far[(0, 0)] > 20.0 * far[(1, 1)], "{far}");
        let (a_near, near) = goal_position(
            &p,
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Vector3::new(1e-4, 0.0, 0.0),
            true,
        );
        assert!((near[(0, 0)] - near[(1, 1)]).abs() < 0.01 * near[(0, 0)]);
        assert!(a_near.x > 0.0);
    }

    proptest! {
        /// No leaf returns NaN or a negative metric, for any state, penetration included.
        #[test]
        fn leaves_are_finite_with_nonnegative_metrics(d in -1.0..2.0f64, v in -10.0..10.0f64) {
            let p = params();
            for (a, m) in [barrier(&p.collision, d, v), barrier(&p.self_collision, d, v), joint_limit(&p.joint_limits, d, v), velocity_cap(&p.velocity_cap, v, 2.175), damping(&p.damping, v)] {
                prop_assert!(a.is_finite() && m.is_finite() && m >= 0.0, "{a} {m}");
            }
        }

        #[test]
        fn goal_metric_is_positive_semidefinite(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64) {
            let (a, m) = goal_position(&params().goal_position, &Vector3::new(x, y, z), &Vector3::zeros(), &Vector3::zeros(), x > 0.0);
            prop_assert!(a.iter().all(|v| v.is_finite()));
            prop_assert!(m.symmetric_eigenvalues().iter().all(|&e| e >= -1e-9));
        }
    }
}
