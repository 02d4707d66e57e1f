//! # spin-model
//!
//! The robot model of SPIN: an immutable [`Robot`] built once from a URDF and a
//! [`RobotData`] workspace allocated once, with algorithms as functions
//! `(robot, data, inputs)` that allocate nothing (Pinocchio's Model/Data split):
//!
//! | algorithm | computes | writes |
//! |---|---|---|
//! | [`forward_kinematics`] | joint frame poses `oMi(q)` | poses (read with [`link_pose`]) |
//! | [`forward_kinematics_with_velocity`] | poses, body velocities, `q̈ = 0` drift | poses, velocities |
//! | [`compute_joint_jacobians`] | all joint Jacobian columns in one pass | `data.joint_jacobians` |
//! | [`point_jacobian`] | `J(q)` of a point on a link, rows `[linear; angular]`, world frame | caller's 6×n buffer |
//! | [`jacobian_dot_qdot`] | `J̇ q̇` of that point (classical acceleration at `q̈ = 0`) | returned |
//! | [`singularity`] | manipulability `√det(J Jᵀ)` and condition number of a `J` | returned |
//! | [`rnea`] | `τ = M q̈ + C q̇ + g` | `data.tau` |
//! | [`bias_forces`] / [`gravity`] | `h = C q̇ + g` / `g` | `data.bias` / `data.gravity` |
//! | [`crba`] | `M(q)` | `data.mass_matrix` |
//! | [`aba`] | `q̈ = M⁻¹ (τ − h)` | `data.qdd` |
//!
//! Conventions are those of [`spatial`]; SE(3) and SO(3) exponentials and logarithms are in
//! [`lie`].
//!
//! ```
//! use spin_model::{Robot, RobotData, forward_kinematics, link_pose, crba};
//! let robot = Robot::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/panda.urdf"))?;
//! let mut data = RobotData::new(&robot);
//! let q = vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02];
//! forward_kinematics(&robot, &mut data, &q);
//! let tcp = link_pose(&robot, &data, robot.link_index("panda_tcp").unwrap());
//! assert!(tcp.trans.z > 0.3);
//! let m = crba(&robot, &mut data, &q);
//! assert!(m.clone().cholesky().is_some());
//! # Ok::<(), spin_model::ModelError>(())
//! ```

#![warn(missing_docs)]

mod data;
mod dynamics;
mod error;
pub mod files;
pub mod ik;
mod kinematics;
pub mod lie;
mod model;
pub mod names;
pub mod sample;
pub mod spatial;
mod urdf;

pub use data::RobotData;
pub use dynamics::{aba, bias_forces, crba, gravity, rnea};
pub use error::{DynamicsError, Location, ModelError};
pub use kinematics::{
    compute_joint_jacobians, forward_kinematics, forward_kinematics_with_velocity,
    jacobian_dot_qdot, joint_pose, link_pose, point_jacobian, singularity, Singularity,
};
pub use model::{Collision, Geometry, Joint, JointKind, JointLimits, Link, Mimic, Robot};
