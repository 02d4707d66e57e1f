//! Offline replay of an input log through a method: the log's samples at the log's own timing,
//! behind the [`Watchdog`], into the controller and a backend, with the full [`Trace`].
//!
//! Under the method the log was recorded with (same scene, parameters and backend) a replay
//! of a SPIN session log reproduces the session, and [`crate::input::verify`] checks it
//! state by state. Under another method it is an *open-loop counterfactual*: the person
//! reacted to what the original run did, not to this one — a replay can say what the method
//! does with that input, not what the person would have done with that method.

use crate::episode::{self, EpisodeConfig, EpisodeResult, Trace};
use crate::eval::BackendKind;
use crate::input::{verify, LogInput, Verification, Watchdog};
use spin_assist::geodesic::GeodesicField;
use spin_assist::{AssistParams, Controller, Method};
use spin_io::log::InputLog;
use spin_io::mapping::Mapping;
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use std::sync::Arc;

/// How long the input holds after a log's last sample before the replay ends (s): long enough
/// for a success hold (0.3 s) under way to complete.
pub const GRACE: f64 = 0.5;

/// What to replay and how.
pub struct ReplaySpec<'a> {
    /// The scene the log was recorded in.
    pub scene: &'a Scene,
    /// The log.
    pub log: &'a InputLog,
    /// The device mapping.
    pub mapping: &'a Mapping,
    /// The method to replay through.
    pub method: Method,
    /// The operator's action space.
    pub action_space: ActionSpace,
    /// Controller parameters.
    pub rmp: &'a RmpParams,
    /// Belief and arbitration parameters.
    pub assist: &'a AssistParams,
    /// The backend.
    pub backend: BackendKind,
    /// A prebuilt geodesic field for the scene (built if `None` and needed).
    pub field: Option<Arc<GeodesicField>>,
}

/// A replay's result.
#[derive(Clone, Debug)]
pub struct Replay {
    /// The episode, its trace included.
    pub result: EpisodeResult,
    /// Whether it reproduced the recorded states.
    pub verification: Verification,
    /// How often the watchdog zeroed the input.
    pub watchdog_trips: usize,
}

impl Replay {
    /// The trace (always recorded by a replay).
    pub fn trace(&self) -> &Trace {
        self.result
            .trace
            .as_ref()
            .expect("replays record their trace")
    }
}

/// Replays `spec.log` through `spec.method`.
pub fn replay(spec: &ReplaySpec) -> Replay {
    let scene = spec.scene;
    let cfg = EpisodeConfig {
        timeout: spec.log.duration() + GRACE + 1.0,
        action_space: spec.action_space,
        record_trace: true,
        ..EpisodeConfig::default()
    };
    let mut controller = Controller::new(
        scene,
        spec.method,
        spec.action_space,
        spec.rmp.clone(),
        *spec.assist,
    )
    .with_oracle_target(scene.true_target);
    if let Some(field) = &spec.field {
        controller = controller.with_geodesic_field(field.clone());
    }
    let mut backend = spec.backend.build(scene, cfg.dt);
    let mut input = Watchdog::new(LogInput::new(spec.log, GRACE));
    let result = episode::run(
        scene,
        &mut controller,
        &mut input,
        spec.mapping,
        backend.as_mut(),
        &cfg,
    );
    let verification = verify(
        spec.log,
        result.trace.as_ref().expect("record_trace was set"),
    );
    Replay {
        result,
        verification,
        watchdog_trips: input.trips,
    }
}
