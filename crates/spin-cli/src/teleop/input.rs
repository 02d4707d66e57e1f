//! The session's input: a live device (keyboard, SpaceMouse over HID, spacenavd) or a log
//! played in real time, each behind the watchdog; the keys' commands.

use super::*;

/// Where live samples come from.
pub(super) enum Device {
    Keyboard {
        terminal: Terminal,
        keys: KeyboardState,
        next: f64,
    },
    #[cfg(feature = "hid")]
    Hid(spin_io::hid::HidDevice),
    Spacenavd(spin_io::spacenavd::Spacenavd),
}

/// The live input: polls the device every control step and makes a sample when it reported.
pub(super) struct Live {
    pub(super) device: Device,
    /// The device's drift rejection (`--rezero-after`), for the SpaceMouse and spacenavd.
    pub(super) drift: Option<DriftRejector>,
    /// When the device was lost, and why.
    pub(super) lost: Option<(f64, String)>,
    /// Keyboard commands not yet acted on.
    pub(super) commands: Vec<KeyCommand>,
}

/// A device update as a sample at `t` (counts already clamped and zero when stale; the
/// axes normalised by full scale and clipped to ±1).
pub(super) fn device_sample(t: f64, update: Update) -> Sample {
    Sample {
        t,
        axes: spin_io::hid::normalised(&update.counts, FULL_SCALE_COUNTS),
        buttons: update.buttons,
    }
}

/// `update` with the device's resting offset taken out, if drift rejection is on.
fn rezeroed(drift: &mut Option<DriftRejector>, t: f64, mut update: Update) -> Update {
    if let Some(d) = drift {
        update.counts = d.apply(t, update.counts);
    }
    update
}

impl InputSource for Live {
    fn poll(&mut self, t: f64, _: &Se3, _: &nalgebra::Vector6<f64>, m: &Mapping) -> Option<Sample> {
        if self.lost.is_some() {
            return None;
        }
        let got: Result<Option<Sample>, String> = match &mut self.device {
            Device::Keyboard {
                terminal,
                keys,
                next,
            } => {
                if t + 1e-9 < *next {
                    return None;
                }
                *next = t + 0.01;
                terminal
                    .poll(keys, t, Duration::ZERO)
                    .map(|cmds| {
                        // Grasp, confirm and cycle are presses of the mapping's buttons in the
                        // sample, as on a device: the episode acts on them and the log keeps
                        // them.
                        let as_button = [
                            (KeyCommand::Grasp, ButtonAction::Grasp),
                            (KeyCommand::Confirm, ButtonAction::Confirm),
                            (KeyCommand::Cycle, ButtonAction::Cycle),
                        ];
                        let buttons = as_button
                            .iter()
                            .filter(|(key, _)| cmds.contains(key))
                            .fold(0, |bits, (_, action)| bits | m.button_bit(*action));
                        self.commands.extend(
                            cmds.into_iter()
                                .filter(|c| as_button.iter().all(|(key, _)| key != c)),
                        );
                        // The keys give a deflection in twist order; the mapping's inverse
                        // makes device axes of it, so keyboard sessions log like devices.
                        let u = keys.deflection(t);
                        let twist = nalgebra::Vector6::from_fn(|k, _| {
                            u[k] * if k < 3 {
                                m.linear_scale
                            } else {
                                m.angular_scale
                            }
                        });
                        Some(Sample {
                            t,
                            axes: m.deflection_for(&twist, &nalgebra::Matrix3::identity()),
                            buttons,
                        })
                    })
                    .map_err(|e| format!("terminal: {e}"))
            }
            #[cfg(feature = "hid")]
            Device::Hid(d) => d
                .poll(t, 0)
                .map(|u| u.map(|u| device_sample(t, rezeroed(&mut self.drift, t, u)))),
            Device::Spacenavd(d) => d
                .poll(t, Duration::ZERO)
                .map(|u| u.map(|u| device_sample(t, rezeroed(&mut self.drift, t, u)))),
        };
        got.unwrap_or_else(|why| {
            // A lost device stops the arm at once: one zero sample, then nothing.
            self.lost = Some((t, why));
            Some(Sample {
                t,
                axes: [0.0; 6],
                buttons: 0,
            })
        })
    }
}

/// The input of a session: live, or a log in real time.
pub(super) enum SessionInput<'a> {
    Live(Box<Watchdog<Live>>),
    Log(Watchdog<LogInput<'a>>),
}

impl InputSource for SessionInput<'_> {
    fn poll(
        &mut self,
        t: f64,
        tool: &Se3,
        twist: &nalgebra::Vector6<f64>,
        m: &Mapping,
    ) -> Option<Sample> {
        match self {
            SessionInput::Live(w) => w.poll(t, tool, twist, m),
            SessionInput::Log(w) => w.poll(t, tool, twist, m),
        }
    }

    fn ended(&self, t: f64) -> bool {
        match self {
            SessionInput::Live(w) => w.ended(t),
            SessionInput::Log(w) => w.ended(t),
        }
    }
}

pub(super) fn open_device(args: &Args) -> Result<Device, String> {
    match args.input.as_str() {
        "keyboard" => {
            let terminal = Terminal::enter().map_err(|e| {
                format!("keyboard input needs a terminal ({e}); use --input log:FILE to play a log")
            })?;
            let release = terminal.release_events();
            Ok(Device::Keyboard {
                terminal,
                keys: KeyboardState::new(release),
                next: 0.0,
            })
        }
        "spacenavd" => Ok(Device::Spacenavd(spin_io::spacenavd::Spacenavd::connect(
            &args.spacenavd_socket,
        )?)),
        "spacemouse" => {
            #[cfg(feature = "hid")]
            {
                Ok(Device::Hid(spin_io::hid::open_first()?))
            }
            #[cfg(not(feature = "hid"))]
            {
                Err("this spin was built without the live SpaceMouse: rebuild with `cargo run --release -p spin-cli --features hid -- teleop --input spacemouse`, or use --input spacenavd if the daemon runs".into())
            }
        }
        other => Err(format!(
            "unknown input '{other}'; valid: keyboard, spacemouse, spacenavd, log:FILE"
        )),
    }
}

/// Live input: its keyboard commands appended to `commands`; `Some` once the device has been
/// lost for over a second.
pub(super) fn live_commands(
    input: &mut SessionInput,
    t: f64,
    commands: &mut Vec<KeyCommand>,
) -> Option<End> {
    if let SessionInput::Live(w) = input {
        commands.append(&mut w.inner.commands);
        if let Some((at, why)) = &w.inner.lost {
            if t - at > 1.0 {
                return Some(End::Quit(format!(
                    "input lost at t = {at:.2} s ({why}); the watchdog stopped the arm"
                )));
            }
        }
    }
    None
}
