//! # spin-scene
//!
//! Scenes read from TOML (obstacles, grasp targets, start state), obstacle geometry on
//! `parry3d-f64`, the robot's collision model as spheres on its links, and the [`GraspTest`]
//! every backend judges a grasp by.
//!
//! ## Scene files
//!
//! ```toml
//! name = "shelf-l"
//! description = "An L-shaped shelf wall between the start and the mug."
//! robot = "../robots/panda.toml"     # a robot file, or a .urdf (defaults then)
//! start = [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785, 0.04, 0.04]   # one value per dof
//! true_target = "mug"                # evaluation only; the controller never sees it
//!
//! [base]                             # pose of the robot base in the world (default 0)
//! xyz = [0.0, 0.0, 0.0]
//! rpy = [0.0, 0.0, 0.0]
//!
//! [[obstacle]]                       # the table top: a half-space, normal out of the solid
//! name = "table"
//! shape = "halfspace"
//! normal = [0, 0, 1]
//! point = [0, 0, 0]
//!
//! [[obstacle]]                       # box (full side lengths), sphere, capsule, cylinder
//! name = "post"                      # (along local z), mesh (convex hull of an OBJ, STL or .dae)
//! shape = "cylinder"
//! radius = 0.03
//! length = 0.4
//! xyz = [0.5, -0.3, 0.2]
//! rpy = [0, 0, 0]
//!
//! [[obstacle]]                       # compound: parts posed relative to the compound
//! name = "shelf"
//! shape = "compound"
//! xyz = [0.55, 0.0, 0.0]
//! parts = [
//!   { shape = "box", size = [0.3, 0.02, 0.4], xyz = [0.0, -0.1, 0.2] },
//!   { shape = "box", size = [0.02, 0.2, 0.4], xyz = [-0.15, 0.0, 0.2] },
//! ]
//!
//! [[target]]                         # the TCP pose at the grasp; TCP z = approach axis
//! name = "mug"
//! xyz = [0.6, 0.1, 0.08]
//! rpy = [3.14159, 0, 0]              # pointing down
//! symmetric = true                   # a parallel gripper: π about the approach axis is as good
//! object = { shape = "cylinder", radius = 0.03, length = 0.1, xyz = [0, 0, 0.02] }
//! object_mass = 0.3                 # kg, where objects are bodies (the rapier backend)
//! object_friction = 0.8
//! ```
//!
//! Every table and key is checked: unknown keys, non-finite numbers, sizes ≤ 0, duplicate
//! names, a start outside the joint limits or in collision, and targets that inverse
//! kinematics cannot reach are errors with file, line and column.
//!
//! ## Robot files
//!
//! ```toml
//! urdf = "panda.urdf"
//! tcp = "panda_tcp"
//! home = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.04, 0.04]
//! gripper_links = ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
//! allowed_self_collisions = [["panda_link5", "panda_hand"]]  # besides adjacent links and finger pairs
//! link_spheres = [{ link = "panda_link0", spheres = [[0.0, 0.0, 0.05, 0.09]] }]
//!
//! [hand]                             # the grasp command moves these between home and closed
//! joints = ["panda_finger_joint1", "panda_finger_joint2"]
//! closed = [0.0, 0.0]
//! speed = 0.05                       # per finger joint, m/s (rad/s for a revolute finger)
//! force = 20.0                       # the grip of each finger's servo, N (N·m)
//! ```
//!
//! Loading a bundled scene and asking where the arm is nearest to hitting something:
//!
//! ```
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/shelf-l.toml");
//! let scene = spin_scene::Scene::load(std::path::Path::new(path)).unwrap();
//! assert!(scene.true_target.is_some() && !scene.targets.is_empty());
//! let contact = scene.nearest_contact(&scene.start).expect("the scene has obstacles");
//! assert!(contact.distance > 0.0, "the start is collision-free");
//! println!("{} is {:.3} m from {}", contact.link_name, contact.distance, contact.obstacle_name);
//! ```

#![warn(missing_docs)]

pub mod convert;
pub mod error;
pub mod file;
pub mod fit;
pub mod fit_cache;
pub mod geometry;
pub mod grasp;
pub mod grid;
pub mod init;
mod mesh;
mod parts;
mod proximity;
pub mod reach;
mod robot;
mod scene;
mod self_collision;
mod source;
pub mod spheres;
mod variant;

pub use error::SceneError;
pub use grasp::{GraspState, GraspTest};
pub use robot::{check_configuration, Hand, RobotModel};
pub use scene::{
    reach_target, Contact, GraspTarget, Obstacle, Scene, World, DEFAULT_OBJECT_FRICTION,
    DEFAULT_OBJECT_MASS, REACH_RESTARTS,
};
