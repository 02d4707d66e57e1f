//! The sphere ↔ shape queries behind
//! [`Part::sphere_proximity`](crate::geometry::Part::sphere_proximity), one file per shape
//! (parry's layout): each takes the sphere centre `c` in the part's own frame and returns
//! the witness `p` (the nearest point of the part's surface), the normal `n = ∂d/∂c`, the
//! Hessian `H = ∂²d/∂c²` of `d = ±‖c − p‖` (all in the part frame) and whether `c` is
//! inside. [`local_proximity`] dispatches on the shape; the module
//! [`geometry`](crate::geometry) explains the quantities and how the caller turns them into
//! the signed distance of the sphere.

mod sphere_ball;
mod sphere_box;
mod sphere_capsule;
mod sphere_convex;
mod sphere_cylinder;
mod sphere_halfspace;

use crate::geometry::Shape;
use nalgebra::{Matrix3, Vector3};

/// Witness, normal, Hessian (all in the part frame) and whether the point is inside.
pub(crate) type LocalProximity = (Vector3<f64>, Vector3<f64>, Matrix3<f64>, bool);

/// Witness, normal, Hessian (all in the part frame) and whether `c` is inside.
#[inline]
pub(crate) fn local_proximity(shape: &Shape, c: &Vector3<f64>) -> LocalProximity {
    match shape {
        Shape::Ball(b) => sphere_ball::proximity(b, c),
        Shape::Cuboid(cub) => sphere_box::proximity(cub, c),
        Shape::Capsule {
            half_length,
            radius,
        } => sphere_capsule::proximity(*half_length, *radius, c),
        Shape::Cylinder(cyl) => sphere_cylinder::proximity(cyl, c),
        Shape::HalfSpace(hs) => sphere_halfspace::proximity(hs, c),
        Shape::Convex(poly) => sphere_convex::proximity(poly, c),
    }
}

/// Unit vector of `v`, or `fallback` when `v` is (numerically) zero.
#[inline]
fn unit_or(v: Vector3<f64>, fallback: Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > 1e-12 {
        v / n
    } else {
        fallback
    }
}

/// `(I − n nᵀ − t tᵀ)/ρ`: the distance Hessian at a sharp feature (a vertex without `t`, an
/// edge of direction `t`, along which the distance does not change), ρ = ‖c − p‖.
#[inline]
fn sharp(n: &Vector3<f64>, along: Option<&Vector3<f64>>, rho: f64) -> Matrix3<f64> {
    let mut p = Matrix3::identity() - n * n.transpose();
    if let Some(t) = along {
        p -= t * t.transpose();
    }
    p / rho.max(1e-9)
}
