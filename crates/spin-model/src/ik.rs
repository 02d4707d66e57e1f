//! Inverse kinematics of one link frame on the model's own Jacobian: damped least squares
//! (Levenberg–Marquardt; Wampler 1986, Buss 2004 §5), the closed-loop IK of Pinocchio's
//! examples, with the joint limits enforced by clamping after every step.
//!
//! Each iteration takes the task error `e` (the position error and the rotation error
//! `log(R* Rᵀ)` in the base frame, see [`so3_log`]), keeps the rows of the task that the
//! robot can move ([`IkTask`]), and steps
//! `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`, then `q ← clamp(q + Δq)`, until the position error is within
//! [`IkOptions::position_tolerance`] and the orientation error within
//! [`IkOptions::angle_tolerance`].
//!
//! ```
//! use spin_model::ik::{solve, IkOptions, IkTask};
//! use spin_model::{forward_kinematics, link_pose, Robot, RobotData};
//! let robot = Robot::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/panda.urdf"))?;
//! let tcp = robot.link_index("panda_tcp").unwrap();
//! let mut data = RobotData::new(&robot);
//! // A pose the arm reaches, from a configuration of its own.
//! let q_goal = [0.3, -0.5, 0.2, -2.0, 0.1, 1.6, 0.5, 0.02, 0.02];
//! forward_kinematics(&robot, &mut data, &q_goal);
//! let goal = link_pose(&robot, &data, tcp);
//! let task = IkTask::for_link(&robot, tcp);
//! let q = solve(&robot, &mut data, &task, &goal, &robot.middle_configuration(), &IkOptions::default())
//!     .expect("reachable");
//! forward_kinematics(&robot, &mut data, &q);
//! assert!((link_pose(&robot, &data, tcp).trans - goal.trans).norm() < 1e-3);
//! # Ok::<(), spin_model::ModelError>(())
//! ```

use crate::data::RobotData;
use crate::kinematics::{forward_kinematics, link_pose, point_jacobian};
use crate::lie::so3_log;
use crate::model::Robot;
use crate::sample::{random_configuration, SplitMix64};
use crate::spatial::Se3;
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};

/// Which part of a link's pose IK asks for: what the robot can move of it.
#[derive(Clone, Debug, PartialEq)]
pub enum IkGoal {
    /// The whole pose (six task rows).
    Pose,
    /// The position and the direction of the link's z axis (the tool's approach axis), free
    /// about it: five rows, for arms with five joints to the tool.
    PositionAndAxis,
    /// Only the base-frame rows listed (`[x, y, z, rx, ry, rz]`), the others ignored: a
    /// planar robot's x, y and heading.
    Rows([bool; 6]),
}

/// A link to place and the part of its pose that counts.
#[derive(Clone, Debug, PartialEq)]
pub struct IkTask {
    /// The link (its origin is placed).
    pub link: usize,
    /// What of the pose is asked for.
    pub goal: IkGoal,
}

/// Below this, a Jacobian entry or singular value is zero (the rows and ranks of
/// [`IkTask::for_link`]).
const RANK_EPS: f64 = 1e-9;

impl IkTask {
    /// The task a robot can do with `link`, read off its Jacobian at a few random
    /// configurations: base-frame rows that no joint ever moves are dropped (a planar robot
    /// keeps x, y and the heading); of the rest, if the Jacobian's rank is below their count
    /// and all six are movable, the rotation about the tool axis is freed
    /// ([`IkGoal::PositionAndAxis`], five joints); otherwise the whole pose.
    pub fn for_link(robot: &Robot, link: usize) -> IkTask {
        let mut data = RobotData::new(robot);
        let mut jac = Matrix6xX::zeros(robot.dof());
        let mut rng = SplitMix64::new(7);
        let mut moved = [false; 6];
        let mut rank = 0;
        for _ in 0..8 {
            let q = random_configuration(robot, &mut rng);
            forward_kinematics(robot, &mut data, &q);
            point_jacobian(robot, &data, link, &Vector3::zeros(), &mut jac);
            for (r, m) in moved.iter_mut().enumerate() {
                *m |= jac.row(r).amax() > RANK_EPS;
            }
            rank = rank.max(jac.clone().svd(false, false).rank(RANK_EPS));
        }
        let rows = moved.iter().filter(|m| **m).count();
        let goal = if rows == 6 && rank == 6 {
            IkGoal::Pose
        } else if rows == 6 && rank == 5 {
            IkGoal::PositionAndAxis
        } else {
            IkGoal::Rows(moved)
        };
        IkTask { link, goal }
    }

