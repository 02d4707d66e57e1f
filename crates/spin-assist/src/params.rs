//! The `[belief]`, `[confirmation]`, `[guidance]` and `[arbitration]` sections of `params/spin.toml` (the bundled file is the
//! default, as for the controller's `[rmp]` section).

use crate::belief::{BeliefParams, StepSize};
use crate::confirmation::ConfirmationParams;
use crate::methods::ArbitrationParams;
use serde::Deserialize;
use strum::{EnumString, IntoStaticStr, VariantArray, VariantNames};

#[derive(Deserialize)]
struct File {
    belief: BeliefSection,
    confirmation: ConfirmationSection,
    guidance: GuidanceSection,
    arbitration: ArbitrationSection,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BeliefSection {
    beta: f64,
    switch_rate: f64,
    step: String,
    kl_bound: f64,
    eta: f64,
    floor: f64,
    update_period: f64,
    deadband: f64,
    user_threshold: f64,
    angular_weight: f64,
    min_norm: f64,
    min_speed: f64,
    stall_time: f64,
    likelihood: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfirmationSection {
    strength: f64,
    decay: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GuidanceSection {
    attractor: String,
    lookahead: f64,
    pregrasp: f64,
    smoothing: f64,
    fade_time: f64,
    cell: f64,
    clearance: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ArbitrationSection {
    kappa: f64,
    alpha: f64,
}

/// Belief and arbitration parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssistParams {
    /// The filter.
    pub belief: BeliefParams,
    /// Belief → weights.
    pub arbitration: ArbitrationParams,
    /// Shortest time between belief updates (s).
    pub update_period: f64,
    /// Normalised deflection below which input is neither evidence nor a command.
    pub deadband: f64,
    /// τ of the `user` hypothesis' cost.
    pub user_threshold: f64,
    /// c_ω of the angular cost term.
    pub angular_weight: f64,
    /// Below this norm an operator velocity has no direction.
    pub min_norm: f64,
    /// A goal predicting a slower tool than this (m/s) predicts nothing.
    pub min_speed: f64,
    /// Time constant of the tracking deficit (s).
    pub stall_time: f64,
    /// Where the goals' predicted motion comes from.
    pub likelihood: Likelihood,
    /// The goal attractors and their geodesic field.
    pub guidance: GuidanceParams,
    /// E-SPIN's explicit selections as evidence.
    pub confirmation: ConfirmationParams,
}

/// The smallest voxel of the geodesic field (m): its grid covers the arm's workspace (a
/// couple of metres a side), at 5 mm tens of millions of voxels, the most that fits a
/// laptop's memory.
pub const MIN_CELL: f64 = 0.005;

/// Where the goal attractors pull (the `[guidance]` section).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuidanceParams {
    /// Straight at the grasp point, or along the geodesic field's way in.
    pub attractor: Attractor,
    /// How far ahead on the way the guided attractor pulls (m).
    pub lookahead: f64,
    /// The pre-grasp point's distance back along the approach axis (m).
    pub pregrasp: f64,
    /// Time constant of the look-ahead point's low-pass (s).
    pub smoothing: f64,
    /// Time over which a goal without a way fades out, or back in (s).
    pub fade_time: f64,
    /// Voxel size of the geodesic field (m).
    pub cell: f64,
    /// Clearance of the field's free voxels (m).
    pub clearance: f64,
}

impl GuidanceParams {
    /// These parameters for an arm `s` times the size of the Panda they were tuned on (a
    /// robot file's `length_scale`): the lengths `lookahead`, `pregrasp`, `cell` and
    /// `clearance` times `s`, the times unchanged — the field of a scene scaled by `s` has the
    /// same voxels and the same ways, scaled. The voxel stays at least [`MIN_CELL`]: the
    /// grid's margins round the task are not scaled, so a smaller voxel could outgrow memory.
    pub fn scaled(&self, s: f64) -> GuidanceParams {
        GuidanceParams {
            lookahead: self.lookahead * s,
            pregrasp: self.pregrasp * s,
            cell: (self.cell * s).max(MIN_CELL.min(self.cell)),
            clearance: self.clearance * s,
            ..*self
        }
    }
}

/// Where a goal's position attractor pulls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Attractor {
    /// At the grasp point (the paper's attractor).
    Straight,
    /// At a look-ahead point on the geodesic field's way to the pre-grasp point, then down
    /// the approach axis.
    Geodesic,
}

/// The source of each goal's predicted linear tool motion in the likelihood.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, VariantArray,
)]
#[strum(serialize_all = "lowercase", ascii_case_insensitive)]
pub enum Likelihood {
    /// A resolve of the goal's attractor with the geometry leaves (the paper's).
    Myopic,
    /// The descent direction of the goal's cost-to-go through free space.
    Geodesic,
    /// Javdani et al.'s cost-to-go progress with a Euclidean cost-to-go (the baseline):
    /// `Q_g − V_g = |v|Δt + C_g(x + vΔt) − C_g(x) ≈ |v|Δt (1 − cos∠(v, g − x))`, normalised
    /// by `|v|Δt`: the misalignment with the straight line to the goal, which ignores both
    /// the robot and the obstacles.
    Javdani,
}

