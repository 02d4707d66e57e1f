//! Device axes → operator twist: a signed axis permutation, a deadband, per-axis scale, a frame
//! (robot base or tool) and button actions, read from a presets file. The bundled presets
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
            if !(0.0..1.0).contains(&spec.deadband) {
                return Err(at(format!("deadband = {}: must be in [0, 1)", spec.deadband)));
            }
            let frame = match spec.frame.as_str() {
                "base" => Frame::Base,
                "tool" => Frame::Tool,
                other => return Err(at(format!("frame = '{other}': expected \"base\" or \"tool\""))),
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
                    other => {
                        return Err(at(format!(
                            "button {n} = '{other}': expected grasp, assist or reset"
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

    /// The deflection in twist order after the permutation, clipping to [−1, 1] and the
    /// deadband: what the twist is made of, and what the belief weighs evidence by.
    pub fn deflection(&self, axes: &[f64; 6]) -> [f64; 6] {
        self.permute(axes)
            .map(|x| self.deadband(x.clamp(-1.0, 1.0)))
    }

    /// The twist `[v; ω]` (base frame) for device axes `axes` (normalised, HID frame) with the
    /// tool at orientation `tool_rotation` (used in the tool frame only).
    pub fn twist(&self, axes: &[f64; 6], tool_rotation: &Matrix3<f64>) -> Vector6<f64> {
        let u = self.deflection(axes);
        let mut v = Vector3::new(u[0], u[1], u[2]) * self.linear_scale;
        let mut w = Vector3::new(u[3], u[4], u[5]) * self.angular_scale;
        if self.frame == Frame::Tool {
            v = tool_rotation * v;
            w = tool_rotation * w;
        }
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }

    /// The deflection a twist needs (base frame, tool at `tool_rotation`): the inverse of
    /// [`Mapping::twist`] outside the deadband, for synthetic operators that think in tool
    /// velocities and must move the device.
    pub fn deflection_for(&self, twist: &Vector6<f64>, tool_rotation: &Matrix3<f64>) -> [f64; 6] {
        let mut v = twist.fixed_rows::<3>(0).into_owned();
        let mut w = twist.fixed_rows::<3>(3).into_owned();
        if self.frame == Frame::Tool {
            v = tool_rotation.transpose() * v;
            w = tool_rotation.transpose() * w;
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
        ];
        for (text, expect) in cases {
            let e = parse_presets(&text, "f.toml").unwrap_err().0;
            assert!(e.contains(expect) && e.starts_with("f.toml"), "{e}");
        }
    }
}
