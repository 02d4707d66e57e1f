//! What one control step is told besides the joint state: the operator's [`ActionSpace`],
//! the arbitration's [`LeafWeights`] (each the exponent of its leaves' Gibbs factor in the
//! product of experts, see [`crate::rmp`]) and the rest of the [`StepInput`].

use nalgebra::{Vector3, Vector6};
use strum::{EnumString, IntoStaticStr, VariantArray, VariantNames};

/// What the operator commands.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, VariantArray,
)]
#[strum(serialize_all = "lowercase", ascii_case_insensitive)]
pub enum ActionSpace {
    /// Linear velocity only; the tool's orientation is held (the arm's counterpart of R²).
    Translation,
    /// The full twist (the arm's counterpart of SE(2)).
    Se3,
}

impl ActionSpace {
    /// Both, in the order help texts list them.
    pub const ALL: &'static [ActionSpace] = <ActionSpace as strum::VariantArray>::VARIANTS;

    /// The name files and command lines use: `translation` or `se3`.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// By name ([`spin_model::names::parse`]); the error lists the valid names.
    pub fn parse(name: &str) -> Result<ActionSpace, spin_model::names::UnknownName> {
        spin_model::names::parse(name)
    }
}

impl spin_model::names::Named for ActionSpace {
    const WHAT: &'static str = "action space";
}

/// Leaf weights chosen by the arbitration (geometry leaves always weigh 1).
#[derive(Clone, Debug, PartialEq)]
pub struct LeafWeights {
    /// Weight of the operator's twist-tracking leaf.
    pub operator: f64,
    /// Weight of each goal's attractor (position and orientation), one per scene target.
    pub goals: Vec<f64>,
}

impl LeafWeights {
    /// Operator only (pure teleoperation).
    pub fn operator_only(targets: usize) -> Self {
        LeafWeights {
            operator: 1.0,
            goals: vec![0.0; targets],
        }
    }

    /// One goal's attractor only (full autonomy towards it).
    pub fn goal_only(targets: usize, goal: usize) -> Self {
        let mut goals = vec![0.0; targets];
        goals[goal] = 1.0;
        LeafWeights {
            operator: 0.0,
            goals,
        }
    }
}

/// The inputs of one control step besides the joint state.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// Time since the previous step (s): the operator's reference pose advances by it, and it
    /// is taken as the period the step's `q̈` is held for, which the joint speed limits clamp
    /// over (none is clamped without one, `dt` not > 0).
    pub dt: f64,
    /// Operator twist `[v; ω]` in the base frame; `None` when there is no input.
    pub operator_twist: Option<Vector6<f64>>,
    /// What the operator commands.
    pub action_space: ActionSpace,
    /// Leaf weights.
    pub weights: &'a LeafWeights,
    /// The grasp target whose object the gripper may approach.
    pub active_target: Option<usize>,
    /// The grasp command: the hand's fingers closing (else opening).
    pub grasp: bool,
    /// Where each goal's position attractor pulls, one point per target (base frame): a
    /// guide's look-ahead point on the way to the grasp (see `spin_assist::geodesic`); `None`
    /// pulls straight at each target's grasp point (the paper's attractor).
    pub goal_points: Option<&'a [Vector3<f64>]>,
}
