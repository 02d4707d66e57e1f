//! The TOML schema of scene and robot files (what serde reads), before validation.
//!
//! Unknown keys are errors everywhere; numbers must be finite, sizes positive.

use serde::{Deserialize, Deserializer};
use toml::Spanned;

/// The largest magnitude of any number in a scene or robot file (metres, radians,
/// kilograms, newtons): nothing on a robot's table comes near it, and a bound keeps the
/// geometry and the inverse kinematics in the range where their arithmetic converges (a
/// target at 5e307 m made the IK's SVD loop forever).
pub const MAX_MAGNITUDE: f64 = 1e6;

/// A finite number of magnitude ≤ [`MAX_MAGNITUDE`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Finite(pub f64);

impl<'de> Deserialize<'de> for Finite {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() && v.abs() <= MAX_MAGNITUDE {
            Ok(Finite(v))
        } else {
            Err(serde::de::Error::custom(format!(
                "expected a finite number of magnitude at most {MAX_MAGNITUDE:e}, found {v:e}"
            )))
        }
    }
}

/// A finite number > 0 and ≤ [`MAX_MAGNITUDE`] (a size).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Positive(pub f64);

impl<'de> Deserialize<'de> for Positive {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() && v > 0.0 && v <= MAX_MAGNITUDE {
            Ok(Positive(v))
        } else {
            Err(serde::de::Error::custom(format!(
                "expected a size (a finite number > 0, at most {MAX_MAGNITUDE:e}), found {v:e}"
            )))
        }
    }
}

/// Three finite numbers.
pub type Vec3 = [Finite; 3];

/// `[f64; 3]` of a [`Vec3`].
pub fn v3(v: &Vec3) -> [f64; 3] {
    [v[0].0, v[1].0, v[2].0]
}

fn zero3() -> Vec3 {
    [Finite(0.0); 3]
}

fn unit_scale() -> Vec3 {
    [Finite(1.0); 3]
}

fn yes() -> bool {
    true
}

/// A scene file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Scene name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Robot file (a robot `.toml` or a `.urdf`), relative to the scene file.
    pub robot: Spanned<String>,
    /// Pose of the robot base in the world (default identity).
    #[serde(default)]
    pub base: Pose,
    /// Start joint configuration (one value per dof).
    pub start: Spanned<Vec<Finite>>,
    /// The target the (simulated) operator wants; used for evaluation only.
    #[serde(default)]
    pub true_target: Option<Spanned<String>>,
    /// Obstacles.
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<Spanned<Shape>>,
    /// Grasp targets.
    #[serde(default, rename = "target")]
    pub targets: Vec<Spanned<Target>>,
    /// The operator's view, for mappings in the `view` frame: `[view] rpy = [r, p, y]`, the
    /// orientation (world frame, URDF roll–pitch–yaw) of a frame whose x points away from the
    /// operator, y to their left and z up — `rpy = [0, 0, 0]` is an operator behind the robot
    /// looking along its +x, `[0, 0, -1.5708]` one on its left (+y) facing it.
    #[serde(default)]
    pub view: Option<View>,
}

/// `[view]`: the operator's view frame's orientation.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct View {
    /// Roll, pitch, yaw (rad) in the world frame.
    pub rpy: Vec3,
}

/// `xyz` (m) and `rpy` (rad, URDF convention), both default zero.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Position.
    #[serde(default = "zero3")]
    pub xyz: Vec3,
    /// Roll, pitch, yaw.
    #[serde(default = "zero3")]
    pub rpy: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Pose {
            xyz: zero3(),
            rpy: zero3(),
        }
    }
}

