//! Device axes → operator twist: a signed axis permutation, a deadband, an optional
//! dominant-axis filter, per-axis scale, a frame (robot base, tool, or the operator's view) and
//! button actions (a clutch among them), read from a presets file. The bundled presets
//! ([`PRESETS`], `crates/spin-io/presets.toml`) reproduce the conventions of SPIN, pyspacemouse,
//! robosuite and the ROS spacenav node; a user file in the same format adds more.

use nalgebra::{Matrix3, Vector3, Vector6};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;

/// The bundled presets file.
pub const PRESETS: &str = include_str!("../presets.toml");

/// The preset used when none is named.
pub const DEFAULT_PRESET: &str = "spin";

/// Which frame the twist is expressed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame {
    /// The robot base frame.
    Base,
    /// The tool (TCP) frame: rotated into the base frame with the tool's orientation.
    Tool,
    /// The operator's view: a fixed frame the scene gives (`[view]`, its rotation from the
    /// base frame), in which the cap's axes mean what they mean in the base frame of the
    /// `base` presets (x away from the operator, y left, z up) — for an operator who does not
    /// stand behind the robot, or watches it through a camera.
    View,
}

/// What a device button does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ButtonAction {
    /// Toggle the gripper.
    Grasp,
    /// Toggle assistance on/off.
    Assist,
    /// Reset the episode.
    Reset,
    /// The clutch (a dead-man): while a mapping has one, the device moves the arm only while
    /// it is held; released, the twist is zero whatever the cap reports.
    Clutch,
    /// Confirm the target the tool points at or heads to (E-SPIN's explicit selection:
    /// evidence for the belief, not a mode switch).
    Confirm,
    /// Select the next target in the belief's order (E-SPIN).
    Cycle,
}

/// One output component: `sign · axes[source]`, or nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Source {
    axis: Option<usize>,
    sign: f64,
}

/// A device-to-twist mapping.
#[derive(Clone, Debug, PartialEq)]
pub struct Mapping {
    /// The preset's name.
    pub name: String,
    /// What it is for, in words.
    pub description: String,
    sources: [Source; 6],
    /// Counts at deflection 1 (for raw inputs).
    pub full_scale: f64,
    /// Per-axis deadband on the normalised deflection.
    pub deadband: f64,
    /// m/s at deflection 1.
    pub linear_scale: f64,
    /// rad/s at deflection 1.
    pub angular_scale: f64,
    /// The twist's frame.
    pub frame: Frame,
    /// The [`Frame::View`] frame's rotation from the base frame (identity until the session
    /// sets the scene's: [`Mapping::with_view`]).
    pub view: Matrix3<f64>,
    /// Whether only the largest deflection (of the six, after the deadband) passes: motion
    /// along one axis at a time, as 3Dconnexion's "dominant axis" mode.
    pub dominant_axis: bool,
    /// The time constant (s) of the command smoothing on the twist
    /// ([`crate::smoothing::TwistFilter`]); 0: none.
    pub smoothing: f64,
    /// Button number → action.
    pub buttons: BTreeMap<u32, ButtonAction>,
}

/// A presets file that could not be read.
#[derive(Clone, Debug, PartialEq)]
pub struct MappingError(pub String);

impl fmt::Display for MappingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for MappingError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PresetSpec {
    description: String,
    axes: [String; 6],
    full_scale: f64,
    deadband: f64,
    linear_scale: f64,
    angular_scale: f64,
    frame: String,
    #[serde(default)]
    dominant_axis: bool,
    #[serde(default)]
    smoothing: f64,
    #[serde(default)]
    buttons: BTreeMap<String, String>,
}

const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

fn parse_source(s: &str) -> Option<Source> {
    let s = s.trim();
    if s == "0" {
        return Some(Source {
            axis: None,
            sign: 0.0,
        });
    }
    let (sign, name) = match s.strip_prefix('-') {
        Some(rest) => (-1.0, rest),
        None => (1.0, s.strip_prefix('+').unwrap_or(s)),
    };
    AXIS_NAMES
        .iter()
        .position(|a| *a == name)
        .map(|axis| Source {
            axis: Some(axis),
            sign,
        })
}

