//! # spin-assist
//!
//! The probabilistic half of SPIN: the [`belief`] filter over "the operator wants control"
//! and the grasp goals (entropic mirror descent with an optional KL bound), the seven
//! arbitration [`methods`] of the paper that turn the belief into leaf weights for the motion
//! policy, and E-SPIN's explicit target selection as evidence ([`confirmation`]).
//!
//! The [`Controller`] runs one control step from an observation: the state evaluated once
//! (kinematics, distances, geometry leaves), the goal attractors' way points from the
//! [`geodesic`] field, the belief update at the input rate ([`likelihood`]: each goal's
//! predicted tool velocity against the operator's twist, and the tracking deficit as the
//! evidence that the operator wants control), arbitration, and the policy's resolve.
//!
//! ```
//! use nalgebra::Vector6;
//! use spin_assist::{AssistParams, Controller, Method, Observation};
//! use spin_rmp::{ActionSpace, RmpParams};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/shelf-toy.toml");
//! let scene = spin_scene::Scene::load(std::path::Path::new(path)).unwrap();
//! let mut c = Controller::new(
//!     &scene,
//!     Method::BSpin,
//!     ActionSpace::Translation,
//!     RmpParams::default(),
//!     AssistParams::default(),
//! );
//! c.reset(&scene.start);
//! let qd = vec![0.0; scene.start.len()];
//! // The operator pushes the tool forward at 6 cm/s (40 % of the device's range).
//! let twist = Vector6::new(0.06, 0.0, 0.0, 0.0, 0.0, 0.0);
//! let obs = Observation {
//!     t: 0.0,
//!     q: &scene.start,
//!     qd: &qd,
//!     operator_twist: Some(twist),
//!     deflection: 0.4,
//!     grasp: false,
//!     select: None, // or Some(Selection::Confirm): "that one" (E-SPIN)
//! };
//! let qdd = c.step(&obs).clone(); // one joint acceleration from the fused RMPs
//! assert_eq!(qdd.len(), scene.start.len());
//! assert!(qdd.iter().all(|a| a.is_finite()));
//! // The belief is a distribution over "the operator wants control" and the targets.
//! assert!((c.belief().iter().sum::<f64>() - 1.0).abs() < 1e-12);
//! ```

#![warn(missing_docs)]

pub mod belief;
pub mod confirmation;
mod controller;
pub mod geodesic;
pub mod likelihood;
pub mod methods;
pub mod params;

pub use belief::{Belief, BeliefParams, StepSize};
pub use confirmation::{ConfirmationParams, Selection};
pub use controller::{Controller, Observation};
pub use methods::{leaf_weights, ArbitrationParams, FixedTargets, Method};
pub use params::{AssistParams, Attractor, GuidanceParams, Likelihood};
