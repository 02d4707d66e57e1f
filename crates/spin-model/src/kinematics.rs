//! Forward kinematics, geometric Jacobians of link points and `J̇ q̇`.

use crate::data::RobotData;
use crate::model::{check_len, Robot};
use crate::spatial::{Motion, Se3};
use nalgebra::{Matrix6xX, Vector3, Vector6};

/// Forward kinematics: the pose of every joint frame at `q` (size `dof`).
///
/// `oMi = oMλ(i) · placement_i · J_i(q_i)`, parents first. Writes the joint poses of `data`
/// (read them with [`link_pose`] or [`RobotData::joint_pose`]). Pinocchio's
/// `forwardKinematics(model, data, q)`.
pub fn forward_kinematics(robot: &Robot, data: &mut RobotData, q: &[f64]) {
    check_len("q", q, robot.dof());
    for (i, joint) in robot.joints.iter().enumerate() {
        let rel = joint.relative_pose(q[i]);
        data.pose[i] = match joint.parent {
            Some(p) => data.pose[p].compose(&rel),
            None => rel,
        };
        data.rel[i] = rel;
    }
}

/// Forward kinematics of poses, velocities and the velocity-product ("drift") accelerations
/// at `q̈ = 0`, without gravity: for every joint, in its frame,
/// `v_i = X_i v_λ + S_i q̇_i` and `a_i = X_i a_λ + v_i ×ᵐ (S_i q̇_i)`.
///
/// Required before [`jacobian_dot_qdot`]. Pinocchio's `forwardKinematics(model, data, q, v, 0)`.
pub fn forward_kinematics_with_velocity(
    robot: &Robot,
    data: &mut RobotData,
    q: &[f64],
    qd: &[f64],
) {
    check_len("q̇", qd, robot.dof());
    forward_kinematics(robot, data, q);
    for (i, joint) in robot.joints.iter().enumerate() {
        let s_qd = joint.motion_subspace().scale(qd[i]);
        let (v_parent, a_parent) = match joint.parent {
            Some(p) => (
                data.rel[i].inv_act_motion(&data.vel[p]),
                data.rel[i].inv_act_motion(&data.drift[p]),
            ),
            None => (Motion::zero(), Motion::zero()),
        };
        let v = v_parent.add(&s_qd);
        data.drift[i] = a_parent.add(&v.cross_motion(&s_qd));
        data.vel[i] = v;
    }
}

/// Pose of `link` in the base frame, from the joint poses of the last forward kinematics.
pub fn link_pose(robot: &Robot, data: &RobotData, link: usize) -> Se3 {
    let l = &robot.links[link];
    match l.joint {
        Some(j) => data.pose[j].compose(&l.placement),
        None => l.placement,
    }
}

/// Pose of joint `j`'s frame in the base frame, from the last forward kinematics.
pub fn joint_pose(data: &RobotData, j: usize) -> Se3 {
    data.pose[j]
}

/// A point given in `link` coordinates, in the joint frame that carries the link.
#[inline]
fn point_in_joint_frame(robot: &Robot, link: usize, point: &Vector3<f64>) -> Vector3<f64> {
    robot.links[link].placement.transform_point(point)
}

/// Spatial motion of joint `j`'s unit motion in the base frame, about the base origin:
/// `S_world = oMj · S_j` (the joint's Jacobian column before it is moved to a point).
#[inline]
fn world_axis(robot: &Robot, data: &RobotData, j: usize) -> Motion {
    data.pose[j].act_motion(&robot.joints[j].motion_subspace())
}

/// Joint Jacobians of all joints in one pass: runs [`forward_kinematics`] and fills
/// `data.joint_jacobians` (column j = `oMj · S_j`, rows `[linear; angular]`, base frame,
/// about the base origin). Pinocchio's `computeJointJacobians(model, data, q)`.
pub fn compute_joint_jacobians(robot: &Robot, data: &mut RobotData, q: &[f64]) {
    forward_kinematics(robot, data, q);
    for j in 0..robot.dof() {
        let s = world_axis(robot, data, j);
        let mut col = data.joint_jacobians.column_mut(j);
        col.fixed_rows_mut::<3>(0).copy_from(&s.lin);
        col.fixed_rows_mut::<3>(3).copy_from(&s.ang);
    }
}

/// Geometric Jacobian of a point fixed to `link` (`point` in link coordinates), written to
/// `out` (6 × dof): rows `[linear; angular]` in the base frame at that point, so that
/// `[ṗ; ω] = J q̇`. Columns of joints that do not move the link are zero.
///
/// Column j of a supporting revolute joint: `[a_j × (p − o_j); a_j]`; prismatic: `[a_j; 0]`
/// (`a_j`, `o_j` the joint axis and origin in the base frame). Reads the joint poses of the
/// last [`forward_kinematics`]. MuJoCo's `mj_jac` (which takes the point in world
/// coordinates), Pinocchio's `getFrameJacobian(…, LOCAL_WORLD_ALIGNED)`.
pub fn point_jacobian(
    robot: &Robot,
    data: &RobotData,
    link: usize,
    point: &Vector3<f64>,
    out: &mut Matrix6xX<f64>,
) {
    assert_eq!(
        out.ncols(),
        robot.dof(),
        "Jacobian buffer has the wrong number of columns"
    );
    out.fill(0.0);
    let Some(owner) = robot.links[link].joint else {
        return;
    };
    let p_world = data.pose[owner].transform_point(&point_in_joint_frame(robot, link, point));
    let mut cur = Some(owner);
    while let Some(j) = cur {
        let s = world_axis(robot, data, j);
        let lin = s.lin + s.ang.cross(&p_world);
        let mut col = out.column_mut(j);
        col.fixed_rows_mut::<3>(0).copy_from(&lin);
        col.fixed_rows_mut::<3>(3).copy_from(&s.ang);
        cur = robot.joints[j].parent;
    }
}

