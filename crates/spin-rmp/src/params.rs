//! The controller's parameters: the `[rmp]` section of `params/spin.toml`.
//!
//! The file bundled with the source *is* the default (`RmpParams::default()` parses it), so
//! the documented file and the defaults cannot drift apart. Each field's meaning and formula
//! is documented in the file itself and at the leaf that uses it ([`crate::leaves`]).

use serde::Deserialize;

/// The bundled parameter file.
pub const DEFAULT_PARAMS: &str = include_str!("../../../params/spin.toml");

/// The parameter file: a version and the `[rmp]` section (later sections are read by the
/// crates they belong to).
#[derive(Clone, Debug, Deserialize)]
pub struct ParamsFile {
    /// File format version (1).
    pub version: u32,
    /// Controller parameters.
    pub rmp: RmpParams,
}

/// All RMP gains and metrics.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RmpParams {
    pub regularization: f64,
    pub max_joint_acceleration: f64,
    pub operator: OperatorParams,
    pub orientation_hold: AxisParams,
    pub goal_position: GoalPositionParams,
    pub goal_orientation: GoalOrientationParams,
    pub collision: BarrierParams,
    pub self_collision: BarrierParams,
    pub joint_limits: JointLimitParams,
    pub velocity_cap: VelocityCapParams,
    pub cspace: CspaceParams,
    pub hand: HandParams,
    pub damping: DampingParams,
    pub mimic: MimicParams,
}

impl RmpParams {
    /// These parameters for an arm `s` times the size of the bundled Panda they were tuned on
    /// (a robot file's `length_scale`; `s = 1` returns them unchanged, to the bit).
    ///
    /// Two rules, from the units alone:
    /// - **lengths** (m) times `s`: the leaves' ranges, gates and soft-normalisations, so each
    ///   leaf switches on, and turns isotropic, at the same fraction of the arm's size;
    /// - **metrics of the tasks on lengths** (the operator's linear part, the goal attractor,
    ///   the collision barriers) over `s²`: a length task's Jacobian is `s` times the Panda's
    ///   at the same joints, so its pulled-back metric `JᵀMJ` is `s²` times as large, while the
    ///   tasks on directions (the tool's axes, the operator's angular part) and the joint-space
    ///   leaves are unchanged by `s`. Without it a small arm weighs orientation and joint
    ///   limits `1/s²` times more against position than the Panda does (the SO-101, `s ≈ 0.42`:
    ///   5.8×, enough for the boosted goal orientation to hold the tool above its target).
    ///
    /// Gains and speeds are unchanged (the operators' device moves the tool as fast on every
    /// arm) except the barriers' push, which is a length per s² (see [`BarrierParams::scaled`]).
    pub fn scaled(&self, s: f64) -> RmpParams {
        RmpParams {
            operator: self.operator.scaled(s),
            goal_position: self.goal_position.scaled(s),
            goal_orientation: self.goal_orientation.scaled(s),
            collision: self.collision.scaled(s),
            self_collision: self.self_collision.scaled(s),
            ..self.clone()
        }
    }
}

impl Default for RmpParams {
    fn default() -> Self {
        parse(DEFAULT_PARAMS)
            .expect("the bundled params/spin.toml is valid")
            .rmp
    }
}

/// The parameter file format this program reads.
pub const VERSION: u32 = 1;

/// Why a parameter file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// Not TOML, or a section, key or type the format does not have (with the place).
    #[error("{0}")]
    Syntax(#[from] toml::de::Error),
    /// A version this build does not read.
    #[error("version = {0}: this spin reads parameter files of version {VERSION}")]
    Version(u32),
    /// A value out of its range: `[section] key = value` and the range.
    #[error("{0}")]
    Value(String),
}

/// Parses a parameter file's text and checks it: `version` is [`VERSION`], and every number of
/// the `[rmp]` section is finite and ≥ 0 — and > 0 where it divides or bounds (the
/// regulariser, the acceleration bound, length scales, epsilons, gates, radii, margins), with
/// `alpha_min` ≤ 1. (`kp = nan` froze the arm and was reported as a timeout.) Errors name the
/// key as `[section] key`.
pub fn parse(text: &str) -> Result<ParamsFile, ParamsError> {
    let file: ParamsFile = toml::from_str(text)?;
    if file.version != VERSION {
        return Err(ParamsError::Version(file.version));
    }
    let table: toml::Table = toml::from_str(text)?;
    if let Some(rmp) = table.get("rmp") {
        check_numbers("rmp", rmp).map_err(ParamsError::Value)?;
    }
    Ok(file)
}

/// Keys that must be > 0 (they divide, or bound something that must not vanish).
fn strictly_positive(key: &str) -> bool {
    [
        "length_",
        "sigma_",
        "epsilon",
        "velocity_gate",
        "radius",
        "distance_min",
    ]
    .iter()
    .any(|p| key.starts_with(p))
        || [
            "regularization",
            "max_joint_acceleration",
            "theta_cap",
            "margin",
        ]
        .contains(&key)
}

