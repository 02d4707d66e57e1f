//! Per-hypothesis costs `J_z` of the belief update (`ℓ_z = e^{−βΔt J_z}`; DESIGN §6): how
//! well each hypothesis explains the operator's twist and what the robot did with it.
//!
//! **Goal i** predicts the tool velocity `(v_i, ω_i)` its policy would reach (a velocity, like
//! the operator's twist `(v_h, ω_h)`, never an acceleration). With the normalised deflection
//! `s ∈ [0, 1]`:
//!
//! `J_i = s [m(v_h, v_i) + c_ω m(ω_h, ω_i)]`,  `m(a, b) = 1 − cos∠(a, b)`,
//!
//! linear and angular parts compared separately (never m/s against rad/s in one cosine). A
//! goal whose predicted tool speed is below `min_speed` predicts nothing (its attractor is
//! blocked, or it has no way): its linear term is `τ`, the user's own, so it is **neutral**
//! against `user` — neither gains. An angular part without a direction on either side is no
//! evidence (0).
//!
//! **User** costs `J_user = s τ (1 − δ̄)`: the threshold `τ` — input that no goal explains
//! better than `τ` raises `user` — scaled by the part of the command the robot executes.
//! The *tracking deficit* `δ = clip(1 − v_eeᵀ v_h/‖v_h‖², 0, 1)` is the fraction of the
//! operator's commanded velocity the tool does not make along it; `δ̄` low-passes it with time
//! constant `T` (`δ̄ ← δ̄ + (1 − e^{−Δt/T})(δ − δ̄)`). When the assistance leads and makes
//! progress the operator's way, the tool moves at least as fast as commanded: `δ̄ = 0`, and
//! only alignment counts. When it does not — a stall behind an obstacle, or the operator
//! pulling away from where the assistance goes — `δ̄ → 1` and `J_user → 0`, below every goal
//! (each costs at least 0, a neutral one `sτ`): control returns to the operator exactly
//! when the autonomy fails to do what they ask. Where the tool is slower than commanded for
//! its own sake — a joint at its velocity cap or held at its speed limit
//! ([`spin_rmp::Policy::finish`]) — the deficit reads the same, as the operator's.
//!
//! The log-odds of `user` against goal i then move at `β s (J_i − J_user)` per second (before
//! the KL bound): with a neutral goal and full deficit `β s τ`; with an aligned goal
//! (`J_i = 0`) and no deficit `−β s τ`.

use nalgebra::{Vector3, Vector6};

/// Likelihood parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LikelihoodParams {
    /// τ, the `user` hypothesis' cost per unit deflection.
    pub user_threshold: f64,
    /// c_ω, the weight of the angular term.
    pub angular_weight: f64,
    /// Below this norm an operator velocity has no direction (m/s, rad/s).
    pub min_norm: f64,
    /// A goal predicting a tool slower than this (m/s) predicts nothing.
    pub min_speed: f64,
}

/// `1 − cos∠(a, b)`, or `None` (no direction) when either is shorter than its bound.
fn misalignment(a: &Vector3<f64>, b: &Vector3<f64>, min_a: f64, min_b: f64) -> Option<f64> {
    let (na, nb) = (a.norm(), b.norm());
    (na >= min_a && nb >= min_b).then(|| 1.0 - a.dot(b) / (na * nb))
}

/// The cost of the goal hypothesis with predicted tool velocity `goal` (rows `[v; ω]`) for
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
        p.min_speed,
    )
    .unwrap_or(p.user_threshold);
    let ang = if angular {
        p.angular_weight
            * misalignment(
                &operator.fixed_rows::<3>(3).into_owned(),
                &goal.fixed_rows::<3>(3).into_owned(),
                p.min_norm,
                p.min_norm,
            )
            .unwrap_or(0.0)
    } else {
        0.0
    };
    s * (lin + ang)
}

/// The `user` hypothesis' cost `s τ (1 − δ̄)` with the low-passed tracking deficit `deficit`.
pub fn user_cost(p: &LikelihoodParams, s: f64, deficit: f64) -> f64 {
    s * p.user_threshold * (1.0 - deficit.clamp(0.0, 1.0))
}

/// The tracking deficit `δ = clip(1 − v_eeᵀ v_h/‖v_h‖², 0, 1)` of the executed tool velocity
/// `executed` against the commanded `commanded` (linear parts); `None` when the command has no
/// direction.
pub fn tracking_deficit(
    p: &LikelihoodParams,
    commanded: &Vector3<f64>,
    executed: &Vector3<f64>,
) -> Option<f64> {
    let n2 = commanded.norm_squared();
    (n2.sqrt() >= p.min_norm).then(|| (1.0 - executed.dot(commanded) / n2).clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: LikelihoodParams = LikelihoodParams {
        user_threshold: 0.6,
        angular_weight: 0.5,
        min_norm: 1e-3,
        min_speed: 0.02,
    };

    #[test]
    fn aligned_goals_cost_nothing_opposed_ones_the_most_and_still_ones_are_neutral() {
        let op = Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
        let along = Vector6::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0);
        let against = Vector6::new(-0.3, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(goal_cost(&P, &op, 1.0, &along, false).abs() < 1e-15);
        assert!((goal_cost(&P, &op, 1.0, &against, false) - 2.0).abs() < 1e-15);
        // Half the deflection, half the cost.
        assert!((goal_cost(&P, &op, 0.5, &against, false) - 1.0).abs() < 1e-15);
        // A goal slower than min_speed is neutral: the user's own τ s, whatever its direction.
        let creeping = Vector6::new(-0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
        for g in [Vector6::zeros(), creeping] {
            let c = goal_cost(&P, &op, 0.8, &g, false);
            assert!((c - user_cost(&P, 0.8, 0.0)).abs() < 1e-15, "{c}");
        }
        // The angular part counts only in se3, with its own weight, and only with a direction.
        let turning = Vector6::new(0.3, 0.0, 0.0, 0.0, 0.0, 1.0);
        assert!(goal_cost(&P, &op, 1.0, &turning, true).abs() < 1e-15);
        let op_turning = Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, -0.2);
        assert!((goal_cost(&P, &op_turning, 1.0, &turning, true) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn the_deficit_is_the_part_of_the_command_not_executed() {
        let v_h = Vector3::new(0.1, 0.0, 0.0);
        let d = |v: Vector3<f64>| tracking_deficit(&P, &v_h, &v).unwrap();
        assert_eq!(d(Vector3::zeros()), 1.0, "a stall");
        assert!(
            (d(Vector3::new(0.04, 0.3, 0.0)) - 0.6).abs() < 1e-12,
            "sideways"
        );
        assert_eq!(
            d(Vector3::new(0.25, 0.0, 0.0)),
            0.0,
            "the assistance outruns"
        );
        assert_eq!(d(Vector3::new(-0.1, 0.0, 0.0)), 1.0, "pulled the other way");
        assert!(tracking_deficit(&P, &Vector3::zeros(), &v_h).is_none());
        // Full deficit: the user costs nothing; none: τ s.
        assert_eq!(user_cost(&P, 1.0, 1.0), 0.0);
        assert!((user_cost(&P, 0.5, 0.0) - 0.3).abs() < 1e-15);
    }
}