impl Likelihood {
    /// Every likelihood, in the order reports list them.
    pub const ALL: &'static [Likelihood] = <Likelihood as strum::VariantArray>::VARIANTS;

    /// The name used in files and on the command line: `myopic`, `geodesic` or `javdani`.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// By name ([`spin_model::names::parse`]); the error lists the valid names.
    pub fn parse(name: &str) -> Result<Likelihood, spin_model::names::UnknownName> {
        spin_model::names::parse(name)
    }
}

impl spin_model::names::Named for Likelihood {
    const WHAT: &'static str = "likelihood";
}

impl Default for AssistParams {
    fn default() -> Self {
        parse(spin_rmp::params::DEFAULT_PARAMS).expect("the bundled params/spin.toml is valid")
    }
}

pub use spin_rmp::params::ParamsError;

/// Reads the sections from a parameter file's text; errors say which value is wrong.
pub fn parse(text: &str) -> Result<AssistParams, ParamsError> {
    let f: File = toml::from_str(text)?;
    let (b, g, a) = (f.belief, f.guidance, f.arbitration);
    let step = check_belief(&b).map_err(ParamsError::Value)?;
    let attractor = check_guidance(&b, &g).map_err(ParamsError::Value)?;
    check_arbitration(&a).map_err(ParamsError::Value)?;
    let c = f.confirmation;
    if !(c.strength.is_finite() && c.strength >= 0.0) {
        return Err(ParamsError::Value(format!(
            "[confirmation] strength = {} must be a finite number ≥ 0 (nats)",
            c.strength
        )));
    }
    if !(c.decay.is_finite() && c.decay > 0.0) {
        return Err(ParamsError::Value(format!(
            "[confirmation] decay = {} must be a finite number > 0 (s)",
            c.decay
        )));
    }
    Ok(AssistParams {
        belief: BeliefParams {
            beta: b.beta,
            switch_rate: b.switch_rate,
            step,
            floor: b.floor,
        },
        arbitration: ArbitrationParams {
            kappa: a.kappa,
            alpha: a.alpha,
        },
        update_period: b.update_period,
        deadband: b.deadband,
        user_threshold: b.user_threshold,
        angular_weight: b.angular_weight,
        min_norm: b.min_norm,
        min_speed: b.min_speed,
        stall_time: b.stall_time,
        likelihood: Likelihood::parse(&b.likelihood)
            .map_err(|e| ParamsError::Value(format!("[belief] {e}")))?,
        guidance: GuidanceParams {
            attractor,
            lookahead: g.lookahead,
            pregrasp: g.pregrasp,
            smoothing: g.smoothing,
            fade_time: g.fade_time,
            cell: g.cell,
            clearance: g.clearance,
        },
        confirmation: ConfirmationParams {
            strength: c.strength,
            decay: c.decay,
        },
    })
}

/// The `[belief]` numbers checked; its step-size rule.
fn check_belief(b: &BeliefSection) -> Result<StepSize, String> {
    let step = match b.step.as_str() {
        "kl_bound" => StepSize::KlBound(b.kl_bound),
        "fixed" if b.eta > 0.0 && b.eta <= 1.0 => StepSize::Fixed(b.eta),
        "fixed" => return Err(format!("[belief] eta = {} must be in (0, 1]", b.eta)),
        other => {
            return Err(format!(
                "[belief] step = \"{other}\": expected \"kl_bound\" or \"fixed\""
            ))
        }
    };
    for (name, v) in [
        ("beta", b.beta),
        ("switch_rate", b.switch_rate),
        ("kl_bound", b.kl_bound),
        ("floor", b.floor),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("[belief] {name} = {v} must be a finite number ≥ 0"));
        }
    }
    // Every hypothesis keeps at least the floor: a dozen of them must fit under 1 with room.
    if b.floor > 0.05 {
        return Err(format!(
            "[belief] floor = {} must be at most 0.05 (each hypothesis keeps it)",
            b.floor
        ));
    }
    // Without a floor and without switching a hypothesis can reach 0, and the KL step of
    // the update is then undefined (the belief became NaN).
    if b.floor == 0.0 && b.switch_rate == 0.0 {
        return Err(
            "[belief] floor = 0 with switch_rate = 0: a hypothesis can reach probability 0, \
             where the update is undefined; give one of them a value > 0"
                .into(),
        );
    }
    Ok(step)
}

