//! Stage 1 of the step: forward kinematics with velocities, the tool's pose, Jacobian,
//! twist and `J̇q̇`, the tool's axes as task maps ([`maps::axis`]), the sphere centres, and —
//! on demand, once per step — each link group's origin Jacobian and each sphere centre's
//! velocity `ċ = v_o + ω × r` and `J̇q̇`.

use super::data::PolicyData;
use super::model::Policy;
use crate::maps;
use nalgebra::Vector3;
use spin_model::{forward_kinematics_with_velocity, jacobian_dot_qdot, link_pose, point_jacobian};

impl Policy {
    /// Stage 1: forward kinematics with velocities, the tool's pose, Jacobian, twist, J̇q̇,
    /// and every sphere centre.
    pub(super) fn kinematics(&self, data: &mut PolicyData, q: &[f64], qd: &[f64]) {
        forward_kinematics_with_velocity(&self.robot, &mut data.model, q, qd);
        data.tcp_pose = link_pose(&self.robot, &data.model, self.tcp);
        point_jacobian(
            &self.robot,
            &data.model,
            self.tcp,
            &Vector3::zeros(),
            &mut data.jac6,
        );
        data.tcp_lin.copy_from(&data.jac6.fixed_rows::<3>(0));
        data.tcp_ang.copy_from(&data.jac6.fixed_rows::<3>(3));
        let qdv = nalgebra::DVectorView::from_slice(qd, qd.len());
        data.tcp_twist = &data.jac6 * qdv;
        data.tcp_jdqd = jacobian_dot_qdot(&self.robot, &data.model, self.tcp, &Vector3::zeros());
        let omega = data.tcp_twist.fixed_rows::<3>(3).into_owned();
        let alpha = data.tcp_jdqd.fixed_rows::<3>(3).into_owned();
        for (axis, k) in data.axes.iter_mut().zip([0, 2]) {
            (axis.n, axis.n_dot, axis.jdqd) = maps::axis(
                &data.tcp_pose.rot,
                k,
                &data.tcp_ang,
                &omega,
                &alpha,
                &mut axis.jac,
            );
        }
        for (g, group) in self.groups.iter().enumerate() {
            let pose = link_pose(&self.robot, &data.model, group.link);
            data.group_centre[g] = pose.transform_point(&group.centre);
            data.group_origin[g] = pose.trans;
            data.group_has_jac[g] = false;
            for k in group.spheres.clone() {
                data.centre[k] = pose.transform_point(&self.spheres[k].center);
                data.has_kinematics[k] = false;
                data.sphere_hit[k] = false;
            }
        }
    }

    /// The Jacobian and twist of group `g`'s link origin, computed once per step.
    ///
    /// The twist is the link's whole motion, the fingers' included; the Jacobian that pulls
    /// the geometry leaves back has the finger joints' columns zeroed: the fingers are not
    /// coordinates of the collision and self-collision leaves, their motion is the hand
    /// servo's alone (as the gripper is outside the c-space of Lula's RMPflow, and as
    /// rapier's finger motors drive them), so an obstacle near a finger moves the arm, not
    /// the finger. (A barrier that could also close a finger closed the Kinova JACO2's open
    /// hand as it passed a wall, and it touched the object before the grasp.)
    fn group_kinematics(&self, data: &mut PolicyData, g: usize, qd: &[f64]) {
        if data.group_has_jac[g] {
            return;
        }
        let jac = &mut data.group_jac[g];
        point_jacobian(
            &self.robot,
            &data.model,
            self.groups[g].link,
            &Vector3::zeros(),
            jac,
        );
        let qdv = nalgebra::DVectorView::from_slice(qd, qd.len());
        data.group_twist[g] = &*jac * qdv;
        for (c, &finger) in self.finger.iter().enumerate() {
            if finger {
                jac.column_mut(c).fill(0.0);
            }
        }
        data.group_has_jac[g] = true;
    }

    /// The velocity `ċ = v_o + ω × r` and `J̇q̇` of sphere `k`'s centre (`r = c − o`, the
    /// offset from its link's origin), computed once per step.
    pub(super) fn sphere_kinematics(&self, data: &mut PolicyData, k: usize, qd: &[f64]) {
        if data.has_kinematics[k] {
            return;
        }
        let g = self.sphere_group[k];
        self.group_kinematics(data, g, qd);
        let s = &self.spheres[k];
        let r = data.centre[k] - data.group_origin[g];
        let twist = &data.group_twist[g];
        data.centre_dot[k] = twist.fixed_rows::<3>(0) + twist.fixed_rows::<3>(3).cross(&r);
        data.centre_jdqd[k] = jacobian_dot_qdot(&self.robot, &data.model, s.link, &s.center)
            .fixed_rows::<3>(0)
            .into_owned();
        data.has_kinematics[k] = true;
    }
}
