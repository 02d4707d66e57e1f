//! Drift rejection: a device at rest that keeps reporting a small constant deflection is
//! re-zeroed.
//!
//! A SpaceMouse cap that does not spring all the way back, or a sensor offset after a change
//! of temperature, reports a few counts on some axis with nobody touching it, and a velocity
//! device turns that into a creeping arm. A hand never holds the cap still to the count for
//! long: its tremor moves the counts by several per report. So a deflection that stays within
//! [`DriftParams::tolerance`] counts of the value it settled at for [`DriftParams::settle`]
//! seconds, and is small on every axis (at most [`DriftParams::max_offset`] counts), is taken
//! as the device's zero and subtracted from then on — the "rezero at rest" of 3Dconnexion's
//! driver, where spacenavd's static deadzone would only hide it. A deflection larger than
//! `max_offset` held dead still (a cap pressed against its stop) is never taken as zero: it
//! is input. All-zero counts (the device's own rest, or a motion older than
//! [`crate::device::MOTION_TIMEOUT`]) clear the offset.
//!
//! ```
//! use spin_io::drift::{DriftParams, DriftRejector};
//! let mut d = DriftRejector::new(DriftParams::default());
//! // Nobody touches the cap, and it reports 4 counts on x, 60 times a second.
//! let mut out = [0i16; 6];
//! for k in 0..=90 {
//!     out = d.apply(k as f64 / 60.0, [4, 0, 0, 0, 0, 0]);
//! }
//! assert_eq!(out, [0; 6]); // re-zeroed after a second at rest
//! ```

/// When a resting deflection counts as drift.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriftParams {
    /// How long (s) the counts must stay within `tolerance` of where they settled.
    pub settle: f64,
    /// The counts' wander still "at rest" (counts, per axis).
    pub tolerance: i16,
    /// The largest offset taken as drift (counts, per axis): 35, a tenth of a SpaceMouse's
    /// full scale of 350.
    pub max_offset: i16,
}

impl Default for DriftParams {
    /// One second within one count, at most 35 counts.
    fn default() -> Self {
        DriftParams {
            settle: 1.0,
            tolerance: 1,
            max_offset: 35,
        }
    }
}

/// The drift rejector of one device (module docs).
#[derive(Clone, Debug)]
pub struct DriftRejector {
    params: DriftParams,
    /// The device's zero, subtracted from its counts.
    offset: [i16; 6],
    /// Where and since when the counts have stayed within the tolerance.
    settled: Option<(f64, [i16; 6])>,
    /// How many times the device was re-zeroed.
    rezeroed: usize,
}

impl DriftRejector {
    /// A rejector with no offset yet.
    pub fn new(params: DriftParams) -> DriftRejector {
        DriftRejector {
            params,
            offset: [0; 6],
            settled: None,
            rezeroed: 0,
        }
    }

    /// The counts of an update at time `t` (s) with the device's zero subtracted; re-zeroes
    /// first when they have rested long enough (module docs).
    pub fn apply(&mut self, t: f64, counts: [i16; 6]) -> [i16; 6] {
        if counts == [0; 6] {
            self.offset = [0; 6];
            self.settled = None;
            return counts;
        }
        let p = self.params;
        let near = |a: &[i16; 6], b: &[i16; 6]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (i32::from(*x) - i32::from(*y)).abs() <= i32::from(p.tolerance))
        };
        match self.settled {
            Some((since, at)) if near(&at, &counts) => {
                let small = counts
                    .iter()
                    .all(|c| c.unsigned_abs() <= p.max_offset.unsigned_abs());
                if small && t - since >= p.settle && !near(&counts, &self.offset) {
                    self.offset = counts;
                    self.rezeroed += 1;
                }
            }
            _ => self.settled = Some((t, counts)),
        }
        let mut out = [0; 6];
        for (o, (c, z)) in out.iter_mut().zip(counts.iter().zip(&self.offset)) {
            *o = crate::device::clamp_count(i32::from(*c) - i32::from(*z));
        }
        out
    }

    /// The device's zero now (counts).
    pub fn offset(&self) -> [i16; 6] {
        self.offset
    }

    /// How many times the device has been re-zeroed.
    pub fn rezeroed(&self) -> usize {
        self.rezeroed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feeds `counts(k)` at 60 Hz for `seconds`; the last output.
    fn run(
        d: &mut DriftRejector,
        from: f64,
        seconds: f64,
        counts: impl Fn(usize) -> [i16; 6],
    ) -> [i16; 6] {
        let mut out = [0; 6];
        let n = (seconds * 60.0).round() as usize;
        for k in 0..=n {
            out = d.apply(from + k as f64 / 60.0, counts(k));
        }
        out
    }

    #[test]
    fn a_resting_offset_is_rezeroed_after_the_settle_time_and_input_then_passes_relative_to_it() {
        let mut d = DriftRejector::new(DriftParams::default());
        // 0.9 s of a constant 4 counts (with a one-count wobble): not yet.
        let wobble = |k: usize| [4 + (k % 2) as i16, 0, -3, 0, 0, 0];
        assert_ne!(run(&mut d, 0.0, 0.9, wobble), [0, 0, 0, 0, 0, 0]);
        assert_eq!(d.rezeroed(), 0);
        // Past a second: the device's zero is where it rested, and its output is ~0.
        let out = run(&mut d, 0.9 + 1.0 / 60.0, 0.2, wobble);
        assert!(out.iter().all(|c| c.abs() <= 1), "{out:?}");
        assert_eq!(d.rezeroed(), 1);
        // A push on y passes, less the offset on the other axes.
        let out = d.apply(2.0, [4, 200, -3, 0, 0, 0]);
        assert_eq!(out[1], 200);
        assert!(out[0].abs() <= 1 && out[2] == 0, "{out:?}");
        // Back to the true zero: no reverse drift, and the offset is gone.
        assert_eq!(d.apply(2.1, [0; 6]), [0; 6]);
        assert_eq!(d.offset(), [0; 6]);
    }

    #[test]
    fn a_hand_is_never_rezeroed_tremor_or_a_pressed_stop() {
        let mut d = DriftRejector::new(DriftParams::default());
        // A hand holding a small deflection: tremor of ±3 counts, 5 s.
        let tremor = |k: usize| [20 + [0, 3, -2, 1, -3, 2][k % 6], 0, 0, 0, 0, 0];
        run(&mut d, 0.0, 5.0, tremor);
        assert_eq!(d.rezeroed(), 0);
        // The cap pressed dead still at 300 counts for 5 s: input, not drift.
        let out = run(&mut d, 5.0, 5.0, |_| [0, 0, 300, 0, 0, 0]);
        assert_eq!((out[2], d.rezeroed()), (300, 0));
    }
}
