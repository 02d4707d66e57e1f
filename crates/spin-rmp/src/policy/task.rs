//! The task-space leaves on the tool: the operator's twist-tracking leaf
//! ([`leaves::operator_twist`], with its reference pose), the orientation hold of
//! `translation` mode, and each goal's position and axis attractors
//! ([`leaves::goal_position`], [`leaves::axis_target`]). Leaves on the tool position and axes
//! are summed in task space and pulled back once per map.

use super::data::PolicyData;
use super::input::{ActionSpace, StepInput};
use super::model::Policy;
use crate::leaves;
use nalgebra::{Matrix3, Vector3, Vector6};

/// The part of the reference error `e` that lies behind the tool along the command `c`:
/// `min(0, ĉᵀe) ĉ` (zero without a command) — what the operator leaf must not pull back.
fn not_ahead(c: &Vector3<f64>, e: &Vector3<f64>) -> Vector3<f64> {
    match c.try_normalize(1e-12) {
        Some(dir) => dir * dir.dot(e).min(0.0),
        None => Vector3::zeros(),
    }
}

impl Policy {
    /// Stage 4: the operator's twist-tracking leaf (the paper's velocity-tracking policy in
    /// the tool's tangent space): `a = K_v (V_h − V_ee) + K_p e(X_ref, X_ee)`, metric
    /// `diag(μ_v I₃, μ_ω I₃)` (in `translation` mode the linear part only).
    ///
    /// `X_ref` is anchored at the tool when input (re)starts, integrated from the operator's
    /// twist while it lasts and held when it stops (zero input holds the pose), kept within
    /// `e_max` of the tool (no wind-up) — and **never ahead of the tool along the operator's
    /// own direction**: where the tool has gone further along `ĥ = v_h/‖v_h‖` than the
    /// reference (the assistance adds speed the operator's way), the reference moves up to it
    /// (`e ← e − min(0, ĥᵀe) ĥ`, and likewise about `ω̂_h`). So the leaf pushes a tool that
    /// lags behind the command and pulls a tool pushed off the operator's line back towards
    /// it (integral action against resisting leaves and an imperfect plant), but does not
    /// pull back motion the assistance adds along the operator's direction: with the
    /// first reference, in steady state the tool moved at exactly the operator's speed, so
    /// assistance could never be faster than the operator (DESIGN §5).
    pub(super) fn operator_leaf(&self, data: &mut PolicyData, input: &StepInput) {
        let po = &self.params.operator;
        let pose = data.tcp_pose;
        let twist = input.operator_twist.filter(|t| t.iter().any(|v| *v != 0.0));
        if data.reference.is_none() || (twist.is_some() && !data.operator_was_active) {
            data.reference = Some(pose);
        }
        data.operator_was_active = twist.is_some();
        let mut v_h = twist.unwrap_or_else(Vector6::zeros);
        if input.action_space == ActionSpace::Translation {
            v_h.fixed_rows_mut::<3>(3).fill(0.0);
        }
        let mut reference = data.reference.unwrap_or(pose);
        reference.trans += v_h.fixed_rows::<3>(0) * input.dt;
        reference.rot =
            spin_model::lie::so3_exp(&(v_h.fixed_rows::<3>(3) * input.dt)) * reference.rot;
        let mut e_p = reference.trans - pose.trans;
        e_p -= not_ahead(&v_h.fixed_rows::<3>(0).into_owned(), &e_p);
        if e_p.norm() > po.max_position_error {
            e_p *= po.max_position_error / e_p.norm();
        }
        reference.trans = pose.trans + e_p;
        let mut e_r = spin_model::lie::so3_log(&(reference.rot * pose.rot.transpose()));
        e_r -= not_ahead(&v_h.fixed_rows::<3>(3).into_owned(), &e_r);
        if e_r.norm() > po.max_rotation_error {
            e_r *= po.max_rotation_error / e_r.norm();
        }
        reference.rot = spin_model::lie::so3_exp(&e_r) * pose.rot;
        data.reference = Some(reference);
        let mut error = Vector6::zeros();
        error.fixed_rows_mut::<3>(0).copy_from(&e_p);
        if input.action_space == ActionSpace::Se3 {
            error.fixed_rows_mut::<3>(3).copy_from(&e_r);
        }
        let (a, m) = leaves::operator_twist(po, &error, &data.tcp_twist, &v_h);
        let w = input.weights.operator;
        let m_l: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        data.sums
            .add_position(w, &(m_l * a.fixed_rows::<3>(0)), &m_l);
        if input.action_space == ActionSpace::Se3 {
            let m_a: Matrix3<f64> = m.fixed_view::<3, 3>(3, 3).into_owned();
            let jd_a = data.tcp_jdqd.fixed_rows::<3>(3).into_owned();
            data.rmp
                .add_natural3(&data.tcp_ang, &jd_a, w, &(m_a * a.fixed_rows::<3>(3)), &m_a);
        }
    }

    /// The orientation-hold leaf of `translation` mode (geometry weight): the tool's x and z
    /// axes held at their directions at the first step of the episode.
    pub(super) fn orientation_hold(&self, data: &mut PolicyData) {
        let pose = data.tcp_pose;
        let held = *data
            .held_axes
            .get_or_insert((pose.rot.column(0).into(), pose.rot.column(2).into()));
        let ph = &self.params.orientation_hold;
        for (slot, goal) in [(0, held.0), (1, held.1)] {
            data.axis_target(slot, &goal, 1.0, ph.kp, ph.kd, ph.metric);
        }
    }

    /// Stage 5: goal `g`'s attractor at weight `w` — tool position (soft-normalised,
    /// directional far metric) towards `point` (default: the grasp point), and the approach
    /// and x axes (the nearer of the two π-symmetric grasps), whose metric grows as the tool
    /// nears the grasp point itself. Accumulated in task space
    /// ([`TaskSums`](super::data::TaskSums)).
    pub(super) fn goal_leaf(
        &self,
        data: &mut PolicyData,
        g: usize,
        w: f64,
        point: Option<&Vector3<f64>>,
    ) {
        if w == 0.0 {
            return;
        }
        let goal = &self.goals[g];
        let pp = &self.params.goal_position;
        let po = &self.params.goal_orientation;
        let x = data.tcp_pose.trans;
        let x_dot = data.tcp_twist.fixed_rows::<3>(0).into_owned();
        let (a, m) = leaves::goal_position(
            pp,
            &x,
            &x_dot,
            point.unwrap_or(&goal.position),
            point.is_none(),
        );
        data.sums.add_position(w, &(m * a), &m);
        let scale = leaves::goal_orientation_scale(po, (goal.position - x).norm());
        let current_x: Vector3<f64> = data.tcp_pose.rot.column(0).into();
        let x_goal = if goal.symmetric && current_x.dot(&goal.x_axis) < 0.0 {
            -goal.x_axis
        } else {
            goal.x_axis
        };
        data.axis_target(1, &goal.approach, w, po.kp, po.kd, po.metric * scale);
        data.axis_target(0, &x_goal, w, po.kp, po.kd, po.metric * scale);
    }
}