    /// The task's rows at the link pose `x` for the goal `target`: the error `e`, the
    /// matching rows of the link's Jacobian `full` (both base frame, rows `[linear;
    /// angular]`), and how many of them are linear (they come first).
    fn rows(&self, x: &Se3, target: &Se3, full: &Matrix6xX<f64>) -> TaskRows {
        let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
        let dp = target.trans - x.trans;
        // Each row: a unit direction, the error along it, and 0 (linear) or 3 (angular).
        let mut rows: Vec<(Vector3<f64>, f64, usize)> =
            axes.iter().map(|a| (*a, a.dot(&dp), 0)).collect();
        match &self.goal {
            IkGoal::Pose => {
                let dr = so3_log(&(target.rot * x.rot.transpose()));
                rows.extend(axes.iter().map(|a| (*a, a.dot(&dr), 3)));
            }
            IkGoal::PositionAndAxis => {
                // The rotation taking z onto z*: angle θ = ∠(z, z*) about z × z*, in the plane
                // normal to z (two rows; the turn about z is free).
                let z: Vector3<f64> = x.rot.column(2).into();
                let z_goal: Vector3<f64> = target.rot.column(2).into();
                let u = z
                    .cross(
                        &(if z.x.abs() < 0.9 {
                            Vector3::x()
                        } else {
                            Vector3::y()
                        }),
                    )
                    .normalize();
                let v = z.cross(&u);
                let cross = z.cross(&z_goal);
                let theta = cross.norm().atan2(z.dot(&z_goal));
                // Opposite axes: any direction normal to z turns one onto the other.
                let dir = if cross.norm() > RANK_EPS {
                    cross.normalize()
                } else {
                    u
                };
                rows.push((u, theta * u.dot(&dir), 3));
                rows.push((v, theta * v.dot(&dir), 3));
            }
            IkGoal::Rows(mask) => {
                let dr = so3_log(&(target.rot * x.rot.transpose()));
                rows.extend(axes.iter().map(|a| (*a, a.dot(&dr), 3)));
                rows = rows
                    .into_iter()
                    .zip(mask)
                    .filter_map(|(r, keep)| keep.then_some(r))
                    .collect();
            }
        }
        let e = DVector::from_iterator(rows.len(), rows.iter().map(|r| r.1));
        let mut j = DMatrix::zeros(rows.len(), full.ncols());
        for (i, (dir, _, block)) in rows.iter().enumerate() {
            j.row_mut(i)
                .copy_from(&(dir.transpose() * full.fixed_rows::<3>(*block)));
        }
        TaskRows {
            linear: rows.iter().filter(|r| r.2 == 0).count(),
            e,
            j,
        }
    }
}

/// A task's error and Jacobian rows at one configuration (linear rows first).
struct TaskRows {
    e: DVector<f64>,
    j: DMatrix<f64>,
    linear: usize,
}

impl TaskRows {
    /// The norms of the position error and of the orientation error (of the rows asked for).
    fn errors(&self) -> (f64, f64) {
        let n = self.e.len();
        let angle = self.e.rows(self.linear, n - self.linear).norm();
        (self.e.rows(0, self.linear).norm(), angle)
    }
}

/// Tolerances and limits of [`solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Largest position error accepted (m).
    pub position_tolerance: f64,
    /// Largest orientation error accepted (rad): the norm of the rotation error's rows
    /// asked for.
    pub angle_tolerance: f64,
    /// Iterations before giving up from one start.
    pub max_iterations: usize,
    /// Damping λ of the least squares (m, rad): keeps steps bounded near singularities.
    pub damping: f64,
    /// Largest joint step per iteration (rad or m, ∞-norm): the linearisation holds.
    pub max_step: f64,
}

impl Default for IkOptions {
    /// 1 mm and 5 mrad (the accuracy of a scene's reachability check), 200 iterations,
    /// λ = 0.01, steps of at most 0.5.
    fn default() -> Self {
        IkOptions {
            position_tolerance: 1e-3,
            angle_tolerance: 5e-3,
            max_iterations: 200,
            damping: 1e-2,
            max_step: 0.5,
        }
    }
}

