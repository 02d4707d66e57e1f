//! Input sources other than the synthetic operators: a recorded log played at its own timing
//! ([`LogInput`]), and the input [`Watchdog`] every live or replayed session runs behind.

use crate::episode::{InputSource, Trace};
use nalgebra::Vector6;
use spin_io::log::{InputLog, Sample};
use spin_io::mapping::Mapping;
use spin_model::spatial::Se3;

/// No sample for this long (s) → the watchdog zeroes the input: the devices' own bound on
/// a motion's life ([`spin_io::device::MOTION_TIMEOUT`]).
pub const WATCHDOG: f64 = spin_io::device::MOTION_TIMEOUT;

/// A log played at its own timing: each sample is delivered at the first control step at or
/// after its time (relative to the log's first sample). After the last sample the input holds
/// for `grace` seconds, then ends.
pub struct LogInput<'a> {
    samples: &'a [Sample],
    t0: f64,
    next: usize,
    grace: f64,
}

impl<'a> LogInput<'a> {
    /// Plays `log`, ending `grace` seconds after its last sample.
    pub fn new(log: &'a InputLog, grace: f64) -> LogInput<'a> {
        LogInput {
            samples: &log.samples,
            t0: log.samples.first().map_or(0.0, |s| s.t),
            next: 0,
            grace,
        }
    }
}

impl InputSource for LogInput<'_> {
    fn poll(&mut self, t: f64, _: &Se3, _: &Vector6<f64>, _: &Mapping) -> Option<Sample> {
        let mut due = None;
        while let Some(s) = self.samples.get(self.next) {
            if s.t - self.t0 > t + 1e-9 {
                break;
            }
            due = Some(Sample {
                t: s.t - self.t0,
                ..*s
            });
            self.next += 1;
        }
        due
    }

    fn ended(&self, t: f64) -> bool {
        self.next >= self.samples.len()
            && self
                .samples
                .last()
                .is_none_or(|s| t > s.t - self.t0 + self.grace)
    }
}

/// Passes samples through; when none has arrived for [`WATCHDOG`] seconds, delivers one zero
/// sample (buttons kept), so an unplugged device or a stalled reader stops the arm. The zero
/// sample is a sample like any other: a session log records it, and a replay reproduces it.
pub struct Watchdog<S> {
    /// The source watched.
    pub inner: S,
    last: Option<(f64, Sample)>,
    tripped: bool,
    /// How many times it fired.
    pub trips: usize,
}

impl<S: InputSource> Watchdog<S> {
    /// Watches `inner`.
    pub fn new(inner: S) -> Watchdog<S> {
        Watchdog {
            inner,
            last: None,
            tripped: false,
            trips: 0,
        }
    }

    /// Whether the input is zeroed now for want of samples.
    pub fn tripped(&self) -> bool {
        self.tripped
    }
}

impl<S: InputSource> InputSource for Watchdog<S> {
    fn poll(
        &mut self,
        t: f64,
        tool: &Se3,
        tool_twist: &Vector6<f64>,
        mapping: &Mapping,
    ) -> Option<Sample> {
        if let Some(s) = self.inner.poll(t, tool, tool_twist, mapping) {
            self.last = Some((t, s));
            self.tripped = false;
            return Some(s);
        }
        match self.last {
            Some((at, s)) if !self.tripped && t - at >= WATCHDOG - 1e-9 => {
                self.tripped = true;
                self.trips += 1;
                // Only a non-zero input needs stopping; the zero sample is delivered either way
                // so that the log shows when the watchdog fired.
                Some(Sample {
                    t,
                    axes: [0.0; 6],
                    buttons: s.buttons,
                })
            }
            _ => None,
        }
    }

    fn ended(&self, t: f64) -> bool {
        self.inner.ended(t)
    }
}

