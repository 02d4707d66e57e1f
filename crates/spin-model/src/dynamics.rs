//! Rigid-body dynamics in spatial algebra (Featherstone 2008, ch. 5–7):
//! `M(q) q̈ + h(q, q̇) = τ` with `h = C(q, q̇) q̇ + g(q)`.
//!
//! All quantities are joint-frame spatial vectors; gravity enters as a fictitious base
//! acceleration `a_0 = −g`. Joint damping and friction of the URDF are *not* part of `h`
//! (MuJoCo puts them in `qfrc_passive`); the simulator adds them. Each joint's reflected
//! rotor inertia ([`Joint::armature`](crate::Joint::armature)) is part of `M`'s diagonal,
//! as MuJoCo's `armature` and Pinocchio's rotor inertia are: `M = M_rigid + diag(armature)`.

use crate::data::RobotData;
use crate::error::DynamicsError;
use crate::model::{check_len, Robot};
use crate::spatial::{Force, Motion};

#[inline]
fn base_acceleration(robot: &Robot) -> Motion {
    Motion::new(nalgebra::Vector3::zeros(), -robot.gravity)
}

/// The recursive Newton–Euler pass shared by [`rnea`], [`bias_forces`] and [`gravity`];
/// `None` for `qd` or `qdd` means zero. Writes joint torques to `out`.
fn rnea_into(
    robot: &Robot,
    data: &mut RobotData,
    q: &[f64],
    qd: Option<&[f64]>,
    qdd: Option<&[f64]>,
    which: Output,
) {
    let n = robot.dof();
    check_len("q", q, n);
    if let Some(v) = qd {
        check_len("q̇", v, n);
    }
    if let Some(a) = qdd {
        check_len("q̈", a, n);
    }
    let a0 = base_acceleration(robot);
    for (i, joint) in robot.joints.iter().enumerate() {
        let rel = joint.relative_pose(q[i]);
        let s = joint.motion_subspace();
        let (v_parent, a_parent) = match joint.parent {
            Some(p) => (
                rel.inv_act_motion(&data.vel[p]),
                rel.inv_act_motion(&data.acc[p]),
            ),
            None => (Motion::zero(), rel.inv_act_motion(&a0)),
        };
        let qd_i = qd.map_or(0.0, |v| v[i]);
        let qdd_i = qdd.map_or(0.0, |a| a[i]);
        let s_qd = s.scale(qd_i);
        let v = v_parent.add(&s_qd);
        let a = a_parent.add(&s.scale(qdd_i)).add(&v.cross_motion(&s_qd));
        let inertia = &joint.inertia;
        data.force[i] = inertia
            .mul_motion(&a)
            .add(&v.cross_force(&inertia.mul_motion(&v)));
        data.vel[i] = v;
        data.acc[i] = a;
        data.rel[i] = rel;
    }
    let out = match which {
        Output::Tau => &mut data.tau,
        Output::Bias => &mut data.bias,
        Output::Gravity => &mut data.gravity,
    };
    for i in (0..n).rev() {
        let joint = &robot.joints[i];
        let f = data.force[i];
        out[i] = joint.motion_subspace().dot(&f) + joint.armature * qdd.map_or(0.0, |a| a[i]);
        if let Some(p) = joint.parent {
            data.force[p] = data.force[p].add(&data.rel[i].act_force(&f));
        }
    }
}

#[derive(Clone, Copy)]
enum Output {
    Tau,
    Bias,
    Gravity,
}

/// Inverse dynamics (RNEA): `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`; `q`, `q̇`, `q̈` of size `dof`.
/// Writes and returns `data.tau`. Pinocchio's `rnea(model, data, q, v, a)`.
pub fn rnea<'d>(
    robot: &Robot,
    data: &'d mut RobotData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> &'d nalgebra::DVector<f64> {
    rnea_into(robot, data, q, Some(qd), Some(qdd), Output::Tau);
    &data.tau
}

/// Bias forces `h(q, q̇) = C(q, q̇) q̇ + g(q)`: the same as `rnea(q, q̇, 0)`.
/// Writes and returns `data.bias`. Pinocchio's `nonLinearEffects`, MuJoCo's `qfrc_bias`.
pub fn bias_forces<'d>(
    robot: &Robot,
    data: &'d mut RobotData,
    q: &[f64],
    qd: &[f64],
) -> &'d nalgebra::DVector<f64> {
    rnea_into(robot, data, q, Some(qd), None, Output::Bias);
    &data.bias
}

/// Generalised gravity `g(q)`: the same as `rnea(q, 0, 0)`.
/// Writes and returns `data.gravity`. Pinocchio's `computeGeneralizedGravity`.
pub fn gravity<'d>(
    robot: &Robot,
    data: &'d mut RobotData,
    q: &[f64],
) -> &'d nalgebra::DVector<f64> {
    rnea_into(robot, data, q, None, None, Output::Gravity);
    &data.gravity
}

