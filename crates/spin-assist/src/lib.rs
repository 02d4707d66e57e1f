//! # spin-assist
//!
//! The probabilistic half of SPIN: the [`belief`] filter over "the operator wants control"
//! and the grasp goals (entropic mirror descent with an optional KL bound), and the seven
//! arbitration [`methods`] that turn the belief into leaf weights for the motion policy.
//!
//! Not yet here (see the issue tracker): the per-goal likelihoods (myopic and geodesic) and the
//! `Controller` that runs one control step from an observation.

pub mod belief;
pub mod methods;
pub mod params;

pub use belief::{Belief, BeliefParams, StepSize};
pub use methods::{leaf_weights, ArbitrationParams, FixedTargets, Method};
pub use params::AssistParams;
