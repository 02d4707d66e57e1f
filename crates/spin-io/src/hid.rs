//! 3Dconnexion SpaceMouse HID reports.
//!
//! Every device sends input reports whose first byte is the report id; axis values are int16
//! little-endian, about ±350 counts at full deflection ([`FULL_SCALE_COUNTS`]):
//!
//! | report | payload | devices |
//! |---|---|---|
//! | 1 | `x, y, z` (6 bytes) | older: SpaceNavigator, SpaceExplorer, SpacePilot, SpaceMouse Pro (wired), Compact |
//! | 2 | `rx, ry, rz` (6 bytes) | the same older devices |
//! | 1 | `x, y, z, rx, ry, rz` (12 bytes) | newer: SpaceMouse Wireless, Pro Wireless, Enterprise, Universal Receiver |
//! | 3 | button bit field, little-endian, bit *i* = button *i* | all |
//!
//! The layout is told apart by the report's length, so a device missing from [`KNOWN_DEVICES`]
//! still parses. Axes are in the device's own frame (HID): x to the right, y towards the user,
//! z down (pressing the cap is +z); rotations right-handed about those axes. Conventions of other
//! tools are [`crate::mapping`] presets over these axes.
//!
//! Sources: the report layouts and product ids as read by pyspacemouse (`devices.toml`),
//! robosuite (`devices/spacemouse.py`) and spacenavd (`dev_usb_linux.c`).

use std::fmt;

/// Counts at full deflection (the devices saturate a little above).
pub const FULL_SCALE_COUNTS: f64 = 350.0;

/// 3Dconnexion's two USB vendor ids: Logitech's (older devices) and 3Dconnexion's own.
pub const VENDORS: [u16; 2] = [0x046d, 0x256f];

/// A known device: vendor id, product id, name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KnownDevice {
    /// USB vendor id.
    pub vendor: u16,
    /// USB product id.
    pub product: u16,
    /// Product name.
    pub name: &'static str,
    /// Whether it sends all six axes in report 1 (else translation in 1, rotation in 2).
    pub six_axis_report: bool,
}

const fn dev(vendor: u16, product: u16, name: &'static str, six: bool) -> KnownDevice {
    KnownDevice {
        vendor,
        product,
        name,
        six_axis_report: six,
    }
}

/// The devices known to SPIN (others from the two vendors are tried all the same).
pub const KNOWN_DEVICES: [KnownDevice; 17] = [
    dev(0x046d, 0xc603, "SpaceMouse Plus XT USB", false),
    dev(0x046d, 0xc605, "CADMan", false),
    dev(0x046d, 0xc606, "SpaceMouse Classic USB", false),
    dev(0x046d, 0xc621, "SpaceBall 5000 USB", false),
    dev(0x046d, 0xc623, "SpaceTraveler", false),
    dev(0x046d, 0xc625, "SpacePilot", false),
    dev(0x046d, 0xc626, "SpaceNavigator", false),
    dev(0x046d, 0xc627, "SpaceExplorer", false),
    dev(0x046d, 0xc628, "SpaceNavigator for Notebooks", false),
    dev(0x046d, 0xc629, "SpacePilot Pro", false),
    dev(0x046d, 0xc62b, "SpaceMouse Pro", false),
    dev(0x256f, 0xc62e, "SpaceMouse Wireless (cable)", true),
    dev(0x256f, 0xc62f, "SpaceMouse Wireless (receiver)", true),
    dev(0x256f, 0xc631, "SpaceMouse Pro Wireless (cable)", true),
    dev(0x256f, 0xc632, "SpaceMouse Pro Wireless (receiver)", true),
    dev(0x256f, 0xc633, "SpaceMouse Enterprise", true),
    dev(0x256f, 0xc635, "SpaceMouse Compact", false),
];

/// More product ids of 3Dconnexion's own vendor id seen in the field (all six-axis).
pub const MORE_DEVICES: [KnownDevice; 4] = [
    dev(0x256f, 0xc636, "SpaceMouse Module", true),
    dev(0x256f, 0xc638, "SpaceMouse Pro Wireless (Bluetooth)", true),
    dev(0x256f, 0xc63a, "SpaceMouse Wireless (2021)", true),
    dev(0x256f, 0xc652, "3Dconnexion Universal Receiver", true),
];

/// The known device with these ids.
pub fn known_device(vendor: u16, product: u16) -> Option<&'static KnownDevice> {
    KNOWN_DEVICES
        .iter()
        .chain(MORE_DEVICES.iter())
        .find(|d| d.vendor == vendor && d.product == product)
}