/// Joint-space inertia matrix by the composite-rigid-body algorithm:
/// `M_ij = S_iᵀ X_{i←j}ᵀ I^c_j S_j` for j in the subtree of i, plus `armature_i` on the
/// diagonal. Writes both triangles of
/// `data.mass_matrix` and returns it. Pinocchio's `crba`, MuJoCo's `mj_fullM` of `qM`.
pub fn crba<'d>(robot: &Robot, data: &'d mut RobotData, q: &[f64]) -> &'d nalgebra::DMatrix<f64> {
    let n = robot.dof();
    check_len("q", q, n);
    for (i, joint) in robot.joints.iter().enumerate() {
        data.rel[i] = joint.relative_pose(q[i]);
        data.composite[i] = joint.inertia;
    }
    for i in (0..n).rev() {
        let joint = &robot.joints[i];
        let mut f: Force = data.composite[i].mul_motion(&joint.motion_subspace());
        data.mass_matrix[(i, i)] = joint.motion_subspace().dot(&f) + joint.armature;
        let mut j = i;
        while let Some(p) = robot.joints[j].parent {
            f = data.rel[j].act_force(&f);
            j = p;
            let m = robot.joints[j].motion_subspace().dot(&f);
            data.mass_matrix[(i, j)] = m;
            data.mass_matrix[(j, i)] = m;
        }
        if let Some(p) = joint.parent {
            let moved = data.composite[i].transformed_by(&data.rel[i]);
            data.composite[p] = data.composite[p].add(&moved);
        }
    }
    &data.mass_matrix
}

/// Forward dynamics by the articulated-body algorithm: `q̈ = M(q)⁻¹ (τ − h(q, q̇))` in O(n).
/// Writes and returns `data.qdd`. Pinocchio's `aba(model, data, q, v, tau)`; MuJoCo's
/// `qacc_smooth` with no passive forces.
///
/// # Errors
/// [`DynamicsError::SingularInertia`] when a joint's articulated inertia
/// `D = Sᵀ I^A S + armature` is not positive (a massless subtree without a rotor), where `q̈`
/// is undefined.
pub fn aba<'d>(
    robot: &Robot,
    data: &'d mut RobotData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<&'d nalgebra::DVector<f64>, DynamicsError> {
    let n = robot.dof();
    check_len("q", q, n);
    check_len("q̇", qd, n);
    check_len("τ", tau, n);
    for (i, joint) in robot.joints.iter().enumerate() {
        let rel = joint.relative_pose(q[i]);
        let s_qd = joint.motion_subspace().scale(qd[i]);
        let v_parent = match joint.parent {
            Some(p) => rel.inv_act_motion(&data.vel[p]),
            None => Motion::zero(),
        };
        let v = v_parent.add(&s_qd);
        data.c_acc[i] = v.cross_motion(&s_qd);
        data.art[i] = joint.inertia.to_articulated();
        data.art_bias[i] = v.cross_force(&joint.inertia.mul_motion(&v));
        data.vel[i] = v;
        data.rel[i] = rel;
    }
    for i in (0..n).rev() {
        let joint = &robot.joints[i];
        let s = joint.motion_subspace();
        let u_col = data.art[i].mul_motion(&s);
        // The rotor turns with its joint alone: `D = Sᵀ I^A S + armature`, and the parent gets
        // `I^A − U D⁻¹ Uᵀ` with that D (Pinocchio's ABA with rotor inertia).
        let d = s.dot(&u_col) + joint.armature;
        if d.is_nan() || d <= 0.0 {
            return Err(DynamicsError::SingularInertia {
                joint: joint.name.clone(),
                value: d,
            });
        }
        let inv_d = 1.0 / d;
        let u = tau[i] - s.dot(&data.art_bias[i]);
        data.u_col[i] = u_col;
        data.inv_d[i] = inv_d;
        data.u_bias[i] = u;
        if let Some(p) = joint.parent {
            let ia = data.art[i].sub_outer(&u_col, inv_d);
            let pa = data.art_bias[i]
                .add(&ia.mul_motion(&data.c_acc[i]))
                .add(&u_col.scale(u * inv_d));
            let rel = data.rel[i];
            let moved = ia.transformed_by(&rel);
            data.art[p].add_assign(&moved);
            data.art_bias[p] = data.art_bias[p].add(&rel.act_force(&pa));
        }
    }
    let a0 = base_acceleration(robot);
    for (i, joint) in robot.joints.iter().enumerate() {
        let a_parent = match joint.parent {
            Some(p) => data.rel[i].inv_act_motion(&data.acc[p]),
            None => data.rel[i].inv_act_motion(&a0),
        };
        let a = a_parent.add(&data.c_acc[i]);
        let qdd = (data.u_bias[i] - a.dot(&data.u_col[i])) * data.inv_d[i];
        data.qdd[i] = qdd;
        data.acc[i] = a.add(&joint.motion_subspace().scale(qdd));
    }
    Ok(&data.qdd)
}