/// The `[guidance]` numbers (and the belief's stall detection) checked; its attractor.
fn check_guidance(b: &BeliefSection, g: &GuidanceSection) -> Result<Attractor, String> {
    let attractor = match g.attractor.as_str() {
        "straight" => Attractor::Straight,
        "geodesic" => Attractor::Geodesic,
        other => {
            return Err(format!(
                "[guidance] attractor = \"{other}\": expected \"straight\" or \"geodesic\""
            ))
        }
    };
    if !(MIN_CELL..=1.0).contains(&g.cell) {
        return Err(format!(
            "[guidance] cell = {} must be between {MIN_CELL} and 1 m (the voxel size of the field)",
            g.cell
        ));
    }
    for (name, v) in [
        ("[belief] min_speed", b.min_speed),
        ("[belief] stall_time", b.stall_time),
        ("[guidance] lookahead", g.lookahead),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{name} = {v} must be a finite number > 0"));
        }
    }
    for (name, v) in [
        ("pregrasp", g.pregrasp),
        ("smoothing", g.smoothing),
        ("fade_time", g.fade_time),
        ("clearance", g.clearance),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!(
                "[guidance] {name} = {v} must be a finite number ≥ 0"
            ));
        }
    }
    Ok(attractor)
}

/// The `[arbitration]` weights checked: each in `[0, 1]`.
fn check_arbitration(a: &ArbitrationSection) -> Result<(), String> {
    for (name, v) in [("kappa", a.kappa), ("alpha", a.alpha)] {
        if !(0.0..=1.0).contains(&v) {
            return Err(format!("[arbitration] {name} = {v} must be in [0, 1]"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_defaults_and_bad_values() {
        let p = AssistParams::default();
        assert_eq!(p.belief.step, StepSize::KlBound(0.3));
        assert_eq!(p.arbitration.alpha, 0.5);
        let bad: Vec<&str> = spin_rmp::params::DEFAULT_PARAMS
            .lines()
            .map(|l| {
                if l.starts_with("kappa = ") {
                    "kappa = 1.5"
                } else {
                    l
                }
            })
            .collect();
        let bad = bad.join("\n");
        assert!(parse(&bad)
            .unwrap_err()
            .to_string()
            .contains("[arbitration] kappa = 1.5"));
        let bad =
            spin_rmp::params::DEFAULT_PARAMS.replace("step = \"kl_bound\"", "step = \"adaptive\"");
        assert!(parse(&bad)
            .unwrap_err()
            .to_string()
            .contains("expected \"kl_bound\" or \"fixed\""));
        assert_eq!(p.guidance.attractor, Attractor::Geodesic);
        let bad = spin_rmp::params::DEFAULT_PARAMS
            .replace("attractor = \"geodesic\"", "attractor = \"magnetic\"");
        assert!(parse(&bad)
            .unwrap_err()
            .to_string()
            .contains("[guidance] attractor = \"magnetic\""));
        let line = |start: &str, with: &str| -> String {
            let text: Vec<&str> = spin_rmp::params::DEFAULT_PARAMS
                .lines()
                .map(|l| if l.starts_with(start) { with } else { l })
                .collect();
            text.join("\n")
        };
        assert!(parse(&line("floor = ", "floor = 1"))
            .unwrap_err()
            .to_string()
            .contains("[belief] floor = 1 must be at most 0.05"));
        let none =
            line("floor = ", "floor = 0").replace("switch_rate = 0.1 ", "switch_rate = 0.0 ");
        assert!(parse(&none)
            .unwrap_err()
            .to_string()
            .contains("floor = 0 with switch_rate = 0"));
        assert!(parse(&line("floor = ", "floor = 0")).is_ok());
        assert_eq!(p.confirmation.decay, 0.3);
        assert!(parse(&line("decay = ", "decay = 0"))
            .unwrap_err()
            .to_string()
            .contains("[confirmation] decay = 0 must be a finite number > 0"));
    }
}
