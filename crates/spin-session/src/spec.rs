//! The one description of a session: [`SessionSpec`]. `demo`, `teleop`, `replay`, `eval`
//! and the Python module all build their controller, backend and synthetic operator from
//! it, and record it as a session log's metadata — so a demo is an evaluation row, a replay
//! rebuilds the session it replays, and Python's simulator is the CLI's.

use crate::episode::{self, EpisodeConfig, EpisodeResult, Trace};
use crate::operators::{Operator, Profile};
use crate::route::RouteMap;
use spin_assist::geodesic::GeodesicField;
use spin_assist::{AssistParams, Controller, Likelihood, Method};
use spin_io::log::{InputLog, LogWriter, StateShape};
use spin_io::mapping::{self, Mapping};
use spin_model::files;
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use spin_sim::{Backend, BackendKind};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a session could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A parameter file (or a sweep's setting of one) is invalid.
    #[error("{origin}: {source}")]
    Params {
        /// The file, or the setting.
        origin: String,
        /// What is wrong, with the `[section] key`.
        #[source]
        source: spin_rmp::params::ParamsError,
    },
    /// A method, likelihood, action space or backend name that is none of the valid ones.
    #[error(transparent)]
    Name(#[from] spin_model::names::UnknownName),
    /// A value that is not one of the valid ones; the message lists them.
    #[error("{0}")]
    Invalid(String),
}

impl SessionError {
    /// Whether the error is a file that is not there.
    pub fn is_not_found(&self) -> bool {
        matches!(self, SessionError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
    }
}

impl From<SessionError> for String {
    fn from(e: SessionError) -> String {
        e.to_string()
    }
}

/// A parameter file: its text (hashed into every output) and what it sets.
#[derive(Clone, Debug)]
pub struct Params {
    /// The file's text.
    pub text: String,
    /// The controller's parameters.
    pub rmp: RmpParams,
    /// Belief, arbitration and guidance.
    pub assist: AssistParams,
}

impl Params {
    /// Parses and checks `text`; errors start with `origin` (the file, or a sweep setting).
    pub fn parse(text: String, origin: &str) -> Result<Params, SessionError> {
        let invalid = |source| SessionError::Params {
            origin: origin.to_string(),
            source,
        };
        let rmp = spin_rmp::params::parse(&text).map_err(invalid)?.rmp;
        let assist = spin_assist::params::parse(&text).map_err(invalid)?;
        Ok(Params { text, rmp, assist })
    }

    /// The file at `path`, else the bundled `params/spin.toml`.
    pub fn load(path: Option<&Path>) -> Result<Params, SessionError> {
        match path {
            Some(p) => {
                let text = spin_model::files::read_text(
                    p,
                    spin_model::files::TEXT_LIMIT,
                    "parameter file",
                )
                .map_err(|source| SessionError::Io {
                    path: p.to_path_buf(),
                    source,
                })?;
                Params::parse(text, &p.display().to_string())
            }
            None => Params::parse(
                spin_rmp::params::DEFAULT_PARAMS.to_string(),
                "the bundled params/spin.toml",
            ),
        }
    }
}

/// The bundled mapping presets, with those of `file` (a presets file of the user's) added.
pub fn presets(file: Option<&Path>) -> Result<BTreeMap<String, Mapping>, SessionError> {
    let invalid = |e: mapping::MappingError| SessionError::Invalid(e.0);
    let mut all = mapping::parse_presets(mapping::PRESETS, "bundled presets").map_err(invalid)?;
    if let Some(f) = file {
        let text = spin_model::files::read_text(f, spin_model::files::TEXT_LIMIT, "presets file")
            .map_err(|source| SessionError::Io {
            path: f.to_path_buf(),
            source,
        })?;
        all.extend(mapping::parse_presets(&text, &f.display().to_string()).map_err(invalid)?);
    }
    Ok(all)
}

/// The preset `name` of `all`; the error lists the valid ones.
pub fn pick<'a>(
    all: &'a BTreeMap<String, Mapping>,
    name: &str,
) -> Result<&'a Mapping, SessionError> {
    all.get(name).ok_or_else(|| {
        SessionError::Invalid(format!(
            "unknown mapping preset '{name}'; valid presets: {}",
            all.keys().cloned().collect::<Vec<_>>().join(", ")
        ))
    })
}

