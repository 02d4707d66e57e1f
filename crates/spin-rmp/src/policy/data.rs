//! The workspace a step writes, allocated once by [`PolicyData::new`] so that the step
//! allocates nothing: the robot's kinematics, the joint-space accumulator
//! ([`JointRmp`]), the tool's maps, per-sphere and per-link buffers, the base RMP shared by
//! goal predictions, and the operator's reference. Also the task-space sums ([`TaskSums`]):
//! leaves on one task map summed before a single pullback.

use super::model::Policy;
use super::report::StepReport;
use crate::leaves;
use crate::rmp::JointRmp;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Matrix6, Matrix6xX, Vector3, Vector6};
use spin_model::spatial::Se3;
use spin_model::{link_pose, Robot, RobotData, Singularity};

/// One tool axis `n = R e_k` as a task map: its Jacobian `−[n]× J_ω`, rate `ṅ` and curvature.
#[derive(Clone, Debug)]
pub(super) struct AxisMap {
    pub(super) jac: Matrix3xX<f64>,
    pub(super) n: Vector3<f64>,
    pub(super) n_dot: Vector3<f64>,
    pub(super) jdqd: Vector3<f64>,
}

impl AxisMap {
    fn new(dof: usize) -> Self {
        AxisMap {
            jac: Matrix3xX::zeros(dof),
            n: Vector3::zeros(),
            n_dot: Vector3::zeros(),
            jdqd: Vector3::zeros(),
        }
    }
}

/// The leaves that share a task map, summed in its task space before one pullback: for
/// leaves `(fᵢ, Mᵢ)` of weights `wᵢ` on the same map `(J, J̇q̇)`,
/// `Σ wᵢ Jᵀ(fᵢ − Mᵢ J̇q̇) = Jᵀ(F − M J̇q̇)` and `Σ wᵢ JᵀMᵢJ = Jᵀ M J` with `F = Σ wᵢ fᵢ`,
/// `M = Σ wᵢ Mᵢ` — the same RMP as one pullback per leaf, at one pullback per map (the
/// operator's linear leaf and every goal's position attractor share the tool position; every
/// goal's axis leaves and the orientation hold share the tool's two axes).
#[derive(Clone, Debug, Default)]
pub(super) struct TaskSums {
    pub(super) position_f: Vector3<f64>,
    pub(super) position_m: Matrix3<f64>,
    pub(super) axis_f: [Vector3<f64>; 2],
    pub(super) axis_m: [Matrix3<f64>; 2],
}

impl TaskSums {
    pub(super) fn add_position(&mut self, w: f64, f: &Vector3<f64>, m: &Matrix3<f64>) {
        self.position_f += f * w;
        self.position_m += m * w;
    }
}

