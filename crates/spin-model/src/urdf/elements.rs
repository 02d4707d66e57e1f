//! The URDF elements a model is built of, each checked: a movable joint's kind and axis, its
//! limits, a link's inertial (mass and inertia, physically valid), and its collision geometry.

use super::Builder;
use crate::error::ModelError;
use crate::model::{Collision, Geometry, JointKind, JointLimits};
use crate::spatial::{rotation_from_rpy, Inertia};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

impl Builder<'_> {
    pub(super) fn movable_kind(&self, j: &urdf_rs::Joint) -> Result<Option<JointKind>, ModelError> {
        use urdf_rs::JointType as T;
        let unit_axis = || -> Result<Vector3<f64>, ModelError> {
            self.finite("joint", &j.name, "<axis>", j.axis.xyz.0)?;
            let a = Vector3::from(j.axis.xyz.0);
            let n = a.norm();
            if n < 1e-9 {
                return Err(self.err("joint", &j.name, "<axis>", "the axis is zero"));
            }
            Ok(a / n)
        };
        Ok(match j.joint_type {
            T::Fixed => None,
            T::Revolute | T::Continuous => Some(JointKind::Revolute { axis: unit_axis()? }),
            T::Prismatic => Some(JointKind::Prismatic { axis: unit_axis()? }),
            T::Floating | T::Planar | T::Spherical => {
                return Err(self.err(
                    "joint",
                    &j.name,
                    "",
                    format!(
                        "joint type {:?} is not supported (a fixed-base tree of revolute, continuous, prismatic and fixed joints is)",
                        j.joint_type
                    )
                    .to_lowercase(),
                ))
            }
        })
    }

    pub(super) fn limits(&self, j: &urdf_rs::Joint) -> Result<JointLimits, ModelError> {
        let l = &j.limit;
        self.finite(
            "joint",
            &j.name,
            "<limit>",
            [l.lower, l.upper, l.velocity, l.effort],
        )?;
        if l.velocity < 0.0 || l.effort < 0.0 {
            return Err(self.err(
                "joint",
                &j.name,
                "<limit>",
                "velocity and effort limits must be ≥ 0",
            ));
        }
        let or_inf = |x: f64| if x > 0.0 { x } else { f64::INFINITY };
        let (lower, upper) = if j.joint_type == urdf_rs::JointType::Continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            if l.lower >= l.upper {
                return Err(self.err(
                    "joint",
                    &j.name,
                    "<limit>",
                    format!(
                        "lower limit {} is not below upper limit {} (a {} joint needs <limit lower=… upper=…>)",
                        l.lower,
                        l.upper,
                        format!("{:?}", j.joint_type).to_lowercase()
                    ),
                ));
            }
            (l.lower, l.upper)
        };
        Ok(JointLimits {
            lower,
            upper,
            velocity: or_inf(l.velocity),
            effort: or_inf(l.effort),
        })
    }

    /// The link's mass and spatial inertia in the link frame.
    pub(super) fn inertial(&self, link: &urdf_rs::Link) -> Result<(f64, Inertia), ModelError> {
        let ine = &link.inertial;
        let i = &ine.inertia;
        let what = "<inertial>";
        self.finite(
            "link",
            &link.name,
            what,
            [ine.mass.value, i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz],
        )?;
        let origin = self.pose("link", &link.name, what, &ine.origin)?;
        let m = ine.mass.value;
        let tensor = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        if m < 0.0 {
            return Err(self.err("link", &link.name, what, format!("negative mass {m}")));
        }
        let scale = tensor.abs().max();
        if m == 0.0 && scale > 0.0 {
            return Err(self.err(
                "link",
                &link.name,
                what,
                "zero mass with a non-zero inertia tensor",
            ));
        }
        if scale > 0.0 {
            let eig = SymmetricEigen::new(tensor).eigenvalues;
            let tol = 1e-9 * scale;
            if eig.iter().any(|&e| e < -tol) {
                return Err(self.err(
                    "link",
                    &link.name,
                    what,
                    format!(
                        "inertia tensor is not positive semi-definite (principal moments {:?})",
                        eig.as_slice()
                    ),
                ));
            }
            for k in 0..3 {
                let (a, b, c) = (eig[k], eig[(k + 1) % 3], eig[(k + 2) % 3]);
                if a + b < c - tol {
                    return Err(self.err(
                        "link",
                        &link.name,
                        what,
                        format!(
                            "principal moments {:?} violate the triangle inequality (A + B ≥ C): no rigid body has this inertia",
                            eig.as_slice()
                        ),
                    ));
                }
            }
        }
        let rot = rotation_from_rpy(ine.origin.rpy.0);
        let inertia = Inertia::from_com(m, origin.trans, rot * tensor * rot.transpose());
        Ok((m, inertia))
    }

    pub(super) fn collision(
        &self,
        link: &str,
        c: &urdf_rs::Collision,
    ) -> Result<Collision, ModelError> {
        use urdf_rs::Geometry as G;
        let what = "<collision>";
        let origin = self.pose("link", link, what, &c.origin)?;
        let positive = |vals: &[f64]| -> Result<(), ModelError> {
            if vals.iter().all(|v| v.is_finite() && *v >= 0.0) {
                Ok(())
            } else {
                Err(self.err(
                    "link",
                    link,
                    what,
                    format!("geometry sizes must be finite and ≥ 0, got {vals:?}"),
                ))
            }
        };
        let geometry = match &c.geometry {
            G::Box { size } => {
                positive(&size.0)?;
                Geometry::Box {
                    size: Vector3::from(size.0),
                }
            }
            G::Cylinder { radius, length } => {
                positive(&[*radius, *length])?;
                Geometry::Cylinder {
                    radius: *radius,
                    length: *length,
                }
            }
            G::Capsule { radius, length } => {
                positive(&[*radius, *length])?;
                Geometry::Capsule {
                    radius: *radius,
                    length: *length,
                }
            }
            G::Sphere { radius } => {
                positive(&[*radius])?;
                Geometry::Sphere { radius: *radius }
            }
            G::Mesh { filename, scale } => {
                let s = scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]);
                self.finite("link", link, what, s)?;
                Geometry::Mesh {
                    filename: filename.clone(),
                    scale: Vector3::from(s),
                }
            }
        };
        Ok(Collision { origin, geometry })
    }
}
