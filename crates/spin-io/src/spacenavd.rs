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

use crate::hid::DeviceState;
use std::io::Read;
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::Duration;

/// Where spacenavd listens.
pub const SOCKET: &str = "/var/run/spnav.sock";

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

/// Parses one 32-byte event; `None` for an unknown type or a button number out of range.
pub fn parse_event(bytes: &[u8; 32]) -> Option<Event> {
    let v: [i32; 8] = std::array::from_fn(|k| {
        i32::from_ne_bytes([
            bytes[4 * k],
            bytes[4 * k + 1],
            bytes[4 * k + 2],
            bytes[4 * k + 3],
        ])
    });
    match v[0] {
        0 => Some(Event::Motion {
            axes: [v[1], v[2], v[3], v[4], v[5], v[6]],
            period: v[7],
        }),
        1 | 2 => Some(Event::Button {
            button: u32::try_from(v[1]).ok().filter(|b| *b < 32)?,
            pressed: v[0] == 1,
        }),
        _ => None,
    }
}

/// spacenavd's default frame → the HID frame: `(x, −z, −y, rx, −rz, −ry)`.
pub fn to_hid_frame(a: [i32; 6]) -> [i16; 6] {
    let c = |v: i32| v.clamp(i16::MIN as i32, i16::MAX as i32) as i16;
    [c(a[0]), c(-a[2]), c(-a[1]), c(a[3]), c(-a[5]), c(-a[4])]
}

/// Applies an event to the device state.
pub fn apply(state: &mut DeviceState, event: Event) {
    match event {
        Event::Motion { axes, .. } => state.counts = to_hid_frame(axes),
        Event::Button { button, pressed } => {
            if pressed {
                state.buttons |= 1 << button;
            } else {
                state.buttons &= !(1 << button);
            }
        }
    }
}

/// A connection to spacenavd.
pub struct Spacenavd {
    stream: UnixStream,
    state: DeviceState,
    pending: Vec<u8>,
}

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
            state: DeviceState::default(),
            pending: Vec::with_capacity(64),
        })
    }

    /// Waits up to `timeout` for events and applies all that arrived: the state if any event
    /// did, `None` if none; `Err` when the daemon closed the connection.
    pub fn poll(&mut self, timeout: Duration) -> Result<Option<DeviceState>, String> {
        let set = if timeout.is_zero() {
            self.stream.set_nonblocking(true)
        } else {
            self.stream
                .set_nonblocking(false)
                .and_then(|()| self.stream.set_read_timeout(Some(timeout)))
        };
        set.map_err(|e| format!("spacenavd: {e}"))?;
        let mut buf = [0u8; 256];
        match self.stream.read(&mut buf) {
            Ok(0) => return Err("spacenavd closed the connection".into()),
            Ok(n) => self.pending.extend_from_slice(&buf[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => return Err(format!("spacenavd: {e}")),
        }
        let whole = self.pending.len() / 32 * 32;
        let arrived = whole > 0;
        for chunk in self.pending[..whole].chunks_exact(32) {
            let event: &[u8; 32] = chunk.try_into().expect("32-byte chunk");
            if let Some(e) = parse_event(event) {
                apply(&mut self.state, e);
            }
        }
        self.pending.drain(..whole);
        Ok(arrived.then_some(self.state))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(v: [i32; 8]) -> [u8; 32] {
        let mut b = [0u8; 32];
        for (k, x) in v.iter().enumerate() {
            b[4 * k..4 * k + 4].copy_from_slice(&x.to_ne_bytes());
        }
        b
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
        let mut s = DeviceState::default();
        apply(&mut s, m);
        assert_eq!(s.counts, [10, -30, -20, 1, -3, -2]);
        apply(
            &mut s,
            parse_event(&event([1, 1, 0, 0, 0, 0, 0, 0])).unwrap(),
        );
        assert_eq!(s.buttons, 2);
        apply(
            &mut s,
            parse_event(&event([1, 0, 0, 0, 0, 0, 0, 0])).unwrap(),
        );
        apply(
            &mut s,
            parse_event(&event([2, 1, 0, 0, 0, 0, 0, 0])).unwrap(),
        );
        assert_eq!(s.buttons, 1);
        assert_eq!(parse_event(&event([7, 0, 0, 0, 0, 0, 0, 0])), None);
        assert_eq!(parse_event(&event([1, 40, 0, 0, 0, 0, 0, 0])), None);
        assert_eq!(parse_event(&event([1, -1, 0, 0, 0, 0, 0, 0])), None);
    }

    #[test]
    fn a_live_socket_delivers_events_split_across_reads() {
        let dir = std::env::temp_dir().join(format!("spin-spnav-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("spnav.sock");
        let _ = std::fs::remove_file(&path);
        let listener = std::os::unix::net::UnixListener::bind(&path).unwrap();
        let server = std::thread::spawn(move || {
            use std::io::Write;
            let (mut c, _) = listener.accept().unwrap();
            let e = event([0, 350, 0, 0, 0, 0, 0, 16]);
            c.write_all(&e[..20]).unwrap();
            c.flush().unwrap();
            std::thread::sleep(Duration::from_millis(20));
            c.write_all(&e[20..]).unwrap();
        });
        let mut d = Spacenavd::connect(&path).unwrap();
        let mut got = DeviceState::default();
        for _ in 0..50 {
            if let Some(s) = d.poll(Duration::from_millis(10)).unwrap() {
                got = s;
            }
            if got.counts[0] == 350 {
                break;
            }
        }
        assert_eq!(got.counts[0], 350);
        server.join().unwrap();
        // The daemon went away: an error, not a silent zero.
        let mut closed = false;
        for _ in 0..50 {
            if d.poll(Duration::from_millis(10)).is_err() {
                closed = true;
                break;
            }
        }
        assert!(closed);
        let _ = std::fs::remove_dir_all(&dir);
        assert!(Spacenavd::connect(&path)
            .err()
            .is_some_and(|e| e.contains("is the daemon running")));
    }
}
