//! The joint-space leaves, in the [`Stage::JointLeaves`](super::Stage::JointLeaves) stage:
//! joint limits on both sides (normalised by the range), velocity cap, the c-space target or
//! the hand's finger servo, damping, and the mimic relations as 1-D leaves.

use super::data::PolicyData;
use super::model::Policy;
use crate::leaves;
use spin_model::Mimic;

impl Policy {
    /// Stage 6: joint limits (both sides, normalised), velocity cap, c-space target (the
    /// hand's servo for finger joints, towards closed while `grasp`, else open) and damping,
    /// and mimic relations — all joint-space leaves.
    pub(super) fn joint_leaves(&self, data: &mut PolicyData, q: &[f64], qd: &[f64], grasp: bool) {
        let p = &self.params;
        let error_norm = q
            .iter()
            .zip(&self.home)
            .zip(&self.hand_slot)
            .filter(|(_, slot)| slot.is_none())
            .map(|((a, b), _)| (b - a).powi(2))
            .sum::<f64>()
            .sqrt();
        let cap = if error_norm > p.cspace.theta_cap {
            p.cspace.theta_cap / error_norm
        } else {
            1.0
        };
        for (i, joint) in self.robot.joints().iter().enumerate() {
            let lim = &joint.limits;
            if lim.lower.is_finite() && lim.upper.is_finite() {
                let range = lim.upper - lim.lower;
                // Lower side x = (q − q_lo)/range (J = 1/range), upper side x = (q_up − q)/range
                // (J = −1/range); in joint space m_q = m/range², a_q = ±a·range.
                let (a, m) =
                    leaves::joint_limit(&p.joint_limits, (q[i] - lim.lower) / range, qd[i] / range);
                data.rmp.add_joint(i, 1.0, a * range, m / (range * range));
                let (a, m) = leaves::joint_limit(
                    &p.joint_limits,
                    (lim.upper - q[i]) / range,
                    -qd[i] / range,
                );
                data.rmp.add_joint(i, 1.0, -a * range, m / (range * range));
            }
            let (a, m) = leaves::velocity_cap(&p.velocity_cap, qd[i], lim.velocity);
            data.rmp.add_joint(i, 1.0, a, m);
            let (a, m) = match (&self.hand, self.hand_slot[i]) {
                (Some(hand), Some(k)) => {
                    let target = if grasp { hand.closed[k] } else { hand.open[k] };
                    leaves::hand(&p.hand, target, q[i], qd[i], hand.speed)
                }
                _ => leaves::cspace(&p.cspace, (self.home[i] - q[i]) * cap, qd[i]),
            };
            data.rmp.add_joint(i, 1.0, a, m);
            let (a, m) = leaves::damping(&p.damping, qd[i]);
            data.rmp.add_joint(i, 1.0, a, m);
            if let Some(mimic) = joint.mimic {
                self.mimic_leaf(data, i, &mimic, q, qd);
            }
        }
    }

    /// Joint `i`'s mimic relation `q_i = m q_l + o` as a 1-D leaf on
    /// `x = q_i − (m q_l + o)` (row `e_i − m e_l`, no curvature): `ẍ = −k_p x − k_d ẋ`.
    fn mimic_leaf(&self, data: &mut PolicyData, i: usize, mimic: &Mimic, q: &[f64], qd: &[f64]) {
        let p = &self.params;
        let l = mimic.leader;
        let x = q[i] - (mimic.multiplier * q[l] + mimic.offset);
        let x_dot = qd[i] - mimic.multiplier * qd[l];
        data.row.fill(0.0);
        data.row[i] = 1.0;
        data.row[l] = -mimic.multiplier;
        let row = std::mem::take(&mut data.row);
        data.rmp.add_scalar(
            &row,
            0.0,
            1.0,
            -p.mimic.kp * x - p.mimic.kd * x_dot,
            p.mimic.metric,
        );
        data.row = row;
    }
}
