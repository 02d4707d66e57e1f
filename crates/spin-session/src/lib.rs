//! # spin-session
//!
//! One session of SPIN, whoever starts it — `demo`, `teleop`, `replay`, `eval` or Python:
//! the [`episode`] (its stages: poll the input, control, advance the backend, record, judge),
//! the input sources ([`input`]: logs and the watchdog every session runs behind; synthetic
//! [`operators`] with their own [`route`] planning), what an episode measures
//! ([`metrics`]), and [`replay`] of input logs with its bit-for-bit verification. A
//! [`SessionSpec`] is the one description they are all built from.

#![warn(missing_docs)]

pub mod episode;
pub mod input;
pub mod judge;
pub mod metrics;
pub mod operators;
pub mod outcome;
pub mod profiles;
pub mod replay;
pub mod route;
pub mod spec;

pub use spec::{Input, Params, SessionError, SessionSpec, Synthetic};
