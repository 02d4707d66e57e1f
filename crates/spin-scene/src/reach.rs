//! Reachability of grasp targets with `k`'s Jacobian IK (k is on nalgebra 0.30: every
//! conversion to and from it is in this module).

use k::InverseKinematicsSolver;
use spin_model::spatial::Se3;
use std::path::Path;

/// The outcome of an IK search for one pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    /// A joint configuration of the serial chain to the tool that reaches the pose, in the
    /// robot's dof order (dofs off that chain keep their seed value).
    pub q: Option<Vec<f64>>,
    /// Number of IK starts tried.
    pub attempts: usize,
}

/// IK for the tool link `tcp` of the URDF at `urdf`: from the seed, then random starts in the
/// joint limits; `ik_position_only` drops the orientation (planar robots with fewer than 6 dof
/// constrain only x, y and yaw).
pub struct ReachSolver {
    chain: k::Chain<f64>,
    arm: k::SerialChain<f64>,
    dof_names: Vec<String>,
    constraints: k::Constraints,
}

fn to_k(x: &Se3) -> k::Isometry3<f64> {
    let r = &x.rot;
    let m = k::nalgebra::Matrix3::new(
        r[(0, 0)],
        r[(0, 1)],
        r[(0, 2)],
        r[(1, 0)],
        r[(1, 1)],
        r[(1, 2)],
        r[(2, 0)],
        r[(2, 1)],
        r[(2, 2)],
    );
    // `from_matrix` is an iterative fit started at the identity, which a half turn defeats
    // (a tool pointing down came out pointing up); `m` is a rotation already, so convert it
    // exactly.
    let rot = k::nalgebra::UnitQuaternion::from_rotation_matrix(
        &k::nalgebra::Rotation3::from_matrix_unchecked(m),
    );
    k::Isometry3::from_parts(k::Translation3::new(x.trans.x, x.trans.y, x.trans.z), rot)
}

impl ReachSolver {
    /// Builds the chain from the URDF file (the same file the `Robot` came from).
    pub fn new(urdf: &Path, tcp: &str, dof_names: Vec<String>) -> Result<Self, String> {
        let text = spin_model::files::read_text(urdf, spin_model::files::TEXT_LIMIT, "URDF")
            .map_err(|e| format!("{}: {e}", urdf.display()))?;
        let robot = urdf_rs::read_from_string(&text).map_err(|e| e.to_string())?;
        let chain = k::Chain::<f64>::from(&robot);
        let end = chain
            .find_link(tcp)
            .ok_or_else(|| format!("k found no link '{tcp}'"))?;
        let arm = k::SerialChain::from_end(end);
        let movable = arm.dof();
        let mut constraints = k::Constraints::default();
        if movable < 6 {
            // A planar robot: x, y and, with a yaw joint, the heading.
            constraints.position_z = false;
            constraints.rotation_x = false;
            constraints.rotation_y = false;
            constraints.rotation_z = movable >= 3;
        }
        Ok(ReachSolver {
            chain,
            arm,
            dof_names,
            constraints,
        })
    }

    /// Tries to reach `target` (base frame) from `seed` and then from `restarts` random
    /// configurations drawn with `rng`.
    pub fn reach(
        &self,
        target: &Se3,
        seed: &[f64],
        restarts: usize,
        rng: &mut spin_model::sample::SplitMix64,
        robot: &spin_model::Robot,
    ) -> Reach {
        let solver = k::JacobianIkSolver::new(1e-3, 5e-3, 0.5, 200);
        let goal = to_k(target);
        for attempt in 0..=restarts {
            let start = if attempt == 0 {
                seed.to_vec()
            } else {
                spin_model::sample::random_configuration(robot, rng)
            };
            for (name, q) in self.dof_names.iter().zip(&start) {
                if let Some(node) = self.chain.find(name) {
                    node.set_joint_position_clamped(*q);
                }
            }
            self.chain.update_transforms();
            if solver
                .solve_with_constraints(&self.arm, &goal, &self.constraints)
                .is_ok()
            {
                let mut q = start.clone();
                for (i, name) in self.dof_names.iter().enumerate() {
                    if let Some(node) = self.chain.find(name) {
                        if let Some(p) = node.joint_position() {
                            q[i] = p;
                        }
                    }
                }
                return Reach {
                    q: Some(q),
                    attempts: attempt + 1,
                };
            }
        }
        Reach {
            q: None,
            attempts: restarts + 1,
        }
    }
}