/// Every preset in `text` (a presets file; `origin` names it in errors), by name.
pub fn parse_presets(text: &str, origin: &str) -> Result<BTreeMap<String, Mapping>, MappingError> {
    let specs: BTreeMap<String, PresetSpec> =
        toml::from_str(text).map_err(|e| MappingError(format!("{origin}: {e}")))?;
    specs
        .into_iter()
        .map(|(name, spec)| {
            let at = |what: String| MappingError(format!("{origin}: preset '{name}': {what}"));
            let mut sources = [Source {
                axis: None,
                sign: 0.0,
            }; 6];
            for (k, a) in spec.axes.iter().enumerate() {
                sources[k] = parse_source(a).ok_or_else(|| {
                    at(format!(
                        "axes[{k}] = '{a}': expected one of x, y, z, rx, ry, rz (optionally negated, e.g. \"-y\") or \"0\""
                    ))
                })?;
            }
            let positive = |v: f64, what: &str| {
                if v.is_finite() && v > 0.0 {
                    Ok(v)
                } else {
                    Err(at(format!("{what} = {v}: must be a positive number")))
                }
            };
            let full_scale = positive(spec.full_scale, "full_scale")?;
            let linear_scale = positive(spec.linear_scale, "linear_scale")?;
            let angular_scale = positive(spec.angular_scale, "angular_scale")?;
            if !(spec.smoothing.is_finite() && (0.0..=1.0).contains(&spec.smoothing)) {
                return Err(at(format!(
                    "smoothing = {}: must be a time constant in [0, 1] s (0: none)",
                    spec.smoothing
                )));
            }
            if !(0.0..1.0).contains(&spec.deadband) {
                return Err(at(format!("deadband = {}: must be in [0, 1)", spec.deadband)));
            }
            let frame = match spec.frame.as_str() {
                "base" => Frame::Base,
                "tool" => Frame::Tool,
                "view" => Frame::View,
                other => return Err(at(format!("frame = '{other}': expected \"base\", \"tool\" or \"view\""))),
            };
            let mut buttons = BTreeMap::new();
            for (b, action) in &spec.buttons {
                let n: u32 = b
                    .parse()
                    .ok()
                    .filter(|n| *n < 32)
                    .ok_or_else(|| at(format!("button '{b}': expected a number 0–31")))?;
                let a = match action.as_str() {
                    "grasp" => ButtonAction::Grasp,
                    "assist" => ButtonAction::Assist,
                    "reset" => ButtonAction::Reset,
                    "clutch" => ButtonAction::Clutch,
                    "confirm" => ButtonAction::Confirm,
                    "cycle" => ButtonAction::Cycle,
                    other => {
                        return Err(at(format!(
                            "button {n} = '{other}': expected grasp, assist, reset, clutch, confirm or cycle"
                        )))
                    }
                };
                buttons.insert(n, a);
            }
            Ok((
                name.clone(),
                Mapping {
                    name,
                    description: spec.description,
                    sources,
                    full_scale,
                    deadband: spec.deadband,
                    linear_scale,
                    angular_scale,
                    frame,
                    view: Matrix3::identity(),
                    dominant_axis: spec.dominant_axis,
                    smoothing: spec.smoothing,
                    buttons,
                },
            ))
        })
        .collect()
}

/// The bundled preset `name`; the error lists the valid ones.
pub fn preset(name: &str) -> Result<Mapping, MappingError> {
    let all = parse_presets(PRESETS, "bundled presets")?;
    let names: Vec<&str> = all.keys().map(String::as_str).collect();
    all.get(name).cloned().ok_or_else(|| {
        MappingError(format!(
            "unknown mapping preset '{name}'; valid presets: {}",
            names.join(", ")
        ))
    })
}

impl Default for Mapping {
    fn default() -> Self {
        preset(DEFAULT_PRESET).expect("the bundled presets parse (tested)")
    }
}

impl Mapping {
    /// The preset's permuted, signed deflection `u` (twist order) from device axes, before the
    /// deadband.
    pub fn permute(&self, axes: &[f64; 6]) -> [f64; 6] {
        self.sources
            .map(|s| s.axis.map_or(0.0, |a| s.sign * axes[a]))
    }

