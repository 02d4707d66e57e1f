//! Offline replay of an input log through a method: the log's samples at the log's own timing,
//! behind the [`Watchdog`], into the controller and a backend, with the full [`Trace`].
//!
//! Under the method the log was recorded with (same scene, parameters and backend) a replay
//! of a SPIN session log reproduces the session, and [`crate::input::verify`] checks it
//! state by state. Under another method it is an *open-loop counterfactual*: the person
//! reacted to what the original run did, not to this one — a replay can say what the method
//! does with that input, not what the person would have done with that method.

use crate::episode::{self, EpisodeConfig, EpisodeResult, Trace};
use crate::input::{verify, LogInput, Verification, Watchdog};
use crate::SessionSpec;
use spin_assist::geodesic::GeodesicField;
use spin_io::log::InputLog;
use std::sync::Arc;

/// How long the input holds after a log's last sample before the replay ends (s): long enough
/// for a success hold (0.3 s) under way to complete.
pub const GRACE: f64 = 0.5;

/// What to replay and how.
pub struct ReplaySpec<'a> {
    /// The session to replay the log in (method, parameters, backend, mapping, …).
    pub session: SessionSpec<'a>,
    /// The log.
    pub log: &'a InputLog,
    /// A prebuilt geodesic field for the scene (built if `None` and needed).
    pub field: Option<Arc<GeodesicField>>,
    /// Whether the result keeps the episode's [`Trace`] (for figures and recordings). It is
    /// recorded anyway when the log has recorded states to verify against, and dropped
    /// after: a long log replayed only for its metrics costs no memory per step.
    pub keep_trace: bool,
}

/// A replay's result.
#[derive(Clone, Debug)]
pub struct Replay {
    /// The episode, its trace included if [`ReplaySpec::keep_trace`].
    pub result: EpisodeResult,
    /// Whether it reproduced the recorded states.
    pub verification: Verification,
    /// How often the watchdog zeroed the input.
    pub watchdog_trips: usize,
}

impl Replay {
    /// The trace, if [`ReplaySpec::keep_trace`] asked for it.
    pub fn trace(&self) -> Option<&Trace> {
        self.result.trace.as_ref()
    }
}

/// Replays `spec.log` in `spec.session`.
pub fn replay(spec: &ReplaySpec) -> Replay {
    let session = &spec.session;
    let cfg = EpisodeConfig {
        timeout: spec.log.duration() + GRACE + 1.0,
        record_trace: spec.keep_trace || !spec.log.states.is_empty(),
        // The trace holds the belief; the result's own copy would double it.
        record_belief: false,
        ..session.episode_config()
    };
    let mut controller = session.controller(spec.field.clone());
    let mut backend = session.backend(cfg.dt);
    let mut input = Watchdog::new(LogInput::new(spec.log, GRACE));
    let mut result = episode::run(
        session.scene,
        &mut controller,
        &mut input,
        session.mapping,
        backend.as_mut(),
        &cfg,
    );
    let verification = match &result.trace {
        Some(trace) => verify(spec.log, trace),
        None => Verification::NoState,
    };
    if !spec.keep_trace {
        result.trace = None;
    }
    Replay {
        result,
        verification,
        watchdog_trips: input.trips,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spin_io::log::Sample;
    use spin_scene::Scene;

    /// 20 s of a device pushed round a circle at 1 kHz, with no recorded state.
    fn circling() -> InputLog {
        InputLog {
            metadata: Default::default(),
            samples: (0..20_000)
                .map(|i| {
                    let t = i as f64 * 1e-3;
                    Sample {
                        t,
                        axes: [-0.5 * t.sin(), 0.5 * t.cos(), 0.0, 0.0, 0.0, 0.0],
                        buttons: 0,
                    }
                })
                .collect(),
            states: Vec::new(),
        }
    }

    #[test]
    fn a_replay_for_its_metrics_keeps_no_history_and_gives_the_same_metrics() {
        let scene = Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/toy.toml"
        )))
        .unwrap();
        let log = circling();
        let params = crate::Params::load(None).unwrap();
        let session = SessionSpec::new(
            &scene.file,
            &scene,
            spin_assist::Method::Pt,
            &params,
            spin_sim::BackendKind::Kinematic,
        );
        let spec = |keep_trace| ReplaySpec {
            session,
            log: &log,
            field: None,
            keep_trace,
        };
        let lean = replay(&spec(false));
        let full = replay(&spec(true));
        assert!(lean.trace().is_none() && lean.result.belief.is_empty());
        assert_eq!(lean.verification, Verification::NoState);
        assert_eq!(lean.result.outcome, full.result.outcome);
        assert_eq!(lean.result.metrics, full.result.metrics);
        assert_eq!(lean.result.duration, full.result.duration);
        // A figure's worth of the full trace: at most the points asked, the ends kept.
        let trace = full.trace().unwrap();
        assert!(trace.samples.len() > 20_000);
        let thin = trace.thinned(1000);
        // k = ⌈n/999⌉ ≤ n/999 + 1 keeps n/k ≥ 999/(1 + 999/n) points: 952 for n ≈ 20 500.
        let n = trace.samples.len() as f64;
        let least = (999.0 / (1.0 + 999.0 / n)).floor() as usize;
        assert!(
            (least..=1000).contains(&thin.samples.len()),
            "{} of {n}",
            thin.samples.len()
        );
        assert_eq!(thin.samples.first(), trace.samples.first());
        assert_eq!(thin.samples.last(), trace.samples.last());
        assert_eq!(thin.states.last(), trace.states.last());
        assert_eq!(thin.tool.len(), thin.samples.len());
    }
}
