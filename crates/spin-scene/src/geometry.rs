//! Obstacle geometry and the sphere ↔ shape signed distance used by the collision leaves.
//!
//! Every query projects a sphere centre onto one convex part with `parry3d-f64`'s
//! [`PointQuery`] in the part's frame (`solid = false`, so `is_inside` tells penetration),
//! then derives, from the feature the witness lies on, the quantities a distance task map
//! needs (DESIGN §4):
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

use crate::convert::{from_parry, pose_to_parry, to_parry};
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::query::PointQuery;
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

    /// Distance between two parts by parry's GJK-based `query::distance` (0 when they
    /// overlap; `None` if parry has no algorithm for the pair, e.g. two half-spaces).
    pub fn distance_to(&self, other: &Part) -> Option<f64> {
        with_parry_shape(&self.shape, |a| {
            with_parry_shape(&other.shape, |b| {
                parry3d_f64::query::distance(
                    &pose_to_parry(&self.pose),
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

/// Witness, normal, Hessian (all in the part frame) and whether `c` is inside.
fn local_proximity(
    shape: &Shape,
    c: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>, Matrix3<f64>, bool) {
    let z = Matrix3::zeros();
    match shape {
        Shape::Ball(b) => {
            let n = unit_or(*c, Vector3::z());
            let rho = c.norm();
            (n * b.radius, n, sharp(&n, None, rho), rho < b.radius)
        }
        Shape::Cuboid(cub) => {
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
        Shape::Capsule {
            half_length,
            radius,
        } => {
            let t = c.z.clamp(-half_length, *half_length);
            let axis_point = Vector3::new(0.0, 0.0, t);
            let rel = c - axis_point;
            let rho = rel.norm();
            let n = unit_or(rel, Vector3::x());
            let witness = axis_point + n * *radius;
            let interior = t.abs() < *half_length;
            let hess = sharp(&n, interior.then_some(&Vector3::z()), rho);
            (witness, n, hess, rho < *radius)
        }
        Shape::Cylinder(cyl) => {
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
        Shape::HalfSpace(hs) => {
            let normal = from_parry(hs.normal);
            let proj = hs.project_local_point(to_parry(c), false);
            (from_parry(proj.point), normal, z, proj.is_inside)
        }
        Shape::Convex(poly) => {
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
    }
}

type Vec3Mask = [bool; 3];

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