/// The configuration that puts `task`'s link at `target` (base frame), from `seed`; joints
/// that do not move the link keep their seed values. `None` if it does not converge within
/// [`IkOptions::max_iterations`].
pub fn solve(
    robot: &Robot,
    data: &mut RobotData,
    task: &IkTask,
    target: &Se3,
    seed: &[f64],
    options: &IkOptions,
) -> Option<Vec<f64>> {
    let (lower, upper) = robot.position_limits();
    let mut q = seed.to_vec();
    for (qi, (lo, hi)) in q.iter_mut().zip(lower.iter().zip(&upper)) {
        *qi = qi.clamp(*lo, *hi);
    }
    let mut full = Matrix6xX::zeros(robot.dof());
    for _ in 0..options.max_iterations {
        forward_kinematics(robot, data, &q);
        let x = link_pose(robot, data, task.link);
        point_jacobian(robot, data, task.link, &Vector3::zeros(), &mut full);
        let rows = task.rows(&x, target, &full);
        let (position, angle) = rows.errors();
        if position <= options.position_tolerance && angle <= options.angle_tolerance {
            return Some(q);
        }
        let TaskRows { e, j, .. } = rows;
        let jjt =
            &j * j.transpose() + DMatrix::identity(e.len(), e.len()) * options.damping.powi(2);
        let y = jjt.cholesky()?.solve(&e);
        let mut dq = j.transpose() * y;
        let largest = dq.amax();
        if largest > options.max_step {
            dq *= options.max_step / largest;
        }
        for (i, qi) in q.iter_mut().enumerate() {
            *qi = (*qi + dq[i]).clamp(lower[i], upper[i]);
        }
    }
    None
}

