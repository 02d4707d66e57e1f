//! Sphere centre ↔ capsule along the local z axis, handled directly as a segment plus a
//! radius.

use super::{sharp, unit_or, LocalProximity};
use nalgebra::Vector3;

/// A capsule of segment half length a and radius r along z: the nearest axis point is
/// `s = (0, 0, t)`, `t = clamp(c_z, −a, a)`; with ρ = ‖c − s‖ and `n = (c − s)/ρ` (`x` on the
/// axis), the witness is `p = s + r n`, and `c` is inside when ρ < r. Beside the segment
/// (|t| < a) the distance does not change along z: `H = (I − n nᵀ − z zᵀ)/ρ`; round a cap,
/// `H = (I − n nᵀ)/ρ`.
#[inline]
pub(super) fn proximity(half_length: f64, radius: f64, c: &Vector3<f64>) -> LocalProximity {
    let t = c.z.clamp(-half_length, half_length);
    let axis_point = Vector3::new(0.0, 0.0, t);
    let rel = c - axis_point;
    let rho = rel.norm();
    let n = unit_or(rel, Vector3::x());
    let witness = axis_point + n * radius;
    let interior = t.abs() < half_length;
    let hess = sharp(&n, interior.then_some(&Vector3::z()), rho);
    (witness, n, hess, rho < radius)
}