/// What one input report says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Report {
    /// Translation counts `x, y, z` (report 1, older layout).
    Translation([i16; 3]),
    /// Rotation counts `rx, ry, rz` (report 2).
    Rotation([i16; 3]),
    /// All six axes (report 1, newer layout).
    Motion([i16; 6]),
    /// Button bit field (report 3).
    Buttons(u32),
}

/// Why a report could not be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ReportError {
    /// No bytes.
    Empty,
    /// A motion report shorter than its layout.
    Short {
        /// The report id.
        id: u8,
        /// Bytes received, the id included.
        len: usize,
    },
    /// A report id this parser does not read (LEDs, battery, …).
    Other(u8),
}

impl fmt::Display for ReportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReportError::Empty => write!(f, "empty HID report"),
            ReportError::Short { id, len } => write!(
                f,
                "HID report {id} has {len} bytes; a motion report needs 7 (id + 3 axes)"
            ),
            ReportError::Other(id) => write!(f, "HID report {id} carries no motion or buttons"),
        }
    }
}

impl std::error::Error for ReportError {}

fn axes<const N: usize>(payload: &[u8]) -> [i16; N] {
    std::array::from_fn(|k| i16::from_le_bytes([payload[2 * k], payload[2 * k + 1]]))
}

/// Counts normalised by `full_scale` and clipped to `[−1, 1]`.
pub fn normalised(counts: &[i16; 6], full_scale: f64) -> [f64; 6] {
    counts.map(|c| (f64::from(c) / full_scale).clamp(-1.0, 1.0))
}

/// Parses one input report (`bytes[0]` = report id).
pub fn parse_report(bytes: &[u8]) -> Result<Report, ReportError> {
    let (&id, payload) = bytes.split_first().ok_or(ReportError::Empty)?;
    match id {
        1 if payload.len() >= 12 => Ok(Report::Motion(axes::<6>(payload))),
        1 | 2 if payload.len() >= 6 => {
            let a = axes::<3>(payload);
            Ok(if id == 1 {
                Report::Translation(a)
            } else {
                Report::Rotation(a)
            })
        }
        1 | 2 => Err(ReportError::Short {
            id,
            len: bytes.len(),
        }),
        3 => {
            let mut field = [0u8; 4];
            let n = payload.len().min(4);
            field[..n].copy_from_slice(&payload[..n]);
            Ok(Report::Buttons(u32::from_le_bytes(field)))
        }
        other => Err(ReportError::Other(other)),
    }
}

/// The device's state, accumulated from its reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DeviceState {
    /// Counts `x, y, z, rx, ry, rz` (HID frame).
    pub counts: [i16; 6],
    /// Buttons held, bit *i* = button *i*.
    pub buttons: u32,
}

impl DeviceState {
    /// Applies one report.
    pub fn apply(&mut self, report: Report) {
        match report {
            Report::Translation(t) => self.counts[..3].copy_from_slice(&t),
            Report::Rotation(r) => self.counts[3..].copy_from_slice(&r),
            Report::Motion(m) => self.counts = m,
            Report::Buttons(b) => self.buttons = b,
        }
    }

    /// The axes normalised by `full_scale` counts and clipped to `[−1, 1]` ([`normalised`]).
    pub fn axes(&self, full_scale: f64) -> [f64; 6] {
        normalised(&self.counts, full_scale)
    }
}

/// A HID device's read: into the buffer, waiting up to the timeout (ms); the bytes read.
pub type ReadReport<'a> = dyn FnMut(&mut [u8], i32) -> Result<usize, String> + 'a;

/// One poll of a HID device through `read` (`hidapi`'s `read_timeout`: bytes read into the
/// buffer, 0 when none came within the timeout in ms): waits up to `timeout_ms` for the
/// first report, then drains what is queued without waiting, up to
/// [`crate::device::DRAIN_LIMIT`] bytes, applying every report to `input` at time `now`;
/// the update of this poll, in which the newest motion wins. Reports that do not parse (other
/// ids: LEDs, battery) are not input.
pub fn drain(
    read: &mut ReadReport,
    input: &mut crate::device::DeviceInput,
    now: f64,
    timeout_ms: i32,
) -> Result<Option<crate::device::Update>, String> {
    let mut buf = [0u8; 64];
    let mut timeout = timeout_ms;
    let mut drained = 0;
    while drained < crate::device::DRAIN_LIMIT {
        let n = read(&mut buf, timeout)?;
        if n == 0 {
            break;
        }
        drained += n;
        if let Ok(report) = parse_report(&buf[..n.min(buf.len())]) {
            input.report(now, report);
        }
        timeout = 0; // drain what is queued, then return
    }
    Ok(input.take(now))
}