    /// The device axes whose [`Mapping::permute`] is `u` (components the preset ignores are
    /// zero): to bring a log written in this preset's convention back to the device frame.
    pub fn unpermute(&self, u: &[f64; 6]) -> [f64; 6] {
        let mut axes = [0.0; 6];
        for (k, s) in self.sources.iter().enumerate() {
            if let Some(a) = s.axis {
                axes[a] = s.sign * u[k];
            }
        }
        axes
    }

    /// The deadband on one deflection: zero inside, `sign(u)(|u| − d)/(1 − d)` outside, so the
    /// output is continuous and still reaches 1.
    pub fn deadband(&self, u: f64) -> f64 {
        let d = self.deadband;
        if u.abs() <= d {
            0.0
        } else {
            u.signum() * (u.abs() - d) / (1.0 - d)
        }
    }

    /// The deflection in twist order after the permutation, clipping to [−1, 1], the
    /// deadband and (with [`Mapping::dominant_axis`]) all but the largest component zeroed
    /// (the first of equals): what the twist is made of, and what the belief weighs evidence
    /// by.
    pub fn deflection(&self, axes: &[f64; 6]) -> [f64; 6] {
        let mut u = self
            .permute(axes)
            .map(|x| self.deadband(x.clamp(-1.0, 1.0)));
        if self.dominant_axis {
            let k = (0..6).fold(0, |k, i| if u[i].abs() > u[k].abs() { i } else { k });
            for (i, x) in u.iter_mut().enumerate() {
                if i != k {
                    *x = 0.0;
                }
            }
        }
        u
    }

    /// This mapping with its [`Frame::View`] frame at `rotation` (from the base frame).
    pub fn with_view(mut self, rotation: Matrix3<f64>) -> Mapping {
        self.view = rotation;
        self
    }

    /// Whether the device drives the arm with `buttons` held: always without a
    /// [`ButtonAction::Clutch`] button, else only while one is held.
    pub fn engaged(&self, buttons: u32) -> bool {
        let clutches = self.button_bit_all(ButtonAction::Clutch);
        clutches == 0 || buttons & clutches != 0
    }

    /// The bits of every button that does `action`.
    fn button_bit_all(&self, action: ButtonAction) -> u32 {
        self.buttons
            .iter()
            .filter(|(_, a)| **a == action)
            .fold(0, |bits, (b, _)| bits | 1 << b)
    }

    /// The rotation that takes the twist's frame to the base frame, the tool at
    /// `tool_rotation`.
    fn frame_rotation(&self, tool_rotation: &Matrix3<f64>) -> Option<Matrix3<f64>> {
        match self.frame {
            Frame::Base => None,
            Frame::Tool => Some(*tool_rotation),
            Frame::View => Some(self.view),
        }
    }

    /// The twist `[v; ω]` (base frame) for device axes `axes` (normalised, HID frame) with the
    /// tool at orientation `tool_rotation` (used in the tool frame only).
    pub fn twist(&self, axes: &[f64; 6], tool_rotation: &Matrix3<f64>) -> Vector6<f64> {
        let u = self.deflection(axes);
        let mut v = Vector3::new(u[0], u[1], u[2]) * self.linear_scale;
        let mut w = Vector3::new(u[3], u[4], u[5]) * self.angular_scale;
        if let Some(r) = self.frame_rotation(tool_rotation) {
            v = r * v;
            w = r * w;
        }
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }

    /// The deflection a twist needs (base frame, tool at `tool_rotation`): the inverse of
    /// [`Mapping::twist`] outside the deadband, for synthetic operators that think in tool
    /// velocities and must move the device.
    pub fn deflection_for(&self, twist: &Vector6<f64>, tool_rotation: &Matrix3<f64>) -> [f64; 6] {
        let mut v = twist.fixed_rows::<3>(0).into_owned();
        let mut w = twist.fixed_rows::<3>(3).into_owned();
        if let Some(r) = self.frame_rotation(tool_rotation) {
            v = r.transpose() * v;
            w = r.transpose() * w;
        }
        let u = [
            v.x / self.linear_scale,
            v.y / self.linear_scale,
            v.z / self.linear_scale,
            w.x / self.angular_scale,
            w.y / self.angular_scale,
            w.z / self.angular_scale,
        ];
        let d = self.deadband;
        let raw = u.map(|x| {
            let x = x.clamp(-1.0, 1.0);
            if x == 0.0 {
                0.0
            } else {
                x.signum() * (d + x.abs() * (1.0 - d))
            }
        });
        self.unpermute(&raw)
    }

