//! Which backend a session runs on, by name: the one factory of backends.

use crate::{Backend, DynamicSim, KinematicSim, Mismatch, RapierSim};
use spin_model::names::UnknownName;
use spin_scene::Scene;

/// Which simulation backend a session runs on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BackendKind {
    /// [`KinematicSim`].
    Kinematic,
    /// [`DynamicSim`] with this mismatch.
    Dynamic(Mismatch),
    /// [`RapierSim`]: the arm as a rapier multibody among the scene's static colliders.
    Rapier,
}

impl BackendKind {
    /// The mismatch of the `dynamic` backend as the CLI names it: a plant 5 % heavier than
    /// the controller's model, with viscous friction at 0.2/s and Coulomb friction of
    /// 0.05 rad/s², each times the joint's inertia `M_jj` at the start (Panda at its ready
    /// posture: 0.11 and 0.027 N·m on the first joint, 0.0014 and 0.0003 N·m on the
    /// seventh).
    pub const DYNAMIC: BackendKind = BackendKind::Dynamic(Mismatch {
        inertia_scale: 1.05,
        viscous_rate: 0.2,
        coulomb_accel: 0.05,
    });

    /// The names [`BackendKind::parse`] reads, in the order help texts list them.
    pub const NAMES: &'static [&'static str] = &["kinematic", "dynamic", "rapier"];

    /// By name, case-insensitively: `kinematic`, `dynamic` ([`BackendKind::DYNAMIC`]) or
    /// `rapier`; the error lists them. (Not a [`spin_model::names::Named`] choice: `dynamic`
    /// carries its mismatch.)
    pub fn parse(name: &str) -> Result<BackendKind, UnknownName> {
        match name.to_ascii_lowercase().as_str() {
            "kinematic" => Ok(BackendKind::Kinematic),
            "dynamic" => Ok(BackendKind::DYNAMIC),
            "rapier" => Ok(BackendKind::Rapier),
            _ => Err(UnknownName {
                what: "backend",
                text: name.to_owned(),
                valid: BackendKind::NAMES,
            }),
        }
    }

    /// The name [`BackendKind::parse`] reads; a dynamic backend of another mismatch than
    /// [`BackendKind::DYNAMIC`]'s is named with its numbers (and cannot be parsed back).
    pub fn name(&self) -> String {
        match *self {
            BackendKind::Kinematic => "kinematic".into(),
            BackendKind::Dynamic(_) if *self == BackendKind::DYNAMIC => "dynamic".into(),
            BackendKind::Dynamic(m) => format!(
                "dynamic(inertia_scale={}, viscous_rate={}, coulomb_accel={})",
                m.inertia_scale, m.viscous_rate, m.coulomb_accel
            ),
            BackendKind::Rapier => "rapier".into(),
        }
    }

    /// A backend of this kind at `scene`'s start state with step `dt`.
    pub fn build(&self, scene: &Scene, dt: f64) -> Box<dyn Backend + Send + Sync> {
        match *self {
            BackendKind::Kinematic => Box::new(KinematicSim::new(scene.start.clone(), dt)),
            BackendKind::Dynamic(m) => Box::new(DynamicSim::new(
                &scene.robot.robot,
                scene.start.clone(),
                dt,
                m,
            )),
            BackendKind::Rapier => Box::new(RapierSim::new(scene, scene.start.clone(), dt)),
        }
    }
}
