//! Keyboard teleoperation in the terminal.
//!
//! | keys | command |
//! |---|---|
//! | `w` / `s` | forward / back (+x / −x, base frame) |
//! | `a` / `d` | left / right (+y / −y) |
//! | `r` / `f` | up / down (+z / −z) |
//! | `u` / `o` | roll (+ωx / −ωx) |
//! | `i` / `k` | pitch (+ωy / −ωy) |
//! | `j` / `l` | yaw (+ωz / −ωz) |
//! | `+` / `-` | speed up / down (25 % steps, 25–100 % of full deflection) |
//! | space | grasp (toggle the gripper) |
//! | `c` | confirm the target the tool points at or heads to (E-SPIN) |
//! | `n` | the next target in the belief's order (E-SPIN) |
//! | `t` | assistance on / off |
//! | `m` | next method |
//! | backspace | reset |
//! | `q`, Esc, Ctrl-C | quit |
//!
//! A held key is a full deflection of its axis (times the speed level). Where the terminal
//! supports crossterm's keyboard enhancement (the kitty protocol), key releases end it;
//! elsewhere a terminal only repeats a held key, after an initial delay of 250–660 ms, so a
//! key counts as held until [`HOLD_TIMEOUT`] after its last press or repeat — longer than
//! that delay, or the axis would drop out between the press and the first repeat. (This is
//! not the device watchdog, which stops the arm when input stops arriving at all.)

use std::time::Duration;

/// How long a key counts as held after its last press or repeat without release events (s):
/// above the longest common auto-repeat delay (660 ms).
pub const HOLD_TIMEOUT: f64 = 0.7;

/// What a key does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyCommand {
    /// Deflect twist component `axis` (0–5, `[v; ω]` order) in direction `sign`.
    Axis {
        /// Twist component.
        axis: usize,
        /// +1 or −1.
        sign: i8,
    },
    /// Speed level up.
    Faster,
    /// Speed level down.
    Slower,
    /// Toggle the gripper.
    Grasp,
    /// Confirm the target pointed at (E-SPIN).
    Confirm,
    /// Select the next target in the belief's order (E-SPIN).
    Cycle,
    /// Toggle assistance.
    Assist,
    /// Switch to the next method.
    NextMethod,
    /// Reset the episode.
    Reset,
    /// Quit.
    Quit,
}

/// The command of a character key, if any.
pub fn command_for(c: char) -> Option<KeyCommand> {
    let axis = |axis, sign| Some(KeyCommand::Axis { axis, sign });
    match c.to_ascii_lowercase() {
        'w' => axis(0, 1),
        's' => axis(0, -1),
        'a' => axis(1, 1),
        'd' => axis(1, -1),
        'r' => axis(2, 1),
        'f' => axis(2, -1),
        'u' => axis(3, 1),
        'o' => axis(3, -1),
        'i' => axis(4, 1),
        'k' => axis(4, -1),
        'j' => axis(5, 1),
        'l' => axis(5, -1),
        '+' | '=' => Some(KeyCommand::Faster),
        '-' | '_' => Some(KeyCommand::Slower),
        ' ' => Some(KeyCommand::Grasp),
        'c' => Some(KeyCommand::Confirm),
        'n' => Some(KeyCommand::Cycle),
        't' => Some(KeyCommand::Assist),
        'm' => Some(KeyCommand::NextMethod),
        'q' => Some(KeyCommand::Quit),
        _ => None,
    }
}

/// The keys held and the speed level.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyboardState {
    /// Per twist component and direction (`2 axis + (sign < 0)`): when the key was last seen
    /// pressed (s), while held.
    held: [Option<f64>; 12],
    /// Speed level in (0, 1].
    pub speed: f64,
    /// Whether the terminal reports key releases.
    pub release_events: bool,
}

impl KeyboardState {
    /// No key held, speed 50 %.
    pub fn new(release_events: bool) -> KeyboardState {
        KeyboardState {
            held: [None; 12],
            speed: 0.5,
            release_events,
        }
    }

    fn slot(axis: usize, sign: i8) -> usize {
        2 * axis + usize::from(sign < 0)
    }

    /// A press (or auto-repeat) of `command` at time `now` (s); returns the commands that are
    /// not axes, for the caller to act on.
    pub fn press(&mut self, command: KeyCommand, now: f64) -> Option<KeyCommand> {
        match command {
            KeyCommand::Axis { axis, sign } => {
                self.held[Self::slot(axis, sign)] = Some(now);
                // The opposite key is released by pressing this one.
                self.held[Self::slot(axis, -sign)] = None;
                None
            }
            KeyCommand::Faster => {
                self.speed = (self.speed + 0.25).min(1.0);
                None
            }
            KeyCommand::Slower => {
                self.speed = (self.speed - 0.25).max(0.25);
                None
            }
            other => Some(other),
        }
    }

    /// A release of `command` (terminals with release events).
    pub fn release(&mut self, command: KeyCommand) {
        if let KeyCommand::Axis { axis, sign } = command {
            self.held[Self::slot(axis, sign)] = None;
        }
    }

