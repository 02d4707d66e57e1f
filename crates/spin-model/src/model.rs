//! The immutable robot model.

use crate::spatial::{Inertia, Se3};
use nalgebra::Vector3;
use std::collections::HashMap;

/// How a movable joint moves its child frame, the axis given in the joint (child) frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// Rotation about a unit axis (URDF `revolute` or `continuous`).
    Revolute {
        /// Unit axis in the joint frame.
        axis: Vector3<f64>,
    },
    /// Translation along a unit axis (URDF `prismatic`).
    Prismatic {
        /// Unit axis in the joint frame.
        axis: Vector3<f64>,
    },
}

/// A joint that copies another: `q_self = multiplier · q_leader + offset` (URDF `<mimic>`).
///
/// The joint keeps its own degree of freedom in this model (as MuJoCo keeps it and adds an
/// equality constraint); the controller and simulator enforce the relation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mimic {
    /// Index of the leading joint (a dof index).
    pub leader: usize,
    /// Multiplier.
    pub multiplier: f64,
    /// Offset (rad or m).
    pub offset: f64,
}

/// Limits of a joint, from URDF `<limit>` (continuous joints: ±∞ position limits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m).
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s); ∞ if the URDF gives 0 or none.
    pub velocity: f64,
    /// Effort limit (N·m or N); ∞ if the URDF gives 0 or none.
    pub effort: f64,
}

/// One movable joint, which is also one moving body of the tree (Pinocchio's "joint").
///
/// Joints are stored in topological order: `parent < index` for every joint.
#[derive(Clone, Debug)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// Type and axis.
    pub kind: JointKind,
    /// Parent joint, `None` if the parent is the fixed base.
    pub parent: Option<usize>,
    /// Pose of this joint's frame at q = 0 relative to the parent joint's frame (the joint
    /// origin composed with every fixed joint in between).
    pub placement: Se3,
    /// Spatial inertia of everything rigidly attached to this joint's frame (the child link
    /// and links fixed to it), in this joint's frame.
    pub inertia: Inertia,
    /// Limits.
    pub limits: JointLimits,
    /// Viscous damping (URDF `<dynamics damping>`), N·m·s/rad or N·s/m.
    pub damping: f64,
    /// Coulomb friction (URDF `<dynamics friction>`), N·m or N.
    pub friction: f64,
    /// Reflected rotor inertia (kg·m² or kg): the motor's rotor inertia times its gear ratio
    /// squared, added to `M_ii` alone — MuJoCo's `armature`, Pinocchio's
    /// `rotorInertia · rotorGearRatio²`. A URDF has none (0); a robot file's `armature` sets
    /// it ([`Robot::with_armature`]). On a geared servo it can exceed the link's own inertia
    /// many times (the SO-101's STS3215: 0.028 against its wrist's ~10⁻⁴).
    pub armature: f64,
    /// Mimic relation, if this joint copies another.
    pub mimic: Option<Mimic>,
    /// The URDF link this joint moves.
    pub child_link: usize,
}

impl Joint {
    /// The unit axis in the joint frame (rotation axis or direction of travel).
    #[inline]
    pub fn axis(&self) -> Vector3<f64> {
        match self.kind {
            JointKind::Revolute { axis } | JointKind::Prismatic { axis } => axis,
        }
    }

    /// The motion subspace `S` in the joint frame: `(a, 0)` revolute, `(0, a)` prismatic.
    #[inline]
    pub fn motion_subspace(&self) -> crate::spatial::Motion {
        match self.kind {
            JointKind::Revolute { axis } => crate::spatial::Motion::new(axis, Vector3::zeros()),
            JointKind::Prismatic { axis } => crate::spatial::Motion::new(Vector3::zeros(), axis),
        }
    }

    /// Pose of the joint frame relative to its parent at position `q`:
    /// `placement · Rot(a, q)` or `placement · Trans(a q)`.
    #[inline]
    pub fn relative_pose(&self, q: f64) -> Se3 {
        match self.kind {
            JointKind::Revolute { axis } => {
                let (s, c) = q.sin_cos();
                Se3::new(
                    self.placement.rot * crate::spatial::axis_angle_rotation(&axis, s, c),
                    self.placement.trans,
                )
            }
            JointKind::Prismatic { axis } => Se3::new(
                self.placement.rot,
                self.placement.trans + self.placement.rot * (axis * q),
            ),
        }
    }
}

/// Primitive or mesh geometry of a link's `<collision>` element.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Box with full side lengths.
    Box {
        /// Side lengths (m).
        size: Vector3<f64>,
    },
    /// Cylinder along the local z axis.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// Capsule along the local z axis (MuJoCo's URDF extension); `length` excludes the caps.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part (m).
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A mesh file, as named in the URDF (often a `package://` URI that may not exist here).
    Mesh {
        /// File name or URI.
        filename: String,
        /// Per-axis scale.
        scale: Vector3<f64>,
    },
}

/// One collision element of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Collision {
    /// Pose of the geometry in the link frame.
    pub origin: Se3,
    /// The geometry.
    pub geometry: Geometry,
}