/// `mapping` for a session in `world`: with the scene's `[view]` as its view frame; a mapping
/// in the `view` frame needs one (the error says so, and how to add it).
pub fn for_world(mapping: &Mapping, world: &spin_scene::World) -> Result<Mapping, SessionError> {
    match (mapping.frame, world.view) {
        (_, Some(view)) => Ok(mapping.clone().with_view(view)),
        (mapping::Frame::View, None) => Err(SessionError::Invalid(format!(
            "mapping preset '{}' is in the operator's view frame, and scene '{}' ({}) gives              none: add `[view]` with `rpy = [roll, pitch, yaw]` (x away from the operator, y              to their left, z up) to the scene, or use a preset in the base or tool frame",
            mapping.name,
            world.name,
            world.file.display()
        ))),
        (_, None) => Ok(mapping.clone()),
    }
}

/// FNV-1a 64-bit hash (stable across platforms and releases), as 16 hex digits: the identity
/// of a parameter file or a scene in every output.
pub fn fnv1a(text: &str) -> String {
    fnv1a_bytes(text.as_bytes())
}

/// [`fnv1a`] of bytes.
pub fn fnv1a_bytes(bytes: &[u8]) -> String {
    format!("{:016x}", files::fnv1a(files::FNV1A_START, bytes))
}

/// The synthetic operator's random seed of a session: a function of its scene's name and its
/// seed only — the same in `demo` and in every `eval` cell, whatever the scene's place in the
/// grid and whatever the method.
pub fn operator_seed(scene: &str, seed: u64) -> u64 {
    files::fnv1a(files::FNV1A_START, scene.as_bytes()) ^ seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// A synthetic operator: its profile and seed (its own random stream is [`operator_seed`]
/// of the scene and the seed).
#[derive(Clone, Copy, Debug)]
pub struct Synthetic {
    /// The profile.
    pub profile: Profile,
    /// The seed.
    pub seed: u64,
}

/// Who drives a session (recorded in its metadata).
#[derive(Clone, Copy, Debug)]
pub enum Input<'a> {
    /// A synthetic operator (`demo`, `eval`).
    Operator(Synthetic),
    /// A person, a device or a log, described in words (`keyboard`, `log:FILE`, …).
    Described(&'a str),
}

/// The metadata keys a replay compares before it verifies a session bit for bit.
pub const REPRODUCING_KEYS: [&str; 7] = [
    "scene_hash",
    "method",
    "likelihood",
    "action_space",
    "mapping",
    "params_hash",
    "backend",
];

/// Everything a session is a function of but its input.
#[derive(Clone, Copy)]
pub struct SessionSpec<'a> {
    /// The scene file (hashed into the metadata).
    pub scene_path: &'a Path,
    /// The scene.
    pub scene: &'a Scene,
    /// The arbitration method.
    pub method: Method,
    /// The goal likelihood (overrides the parameter file's).
    pub likelihood: Likelihood,
    /// The operator's action space.
    pub action_space: ActionSpace,
    /// The device mapping.
    pub mapping: &'a Mapping,
    /// The parameter file.
    pub params: &'a Params,
    /// The backend.
    pub backend: BackendKind,
    /// Give up after this long (s).
    pub timeout: f64,
}