/// [`solve`] from `seed`, then from up to `restarts` random configurations drawn with
/// `rng` ([`random_configuration`]; joints off the link's path keep the seed's values):
/// the solution and the number of starts tried, or `None` and `restarts + 1`.
pub fn solve_with_restarts(
    robot: &Robot,
    task: &IkTask,
    target: &Se3,
    seed: &[f64],
    restarts: usize,
    rng: &mut SplitMix64,
    options: &IkOptions,
) -> (Option<Vec<f64>>, usize) {
    let mut data = RobotData::new(robot);
    for attempt in 0..=restarts {
        let start = if attempt == 0 {
            seed.to_vec()
        } else {
            let random = random_configuration(robot, rng);
            (0..robot.dof())
                .map(|i| {
                    if robot.supports(i, task.link) {
                        random[i]
                    } else {
                        seed[i]
                    }
                })
                .collect()
        };
        if let Some(q) = solve(robot, &mut data, task, target, &start, options) {
            return (Some(q), attempt + 1);
        }
    }
    (None, restarts + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lie::so3_exp;

    fn robot(file: &str) -> Robot {
        Robot::from_urdf_file(format!(
            "{}/../../robots/{file}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("bundled robot")
    }

    /// A five-joint arm like the SO-101's: base yaw, three pitch joints, wrist roll; the tool
    /// 0.1 m past the roll joint along its z.
    const FIVE_DOF: &str = r#"<robot name="five">
      <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/>
      <link name="l5"/><link name="tool"/>
      <joint name="yaw" type="revolute"><parent link="base"/><child link="l1"/>
        <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="shoulder" type="revolute"><parent link="l1"/><child link="l2"/>
        <origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <joint name="elbow" type="revolute"><parent link="l2"/><child link="l3"/>
        <origin xyz="0 0 0.25"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
      <joint name="wrist" type="revolute"><parent link="l3"/><child link="l4"/>
        <origin xyz="0 0 0.25"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <joint name="roll" type="revolute"><parent link="l4"/><child link="l5"/>
        <origin xyz="0 0 0.05"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="tool_joint" type="fixed"><parent link="l5"/><child link="tool"/>
        <origin xyz="0 0 0.1"/></joint>
    </robot>"#;

    /// Every start draws a reachable pose (the link's pose at a random configuration) and
    /// solves it from the middle of the limits: the result meets the tolerances it reports.
    fn round_trips(robot: &Robot, link: usize, expect: IkGoal) {
        let task = IkTask::for_link(robot, link);
        assert_eq!(task.goal, expect);
        let mut rng = SplitMix64::new(3);
        let mut data = RobotData::new(robot);
        let options = IkOptions::default();
        for _ in 0..20 {
            let q_goal = random_configuration(robot, &mut rng);
            forward_kinematics(robot, &mut data, &q_goal);
            let goal = link_pose(robot, &data, link);
            let (q, _) = solve_with_restarts(
                robot,
                &task,
                &goal,
                &robot.middle_configuration(),
                10,
                &mut rng,
                &options,
            );
            let q = q.expect("a pose the robot reached is reachable");
            forward_kinematics(robot, &mut data, &q);
            let x = link_pose(robot, &data, link);
            let rows = task.rows(&x, &goal, &Matrix6xX::zeros(robot.dof()));
            let (position, angle) = rows.errors();
            assert!(position <= options.position_tolerance, "{position}");
            assert!(angle <= options.angle_tolerance, "{angle}");
            let (lower, upper) = robot.position_limits();
            assert!(q
                .iter()
                .zip(lower.iter().zip(&upper))
                .all(|(q, (lo, hi))| lo <= q && q <= hi));
        }
    }

    #[test]
    fn the_panda_reaches_poses_it_reached_with_its_whole_pose() {
        let panda = robot("panda.urdf");
        round_trips(&panda, panda.link_index("panda_tcp").unwrap(), IkGoal::Pose);
    }

    #[test]
    fn planar_robots_keep_only_the_rows_they_move() {
        let r2 = robot("planar-r2.urdf");
        let se2 = robot("planar-se2.urdf");
        let xy = [true, true, false, false, false, false];
        let xy_yaw = [true, true, false, false, false, true];
        round_trips(&r2, r2.links().len() - 1, IkGoal::Rows(xy));
        round_trips(&se2, se2.link_index("ee").unwrap(), IkGoal::Rows(xy_yaw));
    }

    #[test]
    fn a_five_joint_arm_places_the_position_and_the_tool_axis() {
        let arm = Robot::from_urdf_str(FIVE_DOF).unwrap();
        let tool = arm.link_index("tool").unwrap();
        round_trips(&arm, tool, IkGoal::PositionAndAxis);
        // Tool down, 1.5 m up: out of its 0.7 m reach, whatever the orientation.
        let far = Se3 {
            rot: so3_exp(&Vector3::new(std::f64::consts::PI, 0.0, 0.0)),
            trans: Vector3::new(0.3, 0.0, 1.5),
        };
        let task = IkTask::for_link(&arm, tool);
        let mut rng = SplitMix64::new(1);
        let (q, tries) = solve_with_restarts(
            &arm,
            &task,
            &far,
            &arm.middle_configuration(),
            20,
            &mut rng,
            &IkOptions::default(),
        );
        assert_eq!((q, tries), (None, 21));
    }

    /// A downward grasp in front of the Panda at every yaw (a half turn about x, then the
    /// yaw about z): each is reachable, and the solution points the tool down at that yaw.
    #[test]
    fn downward_grasps_are_reachable_at_every_yaw() {
        let panda = robot("panda.urdf");
        let tcp = panda.link_index("panda_tcp").unwrap();
        let task = IkTask::for_link(&panda, tcp);
        let home = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02];
        let mut data = RobotData::new(&panda);
        for yaw in [-std::f64::consts::FRAC_PI_2, 0.0, 0.5, 1.0, 2.0, 3.10] {
            let rot = so3_exp(&Vector3::new(0.0, 0.0, yaw))
                * so3_exp(&Vector3::new(std::f64::consts::PI, 0.0, 0.0));
            let goal = Se3 {
                rot,
                trans: Vector3::new(0.6, 0.0, 0.15),
            };
            let mut rng = SplitMix64::new(1);
            let (q, _) = solve_with_restarts(
                &panda,
                &task,
                &goal,
                &home,
                20,
                &mut rng,
                &IkOptions::default(),
            );
            let q = q.unwrap_or_else(|| panic!("yaw {yaw} not reached"));
            forward_kinematics(&panda, &mut data, &q);
            let x = link_pose(&panda, &data, tcp);
            assert!((x.rot.column(2) + Vector3::z()).norm() < 5e-3, "yaw {yaw}");
            let angle = so3_log(&(goal.rot * x.rot.transpose())).norm();
            assert!(angle < 5e-3, "yaw {yaw}: {angle}");
        }
    }
}
