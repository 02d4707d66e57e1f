//! Obstacle geometry and the sphere ↔ shape signed distance used by the collision leaves.
//!
//! Every query projects a sphere centre onto one convex part with `parry3d-f64`'s
//! [`PointQuery`](parry3d_f64::query::PointQuery) in the part's frame (`solid = false`, so
//! `is_inside` tells penetration), then derives, from the feature the witness lies on, the
//! quantities a distance task map needs (DESIGN §4):
//!
//! - `d = ±‖c − p‖ − r` (negative inside), the **normal** `n = ∂d/∂c` (unit, never NaN);
//! - the **Hessian** `H = ∂²d/∂c²` (symmetric, `H n = 0`), so that `ṅ = H ċ` and the
//!   collision leaf's `J̇ q̇` gets its curvature term `ċᵀ H ċ`. On a face `H = 0`; at a vertex
//!   `H = (I − n nᵀ)/‖c − p‖`; at an edge with direction t, `(I − n nᵀ − t tᵀ)/‖c − p‖`; on a
//!   sphere of radius R, `(I − n nᵀ)/(‖c − p‖ + R)`; on the side of a cylinder or capsule, only
//!   the direction around the axis curves.
//!
//! Balls and capsules are handled directly as a centre or segment plus radius (their
//! projections are two lines each, and stay defined at the centre, where parry's is not);
//! boxes, cylinders, half-spaces and convex polyhedra go through parry.
//!
//! Inside a shape, the distance is to the nearest boundary point and `H` is taken as 0 (the
//! medial axis where it jumps has measure zero).
//!
//! Each shape's derivation lives in its own file under `proximity/` (`sphere_box.rs`,
//! `sphere_cylinder.rs`, …), with its formulas; [`Part::sphere_proximity`] calls them through
//! one dispatcher.

use crate::convert::{from_parry, pose_to_parry, to_parry};
use crate::proximity::local_proximity;
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::shape::{Ball, ConvexPolyhedron, Cuboid, Cylinder, HalfSpace};
use spin_model::spatial::Se3;

/// One convex primitive of an obstacle, in its own frame.
#[derive(Clone, Debug)]
pub enum Shape {
    /// Sphere of a radius.
    Ball(Ball),
    /// Box with half extents.
    Cuboid(Cuboid),
    /// Capsule along the local z axis: half length of the segment and radius.
    Capsule {
        /// Half the length of the segment (caps excluded).
        half_length: f64,
        /// Radius.
        radius: f64,
    },
    /// Cylinder along the local z axis (parry's runs along y; the conversion is internal).
    Cylinder(Cylinder),
    /// The half-space `nᵀ x ≤ 0` of the local frame with outward unit normal n.
    HalfSpace(HalfSpace),
    /// A convex polyhedron (convex hull of a mesh).
    Convex(Box<ConvexPolyhedron>),
}

/// A convex primitive placed in the base frame.
#[derive(Clone, Debug)]
pub struct Part {
    /// Pose of the primitive in the robot base frame.
    pub pose: Se3,
    /// The primitive.
    pub shape: Shape,
    /// Axis-aligned bounding box in the base frame (min, max); infinite for half-spaces.
    pub aabb: (Vector3<f64>, Vector3<f64>),
}

/// The result of one sphere–part query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proximity {
    /// Signed distance between the sphere surface and the part (m); < 0 in penetration.
    pub distance: f64,
    /// Unit normal `∂d/∂c`, pointing from the part towards the sphere centre.
    pub normal: Vector3<f64>,
    /// Closest point on the part's surface (base frame).
    pub witness: Vector3<f64>,
    /// `∂²d/∂c²` in the base frame.
    pub hessian: Matrix3<f64>,
}

/// Parry's cylinders run along their local y axis, SPIN's along z: the parry frame is the
/// SPIN frame turned by Rx(π/2), which maps y onto z.
fn cylinder_frame() -> Se3 {
    Se3::from_xyz_rpy([0.0; 3], [std::f64::consts::FRAC_PI_2, 0.0, 0.0])
}