/// A shape with its pose: an obstacle (with a `name`), a part of a compound, or a target's
/// object. Half-spaces and compounds are obstacles only.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
pub enum Shape {
    /// A box with full side lengths `size`.
    Box {
        /// Name (obstacles only; unique).
        #[serde(default)]
        name: Option<String>,
        /// Side lengths (m).
        size: [Positive; 3],
        /// Position.
        #[serde(default = "zero3")]
        xyz: Vec3,
        /// Orientation.
        #[serde(default = "zero3")]
        rpy: Vec3,
    },
    /// A sphere.
    Sphere {
        /// Name (obstacles only; unique).
        #[serde(default)]
        name: Option<String>,
        /// Radius (m).
        radius: Positive,
        /// Centre.
        #[serde(default = "zero3")]
        xyz: Vec3,
    },
    /// A capsule along its local z axis; `length` excludes the caps.
    Capsule {
        /// Name (obstacles only; unique).
        #[serde(default)]
        name: Option<String>,
        /// Radius (m).
        radius: Positive,
        /// Length of the cylindrical part (m).
        length: Positive,
        /// Centre.
        #[serde(default = "zero3")]
        xyz: Vec3,
        /// Orientation.
        #[serde(default = "zero3")]
        rpy: Vec3,
    },
    /// A cylinder along its local z axis.
    Cylinder {
        /// Name (obstacles only; unique).
        #[serde(default)]
        name: Option<String>,
        /// Radius (m).
        radius: Positive,
        /// Length (m).
        length: Positive,
        /// Centre.
        #[serde(default = "zero3")]
        xyz: Vec3,
        /// Orientation.
        #[serde(default = "zero3")]
        rpy: Vec3,
    },
    /// The convex hull of an OBJ or STL mesh.
    Mesh {
        /// Name (obstacles only; unique).
        #[serde(default)]
        name: Option<String>,
        /// Mesh file, relative to the scene file.
        file: String,
        /// Per-axis scale.
        #[serde(default = "unit_scale")]
        scale: Vec3,
        /// Position.
        #[serde(default = "zero3")]
        xyz: Vec3,
        /// Orientation.
        #[serde(default = "zero3")]
        rpy: Vec3,
    },
    /// Everything on the far side of a plane (a table top): `normal` points out of the solid.
    Halfspace {
        /// Name (unique).
        #[serde(default)]
        name: Option<String>,
        /// Outward normal (need not be unit).
        normal: Vec3,
        /// A point on the plane.
        #[serde(default = "zero3")]
        point: Vec3,
    },
    /// Several primitives moved together (an L is two boxes); part poses are relative to the
    /// compound's pose.
    Compound {
        /// Name (unique).
        #[serde(default)]
        name: Option<String>,
        /// The parts: boxes, spheres, capsules, cylinders, meshes.
        parts: Vec<Shape>,
        /// Position.
        #[serde(default = "zero3")]
        xyz: Vec3,
        /// Orientation.
        #[serde(default = "zero3")]
        rpy: Vec3,
    },
}

impl Shape {
    /// The name given to this shape, if any.
    pub fn name(&self) -> Option<&str> {
        match self {
            Shape::Box { name, .. }
            | Shape::Sphere { name, .. }
            | Shape::Capsule { name, .. }
            | Shape::Cylinder { name, .. }
            | Shape::Mesh { name, .. }
            | Shape::Halfspace { name, .. }
            | Shape::Compound { name, .. } => name.as_deref(),
        }
    }
}

/// A grasp target: the pose the tool (TCP) must reach to grasp it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// Unique name.
    pub name: String,
    /// TCP position at the grasp (m).
    pub xyz: Vec3,
    /// TCP orientation at the grasp; the TCP z axis is the approach axis.
    #[serde(default = "zero3")]
    pub rpy: Vec3,
    /// A parallel gripper grasps equally well turned by π about the approach axis.
    #[serde(default = "yes")]
    pub symmetric: bool,
    /// The object's geometry, posed relative to the target frame (the arm keeps clear of it;
    /// the gripper may approach the active target's).
    #[serde(default)]
    pub object: Option<Shape>,
    /// The object's mass (kg) where it is simulated as a body (the `rapier` backend).
    #[serde(default)]
    pub object_mass: Option<Finite>,
    /// The object's friction coefficient there (Coulomb, combined with the other surface's by
    /// the mean).
    #[serde(default)]
    pub object_friction: Option<Finite>,
}