impl<'a> SessionSpec<'a> {
    /// A session of the parameter file's likelihood, the default mapping, and a 30 s timeout.
    pub fn new(
        scene_path: &'a Path,
        scene: &'a Scene,
        method: Method,
        params: &'a Params,
        backend: BackendKind,
    ) -> SessionSpec<'a> {
        SessionSpec {
            scene_path,
            scene,
            method,
            likelihood: params.assist.likelihood,
            action_space: ActionSpace::Translation,
            mapping: default_mapping(),
            params,
            backend,
            timeout: EpisodeConfig::default().timeout,
        }
    }

    /// Belief, arbitration and guidance parameters, with the session's likelihood.
    pub fn assist(&self) -> AssistParams {
        AssistParams {
            likelihood: self.likelihood,
            ..self.params.assist
        }
    }

    /// How this session's episodes succeed, said to the user (the rule of
    /// [`crate::episode`]): lifting the true target's object where the backend simulates it
    /// (rapier with a hand), else the grasp test round its object, else the reach test. A
    /// rapier session whose robot has no `[hand]` says that it cannot lift.
    pub fn success_rule(&self) -> String {
        let object = self
            .scene
            .true_target
            .is_some_and(|t| !self.scene.targets[t].object.is_empty());
        let hand = self.scene.robot.hand.is_some();
        let lift = format!(
            "the true target's object held by the closed hand and lifted {} cm",
            crate::judge::LIFT_HEIGHT * 100.0
        );
        let grasp = format!(
            "the grasp test (the open hand placed round the true target's object for {} s)",
            self.episode_config().hold
        );
        match (self.backend, object, hand) {
            (BackendKind::Rapier, true, true) => lift,
            (BackendKind::Rapier, true, false) => format!(
                "{grasp}: the robot file has no [hand], so rapier cannot lift (give one to be \
                 judged by {lift})"
            ),
            (_, true, _) => grasp,
            (_, false, _) => "the reach test (the true target has no object)".into(),
        }
    }

    /// The episode settings (the trace and belief recorded or not as the caller needs).
    pub fn episode_config(&self) -> EpisodeConfig {
        EpisodeConfig {
            timeout: self.timeout,
            action_space: self.action_space,
            ..EpisodeConfig::default()
        }
    }

    /// The controller, with the true target for ORACLE only, and `field` as its geodesic
    /// field if one is shared (else it builds its own when its likelihood or attractor
    /// needs one).
    pub fn controller(&self, field: Option<Arc<GeodesicField>>) -> Controller {
        let c = Controller::new(
            self.scene,
            self.method,
            self.action_space,
            self.params.rmp.clone(),
            self.assist(),
        )
        .with_oracle_target(self.scene.true_target);
        match field {
            Some(f) => c.with_geodesic_field(f),
            None => c,
        }
    }

    /// The backend at the scene's start with step `dt`.
    pub fn backend(&self, dt: f64) -> Box<dyn Backend + Send + Sync> {
        self.backend.build(self.scene, dt)
    }

    /// The synthetic operator `op` in this session; it grasps and lifts where `backend`
    /// simulates the true target's object.
    pub fn operator(&self, op: Synthetic, map: Arc<RouteMap>, backend: &dyn Backend) -> Operator {
        Operator::new(
            op.profile,
            self.scene,
            map,
            self.action_space,
            operator_seed(&self.scene.name, op.seed),
        )
        .grasping(backend.has_object(self.scene.true_target.unwrap_or(0)))
    }

    /// Runs the session driven by the synthetic operator `op` to its end, under `cfg` (from
    /// [`SessionSpec::episode_config`]); `map` and `field` may be shared between sessions of
    /// one scene. `demo` and every `eval` cell run through here.
    pub fn run_synthetic(
        &self,
        op: Synthetic,
        cfg: &EpisodeConfig,
        map: Arc<RouteMap>,
        field: Option<Arc<GeodesicField>>,
    ) -> EpisodeResult {
        let mut controller = self.controller(field);
        let mut backend = self.backend(cfg.dt);
        let mut operator = self.operator(op, map, backend.as_ref());
        episode::run(
            self.scene,
            &mut controller,
            &mut operator,
            self.mapping,
            backend.as_mut(),
            cfg,
        )
    }

    /// The metadata a session log driven by `input` starts with (what a replay checks it
    /// re-runs).
    pub fn metadata(&self, input: Input) -> Result<BTreeMap<String, String>, SessionError> {
        let scene_text = spin_model::files::read_bounded(
            self.scene_path,
            spin_model::files::TEXT_LIMIT,
            "scene file",
        )
        .map_err(|source| SessionError::Io {
            path: self.scene_path.to_path_buf(),
            source,
        })?;
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put("program", format!("spin-sa {}", env!("CARGO_PKG_VERSION")));
        put("scene", self.scene.name.clone());
        put("scene_file", self.scene_path.display().to_string());
        put("scene_hash", fnv1a(&String::from_utf8_lossy(&scene_text)));
        if let Some(t) = self.scene.true_target {
            // What the operator was asked to grasp: the success rule's target.
            put("true_target", self.scene.targets[t].name.clone());
        }
        put("method", self.method.to_string());
        put("likelihood", self.likelihood.name().to_string());
        put("action_space", self.action_space.name().to_string());
        put("mapping", self.mapping.name.clone());
        put("params_hash", fnv1a(&self.params.text));
        put("backend", self.backend.name());
        match input {
            Input::Operator(op) => {
                put(
                    "input",
                    format!("synthetic operator '{}', seed {}", op.profile.name, op.seed),
                );
                put("seed", op.seed.to_string());
            }
            Input::Described(what) => put("input", what.to_string()),
        }
        put(
            "state",
            "q after each sample's arrival, belief after its step".to_string(),
        );
        Ok(m)
    }

    /// Why `log`'s recorded session is not this one (empty when it is): the metadata keys
    /// of [`REPRODUCING_KEYS`] that differ, with both values.
    pub fn differences(&self, log: &InputLog) -> Result<Vec<String>, SessionError> {
        let mine = self.metadata(Input::Described(""))?;
        Ok(REPRODUCING_KEYS
            .iter()
            .filter_map(|k| {
                let (a, b) = (log.metadata.get(*k), mine.get(*k));
                (a != b).then(|| {
                    format!(
                        "{k}: recorded {}, replayed {}",
                        a.map_or("(none)", String::as_str),
                        b.map_or("(none)", String::as_str)
                    )
                })
            })
            .collect())
    }
}

