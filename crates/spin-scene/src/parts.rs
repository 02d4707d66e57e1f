//! From a scene file's shape tables to convex [`Part`]s in the base frame: each primitive
//! posed at `parent · T(xyz, rpy)`, meshes as the convex hull of their scaled vertices,
//! half-spaces (obstacles of their own) with a unit normal, compounds (one level deep) as
//! their parts posed relative to the compound.

use crate::error::SceneError;
use crate::file::{self, v3, Finite, Shape as ShapeSpec};
use crate::geometry::{Part, Shape};
use crate::source::Ctx;
use nalgebra::Vector3;
use parry3d_f64::math::Vector;
use parry3d_f64::shape::{Ball, ConvexPolyhedron, Cuboid, Cylinder, HalfSpace};
use spin_model::spatial::Se3;

/// `parent · T(xyz, rpy)`.
fn place(parent: &Se3, xyz: &file::Vec3, rpy: &file::Vec3) -> Se3 {
    parent.compose(&Se3::from_xyz_rpy(v3(xyz), v3(rpy)))
}

impl Ctx<'_> {
    /// The convex parts of a shape placed at `parent` (base frame).
    pub(crate) fn parts(
        &self,
        spec: &ShapeSpec,
        parent: &Se3,
        offset: usize,
        top_level: bool,
    ) -> Result<Vec<Part>, SceneError> {
        Ok(match spec {
            ShapeSpec::Box { size, xyz, rpy, .. } => {
                vec![Part::new(
                    place(parent, xyz, rpy),
                    Shape::Cuboid(Cuboid::new(Vector::new(
                        size[0].0 / 2.0,
                        size[1].0 / 2.0,
                        size[2].0 / 2.0,
                    ))),
                )]
            }
            ShapeSpec::Sphere { radius, xyz, .. } => vec![Part::new(
                place(parent, xyz, &[Finite(0.0); 3]),
                Shape::Ball(Ball::new(radius.0)),
            )],
            ShapeSpec::Capsule {
                radius,
                length,
                xyz,
                rpy,
                ..
            } => {
                vec![Part::new(
                    place(parent, xyz, rpy),
                    Shape::Capsule {
                        half_length: length.0 / 2.0,
                        radius: radius.0,
                    },
                )]
            }
            ShapeSpec::Cylinder {
                radius,
                length,
                xyz,
                rpy,
                ..
            } => {
                vec![Part::new(
                    place(parent, xyz, rpy),
                    Shape::Cylinder(Cylinder::new(length.0 / 2.0, radius.0)),
                )]
            }
            ShapeSpec::Mesh {
                file,
                scale,
                xyz,
                rpy,
                ..
            } => vec![self.mesh_part(file, scale, place(parent, xyz, rpy), offset)?],
            ShapeSpec::Halfspace { normal, point, .. } => {
                vec![self.halfspace_part(normal, point, parent, offset, top_level)?]
            }
            ShapeSpec::Compound {
                parts, xyz, rpy, ..
            } => self.compound_parts(parts, parent, xyz, rpy, offset, top_level)?,
        })
    }

    /// A mesh file (relative to the scene, at most [`spin_model::files::MESH_LIMIT`] bytes)
    /// as the convex hull of its vertices scaled per axis, at `pose`.
    fn mesh_part(
        &self,
        file: &str,
        scale: &file::Vec3,
        pose: Se3,
        offset: usize,
    ) -> Result<Part, SceneError> {
        let path = self.dir.join(file);
        let bytes = spin_model::files::read_bounded(&path, spin_model::files::MESH_LIMIT, "mesh")
            .map_err(|e| self.err(offset, format!("mesh '{}': {e}", path.display())))?;
        let pts = crate::mesh::read(&bytes, &path)
            .map(|m| m.points)
            .map_err(|e| self.err(offset, format!("mesh '{}': {e}", path.display())))?;
        let s = v3(scale);
        let pts: Vec<Vector> = pts
            .iter()
            .map(|p| Vector::new(p.x * s[0], p.y * s[1], p.z * s[2]))
            .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&pts).ok_or_else(|| {
            self.err(
                offset,
                format!(
                    "mesh '{}': its vertices span no volume (no convex hull)",
                    path.display()
                ),
            )
        })?;
        Ok(Part::new(pose, Shape::Convex(Box::new(hull))))
    }

    /// A half-space (top level only) through `parent · point` with the outward unit normal
    /// `R_parent · normal/‖normal‖` (a zero normal is an error), in a frame without rotation.
    fn halfspace_part(
        &self,
        normal: &file::Vec3,
        point: &file::Vec3,
        parent: &Se3,
        offset: usize,
        top_level: bool,
    ) -> Result<Part, SceneError> {
        if !top_level {
            return Err(self.err(offset, "a half-space can only be an obstacle of its own"));
        }
        let n = Vector3::from(v3(normal));
        if n.norm() < 1e-12 {
            return Err(self.err(offset, "half-space normal is zero"));
        }
        let n = parent.rot * n.normalize();
        let p = parent.transform_point(&Vector3::from(v3(point)));
        Ok(Part::new(
            Se3::new(nalgebra::Matrix3::identity(), p),
            Shape::HalfSpace(HalfSpace::new(Vector::new(n.x, n.y, n.z))),
        ))
    }

    /// A compound (top level only, at least one part, parts unnamed and not compounds
    /// themselves): its parts, posed relative to `parent · T(xyz, rpy)`.
    fn compound_parts(
        &self,
        parts: &[ShapeSpec],
        parent: &Se3,
        xyz: &file::Vec3,
        rpy: &file::Vec3,
        offset: usize,
        top_level: bool,
    ) -> Result<Vec<Part>, SceneError> {
        if !top_level {
            return Err(self.err(
                offset,
                "compounds do not nest: list the primitives in one compound",
            ));
        }
        if parts.is_empty() {
            return Err(self.err(offset, "a compound needs at least one part"));
        }
        let frame = place(parent, xyz, rpy);
        let mut out = Vec::new();
        for p in parts {
            if p.name().is_some() {
                return Err(self.err(offset, "parts of a compound have no names of their own"));
            }
            out.extend(self.parts(p, &frame, offset, false)?);
        }
        Ok(out)
    }
}