fn check_numbers(section: &str, v: &toml::Value) -> Result<(), String> {
    let toml::Value::Table(t) = v else {
        return Ok(());
    };
    for (key, v) in t {
        let x = match v {
            toml::Value::Table(_) => {
                check_numbers(&format!("{section}.{key}"), v)?;
                continue;
            }
            toml::Value::Float(x) => *x,
            toml::Value::Integer(i) => *i as f64,
            _ => continue,
        };
        let bad = if !x.is_finite() || x < 0.0 {
            Some("a finite number ≥ 0")
        } else if x == 0.0 && strictly_positive(key) {
            Some("> 0")
        } else if key == "alpha_min" && x > 1.0 {
            Some("in [0, 1]")
        } else {
            None
        };
        if let Some(must) = bad {
            return Err(format!("[{section}] {key} = {x}: must be {must}"));
        }
    }
    Ok(())
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct OperatorParams {
    pub kp: f64,
    pub kv: f64,
    pub metric_linear: f64,
    pub metric_angular: f64,
    pub max_position_error: f64,
    pub max_rotation_error: f64,
}

impl OperatorParams {
    /// For an arm `s` times the Panda's size ([`RmpParams::scaled`]): the reference pose's
    /// lead `max_position_error` times `s`, the linear metric `μ_v` over `s²`; the gains and
    /// the angular part unchanged.
    pub fn scaled(&self, s: f64) -> OperatorParams {
        OperatorParams {
            metric_linear: self.metric_linear / (s * s),
            max_position_error: self.max_position_error * s,
            ..self.clone()
        }
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct AxisParams {
    pub kp: f64,
    pub kd: f64,
    pub metric: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct GoalPositionParams {
    pub kp: f64,
    pub kd: f64,
    pub epsilon: f64,
    pub metric_near: f64,
    pub metric_far: f64,
    pub sigma_alpha: f64,
    pub alpha_min: f64,
    pub boost: f64,
    pub sigma_boost: f64,
}

impl GoalPositionParams {
    /// These parameters for an arm `s` times the size of the Panda they were tuned on
    /// ([`RmpParams::scaled`]): the attractor's lengths — the soft-normalisation `ε` and the
    /// metric's widths `σ_α`, `σ_b` — times `s`, so that its pull turns proportional, and its
    /// metric isotropic, at the same fraction of the arm's size; the metrics `μ_near`, `μ_far`
    /// over `s²` (a length task); `kp`, `kd` unchanged, so it moves at the speed it moves on
    /// the Panda (kp/kd far from the goal), as the operators' device does. Then
    /// [`crate::leaves::goal_position`] at `s·x` is the original's pull at `x` with `1/s²` its
    /// metric.
    pub fn scaled(&self, s: f64) -> GoalPositionParams {
        GoalPositionParams {
            epsilon: self.epsilon * s,
            sigma_alpha: self.sigma_alpha * s,
            sigma_boost: self.sigma_boost * s,
            metric_near: self.metric_near / (s * s),
            metric_far: self.metric_far / (s * s),
            ..self.clone()
        }
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct GoalOrientationParams {
    pub kp: f64,
    pub kd: f64,
    pub metric: f64,
    pub boost: f64,
    pub sigma_boost: f64,
}

impl GoalOrientationParams {
    /// For an arm `s` times the Panda's size ([`RmpParams::scaled`]): the width `σ_b` of the
    /// boost near the goal, a position error, times `s`; the rest (a task on the tool's axes,
    /// which have no length) unchanged.
    pub fn scaled(&self, s: f64) -> GoalOrientationParams {
        GoalOrientationParams {
            sigma_boost: self.sigma_boost * s,
            ..self.clone()
        }
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct BarrierParams {
    pub kp: f64,
    pub length_p: f64,
    pub kd: f64,
    pub length_d: f64,
    pub epsilon_d: f64,
    pub velocity_gate: f64,
    pub metric: f64,
    pub length_m: f64,
    pub epsilon_m: f64,
    pub radius: f64,
    pub distance_min: f64,
}

impl BarrierParams {
    /// These parameters for an arm `s` times the size of the one they were tuned on (the
    /// bundled Panda; a robot file's `length_scale`): every length (`length_p`, `length_d`,
    /// `length_m`, `radius`, `distance_min`), the push `kp` (m/s²) and the velocity gate
    /// `velocity_gate` (m/s) times `s`; `kd` (1/s) and the ε's unchanged; `metric` over `s²`
    /// (a length task, [`RmpParams::scaled`]). Then [`crate::leaves::barrier`] at `(s·d, s·ḋ)`
    /// is `(s·ẍ, m/s²)` of the original at `(d, ḋ)`: an arm and scene scaled by `s`, moving at
    /// the same times, feel the same barrier at the same fraction of their size, and it weighs
    /// as much in their joint space.
    pub fn scaled(&self, s: f64) -> BarrierParams {
        BarrierParams {
            kp: self.kp * s,
            length_p: self.length_p * s,
            length_d: self.length_d * s,
            velocity_gate: self.velocity_gate * s,
            length_m: self.length_m * s,
            radius: self.radius * s,
            distance_min: self.distance_min * s,
            metric: self.metric / (s * s),
            ..self.clone()
        }
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct JointLimitParams {
    pub kp: f64,
    pub length_p: f64,
    pub epsilon_p: f64,
    pub kd: f64,
    pub metric: f64,
    pub length_m: f64,
    pub epsilon_m: f64,
    pub velocity_gate: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct VelocityCapParams {
    pub margin: f64,
    pub kd: f64,
    pub metric: f64,
    pub epsilon: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CspaceParams {
    pub kp: f64,
    pub kd: f64,
    pub metric: f64,
    pub theta_cap: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct HandParams {
    pub kp: f64,
    pub kv: f64,
    pub metric: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct DampingParams {
    pub kd: f64,
    pub metric: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MimicParams {
    pub kp: f64,
    pub kd: f64,
    pub metric: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(line_start: &str, replacement: &str) -> String {
        let mut done = false;
        let text: Vec<String> = DEFAULT_PARAMS
            .lines()
            .map(|l| {
                if !done && l.starts_with(line_start) {
                    done = true;
                    replacement.to_string()
                } else {
                    l.to_string()
                }
            })
            .collect();
        assert!(done, "no line starts with {line_start}");
        text.join("\n")
    }

    proptest::proptest! {
        /// Random text, and the bundled file with a byte changed: a parse or an error, never
        /// a panic; an accepted file passes the checks.
        #[test]
        fn any_text_parses_or_says_why(pos in 0usize..20_000, byte in 32u8..127) {
            let mut bytes = DEFAULT_PARAMS.as_bytes().to_vec();
            let k = pos % bytes.len();
            bytes[k] = byte;
            let text = String::from_utf8_lossy(&bytes);
            match parse(&text) {
                Ok(f) => proptest::prop_assert!(f.rmp.max_joint_acceleration > 0.0),
                Err(e) => proptest::prop_assert!(!e.to_string().is_empty()),
            }
        }
    }

    /// `RmpParams::scaled`: the Panda (`s = 1`) is unchanged to the bit; on another size
    /// every metric of a task on lengths is `1/s²` times (so `s²·μ`, its pull-back through a
    /// Jacobian `s` times the Panda's, is the Panda's), and the metrics of the tasks on
    /// directions and joints, which have no length, are not scaled.
    #[test]
    fn scaling_keeps_the_panda_and_each_length_tasks_pulled_back_metric() {
        let p = RmpParams::default();
        assert_eq!(p.scaled(1.0), p);
        for s in [0.04, 0.417, 0.935, 3.0, 20.0] {
            let q = p.scaled(s);
            let same = |scaled: f64, original: f64| {
                assert!(
                    (scaled * s * s - original).abs() <= 1e-12 * original,
                    "s = {s}"
                );
            };
            same(q.operator.metric_linear, p.operator.metric_linear);
            same(q.goal_position.metric_near, p.goal_position.metric_near);
            same(q.goal_position.metric_far, p.goal_position.metric_far);
            same(q.collision.metric, p.collision.metric);
            same(q.self_collision.metric, p.self_collision.metric);
            assert_eq!(q.operator.metric_angular, p.operator.metric_angular);
            assert_eq!(q.orientation_hold, p.orientation_hold);
            assert_eq!(q.goal_orientation.metric, p.goal_orientation.metric);
            assert_eq!(q.joint_limits, p.joint_limits);
            assert_eq!(q.cspace, p.cspace);
            let length = q.goal_orientation.sigma_boost / s;
            assert!((length - p.goal_orientation.sigma_boost).abs() <= 1e-15);
            let length = q.operator.max_position_error / s;
            assert!((length - p.operator.max_position_error).abs() <= 1e-15);
        }
    }

    #[test]
    fn bad_numbers_and_versions_are_refused_with_the_key() {
        assert!(parse(DEFAULT_PARAMS).is_ok());
        let err = |text: &str| parse(text).unwrap_err().to_string();
        let e = err(&with("kp = 900.0", "kp = nan"));
        assert!(
            e.contains("[rmp.operator] kp = NaN: must be a finite number ≥ 0"),
            "{e}"
        );
        let e = err(&with(
            "max_joint_acceleration",
            "max_joint_acceleration = 0",
        ));
        assert!(
            e.contains("[rmp] max_joint_acceleration = 0: must be > 0"),
            "{e}"
        );
        let e = err(&with("epsilon = 0.075", "epsilon = 0.0"));
        assert!(
            e.contains("[rmp.goal_position] epsilon = 0: must be > 0"),
            "{e}"
        );
        let e = err(&with("kd = 85.0", "kd = -1.0"));
        assert!(e.contains("[rmp.goal_position] kd = -1"), "{e}");
        let v = parse(&with("version = 1", "version = 99")).unwrap_err();
        assert!(matches!(v, ParamsError::Version(99)), "{v}");
        let e = v.to_string();
        assert!(e.contains("version = 99") && e.contains("version 1"), "{e}");
    }
}
