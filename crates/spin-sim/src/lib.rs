//! # spin-sim
//!
//! Simulation for SPIN. So far the `kinematic` backend ([`KinematicSim`]): the commanded
//! joint acceleration integrated semi-implicitly at 1 kHz, used to test the motion policies
//! in closed loop, and the episode [`metrics`] (smoothness, alignment, effort).

mod kinematic;
pub mod metrics;

pub use kinematic::KinematicSim;
