//! What a step tells back: the [`StepReport`] (resolve regulariser and clipping, clearances,
//! active pairs) and, for benchmarks, a [`StageClock`] told as each [`Stage`] of
//! [`Policy::step_with`](super::Policy::step_with) ends.

use crate::rmp::ResolveReport;

/// The stages of a step, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Forward kinematics, tool pose and Jacobian, sphere centres.
    Kinematics,
    /// Sphere ↔ obstacle distance queries and their leaves.
    Collision,
    /// Sphere ↔ sphere self-collision leaves.
    SelfCollision,
    /// Orientation hold (`translation`), joint limits, velocity cap, c-space, damping, mimic.
    JointLeaves,
    /// Operator and goal leaves.
    TaskLeaves,
    /// Cholesky resolve.
    Resolve,
}

impl Stage {
    /// All stages in order.
    pub const ALL: [Stage; 6] = [
        Stage::Kinematics,
        Stage::Collision,
        Stage::SelfCollision,
        Stage::JointLeaves,
        Stage::TaskLeaves,
        Stage::Resolve,
    ];

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Kinematics => "kinematics",
            Stage::Collision => "collision",
            Stage::SelfCollision => "self_collision",
            Stage::TaskLeaves => "task_leaves",
            Stage::JointLeaves => "joint_leaves",
            Stage::Resolve => "resolve",
        }
    }
}

/// Told when each stage of [`Policy::step_with`](super::Policy::step_with) ends.
pub trait StageClock {
    /// `stage` has just finished.
    fn lap(&mut self, stage: Stage);
}

/// A clock that does nothing (what [`Policy::step`](super::Policy::step) uses).
pub struct NoClock;

impl StageClock for NoClock {
    #[inline(always)]
    fn lap(&mut self, _: Stage) {}
}

/// What the last step found, beyond `q̈`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The resolve's regulariser and clipping.
    pub resolve: ResolveReport,
    /// Smallest sphere ↔ obstacle signed distance among pairs within the leaf radius (∞ if
    /// none); self-collision pairs excluded.
    pub min_clearance: f64,
    /// Smallest self-collision sphere distance within the leaf radius (∞ if none).
    pub min_self_clearance: f64,
    /// Number of active (within radius) sphere ↔ obstacle pairs.
    pub active_pairs: usize,
}
