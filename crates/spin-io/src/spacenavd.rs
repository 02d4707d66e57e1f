//! Reading a SpaceMouse through **spacenavd**, the Linux daemon many users run (it holds the
//! device, so hidraw cannot open it while it runs).
//!
//! Protocol (libspnav's original "v0" protocol, which spacenavd speaks to every client that
//! does not ask for another): connect to the UNIX stream socket [`SOCKET`]; the daemon sends
//! each event as eight native-endian `int32`: `[type, …]` with type 0 = motion
//! (`x, y, z, rx, ry, rz, period_ms`), 1 = button press, 2 = button release (`button`).
//!
//! spacenavd reports axes in its own frame, which with its default configuration (axis map
//! `{0, 2, 1, 3, 5, 4}`, inversion `{0, 1, 1, 0, 1, 1}`) is the HID frame with y and z swapped
//! and negated; [`to_hid_frame`] undoes that, so the mapping presets apply unchanged. A user
//! who changed spacenavd's axis configuration gets their own mapping on top.

use crate::device::{clamp_count, DeviceInput, Update, COUNT_RANGE, DRAIN_LIMIT};
use std::io::Read;
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::Duration;

/// Where spacenavd listens.
pub const SOCKET: &str = "/var/run/spnav.sock";

/// The longest motion period spacenavd reports (ms) that is taken as well-formed.
pub const MAX_PERIOD_MS: i32 = 60_000;

/// One spacenavd event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// Axes in spacenavd's frame, and the time since the previous motion event (ms).
    Motion {
        /// `x, y, z, rx, ry, rz`.
        axes: [i32; 6],
        /// ms.
        period: i32,
    },
    /// A button went down (`true`) or up.
    Button {
        /// Button number.
        button: u32,
        /// Pressed.
        pressed: bool,
    },
}

/// Parses one 32-byte event. A type other than motion (0), press (1) or release (2), a button
/// number outside 0–31, an axis beyond ±[`COUNT_RANGE`] or a period outside
/// 0–[`MAX_PERIOD_MS`] is an error saying which: the v0 protocol has no framing, so such an
/// event means the stream is out of step (random bytes hit one of these at once; a stream
/// shifted by a whole field within a few events).
pub fn parse_event(bytes: &[u8; 32]) -> Result<Event, String> {
    let v: [i32; 8] = std::array::from_fn(|k| {
        i32::from_ne_bytes([
            bytes[4 * k],
            bytes[4 * k + 1],
            bytes[4 * k + 2],
            bytes[4 * k + 3],
        ])
    });
    match v[0] {
        0 => {
            let axes = [v[1], v[2], v[3], v[4], v[5], v[6]];
            if let Some(a) = axes
                .iter()
                .find(|a| a.unsigned_abs() > COUNT_RANGE.unsigned_abs())
            {
                return Err(format!("a motion event with an axis of {a} counts"));
            }
            if !(0..=MAX_PERIOD_MS).contains(&v[7]) {
                return Err(format!("a motion event with a period of {} ms", v[7]));
            }
            Ok(Event::Motion { axes, period: v[7] })
        }
        1 | 2 => match u32::try_from(v[1]).ok().filter(|b| *b < 32) {
            Some(button) => Ok(Event::Button {
                button,
                pressed: v[0] == 1,
            }),
            None => Err(format!("a button event for button {}", v[1])),
        },
        other => Err(format!("an event of unknown type {other}")),
    }
}

/// spacenavd's default frame → the HID frame: `(x, −z, −y, rx, −rz, −ry)`.
pub fn spnav_to_hid<T: Copy + std::ops::Neg<Output = T>>(a: [T; 6]) -> [T; 6] {
    [a[0], -a[2], -a[1], a[3], -a[5], -a[4]]
}

/// spacenavd's counts in the HID frame ([`spnav_to_hid`]), each clamped to ±[`COUNT_RANGE`]
/// first (so a negated `−2³¹` cannot wrap).
pub fn to_hid_frame(a: [i32; 6]) -> [i16; 6] {
    spnav_to_hid(a.map(clamp_count))
}

