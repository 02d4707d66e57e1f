//! # spin-io
//!
//! Operator input for SPIN, independent of the robot: SpaceMouse [`hid`] reports (and the live
//! device with the `hid` feature), the [`spacenavd`] daemon's socket, both read under the
//! [`device`] stream rules (only motion carries motion, clamped counts, newest wins), a resting
//! device's offset re-zeroed ([`drift`]), [`keyboard`] teleoperation
//! in the terminal, the device-to-twist [`mapping`] with its presets and optional [`smoothing`], and input [`log`]s in CSV
//! and JSON Lines.
//!
//! ```
//! use spin_io::{hid, mapping::Mapping};
//! // A SpaceNavigator's translation report: the cap pushed away from the user (y = −175).
//! let report = hid::parse_report(&[0x01, 0, 0, 0x51, 0xff, 0, 0]).unwrap();
//! let mut state = hid::DeviceState::default();
//! state.apply(report);
//! let twist = Mapping::default().twist(&state.axes(hid::FULL_SCALE_COUNTS), &nalgebra::Matrix3::identity());
//! assert!(twist[0] > 0.0); // forward, in the robot base frame
//! ```

#![warn(missing_docs)]

pub mod device;
pub mod drift;
pub mod hid;
pub mod keyboard;
pub mod log;
pub mod mapping;
pub mod smoothing;
pub mod spacenavd;
