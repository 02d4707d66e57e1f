//! The control step as a pipeline of stages over [`PolicyData`]: [`Policy::prepare`]
//! evaluates the state once into the *base* RMP (kinematics, collision, self-collision and
//! joint-space leaves), [`Policy::finish`] adds the operator's and the goals' leaves and
//! resolves `q̈ = (M_q + λ I)⁻¹ f_q` ([`crate::rmp`]), and [`Policy::predict_goal`] resolves
//! the base plus one goal's leaves (DESIGN §6).

use super::data::PolicyData;
use super::input::{ActionSpace, StepInput};
use super::model::Policy;
use super::report::{NoClock, Stage, StageClock, StepReport};
use nalgebra::{DVector, Vector3, Vector6};

impl Policy {
    /// One control step: `q̈` for the state `(q, q̇)` and `input`, written to `data.qdd`.
    pub fn step<'d>(
        &self,
        data: &'d mut PolicyData,
        q: &[f64],
        qd: &[f64],
        input: &StepInput,
    ) -> &'d DVector<f64> {
        self.step_with(data, q, qd, input, &mut NoClock)
    }

    /// [`Policy::step`], calling `clock.lap(stage)` as each stage ends (for benchmarks).
    /// Equivalent to [`Policy::prepare`] then [`Policy::finish`].
    pub fn step_with<'d>(
        &self,
        data: &'d mut PolicyData,
        q: &[f64],
        qd: &[f64],
        input: &StepInput,
        clock: &mut impl StageClock,
    ) -> &'d DVector<f64> {
        self.prepare(data, q, qd, input, clock);
        self.finish(data, input, clock)
    }

    /// The part of a step every hypothesis shares: kinematics, the geometry leaves
    /// (collision, self-collision, the orientation hold of `translation` mode) and the
    /// joint-space leaves, accumulated once into `data` (the *base* RMP). Then
    /// [`Policy::predict_goal`] any number of times and [`Policy::finish`] once, each adding
    /// its own leaves to a copy of the base: the state is evaluated once per step, however
    /// many goals are predicted (DESIGN §6). Reads `input.active_target`, `input.grasp` and
    /// `input.action_space`.
    pub fn prepare(
        &self,
        data: &mut PolicyData,
        q: &[f64],
        qd: &[f64],
        input: &StepInput,
        clock: &mut impl StageClock,
    ) {
        data.rmp.clear();
        data.qd.copy_from_slice(qd);
        data.report = StepReport {
            min_clearance: f64::INFINITY,
            min_self_clearance: f64::INFINITY,
            ..StepReport::default()
        };
        self.kinematics(data, q, qd);
        clock.lap(Stage::Kinematics);
        self.collision_leaves(data, qd, input.active_target);
        clock.lap(Stage::Collision);
        self.self_collision_leaves(data, qd);
        clock.lap(Stage::SelfCollision);
        if input.action_space == ActionSpace::Translation {
            self.orientation_hold(data);
            data.flush_sums();
        }
        self.joint_leaves(data, q, qd, input.grasp);
        clock.lap(Stage::JointLeaves);
        data.base_f.copy_from(&data.rmp.f);
        data.base_m.copy_from(&data.rmp.m);
    }

    /// The rest of a step after [`Policy::prepare`] at the same state: the operator's leaf
    /// and the goal leaves with `input.weights`, added to the base RMP, and the resolve into
    /// `data.qdd`.
    pub fn finish<'d>(
        &self,
        data: &'d mut PolicyData,
        input: &StepInput,
        clock: &mut impl StageClock,
    ) -> &'d DVector<f64> {
        assert_eq!(
            input.weights.goals.len(),
            self.goals.len(),
            "one goal weight per target"
        );
        data.restore_base();
        self.operator_leaf(data, input);
        for g in 0..self.goals.len() {
            let point = input.goal_points.map(|p| p[g]);
            self.goal_leaf(data, g, input.weights.goals[g], point.as_ref());
        }
        data.flush_sums();
        clock.lap(Stage::TaskLeaves);
        data.report.resolve = data.rmp.resolve(
            self.params.regularization,
            self.params.max_joint_acceleration,
            &mut data.qdd,
        );
        data.report.resolve.speed_limited = self.keep_speed_limits(data, input.dt);
        clock.lap(Stage::Resolve);
        &data.qdd
    }

    /// Clamps `q̈_i` of every arm joint with a velocity limit `v_i` (the URDF's) by
    /// [`speed_limited`], so that the velocity it reaches after the step stays within `±v_i`.
    /// The velocity-cap leaf ([`crate::leaves::velocity_cap`]) slows a joint smoothly as it
    /// nears its limit; this is the hard bound behind it on what is commanded, whatever the
    /// operator's input (the ros2_control joint limiter's rule, per joint). A plant that does
    /// not track its command (the dynamic and rapier backends) can still run past it. Not
    /// clamped: the joints the hand moves (its fingers and their mimic followers: its own
    /// servo's), joints without a limit or with a non-finite velocity, and a step without a
    /// period (`Δt` not > 0: the first after a reset). Returns whether anything was clamped.
    fn keep_speed_limits(&self, data: &mut PolicyData, dt: f64) -> bool {
        if dt.is_nan() || dt <= 0.0 {
            return false;
        }
        let max_acc = self.params.max_joint_acceleration;
        let mut clamped = false;
        for (i, joint) in self.robot.joints().iter().enumerate() {
            let (v, qd) = (joint.limits.velocity, data.qd[i]);
            if self.finger[i] || !(v.is_finite() && v > 0.0 && qd.is_finite()) {
                continue;
            }
            let kept = speed_limited(qd, data.qdd[i], v, dt, max_acc);
            if kept != data.qdd[i] {
                data.qdd[i] = kept;
                clamped = true;
            }
        }
        clamped
    }

    /// The tool twist goal `g`'s policy would produce, after [`Policy::prepare`] at the same
    /// state: the base RMP plus goal `g`'s leaves alone (position attractor at `point`, or
    /// the grasp point), resolved to `q̈_g`, and the tool velocity that `q̈_g` reaches after
    /// the horizon `h`: `V_g = J (q̇ + h q̈_g)` (rows `[v; ω]`).
    ///
    /// With `h = 1/k_d` of the position attractor this is the attractor's own desired
    /// velocity, `k_p/k_d · (x₀ − x)/(‖x₀ − x‖ + ε)`, wherever the attractor acts alone (its
    /// braking term `−k_d ẋ` cancels the current velocity), and that velocity as the geometry
    /// leaves bend it elsewhere: a velocity, comparable with the operator's twist, not an
    /// acceleration (DESIGN §6).
    pub fn predict_goal(
        &self,
        data: &mut PolicyData,
        g: usize,
        point: Option<&Vector3<f64>>,
        h: f64,
    ) -> Vector6<f64> {
        data.restore_base();
        self.goal_leaf(data, g, 1.0, point);
        data.flush_sums();
        data.rmp.resolve(
            self.params.regularization,
            self.params.max_joint_acceleration,
            &mut data.predicted_qdd,
        );
        let lin = &data.tcp_lin * &data.predicted_qdd;
        let ang = &data.tcp_ang * &data.predicted_qdd;
        data.tcp_twist + Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z) * h
    }

    /// Forgets the operator reference and the held orientation (start of an episode).
    pub fn reset(&self, data: &mut PolicyData) {
        data.reference = None;
        data.operator_was_active = false;
        data.held_axes = None;
    }

    /// Re-anchors the operator's reference at the tool at the next step (control handed to
    /// the operator: what the assistance did is not undone).
    pub fn reanchor(&self, data: &mut PolicyData) {
        data.reference = None;
    }
}

