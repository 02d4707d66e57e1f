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

impl Default for RmpParams {
    fn default() -> Self {
        parse(DEFAULT_PARAMS)
            .expect("the bundled params/spin.toml is valid")
            .rmp
    }
}

/// Parses a parameter file's text.
pub fn parse(text: &str) -> Result<ParamsFile, toml::de::Error> {
    toml::from_str(text)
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