/// A robot-side file: the URDF plus what SPIN needs that URDF does not say.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    /// The URDF, relative to this file.
    pub urdf: Spanned<String>,
    /// The tool link.
    pub tcp: Spanned<String>,
    /// The tool frame in the `tcp` link's frame, if it is not the link's own: SPIN's TCP is
    /// then a frame `spin_tcp` there (no URDF edit). Its z axis is the approach axis.
    #[serde(default)]
    pub tcp_offset: Option<Spanned<Pose>>,
    /// How the collision spheres are fitted to the links' meshes (see `spin_scene::fit`).
    #[serde(default)]
    pub sphere_fit: Option<Spanned<SphereFit>>,
    /// The arm's size against the bundled Panda's, whose reach the parameter file's lengths
    /// were tuned for (default 1): the collision leaves, the goal attractors' lengths, the
    /// controller's corridor and the guidance are scaled by it
    /// (`spin_rmp::params::BarrierParams::scaled`, `spin_rmp::params::GoalPositionParams::scaled`,
    /// `spin_assist::params::GuidanceParams::scaled`), and so are the synthetic operators'
    /// lengths. `robot init` writes the ratio of reaches.
    #[serde(default)]
    pub length_scale: Option<Spanned<Finite>>,
    /// Reflected rotor inertia of the joints' drives (kg·m², or kg for a prismatic joint):
    /// one number for every joint but the mimic followers (driven through their leader's
    /// drive: 0), or a table by joint name (those not named: 0). MuJoCo's
    /// `armature`; a URDF cannot say it. It is part of the model's `M` (so of the computed
    /// torque) and of the dynamic and rapier plants. A geared servo's can be many times its
    /// link's inertia: without it a light wrist is spun by every contact and by its hand's
    /// motor (the SO-101's STS3215 servos: 0.028 in TheRobotStudio's MuJoCo model).
    #[serde(default)]
    pub armature: Option<Spanned<Armature>>,
    /// A nominal configuration (the c-space target's default posture).
    #[serde(default)]
    pub home: Option<Spanned<Vec<Finite>>>,
    /// Links of the gripper: their spheres may approach the active grasp target.
    #[serde(default)]
    pub gripper_links: Vec<Spanned<String>>,
    /// Link pairs never checked for self-collision, beyond those that share a joint.
    #[serde(default)]
    pub allowed_self_collisions: Vec<Spanned<[String; 2]>>,
    /// Spheres that replace a link's generated ones.
    #[serde(default)]
    pub link_spheres: Vec<Spanned<LinkSpheres>>,
    /// The hand: which joints open and close it, and how it grasps.
    #[serde(default)]
    pub hand: Option<Spanned<HandFile>>,
    /// Directories that hold the ROS packages the URDF's `package://` mesh names refer to,
    /// relative to this file (searched before `ROS_PACKAGE_PATH`).
    #[serde(default)]
    pub package_dirs: Vec<String>,
    /// Load the robot even if a collision mesh cannot be read (its link then has no
    /// collision spheres from it, and a warning says so). Default: such a robot is an error.
    #[serde(default)]
    pub allow_missing_collision: bool,
}

/// A robot file's `armature`: every joint's, or some joints' by name.
#[derive(Debug)]
pub enum Armature {
    /// The same for every joint.
    All(Finite),
    /// By joint name, each value with its place in the file.
    Joints(Vec<(String, Spanned<Finite>)>),
}

impl<'de> Deserialize<'de> for Armature {
    /// A number, or a table of numbers by joint name (by hand rather than `untagged`, which
    /// would lose each entry's place and the number's own error).
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = Armature;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a number (every joint's armature, kg·m²) or a table of numbers by joint name",
                )
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Armature, E> {
                Finite::deserialize(serde::de::value::F64Deserializer::<E>::new(v))
                    .map(Armature::All)
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Armature, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Armature, E> {
                self.visit_f64(v as f64)
            }
            fn visit_map<M: serde::de::MapAccess<'de>>(
                self,
                mut m: M,
            ) -> Result<Armature, M::Error> {
                let mut joints = Vec::new();
                while let Some((name, value)) = m.next_entry::<String, Spanned<Finite>>()? {
                    joints.push((name, value));
                }
                Ok(Armature::Joints(joints))
            }
        }
        d.deserialize_any(Visit)
    }
}

/// Sphere fitting: voxel size and slack (m), see `spin_scene::fit::FitOptions`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereFit {
    /// Voxel size `h` (default: the mesh's longest side / 24, within 2 mm … 1 cm).
    #[serde(default)]
    pub voxel: Option<Finite>,
    /// Slack `τ` (default 5 mm).
    #[serde(default)]
    pub slack: Option<Finite>,
    /// The most spheres per link (default 16).
    #[serde(default)]
    pub max_spheres: Option<usize>,
}

/// A parallel hand: its finger joints open at `home`, closed at `closed`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandFile {
    /// The finger joints (a mimic follower listed with its leader).
    pub joints: Vec<Spanned<String>>,
    /// Each finger joint's value with the hand closed (its open value is `home`'s).
    pub closed: Spanned<Vec<Finite>>,
    /// Closing speed of each finger joint (m/s or rad/s), as the hand's own servo moves it.
    pub speed: Finite,
    /// Largest force (N, or torque N·m) each finger joint's servo applies: the grip.
    pub force: Finite,
}

/// Spheres `[x, y, z, radius]` (link frame) for one link.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpheres {
    /// The link.
    pub link: String,
    /// `[x, y, z, r]` each.
    pub spheres: Vec<[Finite; 4]>,
}