/// Applies an event at time `now` (s) to the device input.
pub fn apply(input: &mut DeviceInput, now: f64, event: Event) {
    match event {
        Event::Motion { axes, .. } => input.motion(now, to_hid_frame(axes)),
        Event::Button { button, pressed } => {
            let held = input.buttons_held();
            input.buttons(if pressed {
                held | 1 << button
            } else {
                held & !(1 << button)
            });
        }
    }
}

/// A connection to spacenavd, read under the device stream rules ([`crate::device`]).
pub struct Spacenavd {
    stream: UnixStream,
    input: DeviceInput,
    pending: Vec<u8>,
    /// Bytes of the stream consumed so far (for messages).
    offset: u64,
    /// The daemon closed the connection (what it sent before is still applied).
    closed: bool,
}

const CLOSED: &str = "spacenavd closed the connection";

impl Spacenavd {
    /// Connects to the daemon's socket at `path`; the error says whether it is running.
    pub fn connect(path: &Path) -> Result<Spacenavd, String> {
        let stream = UnixStream::connect(path).map_err(|e| {
            format!(
                "spacenavd: cannot connect to {} ({e}); is the daemon running? (systemctl status spacenavd)",
                path.display()
            )
        })?;
        Ok(Spacenavd {
            stream,
            input: DeviceInput::default(),
            pending: Vec::with_capacity(4096),
            offset: 0,
            closed: false,
        })
    }

    /// Waits up to `timeout` for the first bytes, then drains what is queued (up to
    /// [`DRAIN_LIMIT`] bytes) and applies every whole event at time `now` (s): one
    /// [`Update`] if any event arrived, `None` if none. `Err` — after which the connection is
    /// of no further use — when the daemon closed it (once what it sent before is applied) or
    /// sent an event that is not well-formed (the stream is out of step).
    pub fn poll(&mut self, now: f64, timeout: Duration) -> Result<Option<Update>, String> {
        if self.closed {
            return Err(CLOSED.into());
        }
        let io = |e: std::io::Error| format!("spacenavd: {e}");
        if !timeout.is_zero() {
            self.stream.set_nonblocking(false).map_err(io)?;
            self.stream.set_read_timeout(Some(timeout)).map_err(io)?;
            self.read_some()?;
        }
        self.stream.set_nonblocking(true).map_err(io)?;
        let mut drained = 0;
        while drained < DRAIN_LIMIT {
            match self.read_some()? {
                0 => break,
                n => drained += n,
            }
        }
        let whole = self.pending.len() / 32 * 32;
        for (k, chunk) in self.pending[..whole].chunks_exact(32).enumerate() {
            let event: &[u8; 32] = chunk.try_into().expect("32-byte chunk");
            let event = parse_event(event).map_err(|why| {
                format!(
                    "spacenavd sent {why} at byte {} of the stream: it is out of step or not                      spacenavd; disconnected",
                    self.offset + 32 * k as u64
                )
            })?;
            apply(&mut self.input, now, event);
        }
        self.pending.drain(..whole);
        self.offset += whole as u64;
        match self.input.take(now) {
            None if self.closed => Err(CLOSED.into()),
            update => Ok(update),
        }
    }