/// Whether a replay reproduced a recorded session.
#[derive(Clone, Debug, PartialEq)]
pub enum Verification {
    /// The log has no recorded state to compare with.
    NoState,
    /// Every recorded state (q and belief after each sample, and the twist and weights when
    /// recorded) equals the replay's, bit for bit.
    Identical {
        /// States compared.
        states: usize,
    },
    /// The first sample whose state differs.
    Differs {
        /// Sample index.
        index: usize,
        /// Its time (s, from the log's start).
        t: f64,
        /// What differs first there: `q`, `belief`, `twist`, `weights`, or `end` (the replay
        /// ended before the recording did).
        what: &'static str,
        /// Largest |Δq| there (rad or m).
        max_q_difference: f64,
        /// States compared up to there.
        compared: usize,
    },
}

/// Compares the replay's `trace` with the states recorded in `log`, sample by sample, as far
/// as the recording goes.
pub fn verify(log: &InputLog, trace: &Trace) -> Verification {
    if log.states.is_empty() {
        return Verification::NoState;
    }
    let n = log.states.len().min(trace.states.len());
    for k in 0..n {
        let (a, b) = (&log.states[k], &trace.states[k]);
        if let Some(what) = a.difference(b) {
            let max_q_difference = a.q.iter().zip(&b.q).map(|(x, y)| (x - y).abs()).fold(
                if a.q.len() == b.q.len() {
                    0.0
                } else {
                    f64::INFINITY
                },
                f64::max,
            );
            return Verification::Differs {
                index: k,
                t: log.samples[k].t - log.samples[0].t,
                what,
                max_q_difference,
                compared: k,
            };
        }
    }
    // A replay may run past the recording's end (the input holds, the watchdog fires): only a
    // replay that ends before the recording does differs.
    if trace.states.len() < log.states.len() {
        return Verification::Differs {
            index: n,
            t: log
                .samples
                .get(n)
                .map_or(f64::NAN, |s| s.t - log.samples[0].t),
            what: "end",
            max_q_difference: f64::INFINITY,
            compared: n,
        };
    }
    Verification::Identical { states: n }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(times: &[f64]) -> InputLog {
        InputLog {
            samples: times
                .iter()
                .map(|&t| Sample {
                    t,
                    axes: [0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
                    buttons: 1,
                })
                .collect(),
            ..InputLog::default()
        }
    }

    #[test]
    fn a_log_plays_at_its_own_timing_and_ends_after_the_grace() {
        let l = log(&[10.0, 10.0041, 10.0045, 10.3]);
        let mut input = LogInput::new(&l, 0.5);
        let (pose, twist, m) = (Se3::identity(), Vector6::zeros(), Mapping::default());
        let mut got = Vec::new();
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            if let Some(s) = input.poll(t, &pose, &twist, &m) {
                got.push((k, s.t));
            }
            if input.ended(t) {
                assert_eq!(k, 801, "0.5 s after the last sample (0.3 s)");
                break;
            }
        }
        // Two samples due in one step: the later is delivered; times are rebased.
        assert_eq!(got.len(), 3);
        assert_eq!(got[0], (0, 0.0));
        assert_eq!(got[1].0, 5);
        assert!((got[1].1 - 0.0045).abs() < 1e-12);
        assert_eq!(got[2].0, 300);
    }

    #[test]
    fn the_watchdog_zeroes_a_stalled_input_once() {
        let l = log(&[0.0, 0.05]);
        let mut w = Watchdog::new(LogInput::new(&l, 10.0));
        let (pose, twist, m) = (Se3::identity(), Vector6::zeros(), Mapping::default());
        let mut zero_at = Vec::new();
        for k in 0..500 {
            let t = k as f64 * 1e-3;
            if let Some(s) = w.poll(t, &pose, &twist, &m) {
                if s.axes == [0.0; 6] {
                    zero_at.push(k);
                    assert_eq!(s.buttons, 1);
                }
            }
        }
        assert_eq!(zero_at, vec![150], "0.1 s after the last sample, once");
        assert!(w.tripped());
        assert_eq!(w.trips, 1);
    }
}
