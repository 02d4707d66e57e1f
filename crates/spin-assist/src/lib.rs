//! # spin-assist
//!
//! The probabilistic half of SPIN: the [`belief`] filter over "the operator wants control"
//! and the grasp goals (entropic mirror descent with an optional KL bound), and the seven
//! arbitration [`methods`] that turn the belief into leaf weights for the motion policy.
//!
//! The [`Controller`] runs one control step from an observation: belief update at the input
//! rate with the *myopic* [`likelihood`] (each goal's predicted tool motion from a resolve
//! with its attractor), arbitration, and the policy's resolve. Not yet here: the geodesic
//! likelihood and the Javdani-style baseline.

pub mod belief;
mod controller;
pub mod geodesic;
pub mod likelihood;
pub mod methods;
pub mod params;

pub use belief::{Belief, BeliefParams, StepSize};
pub use controller::{Controller, Observation};
pub use methods::{leaf_weights, ArbitrationParams, FixedTargets, Method};
pub use params::{AssistParams, Likelihood};
