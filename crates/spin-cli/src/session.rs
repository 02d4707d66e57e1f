//! Session logs: the metadata a session records (so a replay can check it is replaying the
//! same thing) and the log written from an episode's trace.

use spin_assist::{AssistParams, Method};
use spin_eval::eval::fnv1a;
use spin_io::log::{InputLog, LogWriter};
use spin_io::mapping::{self, Mapping};
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::Trace;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A parameter file: its text (hashed into every output) and what it sets.
pub struct Params {
    /// The file's text.
    pub text: String,
    /// The controller's parameters.
    pub rmp: spin_rmp::RmpParams,
    /// Belief, arbitration and guidance.
    pub assist: AssistParams,
}

impl Params {
    /// Parses and checks `text`; errors start with `origin` (the file, or a sweep setting).
    pub fn parse(text: String, origin: &str) -> Result<Params, String> {
        let rmp = spin_rmp::params::parse(&text)
            .map_err(|e| format!("{origin}: {e}"))?
            .rmp;
        let assist = spin_assist::params::parse(&text).map_err(|e| format!("{origin}: {e}"))?;
        Ok(Params { text, rmp, assist })
    }

    /// The file at `path`, else the bundled `params/spin.toml`.
    pub fn load(path: Option<&Path>) -> Result<Params, String> {
        match path {
            Some(p) => {
                let text = spin_model::files::read_text(
                    p,
                    spin_model::files::TEXT_LIMIT,
                    "parameter file",
                )
                .map_err(|e| format!("{}: {e}", p.display()))?;
                Params::parse(text, &p.display().to_string())
            }
            None => Params::parse(
                spin_rmp::params::DEFAULT_PARAMS.to_string(),
                "the bundled params/spin.toml",
            ),
        }
    }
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

/// What a session was run with.
pub struct SessionInfo<'a> {
    /// The scene file.
    pub scene_path: &'a Path,
    /// The scene.
    pub scene: &'a Scene,
    /// The method.
    pub method: Method,
    /// Belief parameters (the likelihood is recorded).
    pub assist: &'a AssistParams,
    /// The action space.
    pub action_space: ActionSpace,
    /// The mapping preset's name.
    pub mapping: &'a str,
    /// The parameter file's text.
    pub params_text: &'a str,
    /// The backend's name.
    pub backend: &'a str,
    /// Where the input came from (`synthetic operator 'direct', seed 1`, `keyboard`, …).
    pub input: String,
    /// The random seed of a synthetic operator (none for people).
    pub seed: Option<u64>,
}

/// The bundled mapping presets, with those of `file` (a presets file of the user's) added.
pub fn presets(file: Option<&Path>) -> Result<BTreeMap<String, Mapping>, String> {
    let mut all = mapping::parse_presets(mapping::PRESETS, "bundled presets").map_err(|e| e.0)?;
    if let Some(f) = file {
        let text = spin_model::files::read_text(f, spin_model::files::TEXT_LIMIT, "presets file")
            .map_err(|e| format!("{}: {e}", f.display()))?;
        all.extend(mapping::parse_presets(&text, &f.display().to_string()).map_err(|e| e.0)?);
    }
    Ok(all)
}

/// The preset `name` of `all`; the error lists the valid ones.
pub fn pick<'a>(all: &'a BTreeMap<String, Mapping>, name: &str) -> Result<&'a Mapping, String> {
    all.get(name).ok_or_else(|| {
        format!(
            "unknown mapping preset '{name}'; valid presets: {}",
            all.keys().cloned().collect::<Vec<_>>().join(", ")
        )
    })
}

/// A clearance for people: millimetres, or "none" when nothing was near enough to measure.
pub fn millimetres(d: f64) -> String {
    if d.is_finite() {
        format!("{:.1} mm", d * 1e3)
    } else {
        "none (nothing to collide with)".into()
    }
}

/// The name of an action space in files and on the command line.
pub fn space_name(a: ActionSpace) -> &'static str {
    match a {
        ActionSpace::Translation => "translation",
        ActionSpace::Se3 => "se3",
    }
}

/// An action space by name; the error lists the valid ones.
pub fn parse_space(name: &str) -> Result<ActionSpace, String> {
    match name {
        "translation" => Ok(ActionSpace::Translation),
        "se3" => Ok(ActionSpace::Se3),
        other => Err(format!(
            "unknown action space '{other}'; valid: translation, se3"
        )),
    }
}

/// The metadata a session log starts with.
pub fn metadata(info: &SessionInfo) -> Result<BTreeMap<String, String>, String> {
    let scene_text = spin_model::files::read_bounded(
        info.scene_path,
        spin_model::files::TEXT_LIMIT,
        "scene file",
    )
    .map_err(|e| format!("{}: {e}", info.scene_path.display()))?;
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put("program", format!("spin {}", env!("CARGO_PKG_VERSION")));
    put("scene", info.scene.name.clone());
    put("scene_file", info.scene_path.display().to_string());
    put("scene_hash", fnv1a(&String::from_utf8_lossy(&scene_text)));
    put("method", info.method.to_string());
    put("likelihood", info.assist.likelihood.name().to_string());
    put("action_space", space_name(info.action_space).to_string());
    put("mapping", info.mapping.to_string());
    put("params_hash", fnv1a(info.params_text));
    put("backend", info.backend.to_string());
    put("input", info.input.clone());
    if let Some(seed) = info.seed {
        put("seed", seed.to_string());
    }
    put(
        "state",
        "q after each sample's arrival, belief after its step".to_string(),
    );
    Ok(m)
}

/// Writes the session log of `trace` to `path` (whole or not at all).
pub fn write_log(
    path: &Path,
    metadata: &BTreeMap<String, String>,
    trace: &Trace,
) -> Result<PathBuf, String> {
    let state = trace.states.first().map(|s| (s.q.len(), s.belief.len()));
    let mut w = LogWriter::create(path, metadata, state).map_err(|e| e.to_string())?;
    for (s, st) in trace.samples.iter().zip(&trace.states) {
        w.push(s, Some(st)).map_err(|e| e.to_string())?;
    }
    w.finish().map_err(|e| e.to_string())
}

/// Why a log's recorded run is not what a replay re-runs (empty when it is): the metadata
/// keys that differ, with both values.
pub fn differences(log: &InputLog, replay: &BTreeMap<String, String>) -> Vec<String> {
    REPRODUCING_KEYS
        .iter()
        .filter_map(|k| {
            let (a, b) = (log.metadata.get(*k), replay.get(*k));
            (a != b).then(|| {
                format!(
                    "{k}: recorded {}, replayed {}",
                    a.map_or("(none)", String::as_str),
                    b.map_or("(none)", String::as_str)
                )
            })
        })
        .collect()
}
