//! Reachability of grasp poses: inverse kinematics on the robot model's own Jacobian
//! ([`spin_model::ik`]), asking for the part of the pose the arm can set
//! ([`IkTask::for_link`]: the whole pose with six joints or more, position and approach axis
//! with five, a planar robot's x, y and heading).

use spin_model::ik::{self, IkOptions, IkTask};
use spin_model::sample::SplitMix64;
use spin_model::spatial::Se3;
use spin_model::Robot;

/// The outcome of an IK search for one pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    /// A joint configuration that reaches the pose, in the robot's dof order (dofs that do
    /// not move the tool keep their seed value).
    pub q: Option<Vec<f64>>,
    /// Number of IK starts tried.
    pub attempts: usize,
}

/// IK for a robot's tool link: from a seed, then random starts within the joint limits.
#[derive(Clone, Debug)]
pub struct ReachSolver {
    task: IkTask,
    options: IkOptions,
}

impl ReachSolver {
    /// The solver for link `tcp` of `robot`, to [`IkOptions::default`]'s 1 mm and 5 mrad.
    pub fn new(robot: &Robot, tcp: usize) -> Self {
        ReachSolver {
            task: IkTask::for_link(robot, tcp),
            options: IkOptions::default(),
        }
    }

    /// Tries to reach `target` (base frame) from `seed` and then from `restarts` random
    /// configurations drawn with `rng`.
    pub fn reach(
        &self,
        target: &Se3,
        seed: &[f64],
        restarts: usize,
        rng: &mut SplitMix64,
        robot: &Robot,
    ) -> Reach {
        let (q, attempts) = ik::solve_with_restarts(
            robot,
            &self.task,
            target,
            seed,
            restarts,
            rng,
            &self.options,
        );
        Reach { q, attempts }
    }
}