impl Part {
    /// Places a primitive; computes its bounding box.
    pub fn new(pose: Se3, shape: Shape) -> Part {
        let pose = match shape {
            Shape::Cylinder(_) => pose.compose(&cylinder_frame()),
            _ => pose,
        };
        let aabb = aabb(&pose, &shape);
        Part { pose, shape, aabb }
    }

    /// The same part moved by `delta` (base frame).
    pub fn translated(&self, delta: &Vector3<f64>) -> Part {
        let mut p = self.clone();
        p.pose.trans += delta;
        p.aabb = (p.aabb.0 + delta, p.aabb.1 + delta);
        p
    }

    /// Squared distance from a point to this part's bounding box (0 inside).
    #[inline]
    pub fn aabb_distance_squared(&self, c: &Vector3<f64>) -> f64 {
        let mut s = 0.0;
        for k in 0..3 {
            let e = (self.aabb.0[k] - c[k]).max(c[k] - self.aabb.1[k]).max(0.0);
            s += e * e;
        }
        s
    }

    /// Signed distance, normal, witness and Hessian for a sphere (centre `c`, radius `r`, base
    /// frame); `None` when the bounding box is already farther than `cutoff` from the sphere.
    pub fn sphere_proximity(&self, c: &Vector3<f64>, r: f64, cutoff: f64) -> Option<Proximity> {
        let reach = cutoff + r;
        if self.aabb_distance_squared(c) > reach * reach {
            return None;
        }
        let local = self.pose.inverse().transform_point(c);
        let (witness, normal, hessian, inside) = local_proximity(&self.shape, &local);
        let gap = (local - witness).norm();
        let distance = if inside { -gap } else { gap } - r;
        let rot = &self.pose.rot;
        Some(Proximity {
            distance,
            normal: rot * normal,
            witness: self.pose.transform_point(&witness),
            hessian: rot * hessian * rot.transpose(),
        })
    }
}

impl Part {
    /// The part of a URDF `<collision>` primitive of a link at `link_pose` (meshes: `None`;
    /// the sphere model covers them).
    pub fn from_urdf(link_pose: &Se3, collision: &spin_model::Collision) -> Option<Part> {
        use spin_model::Geometry as G;
        let pose = link_pose.compose(&collision.origin);
        let shape = match &collision.geometry {
            G::Box { size } => Shape::Cuboid(Cuboid::new(to_parry(&(size / 2.0)))),
            G::Cylinder { radius, length } => Shape::Cylinder(Cylinder::new(length / 2.0, *radius)),
            G::Capsule { radius, length } => Shape::Capsule {
                half_length: length / 2.0,
                radius: *radius,
            },
            G::Sphere { radius } => Shape::Ball(Ball::new(*radius)),
            G::Mesh { .. } => return None,
        };
        Some(Part::new(pose, shape))
    }

    /// This part's bounding box `(min, max)` with the part at `pose` instead of its own, in
    /// the frame `pose` is given in (e.g. a grasp frame, for the part's extent along the
    /// approach axis).
    pub fn aabb_at(&self, pose: &Se3) -> (Vector3<f64>, Vector3<f64>) {
        aabb(pose, &self.shape)
    }

    /// Distance between two parts by parry's GJK-based `query::distance` (0 when they
    /// overlap; `None` if parry has no algorithm for the pair, e.g. two half-spaces).
    pub fn distance_to(&self, other: &Part) -> Option<f64> {
        self.distance_at(&self.pose, other)
    }

    /// [`Part::distance_to`] with this part at `pose` instead of its own (a part kept in its
    /// link's frame, placed where the link is, without a copy).
    pub fn distance_at(&self, pose: &Se3, other: &Part) -> Option<f64> {
        with_parry_shape(&self.shape, |a| {
            with_parry_shape(&other.shape, |b| {
                parry3d_f64::query::distance(
                    &pose_to_parry(pose),
                    a,
                    &pose_to_parry(&other.pose),
                    b,
                )
                .ok()
                .map(|d| d.distance)
            })
        })
    }
}

