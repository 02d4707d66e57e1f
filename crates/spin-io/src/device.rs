//! The rules every live device stream follows before its input may drive the arm (HID and
//! spacenavd alike):
//!
//! 1. **Only a well-formed motion event carries and refreshes motion.** Button events carry
//!    no axes: an update made by buttons alone repeats the last motion only while it is
//!    younger than [`MOTION_TIMEOUT`], else it carries zero axes. So no stream of button,
//!    LED or unknown events keeps an old deflection alive, and the arm stops at most
//!    [`MOTION_TIMEOUT`] (plus one control period) after the last motion event.
//! 2. **Counts are clamped to the device's range** ([`COUNT_RANGE`]) as they arrive, before any
//!    change of frame or scaling: `−2³¹` cannot flip sign on the way.
//! 3. **The newest motion wins.** A poll drains everything queued (up to [`DRAIN_LIMIT`] bytes,
//!    so a flood cannot hold the control loop) and reports one update: the lag under a flood
//!    is one control period plus the operating system's buffering.
//!
//! [`DeviceInput`] keeps these rules; the device readers feed it events and take one
//! [`Update`] per poll.

use crate::hid::DeviceState;

/// How long a motion event stays valid (s): after this, with no newer motion event, the
/// axes are zero whatever else arrives. The input watchdog of a session uses the same bound.
pub const MOTION_TIMEOUT: f64 = 0.1;

/// The largest count magnitude kept (a SpaceMouse saturates near ±500 counts; spacenavd may
/// scale them up to its sensitivity, never past 16 bits).
pub const COUNT_RANGE: i32 = i16::MAX as i32;

/// The most bytes one poll reads from a device before it reports (a flood beyond is left for
/// the next poll).
pub const DRAIN_LIMIT: usize = 64 * 1024;

/// What one poll of a device brought.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Update {
    /// Counts `x, y, z, rx, ry, rz` (HID frame): the newest motion, or zero where the motion
    /// is older than [`MOTION_TIMEOUT`].
    pub counts: [i16; 6],
    /// Buttons held now.
    pub buttons: u32,
    /// Whether a motion event arrived in this poll.
    pub motion: bool,
}

/// A device's state under the stream rules (module docs).
#[derive(Clone, Debug, Default)]
pub struct DeviceInput {
    state: DeviceState,
    /// When the newest motion event arrived (s, the caller's clock).
    motion_at: Option<f64>,
    /// Whether anything arrived since the last [`DeviceInput::take`], and motion.
    arrived: bool,
    motion: bool,
}

impl DeviceInput {
    /// A motion event of all six axes.
    pub fn motion(&mut self, now: f64, counts: [i16; 6]) {
        self.state.counts = counts;
        self.saw_motion(now);
    }

    /// A motion event of three axes: translation (`first = 0`) or rotation (`first = 3`).
    pub fn motion3(&mut self, now: f64, first: usize, counts: [i16; 3]) {
        // Axes not in this event keep their value only while it is fresh.
        if !self.fresh(now) {
            self.state.counts = [0; 6];
        }
        self.state.counts[first..first + 3].copy_from_slice(&counts);
        self.saw_motion(now);
    }

    /// One HID report ([`crate::hid::parse_report`]).
    pub fn report(&mut self, now: f64, report: crate::hid::Report) {
        use crate::hid::Report;
        match report {
            Report::Translation(t) => self.motion3(now, 0, t),
            Report::Rotation(r) => self.motion3(now, 3, r),
            Report::Motion(m) => self.motion(now, m),
            Report::Buttons(b) => self.buttons(b),
        }
    }

    /// A button event: the buttons held now.
    pub fn buttons(&mut self, buttons: u32) {
        self.state.buttons = buttons;
        self.arrived = true;
    }

    /// The update of this poll, if anything arrived since the last; the motion in it is zero
    /// if older than [`MOTION_TIMEOUT`] at `now`.
    pub fn take(&mut self, now: f64) -> Option<Update> {
        if !std::mem::take(&mut self.arrived) {
            return None;
        }
        Some(Update {
            counts: if self.fresh(now) {
                self.state.counts
            } else {
                [0; 6]
            },
            buttons: self.state.buttons,
            motion: std::mem::take(&mut self.motion),
        })
    }

    /// The buttons held now.
    pub fn buttons_held(&self) -> u32 {
        self.state.buttons
    }

    fn saw_motion(&mut self, now: f64) {
        self.motion_at = Some(now);
        self.arrived = true;
        self.motion = true;
    }

    fn fresh(&self, now: f64) -> bool {
        self.motion_at
            .is_some_and(|at| now - at < MOTION_TIMEOUT - 1e-9)
    }
}

/// A count clamped to ±[`COUNT_RANGE`].
pub fn clamp_count(v: i32) -> i16 {
    v.clamp(-COUNT_RANGE, COUNT_RANGE) as i16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buttons_never_carry_an_old_motion_and_never_refresh_it() {
        let mut d = DeviceInput::default();
        assert_eq!(d.take(0.0), None);
        d.motion(0.0, [350, 0, 0, 0, 0, 0]);
        let u = d.take(0.001).unwrap();
        assert!(u.motion && u.counts[0] == 350);
        // A button 50 ms later: the motion is still fresh, and repeated, but not as motion.
        d.buttons(1);
        let u = d.take(0.05).unwrap();
        assert_eq!((u.counts[0], u.buttons, u.motion), (350, 1, false));
        // Buttons every 50 ms after: past MOTION_TIMEOUT from the motion, the axes are zero.
        d.buttons(0);
        let u = d.take(0.1).unwrap();
        assert_eq!((u.counts, u.motion), ([0; 6], false));
        d.buttons(1);
        assert_eq!(d.take(0.15).unwrap().counts, [0; 6]);
        // Nothing arrived: nothing to report.
        assert_eq!(d.take(0.2), None);
    }

    #[test]
    fn three_axis_events_keep_the_other_half_only_while_fresh() {
        let mut d = DeviceInput::default();
        d.motion3(0.0, 0, [100, 0, 0]);
        d.motion3(0.01, 3, [0, 0, 50]);
        assert_eq!(d.take(0.01).unwrap().counts, [100, 0, 0, 0, 0, 50]);
        d.motion3(0.5, 3, [0, 0, 60]);
        assert_eq!(d.take(0.5).unwrap().counts, [0, 0, 0, 0, 0, 60]);
    }

    #[test]
    fn counts_are_clamped_symmetrically_so_negation_cannot_overflow() {
        assert_eq!(clamp_count(i32::MIN), -32767);
        assert_eq!(clamp_count(i32::MAX), 32767);
        assert_eq!(-clamp_count(i32::MIN), 32767);
        assert_eq!(clamp_count(-350), -350);
    }
}
