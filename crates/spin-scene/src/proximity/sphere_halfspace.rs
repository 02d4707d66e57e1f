//! Sphere centre ↔ half-space, through parry's projection.

use super::LocalProximity;
use crate::convert::{from_parry, to_parry};
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::HalfSpace;

/// The half-space `nᵀ x ≤ 0` with outward unit normal n: `p` is parry's projection of `c`
/// onto the plane, so `±‖c − p‖ = nᵀ c`; the normal is n everywhere and `H = 0`; inside as
/// parry says.
#[inline]
pub(super) fn proximity(hs: &HalfSpace, c: &Vector3<f64>) -> LocalProximity {
    let z = Matrix3::zeros();
    let normal = from_parry(hs.normal);
    let proj = hs.project_local_point(to_parry(c), false);
    (from_parry(proj.point), normal, z, proj.is_inside)
}