/// The mapping synthetic operators move the device through, and sessions use unless told.
pub fn default_mapping() -> &'static Mapping {
    static DEFAULT: std::sync::OnceLock<Mapping> = std::sync::OnceLock::new();
    DEFAULT.get_or_init(Mapping::default)
}

/// What a log recorded and the caller overrides: the names a replay of it is built from.
#[derive(Clone, Debug, Default)]
pub struct LogChoices {
    /// The scene: a file, or a bundled scene's name.
    pub scene: Option<String>,
    /// The method.
    pub method: Option<String>,
    /// The likelihood.
    pub likelihood: Option<String>,
    /// The action space.
    pub action_space: Option<String>,
    /// The backend.
    pub backend: Option<String>,
    /// The mapping preset.
    pub mapping: Option<String>,
}

/// A replay's settings, resolved: what the caller gave, else what the log recorded, else the
/// defaults (B-SPIN is not a default: a log that records no method needs one given).
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The scene: the caller's, else the recorded scene file where it still is, else the
    /// bundled scene of the recorded name.
    pub scene: String,
    /// The likelihood (`None`: the parameter file's).
    pub likelihood: Option<Likelihood>,
    /// The action space.
    pub action_space: ActionSpace,
    /// The backend.
    pub backend: BackendKind,
    /// The mapping preset's name.
    pub mapping: String,
    /// The target the operator was asked to grasp, as the log recorded it (`None`: the
    /// scene file's `true_target`).
    pub true_target: Option<String>,
    /// Whether the caller gave the scene (else it is the log's own).
    pub scene_given: bool,
}