/// A URDF link: a frame rigidly attached to one joint (or to the base).
#[derive(Clone, Debug)]
pub struct Link {
    /// URDF name.
    pub name: String,
    /// The joint whose frame this link is fixed to; `None` for the base and links fixed to it.
    pub joint: Option<usize>,
    /// Pose of the link frame in that joint's frame (in the base frame if `joint` is `None`).
    pub placement: Se3,
    /// The parent link in the URDF tree and the URDF joint (of any type) between them;
    /// `None` for the base.
    pub parent: Option<(usize, String)>,
    /// Mass of this link alone (kg).
    pub mass: f64,
    /// Collision elements.
    pub collisions: Vec<Collision>,
}

/// An immutable kinematic tree with rigid-body parameters, built once from a URDF
/// ([`Robot::from_urdf_file`]).
///
/// The base (the URDF root link) is fixed; world coordinates are the base frame. Each movable
/// joint has one degree of freedom, so `nq = nv = dof()`; `q[i]` belongs to `joints()[i]`.
/// Buffers for the algorithms live in a [`RobotData`](crate::RobotData).
#[derive(Clone, Debug)]
pub struct Robot {
    pub(crate) name: String,
    pub(crate) joints: Vec<Joint>,
    pub(crate) links: Vec<Link>,
    pub(crate) link_index: HashMap<String, usize>,
    pub(crate) joint_index: HashMap<String, usize>,
    /// Gravity in the base frame (m/s²); MuJoCo's and Pinocchio's default `(0, 0, −9.81)`.
    pub gravity: Vector3<f64>,
}

impl Robot {
    /// The URDF robot name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of degrees of freedom (movable joints, mimic joints included).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The movable joints in dof order (topological: parents first).
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// All URDF links, the base first.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_index.get(name).copied()
    }

    /// Index (dof) of a movable joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_index.get(name).copied()
    }

    /// Index of the base (root) link, always 0.
    pub fn base_link(&self) -> usize {
        0
    }

    /// Total mass of all links (kg), the base included.
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass).sum()
    }

    /// Whether joint `j` moves link `link` (is on the path from the base to it).
    pub fn supports(&self, j: usize, link: usize) -> bool {
        let mut cur = self.links[link].joint;
        while let Some(i) = cur {
            if i == j {
                return true;
            }
            cur = self.joints[i].parent;
        }
        false
    }

    /// The middle of each joint's limits (0 for continuous joints): a neutral posture for
    /// robots that name no home.
    pub fn middle_configuration(&self) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| {
                if j.limits.lower.is_finite() {
                    0.5 * (j.limits.lower + j.limits.upper)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// A copy whose every link inertia (mass, first moment, rotational inertia) is scaled by
    /// `factor` — a model mismatch for simulation (the plant differs from the controller's
    /// model).
    pub fn with_scaled_inertia(&self, factor: f64) -> Robot {
        let mut r = self.clone();
        for j in &mut r.joints {
            j.inertia = crate::spatial::Inertia {
                mass: j.inertia.mass * factor,
                first_moment: j.inertia.first_moment * factor,
                rot_origin: j.inertia.rot_origin * factor,
            };
        }
        for l in &mut r.links {
            l.mass *= factor;
        }
        r
    }

    /// A copy whose joint `j` has reflected rotor inertia `armature[j]` ([`Joint::armature`]).
    ///
    /// # Panics
    /// If `armature` is not of length `dof()`, or holds a negative or non-finite value.
    pub fn with_armature(&self, armature: &[f64]) -> Robot {
        check_len("armature", armature, self.dof());
        let mut r = self.clone();
        for (j, &a) in r.joints.iter_mut().zip(armature) {
            assert!(a.is_finite() && a >= 0.0, "armature of '{}': {a}", j.name);
            j.armature = a;
        }
        r
    }

    /// A copy with one more link, `name`, fixed to `parent` at `offset` (in `parent`'s frame):
    /// massless and without collision geometry, a tool frame added without editing the URDF
    /// (as a robot file's `tcp_offset`). `None` if the name is taken or `parent` is no link.
    pub fn with_frame(&self, name: &str, parent: usize, offset: Se3) -> Option<Robot> {
        if self.link_index.contains_key(name) || parent >= self.links.len() {
            return None;
        }
        let mut r = self.clone();
        let p = &self.links[parent];
        r.link_index.insert(name.to_string(), r.links.len());
        r.links.push(Link {
            name: name.to_string(),
            joint: p.joint,
            placement: p.placement.compose(&offset),
            parent: Some((parent, format!("{name}_fixed"))),
            mass: 0.0,
            collisions: Vec::new(),
        });
        Some(r)
    }

    /// Lower and upper position limits as two vectors of length `dof()`.
    pub fn position_limits(&self) -> (Vec<f64>, Vec<f64>) {
        self.joints
            .iter()
            .map(|j| (j.limits.lower, j.limits.upper))
            .unzip()
    }
}

/// Panics unless a joint-space input has one entry per dof: a programming error, like an
/// out-of-bounds index (the Python bridge and the CLI check lengths before calling).
#[inline]
pub(crate) fn check_len(what: &str, v: &[f64], n: usize) {
    assert_eq!(
        v.len(),
        n,
        "{what} has length {} but the robot has {n} dofs",
        v.len()
    );
}
