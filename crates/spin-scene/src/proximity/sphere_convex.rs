//! Sphere centre ↔ convex polyhedron (the hull of a mesh), through parry's projection.

use super::{sharp, unit_or, LocalProximity};
use crate::convert::{from_parry, to_parry};
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::ConvexPolyhedron;

/// A convex polyhedron: `p` is parry's projection of `c`, and the feature it lies on is told
/// by the faces whose planes contain it (`|n_fᵀ p − n_fᵀ v_f| < 1e-9`; parry's own feature id
/// names a face even when the witness is on that face's border), n₀, n₁, … their normals.
///
/// - Inside, `n = (p − c)/‖p − c‖` (−n₀ if `c` is on the surface, `z` without a face) and
///   `H = 0`.
/// - Outside, `n = (c − p)/ρ` (n₀ on the surface) with ρ = ‖c − p‖; on a face (one plane or
///   none) `H = 0`; on an edge (two), `t = n₀ × n₁/‖n₀ × n₁‖` and `H = (I − n nᵀ − t tᵀ)/ρ`;
///   at a vertex (three or more) `H = (I − n nᵀ)/ρ`.
#[inline]
pub(super) fn proximity(poly: &ConvexPolyhedron, c: &Vector3<f64>) -> LocalProximity {
    let z = Matrix3::zeros();
    let proj = poly.project_local_point(to_parry(c), false);
    let p = from_parry(proj.point);
    let rho = (c - p).norm();
    // The feature the witness lies on, from the faces whose planes contain it (parry's
    // own feature id names a face even when the witness is on that face's border).
    let mut normals = [Vector3::zeros(); 3];
    let mut count = 0;
    for face in poly.faces() {
        let n_f = from_parry(face.normal);
        let v0 = poly.vertices_adj_to_face()[face.first_vertex_or_edge as usize];
        let offset = n_f.dot(&from_parry(poly.points()[v0 as usize]));
        if (n_f.dot(&p) - offset).abs() < 1e-9 {
            if count < 3 {
                normals[count] = n_f;
            }
            count += 1;
        }
    }
    if proj.is_inside {
        let n = unit_or(p - c, if count > 0 { -normals[0] } else { Vector3::z() });
        return (p, n, z, true);
    }
    let n = unit_or(c - p, normals[0]);
    let hess = match count {
        0 | 1 => z,
        2 => sharp(
            &n,
            Some(&unit_or(normals[0].cross(&normals[1]), Vector3::z())),
            rho,
        ),
        _ => sharp(&n, None, rho),
    };
    (p, n, hess, false)
}