impl Resolved {
    /// `scene` with the log's true target (the success rule of the session it replays), and
    /// a note when it is not applied: a scene the caller gave (replaying a log in another
    /// scene) without a target of that name keeps its own. The log's own scene without it
    /// is an error.
    pub fn with_target(&self, scene: Scene) -> Result<(Scene, Option<String>), SessionError> {
        let Some(name) = &self.true_target else {
            return Ok((scene, None));
        };
        if self.scene_given && !scene.targets.iter().any(|t| t.name == *name) {
            let note = format!(
                "the log's true target '{name}' is not a target of scene '{}': its own true \
                 target is used",
                scene.name
            );
            return Ok((scene, Some(note)));
        }
        scene
            .with_true_target(name)
            .map(|s| (s, None))
            .map_err(|e| SessionError::Invalid(format!("the log's true_target: {e}")))
    }
}

impl LogChoices {
    /// Resolves these choices against `log`'s metadata (`path` names the log in errors).
    pub fn resolve(&self, log: &InputLog, path: &Path) -> Result<Resolved, SessionError> {
        let meta = &log.metadata;
        let or_meta =
            |given: &Option<String>, key: &str| given.clone().or_else(|| meta.get(key).cloned());
        let scene = self
            .scene
            .clone()
            .or_else(|| {
                meta.get("scene_file")
                    .filter(|f| Path::new(f).is_file())
                    .cloned()
            })
            .or_else(|| meta.get("scene").cloned())
            .ok_or_else(|| {
                SessionError::Invalid(format!(
                    "{}: the log names no scene (no metadata): give the scene",
                    path.display()
                ))
            })?;
        let likelihood = or_meta(&self.likelihood, "likelihood")
            .filter(|l| !l.is_empty())
            .map(|l| Likelihood::parse(&l))
            .transpose()?;
        let action_space = ActionSpace::parse(
            &or_meta(&self.action_space, "action_space").unwrap_or_else(|| "translation".into()),
        )?;
        let backend = BackendKind::parse(
            &or_meta(&self.backend, "backend").unwrap_or_else(|| "kinematic".into()),
        )?;
        let mapping = or_meta(&self.mapping, "mapping")
            .unwrap_or_else(|| mapping::DEFAULT_PRESET.to_string());
        Ok(Resolved {
            scene,
            likelihood,
            action_space,
            backend,
            mapping,
            true_target: meta.get("true_target").cloned(),
            scene_given: self.scene.is_some(),
        })
    }
}

/// Writes the session log of `trace` to `path` (whole or not at all).
pub fn write_log(
    path: &Path,
    metadata: &BTreeMap<String, String>,
    trace: &Trace,
) -> Result<PathBuf, SessionError> {
    let state = trace.states.first().map(StateShape::of);
    let invalid = |e: spin_io::log::LogError| SessionError::Invalid(e.to_string());
    let mut w = LogWriter::create(path, metadata, state).map_err(invalid)?;
    for (s, st) in trace.samples.iter().zip(&trace.states) {
        w.push(s, Some(st)).map_err(invalid)?;
    }
    w.finish().map_err(invalid)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shelf_l() -> Scene {
        Scene::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/shelf-l.toml"
        )))
        .unwrap()
    }

    /// The success rule is said, and a rapier session of a robot without a `[hand]` says
    /// that it cannot lift (it used to fall back to the grasp test without a word).
    #[test]
    fn the_success_rule_says_what_judges_and_why() {
        let scene = shelf_l();
        let params = Params::load(None).unwrap();
        let path = Path::new("shelf-l.toml");
        let rule = |scene: &Scene, backend| {
            SessionSpec::new(path, scene, Method::BSpin, &params, backend).success_rule()
        };
        assert!(rule(&scene, BackendKind::Rapier).contains("lifted 5 cm"));
        assert!(rule(&scene, BackendKind::Kinematic).starts_with("the grasp test"));
        let mut handless = scene.clone();
        handless.world.robot.hand = None;
        let said = rule(&handless, BackendKind::Rapier);
        assert!(said.contains("no [hand], so rapier cannot lift"), "{said}");
        let mut bare = scene.clone();
        for t in &mut bare.world.targets {
            t.object.clear();
        }
        assert!(rule(&bare, BackendKind::Rapier).starts_with("the reach test"));
    }
}
