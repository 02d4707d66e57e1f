//! The workspace of the algorithms: every buffer they write, allocated once per robot.

use crate::model::Robot;
use crate::spatial::{ArticulatedInertia, Force, Inertia, Motion, Se3};
use nalgebra::{DMatrix, DVector, Matrix6xX};

/// Buffers for [`Robot`]'s algorithms (Pinocchio's `Data`, MuJoCo's `mjData`).
///
/// Create one per robot and thread with [`RobotData::new`]; every algorithm writes into it
/// and allocates nothing. Which fields an algorithm fills is stated on the algorithm.
#[derive(Clone, Debug)]
pub struct RobotData {
    /// Joint frame relative to its parent joint frame at the last `q` (`liMi`).
    pub(crate) rel: Vec<Se3>,
    /// Joint frame in the base frame at the last `q` (`oMi`).
    pub(crate) pose: Vec<Se3>,
    /// Body spatial velocity in the joint frame.
    pub(crate) vel: Vec<Motion>,
    /// Body spatial acceleration in the joint frame (RNEA, ABA).
    pub(crate) acc: Vec<Motion>,
    /// Body spatial acceleration at `q̈ = 0` without gravity (the drift behind `J̇ q̇`).
    pub(crate) drift: Vec<Motion>,
    /// Spatial force transmitted by each joint, in the joint frame (RNEA).
    pub(crate) force: Vec<Force>,
    /// Composite rigid-body inertias (CRBA).
    pub(crate) composite: Vec<Inertia>,
    /// Articulated-body inertias (ABA).
    pub(crate) art: Vec<ArticulatedInertia>,
    /// Articulated bias forces `p^A` (ABA).
    pub(crate) art_bias: Vec<Force>,
    /// `U = I^A S` (ABA).
    pub(crate) u_col: Vec<Force>,
    /// `1 / D = 1 / (Sᵀ U)` (ABA).
    pub(crate) inv_d: Vec<f64>,
    /// `u = τ − Sᵀ p^A` (ABA).
    pub(crate) u_bias: Vec<f64>,
    /// Joint-frame velocity-product acceleration `c = v × S q̇` (ABA).
    pub(crate) c_acc: Vec<Motion>,
    /// Joint torques from [`rnea`](crate::rnea) (`τ`).
    pub tau: DVector<f64>,
    /// Bias forces `h(q, q̇) = C(q, q̇) q̇ + g(q)` from [`bias_forces`](crate::bias_forces).
    pub bias: DVector<f64>,
    /// Generalised gravity `g(q)` from [`gravity`](crate::gravity).
    pub gravity: DVector<f64>,
    /// Joint-space inertia `M(q)`, both triangles, from [`crba`](crate::crba).
    pub mass_matrix: DMatrix<f64>,
    /// Joint accelerations from [`aba`](crate::aba).
    pub qdd: DVector<f64>,
    /// Joint Jacobians (6 × n, rows `[linear; angular]`, world frame, about the world
    /// origin) from [`compute_joint_jacobians`](crate::compute_joint_jacobians): column j is
    /// the spatial motion of joint j's axis (Pinocchio's `data.J` in `WORLD`).
    pub joint_jacobians: Matrix6xX<f64>,
}

impl RobotData {
    /// Allocates every buffer for `robot`.
    pub fn new(robot: &Robot) -> Self {
        let n = robot.dof();
        Self {
            rel: vec![Se3::identity(); n],
            pose: vec![Se3::identity(); n],
            vel: vec![Motion::zero(); n],
            acc: vec![Motion::zero(); n],
            drift: vec![Motion::zero(); n],
            force: vec![Force::zero(); n],
            composite: vec![Inertia::zero(); n],
            art: vec![ArticulatedInertia::default(); n],
            art_bias: vec![Force::zero(); n],
            u_col: vec![Force::zero(); n],
            inv_d: vec![0.0; n],
            u_bias: vec![0.0; n],
            c_acc: vec![Motion::zero(); n],
            tau: DVector::zeros(n),
            bias: DVector::zeros(n),
            gravity: DVector::zeros(n),
            mass_matrix: DMatrix::zeros(n, n),
            qdd: DVector::zeros(n),
            joint_jacobians: Matrix6xX::zeros(n),
        }
    }

    /// Pose of joint `j`'s frame in the base frame after the last forward kinematics.
    pub fn joint_pose(&self, j: usize) -> &Se3 {
        &self.pose[j]
    }
}
