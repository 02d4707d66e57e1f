//! # spin-rmp
//!
//! Riemannian Motion Policies for SPIN: leaf policies in their task spaces
//! ([`leaves`]), the pullback/resolve algebra ([`rmp`]), and the assembled [`Policy`] of a
//! robot in a scene, whose [`Policy::step`] turns the joint state, the operator's twist and
//! the leaf weights into one joint acceleration without allocating.
//!
//! ```
//! use spin_rmp::{Policy, PolicyData, RmpParams, StepInput, ActionSpace, LeafWeights};
//! let scene = spin_scene::Scene::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/shelf-toy.toml")))?;
//! let policy = Policy::new(&scene, RmpParams::default());
//! let mut data = PolicyData::new(&policy);
//! let weights = LeafWeights::goal_only(scene.targets.len(), 2);
//! let input = StepInput { dt: 1e-3, operator_twist: None, action_space: ActionSpace::Se3, weights: &weights, active_target: Some(2), grasp: false , goal_points: None};
//! let qdd = policy.step(&mut data, &scene.start, &vec![0.0; 9], &input);
//! assert!(qdd.iter().all(|a| a.is_finite()));
//! # Ok::<(), spin_scene::SceneError>(())
//! ```

#![warn(missing_docs)]

pub mod leaves;
pub mod maps;
pub mod params;
mod policy;
pub mod rmp;

pub use params::RmpParams;
pub use policy::{
    ActionSpace, LeafWeights, NoClock, Policy, PolicyData, Stage, StageClock, StepInput, StepReport,
};
pub use spin_model::Singularity;