/// `J̇ q̇` of a point fixed to `link` (`point` in link coordinates): the classical
/// acceleration `[p̈; ω̇]` of that point at `q̈ = 0`, base frame (the linear part includes
/// the centripetal `ω × (ω × r)` and Coriolis terms), computed analytically.
///
/// With the joint-frame velocity `(ω, v)` and drift `(α, a)` of the carrying joint and `r`
/// the point in that frame: `p̈ = R (a + α × r + ω × (v + ω × r))`, `ω̇ = R α`.
/// Reads the buffers of the last [`forward_kinematics_with_velocity`]. Equals
/// `d/dt(J(q)) q̇` (MuJoCo's `mj_jacDot` times `qvel`).
pub fn jacobian_dot_qdot(
    robot: &Robot,
    data: &RobotData,
    link: usize,
    point: &Vector3<f64>,
) -> Vector6<f64> {
    let Some(owner) = robot.links[link].joint else {
        return Vector6::zeros();
    };
    let r = point_in_joint_frame(robot, link, point);
    let v = &data.vel[owner];
    let a = &data.drift[owner];
    let lin = a.lin + a.ang.cross(&r) + v.ang.cross(&(v.lin + v.ang.cross(&r)));
    let rot = &data.pose[owner].rot;
    let lin_w = rot * lin;
    let ang_w = rot * a.ang;
    Vector6::new(lin_w.x, lin_w.y, lin_w.z, ang_w.x, ang_w.y, ang_w.z)
}

/// An arm's distance from a singularity, from its tool Jacobian ([`singularity`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Singularity {
    /// Yoshikawa's manipulability `w = Π σ_i = √det(J Jᵀ)` (over the `r` largest singular
    /// values): 0 at a singularity.
    pub manipulability: f64,
    /// The condition number `κ = σ₁/σ_r`: ∞ at a singularity (MoveIt Servo slows from 17 and
    /// stops at 30 by default).
    pub condition: f64,
}

/// [`Singularity`] of a 6 × n Jacobian `J` (`[v; ω]`, m/rad and rad/rad, as MoveIt Servo's):
/// its singular values `σ₁ ≥ … ≥ σ_r`, `r = min(6, n)`, are the square roots of the largest
/// `r` eigenvalues of `J Jᵀ`, so an arm with fewer than six joints is measured in the motions
/// it has. Allocates nothing.
pub fn singularity(j: &nalgebra::Matrix6xX<f64>) -> Singularity {
    let jjt = nalgebra::Matrix6::from_fn(|a, b| j.row(a).dot(&j.row(b)));
    let mut eig = nalgebra::SymmetricEigen::new(jjt).eigenvalues;
    let values = eig.as_mut_slice();
    values.sort_unstable_by(|a, b| b.total_cmp(a));
    let r = j.ncols().clamp(1, 6);
    let sigma = |k: usize| values[k].max(0.0).sqrt();
    Singularity {
        manipulability: (0..r).map(sigma).product(),
        condition: sigma(0) / sigma(r - 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Matrix6xX};

    /// `J = U Σ Vᵀ` with orthonormal `U` (6 × 6), `V` (n × n) from QR of fixed matrices and
    /// known singular values: the measure finds them (to rounding: a few ulps of σ₁ in the
    /// eigenvalues of `J Jᵀ`, so ~1e-12 relative on the smallest).
    #[test]
    fn the_singular_values_are_found_for_redundant_square_and_short_arms() {
        let orthonormal = |n: usize, seed: f64| {
            DMatrix::from_fn(n, n, |i, j| {
                ((i * 7 + j * 3) as f64 * seed).sin() + if i == j { 2.0 } else { 0.0 }
            })
            .qr()
            .q()
        };
        for (n, sigma) in [
            (7, vec![6.0, 5.0, 4.0, 3.0, 2.0, 0.5]),
            (6, vec![1.0, 0.9, 0.8, 0.3, 0.2, 0.1]),
            (5, vec![2.0, 1.5, 1.0, 0.5, 0.25]),
        ] {
            let mut s = DMatrix::zeros(6, n);
            for (k, v) in sigma.iter().enumerate() {
                s[(k, k)] = *v;
            }
            let j = orthonormal(6, 0.37) * s * orthonormal(n, 0.91).transpose();
            let j = Matrix6xX::from_iterator(n, j.iter().copied());
            let m = singularity(&j);
            let w: f64 = sigma.iter().product();
            let kappa = sigma[0] / sigma[sigma.len() - 1];
            assert!(
                (m.manipulability - w).abs() < 1e-12 * w.max(1.0),
                "{n}: {m:?}"
            );
            assert!((m.condition - kappa).abs() < 1e-10 * kappa, "{n}: {m:?}");
        }
        // A lost direction: w = 0, κ = ∞.
        let mut j = Matrix6xX::zeros(6);
        for k in 0..5 {
            j[(k, k)] = 1.0;
        }
        let m = singularity(&j);
        assert_eq!((m.manipulability, m.condition), (0.0, f64::INFINITY));
    }
}