    /// The action of button `b`, if any.
    pub fn button(&self, b: u32) -> Option<ButtonAction> {
        self.buttons.get(&b).copied()
    }

    /// The bit (`1 << button`) of the first button that does `action`, or 0 if none does.
    pub fn button_bit(&self, action: ButtonAction) -> u32 {
        self.buttons
            .iter()
            .find(|(_, a)| **a == action)
            .map_or(0, |(b, _)| 1 << b)
    }
}

#[cfg(test)]
mod tests {
    proptest::proptest! {
        /// Any text as a presets file: presets, or an error that starts with the file's name.
        #[test]
        fn random_text_as_presets_is_an_error_with_the_origin(text in "[-=\\[\\]a-z0-9.,\" \\n]{0,200}") {
            if let Err(e) = parse_presets(&text, "my-presets.toml") {
                proptest::prop_assert!(e.0.starts_with("my-presets.toml"), "{}", e.0);
            }
        }
    }

    use super::*;

    #[test]
    fn bundled_presets_parse_and_differ() {
        let all = parse_presets(PRESETS, "bundled").unwrap();
        for name in [
            "spin",
            "pyspacemouse",
            "robosuite",
            "ros-spacenav",
            "tool-frame",
        ] {
            assert!(all.contains_key(name), "{name}");
        }
        // Pushing the cap away from the user (HID −y) moves the tool forward (+x) in SPIN's
        // and ROS's convention; pyspacemouse reports it as +y; robosuite as −x.
        let away = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
        let r = Matrix3::identity();
        assert!((all["spin"].twist(&away, &r)[0] - 0.15).abs() < 1e-15);
        assert!((all["pyspacemouse"].twist(&away, &r)[1] - 0.15).abs() < 1e-15);
        assert!((all["robosuite"].twist(&away, &r)[0] + 0.15).abs() < 1e-15);
        // ROS normalises by 512: 350 counts is 0.68 of full speed.
        let ros = &all["ros-spacenav"];
        let raw = [0.0, -350.0 / ros.full_scale, 0.0, 0.0, 0.0, 0.0];
        assert!((ros.twist(&raw, &r)[0] - 0.15 * 350.0 / 512.0).abs() < 1e-15);
        assert!(preset("nope")
            .unwrap_err()
            .0
            .contains("valid presets: pyspacemouse"));
    }