/// Calls `f` with the parry shape of `shape` (capsules are built on the fly).
fn with_parry_shape<R>(shape: &Shape, f: impl FnOnce(&dyn parry3d_f64::shape::Shape) -> R) -> R {
    match shape {
        Shape::Ball(b) => f(b),
        Shape::Cuboid(c) => f(c),
        Shape::Capsule {
            half_length,
            radius,
        } => f(&parry3d_f64::shape::Capsule::new_z(*half_length, *radius)),
        Shape::Cylinder(c) => f(c),
        Shape::HalfSpace(h) => f(h),
        Shape::Convex(p) => f(p.as_ref()),
    }
}

fn aabb(pose: &Se3, shape: &Shape) -> (Vector3<f64>, Vector3<f64>) {
    let corners_of = |half: Vector3<f64>| {
        // Extent of a rotated box: |R| · half.
        let ext = pose.rot.abs() * half;
        (pose.trans - ext, pose.trans + ext)
    };
    match shape {
        Shape::Ball(b) => {
            let e = Vector3::repeat(b.radius);
            (pose.trans - e, pose.trans + e)
        }
        Shape::Cuboid(c) => corners_of(from_parry(c.half_extents)),
        Shape::Capsule {
            half_length,
            radius,
        } => corners_of(Vector3::new(*radius, *radius, half_length + radius)),
        Shape::Cylinder(c) => corners_of(Vector3::new(c.radius, c.half_height, c.radius)),
        Shape::HalfSpace(_) => (
            Vector3::repeat(f64::NEG_INFINITY),
            Vector3::repeat(f64::INFINITY),
        ),
        Shape::Convex(p) => {
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for v in p.points() {
                let w = pose.transform_point(&from_parry(*v));
                lo = lo.inf(&w);
                hi = hi.sup(&w);
            }
            (lo, hi)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::math::Vector;

    fn shapes() -> Vec<Part> {
        let pose = Se3::from_xyz_rpy([0.1, -0.2, 0.3], [0.4, -0.3, 0.8]);
        let hull = ConvexPolyhedron::from_convex_hull(&[
            Vector::new(0.0, 0.0, 0.0),
            Vector::new(0.2, 0.0, 0.0),
            Vector::new(0.0, 0.15, 0.0),
            Vector::new(0.0, 0.0, 0.1),
            Vector::new(0.12, 0.1, 0.08),
        ])
        .unwrap();
        vec![
            Part::new(pose, Shape::Ball(Ball::new(0.1))),
            Part::new(
                pose,
                Shape::Cuboid(Cuboid::new(Vector::new(0.1, 0.05, 0.2))),
            ),
            Part::new(
                pose,
                Shape::Capsule {
                    half_length: 0.1,
                    radius: 0.04,
                },
            ),
            Part::new(pose, Shape::Cylinder(Cylinder::new(0.1, 0.06))),
            Part::new(
                pose,
                Shape::HalfSpace(HalfSpace::new(Vector::new(0.0, 0.0, 1.0))),
            ),
            Part::new(pose, Shape::Convex(Box::new(hull))),
        ]
    }

    /// Deterministic sample points around the shapes.
    fn points() -> Vec<Vector3<f64>> {
        let mut v = Vec::new();
        let mut s = 7u64;
        for _ in 0..400 {
            let mut r = || {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 0.8 - 0.4
            };
            v.push(Vector3::new(0.1 + r(), -0.2 + r(), 0.3 + r()));
        }
        v
    }

    #[test]
    fn normal_and_hessian_match_finite_differences() {
        // d(c) is C¹ away from the medial axis and C² away from Voronoi-region boundaries of the
        // features; test points within 1e-3 of a boundary (detected by a feature change
        // between the ± probes: the Hessian disagrees) are skipped, the rest must match.
        // Central differences with h = 1e-6: truncation h²·|d'''| ≲ 1e-10 (curvatures ≤ 1/ρ
        // with ρ ≥ 1e-2 typically), rounding ε/h ≈ 1e-10 for the gradient and ε/h² ≈ 1e-4 for
        // the Hessian, hence the bars 1e-6 and 2e-3 (relative to O(1/ρ) entries).
        let h = 1e-6;
        let mut checked = 0;
        for part in shapes() {
            for c in points() {
                let Some(p0) = part.sphere_proximity(&c, 0.0, f64::INFINITY) else {
                    continue;
                };
                let mut grad = Vector3::zeros();
                let mut hess = Matrix3::zeros();
                let mut consistent = true;
                for k in 0..3 {
                    let mut e = Vector3::zeros();
                    e[k] = h;
                    let pp = part.sphere_proximity(&(c + e), 0.0, f64::INFINITY).unwrap();
                    let pm = part.sphere_proximity(&(c - e), 0.0, f64::INFINITY).unwrap();
                    grad[k] = (pp.distance - pm.distance) / (2.0 * h);
                    hess.set_column(k, &((pp.normal - pm.normal) / (2.0 * h)));
                    consistent &= (pp.hessian - p0.hessian).amax()
                        < 1e-3 * (1.0 + p0.hessian.amax())
                        && (pm.hessian - p0.hessian).amax() < 1e-3 * (1.0 + p0.hessian.amax());
                }
                if !consistent || p0.distance.abs() < 1e-3 {
                    continue;
                }
                assert!(
                    (grad - p0.normal).amax() < 1e-6,
                    "{:?} at {c:?}: ∇d {grad:?} vs n {:?}",
                    part.shape,
                    p0.normal
                );
                assert!((p0.normal.norm() - 1.0).abs() < 1e-12);
                if p0.distance > 0.0 {
                    assert!(
                        (hess - p0.hessian).amax() < 2e-3 * (1.0 + p0.hessian.amax()),
                        "{:?} at {c:?}:\nFD {hess}\nanalytic {}",
                        part.shape,
                        p0.hessian
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 1500, "only {checked} points checked");
    }

    #[test]
    fn penetration_gives_negative_distance_and_a_unit_normal() {
        for part in shapes() {
            let centre = part.pose.trans;
            let p = part.sphere_proximity(&centre, 0.01, 1.0).unwrap();
            if !matches!(part.shape, Shape::Convex(_)) {
                assert!(p.distance < 0.0, "{:?}: {}", part.shape, p.distance);
            }
            assert!(
                p.normal.iter().all(|x| x.is_finite()) && (p.normal.norm() - 1.0).abs() < 1e-12
            );
        }
    }

    #[test]
    fn part_distances_by_gjk_match_the_analytic_ones() {
        let a = Part::new(Se3::identity(), Shape::Ball(Ball::new(0.1)));
        let b = Part::new(
            Se3::from_xyz_rpy([0.5, 0.0, 0.0], [0.0; 3]),
            Shape::Cuboid(Cuboid::new(Vector::new(0.1, 0.2, 0.3))),
        );
        assert!((a.distance_to(&b).unwrap() - 0.3).abs() < 1e-9);
        let c = Part::new(
            Se3::from_xyz_rpy([0.0, 0.0, 0.5], [0.3, 0.0, 0.0]),
            Shape::Capsule {
                half_length: 0.1,
                radius: 0.05,
            },
        );
        let d = a.distance_to(&c).unwrap();
        // The capsule's lower end point is at z = 0.5 − 0.1 cos 0.3 from the ball's centre (y
        // offset 0.1 sin 0.3): distance = |end| − 0.05 − 0.1.
        let end = Vector3::new(0.0, 0.1 * 0.3f64.sin(), 0.5 - 0.1 * 0.3f64.cos());
        assert!((d - (end.norm() - 0.15)).abs() < 1e-6, "{d}");
    }

    #[test]
    fn aabb_culls_far_spheres() {
        let part = Part::new(Se3::identity(), Shape::Ball(Ball::new(0.1)));
        assert!(part
            .sphere_proximity(&Vector3::new(1.0, 0.0, 0.0), 0.05, 0.5)
            .is_none());
        let p = part
            .sphere_proximity(&Vector3::new(0.5, 0.0, 0.0), 0.05, 0.5)
            .unwrap();
        assert!((p.distance - 0.35).abs() < 1e-15);
    }
}