    /// Releases every key (focus lost, reset).
    pub fn release_all(&mut self) {
        self.held = [None; 12];
    }

    /// The deflection now, twist order `[v; ω]`, each component −speed, 0 or +speed.
    pub fn deflection(&mut self, now: f64) -> [f64; 6] {
        if !self.release_events {
            for h in &mut self.held {
                if h.is_some_and(|t| now - t > HOLD_TIMEOUT) {
                    *h = None;
                }
            }
        }
        std::array::from_fn(|axis| {
            let pos = self.held[Self::slot(axis, 1)].is_some();
            let neg = self.held[Self::slot(axis, -1)].is_some();
            (f64::from(u8::from(pos)) - f64::from(u8::from(neg))) * self.speed
        })
    }
}

/// The terminal in raw mode, reading keys; restores the terminal when dropped.
pub struct Terminal {
    enhanced: bool,
}

impl Terminal {
    /// Enters raw mode and asks for key-release events where the terminal supports them.
    pub fn enter() -> std::io::Result<Terminal> {
        use crossterm::event::{KeyboardEnhancementFlags, PushKeyboardEnhancementFlags};
        crossterm::terminal::enable_raw_mode()?;
        let enhanced = crossterm::terminal::supports_keyboard_enhancement().unwrap_or(false);
        if enhanced {
            crossterm::execute!(
                std::io::stdout(),
                PushKeyboardEnhancementFlags(KeyboardEnhancementFlags::REPORT_EVENT_TYPES)
            )?;
        }
        Ok(Terminal { enhanced })
    }

    /// Whether key releases are reported.
    pub fn release_events(&self) -> bool {
        self.enhanced
    }

    /// Reads the key events that arrive within `timeout` into `state`; returns the non-axis
    /// commands pressed, in order.
    pub fn poll(
        &self,
        state: &mut KeyboardState,
        now: f64,
        timeout: Duration,
    ) -> std::io::Result<Vec<KeyCommand>> {
        use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
        let mut out = Vec::new();
        let mut wait = timeout;
        while event::poll(wait)? {
            wait = Duration::ZERO;
            let Event::Key(key) = event::read()? else {
                continue;
            };
            let command = match key.code {
                KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => {
                    Some(KeyCommand::Quit)
                }
                KeyCode::Char(c) => command_for(c),
                KeyCode::Esc => Some(KeyCommand::Quit),
                KeyCode::Backspace => Some(KeyCommand::Reset),
                _ => None,
            };
            let Some(command) = command else { continue };
            match key.kind {
                KeyEventKind::Release => state.release(command),
                _ => out.extend(state.press(command, now)),
            }
        }
        Ok(out)
    }
}

impl Drop for Terminal {
    fn drop(&mut self) {
        if self.enhanced {
            let _ = crossterm::execute!(
                std::io::stdout(),
                crossterm::event::PopKeyboardEnhancementFlags
            );
        }
        let _ = crossterm::terminal::disable_raw_mode();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_release_events_a_key_holds_past_the_repeat_delay_then_drops() {
        let mut k = KeyboardState::new(false);
        k.press(command_for('w').unwrap(), 0.0);
        // 0.66 s: the longest initial auto-repeat delay; the key still counts as held.
        assert_eq!(k.deflection(0.66)[0], 0.5);
        // A repeat at 0.66 s keeps it; 0.7 s after the last repeat it is dropped.
        k.press(command_for('w').unwrap(), 0.66);
        assert_eq!(k.deflection(1.3)[0], 0.5);
        assert_eq!(k.deflection(1.37)[0], 0.0);
    }

    #[test]
    fn releases_opposites_speed_and_commands() {
        let mut k = KeyboardState::new(true);
        k.press(command_for('j').unwrap(), 0.0);
        assert_eq!(k.deflection(10.0)[5], 0.5, "held until released");
        k.release(command_for('j').unwrap());
        assert_eq!(k.deflection(10.0)[5], 0.0);
        k.press(command_for('a').unwrap(), 0.0);
        k.press(command_for('d').unwrap(), 0.1);
        assert_eq!(k.deflection(0.2)[1], -0.5, "the opposite key takes over");
        for _ in 0..5 {
            k.press(KeyCommand::Faster, 0.0);
        }
        assert_eq!(k.speed, 1.0);
        for _ in 0..5 {
            k.press(KeyCommand::Slower, 0.0);
        }
        assert_eq!(k.speed, 0.25);
        assert_eq!(k.press(KeyCommand::Grasp, 0.0), Some(KeyCommand::Grasp));
        assert_eq!(command_for('Q'), Some(KeyCommand::Quit));
        assert_eq!(command_for('c'), Some(KeyCommand::Confirm));
        assert_eq!(command_for('n'), Some(KeyCommand::Cycle));
        assert_eq!(command_for('x'), None);
        k.release_all();
        assert_eq!(k.deflection(0.2), [0.0; 6]);
    }
}
