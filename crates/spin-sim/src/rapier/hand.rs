//! The hand: its fingers as rapier joint motors (the hand's own servo), not torque-driven.

use super::*;

impl RapierSim {
    /// Sets the finger motors from the grasp command: closing at the hand's speed with at most
    /// its force, or a position motor back to open (stiff enough to hold the fingers against
    /// the arm's motion, limited to the same force).
    ///
    /// A mimic finger is servoed to its leader's value and velocity instead (updated every
    /// step): the fingers move as one mechanism, so a finger that meets the object first
    /// pushes it (the grip beats its friction on the table) until the other meets it.
    pub(super) fn drive_hand(&mut self) {
        let Some(hand) = &self.hand else {
            return;
        };
        for (k, &j) in hand.joints.iter().enumerate() {
            let (_, _, h) = self.bodies[j];
            let mimic = self.model.joints()[j].mimic;
            let axis = match self.model.joints()[j].kind {
                JointKind::Revolute { .. } => JointAxis::AngX,
                JointKind::Prismatic { .. } => JointAxis::LinX,
            };
            let (mb, id) = self.world.multibody_joints.get_mut(h).expect("inserted");
            let joint = &mut mb.link_mut(id).expect("its link").joint.data;
            joint.set_motor_model(axis, MotorModel::ForceBased);
            joint.set_motor_max_force(axis, hand.force);
            let (open, closed) = (hand.open[k], hand.closed[k]);
            if let Some(m) = mimic {
                // The coupling is the mechanism's, not a second grip: stiff, and strong
                // enough to hold against the leader's.
                let target = m.multiplier * self.state.q[m.leader] + m.offset;
                let v = m.multiplier * self.state.qd[m.leader];
                joint.set_motor_max_force(axis, MIMIC_STRENGTH * hand.force);
                joint.set_motor(axis, target, v, MIMIC_STIFFNESS, HAND_DAMPING);
            } else if self.grasp {
                // Towards closed at the hand's speed, slowing within speed/HAND_GAIN of it
                // (the policy's hand leaf ramps the same way); held off by what it grips.
                let v = (HAND_GAIN * (closed - self.state.q[j])).clamp(-hand.speed, hand.speed);
                joint.set_motor(axis, closed, v, 0.0, HAND_DAMPING);
            } else {
                joint.set_motor(axis, open, 0.0, HAND_STIFFNESS, HAND_DAMPING);
            }
        }
    }
}
