//! Sphere centre ↔ cylinder, through parry's projection, in parry's cylinder frame (axis
//! along y; [`Part::new`](crate::geometry::Part::new) turns SPIN's z axis onto it).

use super::{sharp, unit_or, LocalProximity};
use crate::convert::{from_parry, to_parry};
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Cylinder;

/// A cylinder of half height a and radius R along y: `p` is parry's projection of `c`; with
/// the radial part `(c_x, 0, c_z)` of length ρ and direction `e_r` (`x` on the axis), and
/// `e_φ = y × e_r` the direction round the axis:
///
/// - inside, `n = e_r` if the side is nearer (`R − ρ < a − |c_y|`), else the cap's
///   `(0, sign(c_y), 0)`; `H = 0`;
/// - outside, `n = (c − p)/d` with d = ‖c − p‖, and `H = 0` over a cap face (ρ ≤ R),
///   `H = e_φ e_φᵀ/ρ` beside the side (|c_y| ≤ a), and at the rim circle, sharp across it and
///   curved along it, `H = (I − n nᵀ − e_φ e_φᵀ)/d + e_φ e_φᵀ (ρ − R)/(d ρ)`.
#[inline]
pub(super) fn proximity(cyl: &Cylinder, c: &Vector3<f64>) -> LocalProximity {
    let z = Matrix3::zeros();
    // Parry frame: axis along y.
    let proj = cyl.project_local_point(to_parry(c), false);
    let p = from_parry(proj.point);
    let (a, radius) = (cyl.half_height, cyl.radius);
    let radial = Vector3::new(c.x, 0.0, c.z);
    let rho = radial.norm();
    let e_r = unit_or(radial, Vector3::x());
    if proj.is_inside {
        let side_margin = radius - rho;
        let cap_margin = a - c.y.abs();
        let n = if side_margin < cap_margin {
            e_r
        } else {
            Vector3::new(0.0, c.y.signum(), 0.0)
        };
        return (p, n, z, true);
    }
    let n = unit_or(c - p, Vector3::y());
    let d = (c - p).norm();
    let e_phi = Vector3::y().cross(&e_r);
    let hess = if rho <= radius {
        z // cap face
    } else if c.y.abs() <= a {
        e_phi * e_phi.transpose() / rho.max(1e-9) // side
    } else {
        // Rim circle: sharp across it, curved along it.
        let mut h = sharp(&n, Some(&e_phi), d);
        h += e_phi * e_phi.transpose() * ((rho - radius) / (d.max(1e-9) * rho.max(1e-9)));
        h
    };
    (p, n, hess, false)
}
