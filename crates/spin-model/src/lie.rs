//! Exponential and logarithm maps of SO(3) and SE(3).
//!
//! Twists are ordered `[v; ω]` (linear first), the row order of this crate's Jacobians.
//! Formulas: Barfoot, *State Estimation for Robotics* (2017) §7.1; Sola et al., "A micro Lie
//! theory for state estimation in robotics" (2018), eqs. (143)–(146), (172)–(174). Near θ = 0
//! the coefficients use their Taylor series so nothing divides by zero.

use crate::spatial::{skew, Se3};
use nalgebra::{Matrix3, Vector3, Vector6};

/// Below this angle the trigonometric coefficients use their Taylor series.
const SMALL_ANGLE: f64 = 1e-4;

/// Coefficients `a = sin θ / θ`, `b = (1 − cos θ) / θ²`, `c = (θ − sin θ) / θ³`.
fn coefficients(theta: f64) -> (f64, f64, f64) {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let (s, c) = theta.sin_cos();
        let t2 = theta * theta;
        (s / theta, (1.0 - c) / t2, (theta - s) / (t2 * theta))
    }
}

/// `exp([ω]×) = I + (sin θ/θ)[ω]× + ((1 − cos θ)/θ²)[ω]×²`, θ = ‖ω‖ (Rodrigues).
pub fn so3_exp(omega: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b, _) = coefficients(omega.norm());
    let w = skew(omega);
    Matrix3::identity() + w * a + w * w * b
}

/// `log(R)`: the rotation vector ω with `exp([ω]×) = R` and ‖ω‖ ∈ [0, π].
///
/// θ comes from `atan2(‖vee(R − Rᵀ)‖/2, (tr R − 1)/2)`, accurate at every angle; near π the
/// axis is read from the symmetric part `(R + Rᵀ)/2 − cos θ·I = (1 − cos θ) a aᵀ`.
pub fn so3_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let vee = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let s = 0.5 * vee.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let theta = s.atan2(c);
    if theta < SMALL_ANGLE {
        // vee = 2 sin θ a, so ω = θ a = vee · θ / (2 sin θ) with θ/sin θ ≈ 1 + θ²/6.
        return vee * (0.5 * (1.0 + theta * theta / 6.0));
    }
    if theta < 3.0 {
        return vee * (0.5 * theta / theta.sin());
    }
    // Near π: sin θ is small and vee loses precision; take the axis from the symmetric part.
    let sym = (r + r.transpose()) * 0.5 - Matrix3::identity() * c;
    let k = (0..3)
        .max_by(|&i, &j| sym[(i, i)].total_cmp(&sym[(j, j)]))
        .unwrap_or(0);
    let mut axis: Vector3<f64> = sym.column(k).into();
    axis /= axis.norm();
    if axis.dot(&vee) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

/// The left Jacobian of SO(3), `V(ω) = I + b [ω]× + c [ω]×²` (translation part of the SE(3)
/// exponential).
fn left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    let (_, b, c) = coefficients(omega.norm());
    let w = skew(omega);
    Matrix3::identity() + w * b + w * w * c
}

/// `exp` of a twist `ξ = [v; ω]`: `R = exp([ω]×)`, `p = V(ω) v`.
pub fn se3_exp(xi: &Vector6<f64>) -> Se3 {
    let v = xi.fixed_rows::<3>(0).into_owned();
    let w = xi.fixed_rows::<3>(3).into_owned();
    Se3::new(so3_exp(&w), left_jacobian(&w) * v)
}

/// `log` of a transform: the twist `ξ = [v; ω]` with `se3_exp(ξ) = X`, `v = V(ω)⁻¹ p`, where
/// `V⁻¹ = I − ½[ω]× + (1/θ²)(1 − (θ sin θ)/(2(1 − cos θ)))[ω]×²`.
pub fn se3_log(x: &Se3) -> Vector6<f64> {
    let w = so3_log(&x.rot);
    let theta = w.norm();
    let d = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let (s, c) = theta.sin_cos();
        (1.0 - theta * s / (2.0 * (1.0 - c))) / (theta * theta)
    };
    let wx = skew(&w);
    let v_inv = Matrix3::identity() - wx * 0.5 + wx * wx * d;
    let v = v_inv * x.trans;
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vector3<f64>> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    proptest! {
        /// log ∘ exp = id for rotation angles below π (where log is unique).
        #[test]
        fn so3_log_inverts_exp(axis in vec3(), angle in 0.0..(std::f64::consts::PI - 1e-3)) {
            prop_assume!(axis.norm() > 1e-3);
            let w = axis.normalize() * angle;
            let back = so3_log(&so3_exp(&w));
            // exp and log are each accurate to a few ulps of their O(1) entries; near π the
            // axis extraction loses about one digit per decade of (π − θ): 1e-10 is ample.
            prop_assert!((back - w).norm() < 1e-10, "{back:?} vs {w:?}");
        }

        #[test]
        fn so3_exp_is_a_rotation(w in vec3()) {
            let r = so3_exp(&(w * 3.0));
            prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-14);
        }

        #[test]
        fn se3_log_inverts_exp(v in vec3(), axis in vec3(), angle in 0.0..3.1f64) {
            prop_assume!(axis.norm() > 1e-3);
            let w = axis.normalize() * angle;
            let xi = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
            let back = se3_log(&se3_exp(&xi));
            prop_assert!((back - xi).norm() < 1e-9, "{back:?} vs {xi:?}");
        }
    }

    #[test]
    fn small_angles_match_first_order() {
        let w = Vector3::new(1e-9, -2e-9, 3e-9);
        let r = so3_exp(&w);
        assert!((r - (Matrix3::identity() + skew(&w))).norm() < 1e-17);
        assert!((so3_log(&r) - w).norm() < 1e-20);
    }

    #[test]
    fn log_at_pi_is_finite_and_correct() {
        for axis in [
            Vector3::x(),
            Vector3::y(),
            Vector3::new(1.0, 1.0, 0.0).normalize(),
        ] {
            let r = so3_exp(&(axis * std::f64::consts::PI));
            let w = so3_log(&r);
            assert!((w.norm() - std::f64::consts::PI).abs() < 1e-12);
            // At exactly π the sign of the axis is ambiguous: both ±a give R.
            assert!((so3_exp(&w) - r).norm() < 1e-12);
        }
    }

    #[test]
    fn se3_exp_of_pure_translation() {
        let xi = Vector6::new(0.1, -0.2, 0.3, 0.0, 0.0, 0.0);
        let x = se3_exp(&xi);
        assert_eq!(x.rot, Matrix3::identity());
        assert!((x.trans - Vector3::new(0.1, -0.2, 0.3)).norm() < 1e-17);
    }
}
