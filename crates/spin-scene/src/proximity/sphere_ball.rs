//! Sphere centre ↔ ball, handled directly (parry's projection is undefined at the centre).

use super::{sharp, unit_or, LocalProximity};
use nalgebra::Vector3;
use parry3d_f64::shape::Ball;

/// A ball of radius R at the origin: with ρ = ‖c‖ and `n = c/ρ` (`z` at the centre), the
/// witness is `p = R n`, the Hessian `H = (I − n nᵀ)/ρ` (= `(I − n nᵀ)/(‖c − p‖ + R)`
/// outside; the same expression inside), and `c` is inside when ρ < R.
#[inline]
pub(super) fn proximity(b: &Ball, c: &Vector3<f64>) -> LocalProximity {
    let n = unit_or(*c, Vector3::z());
    let rho = c.norm();
    (n * b.radius, n, sharp(&n, None, rho), rho < b.radius)
}