    /// One read into the pending bytes: how many arrived (0: none queued, or the end).
    fn read_some(&mut self) -> Result<usize, String> {
        if self.closed {
            return Ok(0);
        }
        let mut buf = [0u8; 4096];
        match self.stream.read(&mut buf) {
            Ok(0) => {
                self.closed = true;
                Ok(0)
            }
            Ok(n) => {
                self.pending.extend_from_slice(&buf[..n]);
                Ok(n)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(0)
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(0),
            Err(e) => Err(format!("spacenavd: {e}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::os::unix::net::UnixListener;

    fn event(v: [i32; 8]) -> [u8; 32] {
        let mut b = [0u8; 32];
        for (k, x) in v.iter().enumerate() {
            b[4 * k..4 * k + 4].copy_from_slice(&x.to_ne_bytes());
        }
        b
    }

    fn motion(x: i32) -> [u8; 32] {
        event([0, x, 0, 0, 0, 0, 0, 16])
    }

    /// A fake spacenavd on a socket in a fresh folder: runs `serve` on the accepted
    /// connection in a thread; returns the client and the thread.
    fn daemon(
        tag: &str,
        serve: impl FnOnce(std::os::unix::net::UnixStream) + Send + 'static,
    ) -> (Spacenavd, std::thread::JoinHandle<()>, std::path::PathBuf) {
        let dir = std::env::temp_dir().join(format!("spin-spnav-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("spnav.sock");
        let listener = UnixListener::bind(&path).unwrap();
        let server = std::thread::spawn(move || serve(listener.accept().unwrap().0));
        (Spacenavd::connect(&path).unwrap(), server, dir)
    }

    /// Polls (10 ms timeout each) until `f` says stop or 200 polls; the last result.
    fn poll_until(
        d: &mut Spacenavd,
        now: f64,
        mut f: impl FnMut(&Result<Option<Update>, String>) -> bool,
    ) -> Result<Option<Update>, String> {
        let mut last = Ok(None);
        for _ in 0..200 {
            last = d.poll(now, Duration::from_millis(10));
            if f(&last) {
                break;
            }
        }
        last
    }

    proptest::proptest! {
        /// Any 32 bytes: an event, or an error that says what is wrong; never a panic, and a
        /// motion is always within the device's range.
        #[test]
        fn any_32_bytes_parse_or_say_why(bytes in proptest::array::uniform32(proptest::num::u8::ANY)) {
            match parse_event(&bytes) {
                Ok(Event::Motion { axes, .. }) => {
                    proptest::prop_assert!(axes.iter().all(|a| a.unsigned_abs() <= 32767));
                }
                Ok(Event::Button { button, .. }) => proptest::prop_assert!(button < 32),
                Err(why) => proptest::prop_assert!(!why.is_empty()),
            }
        }
    }

    #[test]
    fn motion_and_buttons() {
        let m = parse_event(&event([0, 10, 20, 30, 1, 2, 3, 16])).unwrap();
        assert_eq!(
            m,
            Event::Motion {
                axes: [10, 20, 30, 1, 2, 3],
                period: 16
            }
        );
        let mut s = DeviceInput::default();
        apply(&mut s, 0.0, m);
        assert_eq!(s.take(0.0).unwrap().counts, [10, -30, -20, 1, -3, -2]);
        for e in [[1, 1, 0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0, 0]] {
            apply(&mut s, 0.0, parse_event(&event(e)).unwrap());
        }
        assert_eq!(s.buttons_held(), 3);
        apply(
            &mut s,
            0.0,
            parse_event(&event([2, 1, 0, 0, 0, 0, 0, 0])).unwrap(),
        );
        assert_eq!(s.buttons_held(), 1);
    }

    #[test]
    fn events_that_are_not_well_formed_are_errors_that_say_why() {
        let bad = |v| parse_event(&event(v)).unwrap_err();
        assert!(bad([7, 0, 0, 0, 0, 0, 0, 0]).contains("unknown type 7"));
        assert!(bad([1, 40, 0, 0, 0, 0, 0, 0]).contains("button 40"));
        assert!(bad([1, -1, 0, 0, 0, 0, 0, 0]).contains("button -1"));
        assert!(bad([0, 0, i32::MIN, 0, 0, 0, 0, 16]).contains("-2147483648 counts"));
        assert!(bad([0, 40_000, 0, 0, 0, 0, 0, 16]).contains("40000 counts"));
        assert!(bad([0, 0, 0, 0, 0, 0, 0, -5]).contains("period of -5 ms"));
        // The largest counts kept flip sign exactly in the change of frame.
        assert_eq!(
            to_hid_frame([0, i32::MIN, 0, 0, 0, 0]),
            [0, 0, 32767, 0, 0, 0]
        );
    }

    #[test]
    fn a_live_socket_delivers_events_split_across_reads() {
        let (mut d, server, dir) = daemon("split", |mut c| {
            let e = motion(350);
            c.write_all(&e[..20]).unwrap();
            c.flush().unwrap();
            std::thread::sleep(Duration::from_millis(20));
            c.write_all(&e[20..]).unwrap();
        });
        let got = poll_until(&mut d, 0.0, |r| matches!(r, Ok(Some(_))));
        assert_eq!(got.unwrap().unwrap().counts[0], 350);
        server.join().unwrap();
        // The daemon went away: an error, not a silent zero.
        assert!(poll_until(&mut d, 0.0, |r| r.is_err()).is_err());
        let path = dir.join("spnav.sock");
        let _ = std::fs::remove_dir_all(&dir);
        assert!(Spacenavd::connect(&path)
            .err()
            .is_some_and(|e| e.contains("is the daemon running")));
    }

    #[test]
    fn unknown_events_do_not_feed_the_motion_they_end_the_connection() {
        let (mut d, server, dir) = daemon("unknown", |mut c| {
            c.write_all(&motion(350)).unwrap();
            std::thread::sleep(Duration::from_millis(50));
            c.write_all(&event([9, 0, 0, 0, 0, 0, 0, 0])).unwrap();
            std::thread::sleep(Duration::from_millis(200));
        });
        assert!(poll_until(&mut d, 0.0, |r| matches!(r, Ok(Some(_)))).is_ok());
        let e = poll_until(&mut d, 0.05, |r| r.is_err()).unwrap_err();
        assert!(e.contains("unknown type 9") && e.contains("byte 32"), "{e}");
        server.join().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_lone_button_event_after_the_motion_went_stale_carries_no_axes() {
        let (mut d, server, dir) = daemon("button", |mut c| {
            c.write_all(&motion(350)).unwrap();
            std::thread::sleep(Duration::from_millis(100));
            c.write_all(&event([1, 0, 0, 0, 0, 0, 0, 0])).unwrap();
            std::thread::sleep(Duration::from_millis(200));
        });
        let first = poll_until(&mut d, 0.0, |r| matches!(r, Ok(Some(_))));
        assert_eq!(first.unwrap().unwrap().counts[0], 350);
        // The button arrives 0.15 s after the motion (by the caller's clock).
        let u = poll_until(&mut d, 0.15, |r| matches!(r, Ok(Some(_))))
            .unwrap()
            .unwrap();
        assert_eq!((u.counts, u.buttons, u.motion), ([0; 6], 1, false));
        server.join().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn random_bytes_are_caught_at_once() {
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let noise: Vec<u8> = (0..10_000)
            .map(|_| {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                rng as u8
            })
            .collect();
        let (mut d, server, dir) = daemon("noise", move |mut c| {
            c.write_all(&motion(350)).unwrap();
            c.write_all(&noise).unwrap();
            std::thread::sleep(Duration::from_millis(200));
        });
        let e = poll_until(&mut d, 0.0, |r| r.is_err()).unwrap_err();
        assert!(e.contains("out of step") && e.contains("byte 32"), "{e}");
        server.join().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn under_a_flood_one_poll_drains_the_queue_and_the_newest_motion_wins() {
        let (mut d, server, dir) = daemon("flood", |mut c| {
            let mut all = Vec::new();
            for k in 0..2000 {
                all.extend_from_slice(&motion(k % 300));
            }
            all.extend_from_slice(&motion(349));
            c.write_all(&all).unwrap();
            std::thread::sleep(Duration::from_millis(300));
        });
        // Everything was written before the first poll returns something whole.
        std::thread::sleep(Duration::from_millis(100));
        let u = d.poll(0.0, Duration::from_millis(10)).unwrap().unwrap();
        assert_eq!(u.counts[0], 349, "the newest of 2001 queued events");
        assert_eq!(d.poll(0.001, Duration::ZERO).unwrap(), None);
        server.join().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
