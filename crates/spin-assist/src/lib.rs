//! # spin-assist
//!
//! The probabilistic half of SPIN: the [`belief`] filter over "the operator wants control"
//! and the grasp goals (entropic mirror descent with an optional KL bound), and the seven
//! arbitration [`methods`] that turn the belief into leaf weights for the motion policy.
//!
//! The [`Controller`] runs one control step from an observation: the state evaluated once
//! (kinematics, distances, geometry leaves), the goal attractors' way points from the
//! [`geodesic`] field, the belief update at the input rate ([`likelihood`]: each goal's
//! predicted tool velocity against the operator's twist, and the tracking deficit as the
//! evidence that the operator wants control), arbitration, and the policy's resolve.

pub mod belief;
mod controller;
pub mod geodesic;
pub mod likelihood;
pub mod methods;
pub mod params;

pub use belief::{Belief, BeliefParams, StepSize};
pub use controller::{Controller, Observation};
pub use methods::{leaf_weights, ArbitrationParams, FixedTargets, Method};
pub use params::{AssistParams, Attractor, GuidanceParams, Likelihood};