    #[test]
    fn spin_preset_is_a_proper_rotation_of_the_device_frame() {
        // Translation and rotation use the same signed permutation, and it has det +1, so the
        // twist of a right-handed device motion is right-handed in the base frame.
        let m = Mapping::default();
        let mut p = Matrix3::zeros();
        for k in 0..3 {
            let mut e = [0.0; 6];
            e[k] = 1.0;
            let u = m.permute(&e);
            p.set_column(k, &Vector3::new(u[0], u[1], u[2]));
            let mut er = [0.0; 6];
            er[k + 3] = 1.0;
            let ur = m.permute(&er);
            assert_eq!([ur[3], ur[4], ur[5]], [u[0], u[1], u[2]]);
        }
        assert!((p.determinant() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn deadband_frame_and_inverse() {
        let m = Mapping::default();
        assert_eq!(m.deadband(0.04), 0.0);
        assert!((m.deadband(1.0) - 1.0).abs() < 1e-15);
        assert!((m.deadband(-0.525) + 0.5).abs() < 1e-12);
        // Tool frame: the tool turned by 90° about z turns the commanded velocity with it.
        let tool = preset("tool-frame").unwrap();
        let rz =
            *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2)
                .matrix();
        let away = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
        let t = tool.twist(&away, &rz);
        assert!((t[1] - 0.15).abs() < 1e-12 && t[0].abs() < 1e-12, "{t:?}");
        // deflection_for inverts twist (outside the deadband), in both frames.
        for m in [&m, &tool] {
            let want = Vector6::new(0.05, -0.1, 0.02, 0.3, 0.0, -0.2);
            let back = m.twist(&m.deflection_for(&want, &rz), &rz);
            assert!((back - want).norm() < 1e-12, "{}: {back:?}", m.name);
        }
    }

    #[test]
    fn the_dominant_axis_filter_passes_the_largest_deflection_alone() {
        let m = preset("spin-clutch").unwrap();
        assert!(m.dominant_axis && !Mapping::default().dominant_axis);
        // Away (−y: +vx) at 0.6 with a sideways 0.3 and a twist 0.4: only vx passes.
        let axes = [0.3, -0.6, 0.0, 0.0, 0.0, 0.4];
        let u = m.deflection(&axes);
        assert!(u[0] > 0.5 && u[1..].iter().all(|&x| x == 0.0), "{u:?}");
        // Without the filter all three pass.
        let all = Mapping::default().deflection(&axes);
        assert_eq!(all.iter().filter(|&&x| x != 0.0).count(), 3);
        // The rotation wins when it is the largest.
        let u = m.deflection(&[0.1, -0.2, 0.0, 0.0, 0.0, 0.7]);
        assert!(u[5] < -0.6 && u[..5].iter().all(|&x| x == 0.0), "{u:?}");
    }

    #[test]
    fn the_clutch_engages_the_device_only_while_held() {
        let m = preset("spin-clutch").unwrap();
        let clutch = 1 << 1;
        assert!(!m.engaged(0) && m.engaged(clutch) && m.engaged(clutch | 1));
        assert!(!m.engaged(1), "the grasp button is not the clutch");
        // Without a clutch button the device is always engaged.
        assert!(Mapping::default().engaged(0));
    }

    #[test]
    fn the_view_frame_turns_the_twist_with_the_operators_view() {
        // The operator stands on the robot's left (+y), facing it: their "away" is −y.
        let view =
            *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2)
                .matrix();
        let m = preset("spin-view").unwrap().with_view(view);
        let away = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
        let tool = Matrix3::identity();
        let t = m.twist(&away, &tool);
        assert!((t[1] + 0.15).abs() < 1e-12 && t[0].abs() < 1e-12, "{t:?}");
        // Up is up, and the inverse holds.
        let up = m.twist(&[0.0, 0.0, -1.0, 0.0, 0.0, 0.0], &tool);
        assert!((up[2] - 0.15).abs() < 1e-12, "{up:?}");
        let want = Vector6::new(0.05, -0.1, 0.02, 0.3, 0.0, -0.2);
        assert!((m.twist(&m.deflection_for(&want, &tool), &tool) - want).norm() < 1e-12);
        // The tool's orientation does not enter the view frame.
        let turned = *nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 1.0).matrix();
        assert_eq!(m.twist(&away, &turned), t);
    }

    #[test]
    fn bad_presets_name_the_problem() {
        let base = r#"[p]
description = "d"
axes = ["x", "y", "z", "rx", "ry", "rz"]
full_scale = 350.0
deadband = 0.1
linear_scale = 0.1
angular_scale = 0.5
frame = "base"
"#;
        assert!(parse_presets(base, "f.toml").is_ok());
        let cases = [
            (base.replace("\"rz\"]", "\"w\"]"), "axes[5] = 'w'"),
            (
                base.replace("deadband = 0.1", "deadband = 1.5"),
                "deadband = 1.5",
            ),
            (base.replace("\"base\"", "\"world\""), "frame = 'world'"),
            (
                base.replace("full_scale = 350.0", "full_scale = -1.0"),
                "full_scale = -1",
            ),
            (
                format!("{base}buttons = {{ 40 = \"grasp\" }}\n"),
                "button '40'",
            ),
            (
                format!("{base}buttons = {{ 0 = \"fly\" }}\n"),
                "button 0 = 'fly'",
            ),
            (format!("{base}speed = 3\n"), "unknown field"),
            (format!("{base}smoothing = 2.0\n"), "smoothing = 2"),
        ];
        for (text, expect) in cases {
            let e = parse_presets(&text, "f.toml").unwrap_err().0;
            assert!(e.contains(expect) && e.starts_with("f.toml"), "{e}");
        }
    }
}
