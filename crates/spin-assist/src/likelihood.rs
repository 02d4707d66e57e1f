//! Per-hypothesis costs `J_z` of the belief update from the operator's twist and the motion
//! each goal's attractor would produce (the *myopic* likelihood of the paper; DESIGN §6).
//!
//! For goal i with predicted tool motion `(v_i, ω_i)` and operator twist `(v_h, ω_h)` of
//! normalised deflection `s ∈ [0, 1]`:
//!
//! `J_i = s [(1 − cos∠(v_h, v_i)) + c_ω (1 − cos∠(ω_h, ω_i))]`,
//!
//! linear and angular parts compared separately (never m/s against rad/s in one cosine). A
//! part without a direction — the operator's below `min_norm`, or the goal's — is no
//! evidence: its `1 − cos` is taken as 1, the mean over uniformly random directions. The
//! `user` hypothesis costs `s τ`: input that no goal explains better than `τ` raises it.

use nalgebra::{Vector3, Vector6};

/// Likelihood parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LikelihoodParams {
    /// τ, the `user` hypothesis' cost per unit deflection.
    pub user_threshold: f64,
    /// c_ω, the weight of the angular term.
    pub angular_weight: f64,
    /// Below this norm a velocity has no direction (m/s, rad/s, or the goals' m/s², rad/s²).
    pub min_norm: f64,
}

/// `1 − cos∠(a, b)`, or 1 (no evidence) when either has no direction.
fn misalignment(a: &Vector3<f64>, b: &Vector3<f64>, min_norm: f64) -> f64 {
    let (na, nb) = (a.norm(), b.norm());
    if na < min_norm || nb < min_norm {
        1.0
    } else {
        1.0 - a.dot(b) / (na * nb)
    }
}

/// The cost of goal hypothesis with predicted motion `goal` (rows `[linear; angular]`) for
/// the operator twist `operator` of deflection `s`; `angular` says whether the angular part
/// counts (the `se3` action space).
pub fn goal_cost(
    p: &LikelihoodParams,
    operator: &Vector6<f64>,
    s: f64,
    goal: &Vector6<f64>,
    angular: bool,
) -> f64 {
    let lin = misalignment(
        &operator.fixed_rows::<3>(0).into_owned(),
        &goal.fixed_rows::<3>(0).into_owned(),
        p.min_norm,
    );
    let ang = if angular {
        p.angular_weight
            * misalignment(
                &operator.fixed_rows::<3>(3).into_owned(),
                &goal.fixed_rows::<3>(3).into_owned(),
                p.min_norm,
            )
    } else {
        0.0
    };
    s * (lin + ang)
}

/// The `user` hypothesis' cost, `s τ`.
pub fn user_cost(p: &LikelihoodParams, s: f64) -> f64 {
    s * p.user_threshold
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: LikelihoodParams = LikelihoodParams {
        user_threshold: 0.6,
        angular_weight: 0.5,
        min_norm: 1e-3,
    };

    #[test]
    fn aligned_goals_cost_nothing_and_opposed_ones_the_most() {
        let op = Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
        let along = Vector6::new(2.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let against = Vector6::new(-2.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(goal_cost(&P, &op, 1.0, &along, false).abs() < 1e-15);
        assert!((goal_cost(&P, &op, 1.0, &against, false) - 2.0).abs() < 1e-15);
        // Half the deflection, half the cost; a still goal is no evidence (cost as a random one).
        assert!((goal_cost(&P, &op, 0.5, &against, false) - 1.0).abs() < 1e-15);
        assert!((goal_cost(&P, &op, 1.0, &Vector6::zeros(), false) - 1.0).abs() < 1e-15);
        // The angular part counts only in se3, with its own weight, and only with a direction.
        let turning = Vector6::new(2.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        assert!((goal_cost(&P, &op, 1.0, &turning, true) - 0.5).abs() < 1e-15);
        assert!((user_cost(&P, 0.5) - 0.3).abs() < 1e-15);
    }
}