#[cfg(feature = "hid")]
pub use live::{open_first, HidDevice};

/// The live device through `hidapi` (feature `hid`).
#[cfg(feature = "hid")]
mod live {
    use super::*;
    use crate::device::{DeviceInput, Update};

    /// An open SpaceMouse, read under the device stream rules ([`crate::device`]).
    pub struct HidDevice {
        device: hidapi::HidDevice,
        /// What was opened, for messages and logs.
        pub description: String,
        input: DeviceInput,
    }

    impl HidDevice {
        /// Waits up to `timeout_ms` for a report, then drains what is queued (up to
        /// [`DRAIN_LIMIT`] bytes) and applies every report at time `now` (s): one [`Update`]
        /// if a motion or button report arrived, `None` if none did (reports of other ids —
        /// LEDs, battery — are not input). `Err` when the device is gone (unplugged).
        pub fn poll(&mut self, now: f64, timeout_ms: i32) -> Result<Option<Update>, String> {
            let (device, description) = (&self.device, &self.description);
            let mut read = |buf: &mut [u8], timeout: i32| {
                device
                    .read_timeout(buf, timeout)
                    .map_err(|e| format!("{description}: {e}"))
            };
            drain(&mut read, &mut self.input, now, timeout_ms)
        }
    }

    /// Opens the first 3Dconnexion device found; the error lists what was found and how to
    /// grant access.
    pub fn open_first() -> Result<HidDevice, String> {
        let api = hidapi::HidApi::new().map_err(|e| format!("hidapi: {e}"))?;
        let all: Vec<&hidapi::DeviceInfo> = api.device_list().collect();
        let candidates = all
            .iter()
            .filter(|d| VENDORS.contains(&d.vendor_id()))
            .collect::<Vec<_>>();
        let mut errors = Vec::new();
        for info in &candidates {
            let name = known_device(info.vendor_id(), info.product_id())
                .map_or("unknown 3Dconnexion device", |k| k.name);
            let description = format!(
                "{name} ({:04x}:{:04x}) at {}",
                info.vendor_id(),
                info.product_id(),
                info.path().to_string_lossy()
            );
            match info.open_device(&api) {
                Ok(device) => {
                    return Ok(HidDevice {
                        device,
                        description,
                        input: DeviceInput::default(),
                    })
                }
                Err(e) => errors.push(format!("  {description}: {e}")),
            }
        }
        let found: Vec<String> = all
            .iter()
            .map(|d| {
                format!(
                    "  {:04x}:{:04x} {}",
                    d.vendor_id(),
                    d.product_id(),
                    d.product_string().unwrap_or("?")
                )
            })
            .collect();
        Err(format!(
            "no SpaceMouse could be opened.\n{}HID devices found:\n{}\nTo grant access to 3Dconnexion devices without root, add a udev rule, e.g.\n  echo 'KERNEL==\"hidraw*\", ATTRS{{idVendor}}==\"256f\", MODE=\"0660\", TAG+=\"uaccess\"' | sudo tee /etc/udev/rules.d/99-spacemouse.rules\n  (and the same with 046d for older devices), then: sudo udevadm control --reload && sudo udevadm trigger\nIf spacenavd is running it holds the device: use --input spacenavd instead.",
            if errors.is_empty() {
                String::new()
            } else {
                format!("could not open:\n{}\n", errors.join("\n"))
            },
            if found.is_empty() {
                "  (none)".to_string()
            } else {
                found.join("\n")
            }
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn older_layout_translation_then_rotation() {
        // SpaceNavigator: report 1 = x 100, y −2, z 350; report 2 = rx 0, ry −30, rz 1.
        let t = [0x01, 0x64, 0x00, 0xfe, 0xff, 0x5e, 0x01];
        let r = [0x02, 0x00, 0x00, 0xe2, 0xff, 0x01, 0x00];
        assert_eq!(parse_report(&t), Ok(Report::Translation([100, -2, 350])));
        assert_eq!(parse_report(&r), Ok(Report::Rotation([0, -30, 1])));
        let mut s = DeviceState::default();
        s.apply(parse_report(&t).unwrap());
        s.apply(parse_report(&r).unwrap());
        assert_eq!(s.counts, [100, -2, 350, 0, -30, 1]);
        let a = s.axes(FULL_SCALE_COUNTS);
        assert_eq!(a[2], 1.0);
        assert!((a[0] - 100.0 / 350.0).abs() < 1e-15);
    }

    #[test]
    fn newer_layout_six_axes_in_one_report() {
        let mut bytes = vec![0x01];
        for v in [-350i16, 0, 12, 400, -1, 7] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        assert_eq!(
            parse_report(&bytes),
            Ok(Report::Motion([-350, 0, 12, 400, -1, 7]))
        );
        let mut s = DeviceState::default();
        s.apply(parse_report(&bytes).unwrap());
        // Saturation: 400 counts clips to 1.
        assert_eq!(s.axes(FULL_SCALE_COUNTS)[3], 1.0);
        assert_eq!(s.axes(FULL_SCALE_COUNTS)[0], -1.0);
    }

    #[test]
    fn buttons_and_bad_reports() {
        assert_eq!(parse_report(&[0x03, 0x01, 0x00]), Ok(Report::Buttons(1)));
        assert_eq!(parse_report(&[0x03, 0x02]), Ok(Report::Buttons(2)));
        assert_eq!(
            parse_report(&[0x03, 0x00, 0x01, 0x00, 0x80]),
            Ok(Report::Buttons(0x8000_0100))
        );
        assert_eq!(parse_report(&[]), Err(ReportError::Empty));
        assert_eq!(
            parse_report(&[0x01, 0x00, 0x00]),
            Err(ReportError::Short { id: 1, len: 3 })
        );
        assert_eq!(parse_report(&[0x17, 0x64]), Err(ReportError::Other(0x17)));
    }

    /// A flood of 10 000 motion reports queued between two polls: one poll drains what the
    /// drain limit allows and reports the newest motion of it, the next poll the rest, and
    /// nothing older than the newest report ever drives the arm after it.
    #[test]
    fn under_a_flood_one_poll_drains_the_queue_and_the_newest_motion_wins() {
        use crate::device::{DeviceInput, DRAIN_LIMIT};
        let report = |x: i16| {
            let mut r = vec![1u8];
            for v in [x, 0, 0, 0, 0, 0] {
                r.extend_from_slice(&v.to_le_bytes());
            }
            r
        };
        let mut queue: std::collections::VecDeque<Vec<u8>> =
            (1..=10_000).map(|k| report((k % 300) as i16 + 1)).collect();
        let len = queue[0].len();
        let waits = std::cell::RefCell::new(Vec::new());
        let mut read = |buf: &mut [u8], timeout: i32| {
            waits.borrow_mut().push(timeout);
            Ok(queue.pop_front().map_or(0, |r| {
                buf[..r.len()].copy_from_slice(&r);
                r.len()
            }))
        };
        let mut input = DeviceInput::default();
        let u = drain(&mut read, &mut input, 0.0, 5).unwrap().unwrap();
        let per_poll = DRAIN_LIMIT.div_ceil(len);
        assert_eq!(
            u.counts[0],
            (per_poll % 300) as i16 + 1,
            "the newest of the first poll"
        );
        let u = drain(&mut read, &mut input, 0.001, 0).unwrap().unwrap();
        assert_eq!(u.counts[0], (10_000 % 300) as i16 + 1, "the newest of all");
        // Only the first read of a poll waits.
        let waits = waits.borrow();
        assert_eq!(waits[0], 5);
        assert!(waits[1..per_poll].iter().all(|&w| w == 0));
        drop(waits);
        // Drained: the next poll has nothing new.
        assert_eq!(drain(&mut read, &mut input, 0.002, 0).unwrap(), None);
    }

    #[test]
    fn device_table() {
        assert_eq!(known_device(0x046d, 0xc626).unwrap().name, "SpaceNavigator");
        assert!(known_device(0x256f, 0xc652).unwrap().six_axis_report);
        assert!(known_device(0x1234, 0xc626).is_none());
        for d in KNOWN_DEVICES.iter().chain(&MORE_DEVICES) {
            assert!(VENDORS.contains(&d.vendor), "{d:?}");
        }
    }

    proptest::proptest! {
        #[test]
        fn any_bytes_parse_or_err_without_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..80)) {
            if let Ok(r) = parse_report(&bytes) {
                let mut s = DeviceState::default();
                s.apply(r);
                proptest::prop_assert!(s.axes(FULL_SCALE_COUNTS).iter().all(|a| a.abs() <= 1.0));
            }
        }
    }
}
