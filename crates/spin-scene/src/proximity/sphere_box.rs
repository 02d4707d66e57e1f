//! Sphere centre ↔ box (cuboid of half extents h), through parry's projection.

use super::{sharp, unit_or, LocalProximity};
use crate::convert::{from_parry, to_parry};
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Cuboid;

/// Which of the three axes `|c_k| > h_k` holds for.
type Vec3Mask = [bool; 3];

/// A box of half extents h: `p` is parry's projection of `c`.
///
/// - Inside, the nearest face is that of the axis k with the smallest margin `h_k − |c_k|`;
///   `n = sign(c_k) e_k` (`+e_k` for `c_k = 0`) and `H = 0`.
/// - Outside, `n = (c − p)/ρ` with ρ = ‖c − p‖, and by the number of axes with `|c_k| > h_k`:
///   one, a face, `H = 0`; two, an edge along the remaining axis `t = e_k`,
///   `H = (I − n nᵀ − t tᵀ)/ρ`; three, a vertex, `H = (I − n nᵀ)/ρ`.
#[inline]
pub(super) fn proximity(cub: &Cuboid, c: &Vector3<f64>) -> LocalProximity {
    let z = Matrix3::zeros();
    let proj = cub.project_local_point(to_parry(c), false);
    let p = from_parry(proj.point);
    let h = from_parry(cub.half_extents);
    if proj.is_inside {
        // Nearest face: the axis with the smallest margin.
        let k = (0..3)
            .min_by(|&i, &j| (h[i] - c[i].abs()).total_cmp(&(h[j] - c[j].abs())))
            .unwrap_or(0);
        let mut n = Vector3::zeros();
        n[k] = if c[k] >= 0.0 { -1.0 } else { 1.0 };
        // n = ∂d/∂c: moving the centre towards the face makes d less negative.
        return (p, -n, z, true);
    }
    let outside: Vec3Mask = [c.x.abs() > h.x, c.y.abs() > h.y, c.z.abs() > h.z];
    let n = unit_or(c - p, Vector3::z());
    let rho = (c - p).norm();
    let hess = match outside.iter().filter(|&&o| o).count() {
        1 => z,
        2 => {
            let k = outside.iter().position(|&o| !o).unwrap_or(0);
            let mut t = Vector3::zeros();
            t[k] = 1.0;
            sharp(&n, Some(&t), rho)
        }
        _ => sharp(&n, None, rho),
    };
    (p, n, hess, false)
}