/// Every buffer the policy writes, allocated once.
#[derive(Clone, Debug)]
pub struct PolicyData {
    pub(super) model: RobotData,
    pub(super) rmp: JointRmp,
    /// The last joint acceleration.
    pub qdd: DVector<f64>,
    /// The last step's report.
    pub report: StepReport,
    pub(super) jac6: Matrix6xX<f64>,
    pub(super) tcp_lin: Matrix3xX<f64>,
    pub(super) tcp_ang: Matrix3xX<f64>,
    /// The tool's x and z axes as task maps ([`crate::maps::axis`]), evaluated once per
    /// step.
    pub(super) axes: [AxisMap; 2],
    /// Task-space sums of the leaves on the tool position and axes, pulled back once each.
    pub(super) sums: TaskSums,
    pub(super) row: Vec<f64>,
    pub(super) tcp_pose: Se3,
    pub(super) tcp_twist: Vector6<f64>,
    pub(super) tcp_jdqd: Vector6<f64>,
    pub(super) centre: Vec<Vector3<f64>>,
    pub(super) centre_dot: Vec<Vector3<f64>>,
    pub(super) centre_jdqd: Vec<Vector3<f64>>,
    pub(super) has_kinematics: Vec<bool>,
    pub(super) sphere_f: Vec<Vector3<f64>>,
    pub(super) sphere_m: Vec<Matrix3<f64>>,
    pub(super) sphere_hit: Vec<bool>,
    pub(super) group_centre: Vec<Vector3<f64>>,
    /// Per link group: Jacobian of the link origin (6 × n, `[v; ω]`), its twist and
    /// position, computed once per step when a sphere of the link is near something.
    pub(super) group_jac: Vec<Matrix6xX<f64>>,
    pub(super) group_twist: Vec<Vector6<f64>>,
    pub(super) group_origin: Vec<Vector3<f64>>,
    pub(super) group_has_jac: Vec<bool>,
    /// The link's spheres' collision RMPs gathered at the link origin (`Σ Gᵀ(f − M J̇q̇_c)`,
    /// `Σ Gᵀ M G`, `G = [I, −[r]×]`).
    pub(super) group_f: Vec<Vector6<f64>>,
    pub(super) group_m: Vec<Matrix6<f64>>,
    /// The base RMP of the step ([`Policy::prepare`]): geometry and joint-space leaves.
    pub(super) base_f: DVector<f64>,
    pub(super) base_m: DMatrix<f64>,
    /// The last goal prediction's `q̈_g` ([`Policy::predict_goal`]).
    pub(super) predicted_qdd: DVector<f64>,
    /// The joint velocities of the step being computed (for the speed limits of the resolve).
    pub(super) qd: DVector<f64>,
    /// The operator's reference pose, when anchored.
    pub(super) reference: Option<Se3>,
    pub(super) operator_was_active: bool,
    /// Tool x and z axes held in `translation` mode.
    pub(super) held_axes: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl PolicyData {
    /// Buffers for `policy`.
    pub fn new(policy: &Policy) -> Self {
        let n = policy.robot.dof();
        let s = policy.spheres.len();
        PolicyData {
            model: RobotData::new(&policy.robot),
            rmp: JointRmp::new(n),
            qdd: DVector::zeros(n),
            report: StepReport::default(),
            jac6: Matrix6xX::zeros(n),
            tcp_lin: Matrix3xX::zeros(n),
            tcp_ang: Matrix3xX::zeros(n),
            axes: [AxisMap::new(n), AxisMap::new(n)],
            sums: TaskSums::default(),
            row: vec![0.0; n],
            tcp_pose: Se3::identity(),
            tcp_twist: Vector6::zeros(),
            tcp_jdqd: Vector6::zeros(),
            centre: vec![Vector3::zeros(); s],
            centre_dot: vec![Vector3::zeros(); s],
            centre_jdqd: vec![Vector3::zeros(); s],
            has_kinematics: vec![false; s],
            sphere_f: vec![Vector3::zeros(); s],
            sphere_m: vec![Matrix3::zeros(); s],
            sphere_hit: vec![false; s],
            group_centre: vec![Vector3::zeros(); policy.groups.len()],
            group_jac: vec![Matrix6xX::zeros(n); policy.groups.len()],
            group_twist: vec![Vector6::zeros(); policy.groups.len()],
            group_origin: vec![Vector3::zeros(); policy.groups.len()],
            group_has_jac: vec![false; policy.groups.len()],
            group_f: vec![Vector6::zeros(); policy.groups.len()],
            group_m: vec![Matrix6::zeros(); policy.groups.len()],
            base_f: DVector::zeros(n),
            base_m: DMatrix::zeros(n, n),
            predicted_qdd: DVector::zeros(n),
            qd: DVector::zeros(n),
            reference: None,
            operator_was_active: false,
            held_axes: None,
        }
    }

    /// The tool pose at the last step (base frame).
    pub fn tcp_pose(&self) -> &Se3 {
        &self.tcp_pose
    }

    /// The pose of `link` at the last step (base frame); `robot` is the policy's
    /// ([`Policy::robot`]).
    pub fn link_pose(&self, robot: &Robot, link: usize) -> Se3 {
        link_pose(robot, &self.model, link)
    }

    /// The tool twist `[v; ω]` at the last step.
    pub fn tcp_twist(&self) -> &Vector6<f64> {
        &self.tcp_twist
    }

    /// How far the arm is from a singularity at the last step: [`spin_model::singularity`] of
    /// the tool's Jacobian. Allocates nothing.
    pub fn singularity(&self) -> Singularity {
        spin_model::singularity(&self.jac6)
    }

    /// An axis-target leaf at weight `w` on tool axis `slot` (0: x, 1: z), added to its sum:
    /// `n̈ = kp (n₀ − n) − kd ṅ`, metric `μ I` ([`leaves::axis_target`]).
    pub(super) fn axis_target(
        &mut self,
        slot: usize,
        goal: &Vector3<f64>,
        w: f64,
        kp: f64,
        kd: f64,
        metric: f64,
    ) {
        if w == 0.0 {
            return;
        }
        let axis = &self.axes[slot];
        let (a, m) = leaves::axis_target(kp, kd, metric, &axis.n, &axis.n_dot, goal);
        self.sums.axis_f[slot] += m * a * w;
        self.sums.axis_m[slot] += m * w;
    }

    /// Pulls back the task-space sums (tool position, the two axes) once each and clears
    /// them.
    pub(super) fn flush_sums(&mut self) {
        let sums = std::mem::take(&mut self.sums);
        if sums.position_m != Matrix3::zeros() {
            let jd_l = self.tcp_jdqd.fixed_rows::<3>(0).into_owned();
            self.rmp.add_natural3(
                &self.tcp_lin,
                &jd_l,
                1.0,
                &sums.position_f,
                &sums.position_m,
            );
        }
        for (slot, axis) in self.axes.iter().enumerate() {
            if sums.axis_m[slot] != Matrix3::zeros() {
                self.rmp.add_natural3(
                    &axis.jac,
                    &axis.jdqd,
                    1.0,
                    &sums.axis_f[slot],
                    &sums.axis_m[slot],
                );
            }
        }
    }

    /// Puts the base RMP of [`Policy::prepare`] back into the accumulator.
    pub(super) fn restore_base(&mut self) {
        self.rmp.f.copy_from(&self.base_f);
        self.rmp.m.copy_from(&self.base_m);
    }

    /// Sphere centres at the last step (base frame).
    pub fn sphere_centres(&self) -> &[Vector3<f64>] {
        &self.centre
    }
}