/// A joint acceleration `qdd` at velocity `qd` (finite), clamped so that `qd + qdd dt` stays
/// within `±v` (`v`, `dt` > 0), and then within `±max_acc`: a joint already past its limit
/// brakes, by at most `max_acc`. Unchanged, to the bit, where it keeps within both.
fn speed_limited(qd: f64, qdd: f64, v: f64, dt: f64, max_acc: f64) -> f64 {
    qdd.clamp((-v - qd) / dt, (v - qd) / dt)
        .clamp(-max_acc, max_acc)
}

#[cfg(test)]
mod tests {
    use super::speed_limited;

    #[test]
    fn a_joint_acceleration_is_clamped_only_where_the_step_would_pass_the_speed_limit() {
        let (v, dt, max_acc) = (2.0, 1e-3, 100.0);
        // Within the limit after the step: unchanged, to the bit (either sign).
        for (qd, qdd) in [(1.0, 50.0), (-1.9, -99.0), (1.95, 50.0), (0.0, -100.0)] {
            assert_eq!(
                speed_limited(qd, qdd, v, dt, max_acc).to_bits(),
                qdd.to_bits()
            );
        }
        // Would pass it: lands on the limit (1 ulp: one division, one product).
        for (qd, qdd) in [(1.99, 50.0), (-1.99, -50.0), (2.0, 1.0)] {
            let next = qd + speed_limited(qd, qdd, v, dt, max_acc) * dt;
            assert!(
                (next.abs() - v).abs() <= 4.0 * f64::EPSILON * v,
                "{qd} {qdd}: {next}"
            );
        }
        // Past it: brakes at the bound while the limit is farther than a step's braking,
        // reaches it when nearer; moving back from it is left alone.
        assert_eq!(speed_limited(3.0, 20.0, v, dt, max_acc), -max_acc);
        assert_eq!(speed_limited(-3.0, 0.0, v, dt, max_acc), max_acc);
        let next = 2.05 + speed_limited(2.05, 0.0, v, dt, max_acc) * dt;
        assert!((next - v).abs() <= 4.0 * f64::EPSILON * v, "{next}");
        assert_eq!(speed_limited(2.05, -100.0, v, dt, max_acc), -100.0);
    }
}
