//! What an evaluation runs, decided once before any episode: the [`Options`] a user gives
//! (`spin-sa eval`'s, or `spin_sa.eval_grid`'s), checked and resolved into a [`Plan`] — the
//! scenes with their random variants, the parameter settings of a sweep, the mapping, every
//! episode's [`RowKey`] in one global order — and each episode as a plain [`EpisodeSpec`]
//! that any process can run on its own ([`run_episode`]) with the row it gives bit-identical
//! to the row of the same episode in a one-machine run.
//!
//! The global order is what sharding and distributed runs are built on: settings in the
//! order given, then each setting's grid in the order of its loops (scene, method,
//! likelihood, operator, action space, seed). Shard `i` of `n` is the episodes whose index
//! in that order is `i − 1` modulo `n`.

use crate::eval::{self, Grid, Row, RowKey};
use spin_assist::{Likelihood, Method};
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::EpisodeConfig;
use spin_session::operators::{profile, Profile};
use spin_session::spec::fnv1a;
use spin_session::Params;
use spin_sim::BackendKind;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The most episodes one evaluation plans (its rows are kept in memory until written).
pub const MAX_EPISODES: u64 = 1_000_000;

/// The bundled scenes' folder.
const SCENES_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes");

/// A scene given by name (a bundled scene, `scenes/NAME.toml`) or as a path (anything with
/// an extension or a folder in it).
pub fn scene_path(name: &str) -> PathBuf {
    let p = PathBuf::from(name);
    if p.extension().is_some() || p.components().count() > 1 {
        p
    } else {
        PathBuf::from(SCENES_DIR).join(format!("{name}.toml"))
    }
}

/// Random variants' largest shift of obstacles and targets (m) and of start joints (rad).
const VARIANT_SHIFT: f64 = 0.03;
const VARIANT_JOINT_NOISE: f64 = 0.1;

/// What a user asks an evaluation for (the defaults are `spin-sa eval`'s).
#[derive(Clone, Debug)]
pub struct Options {
    /// Scenes: bundled names or paths ([`scene_path`]).
    pub scenes: Vec<String>,
    /// Methods.
    pub methods: Vec<Method>,
    /// Operator profiles.
    pub operators: Vec<Profile>,
    /// Action spaces; `None` is each scene's native one.
    pub action_spaces: Vec<Option<ActionSpace>>,
    /// Likelihoods (methods that do not infer run once, with the first).
    pub likelihoods: Vec<Likelihood>,
    /// Seeds `0..seeds` per cell.
    pub seeds: u64,
    /// Backend.
    pub backend: BackendKind,
    /// Episode timeout (s).
    pub timeout: f64,
    /// The device mapping preset the operators move.
    pub mapping: String,
    /// Random variants per scene.
    pub randomize: u64,
    /// A parameter file instead of the bundled one.
    pub params: Option<PathBuf>,
    /// Sweeps `KEY=V1,V2,...` (every combination).
    pub sweep: Vec<String>,
}

/// The default scenes of an evaluation.
pub const DEFAULT_SCENES: &str = "toy,l-toy,shelf-toy,shelf-l,clutter";
/// The default likelihoods of an evaluation.
pub const DEFAULT_LIKELIHOODS: &str = "myopic,geodesic,javdani";

impl Default for Options {
    fn default() -> Options {
        Options {
            scenes: DEFAULT_SCENES.split(',').map(String::from).collect(),
            methods: Method::ALL.to_vec(),
            operators: spin_session::operators::PROFILES.to_vec(),
            action_spaces: vec![Some(ActionSpace::Translation)],
            likelihoods: vec![
                Likelihood::Myopic,
                Likelihood::Geodesic,
                Likelihood::Javdani,
            ],
            seeds: 2,
            backend: BackendKind::Kinematic,
            timeout: 30.0,
            mapping: spin_io::mapping::DEFAULT_PRESET.to_string(),
            randomize: 0,
            params: None,
            sweep: Vec::new(),
        }
    }
}

/// One parameter setting of a plan: its label (a sweep's `KEY=V; KEY=V`, empty without a
/// sweep) and the parameter file's text under it.
#[derive(Clone, Debug)]
pub struct Setting {
    /// The label every row of it carries.
    pub label: String,
    /// The parameter file's text.
    pub text: String,
}

/// Where a scene of a plan came from: its file and, for a random variant, the variant's index.
pub type Origin = (PathBuf, Option<u64>);

/// An evaluation decided: the options checked, the scenes loaded (variants after the scenes
/// they vary), the settings, the mapping and the episode count.
pub struct Plan {
    /// The options it was made from.
    pub options: Options,
    /// Scenes, each with targets and a true target, each name once.
    pub scenes: Vec<Scene>,
    /// Where each scene came from.
    pub origins: Vec<Origin>,
    /// The parameter settings, in order.
    pub settings: Vec<Setting>,
    /// The device mapping.
    pub mapping: spin_io::mapping::Mapping,
    /// Episodes in all.
    pub total: u64,
}

impl Plan {
    /// Checks `options` and loads what they name; every error says which option or file.
    pub fn new(options: Options) -> Result<Plan, String> {
        if options.scenes.is_empty() {
            return Err("no scenes: name at least one".into());
        }
        if options.methods.is_empty() {
            return Err("no methods: name at least one".into());
        }
        if options.operators.is_empty() {
            return Err("no operators: name at least one".into());
        }
        if options.action_spaces.is_empty() {
            return Err("no action spaces: name at least one".into());
        }
        if options.likelihoods.is_empty() {
            return Err("--likelihoods needs at least one of myopic, geodesic, javdani".into());
        }
        if options.seeds == 0 {
            return Err("--seeds must be ≥ 1".into());
        }
        spin_session::episode::check_duration("--timeout", options.timeout)?;
        let base_text = Params::load(options.params.as_deref())?.text;
        let mapping =
            spin_session::spec::pick(&spin_session::spec::presets(None)?, &options.mapping)?
                .clone();
        let confirm = spin_io::mapping::ButtonAction::Confirm;
        if let Some(m) = options.methods.iter().find(|m| m.confirms()) {
            if mapping.button_bit(confirm) == 0 {
                return Err(format!(
                    "{m} is B-SPIN with the operator's explicit confirmation, and mapping '{}' \
                     has no confirm button for the synthetic operators to press: use a preset \
                     that has one (spin, spin-view, spin-smooth, tool-frame) or leave {m} out",
                    mapping.name
                ));
            }
        }
        let settings = sweep_settings(&base_text, &options.sweep)?;
        // Each episode once: its key is its identity (skipping, sharding and merging go by it).
        once("--methods", options.methods.iter().map(|m| m.name()))?;
        once(
            "--likelihoods",
            options.likelihoods.iter().map(|l| l.name()),
        )?;
        once("--operators", options.operators.iter().map(|p| p.name))?;
        once(
            "--sweep settings",
            settings.iter().map(|s| s.label.as_str()),
        )?;
        let (scenes, origins) = load_scenes(&options)?;
        for scene in &scenes {
            let native = eval::native_action_space(scene);
            once(
                &format!(
                    "--action-spaces (native is {} on {})",
                    native.name(),
                    scene.name
                ),
                options
                    .action_spaces
                    .iter()
                    .map(|a| a.unwrap_or(native).name()),
            )?;
        }
        let inferring = options
            .methods
            .iter()
            .filter(|m| m.updates_belief())
            .count();
        let variants = inferring * options.likelihoods.len() + (options.methods.len() - inferring);
        let total = (settings.len()
            * scenes.len()
            * variants
            * options.operators.len()
            * options.action_spaces.len()) as u64
            * options.seeds;
        if total > MAX_EPISODES {
            return Err(format!(
                "the grid has {total} episodes; at most {MAX_EPISODES} are run at once (fewer \
                 --seeds, scenes, methods, operators or settings)"
            ));
        }
        Ok(Plan {
            options,
            scenes,
            origins,
            settings,
            mapping,
            total,
        })
    }

    /// The grid of setting `index`, with `params` (parsed from that setting's text).
    pub fn grid<'a>(&'a self, index: usize, params: &'a Params) -> Grid<'a> {
        let o = &self.options;
        Grid {
            scenes: &self.scenes,
            methods: &o.methods,
            operators: &o.operators,
            action_spaces: &o.action_spaces,
            likelihoods: &o.likelihoods,
            seeds: o.seeds,
            backend: o.backend,
            episode: EpisodeConfig {
                timeout: o.timeout,
                ..EpisodeConfig::default()
            },
            params,
            mapping: &self.mapping,
            setting: &self.settings[index].label,
            belief_traces: index == 0,
        }
    }

    /// The parameters of setting `index`.
    pub fn params(&self, index: usize) -> Result<Params, String> {
        let setting = &self.settings[index];
        let where_ = if setting.label.is_empty() {
            "the parameter file".to_string()
        } else {
            format!("--sweep {}", setting.label)
        };
        Ok(Params::parse(setting.text.clone(), &where_)?)
    }

    /// Every episode, in the global order (settings, then each grid's loops), with its
    /// setting's index and whether its row keeps its belief trace.
    pub fn episodes(&self) -> Result<Vec<(usize, RowKey, bool)>, String> {
        let mut all = Vec::with_capacity(self.total as usize);
        for index in 0..self.settings.len() {
            let params = self.params(index)?;
            let grid = self.grid(index, &params);
            let traced = grid.belief_keys();
            all.extend(grid.keys().into_iter().map(|k| {
                let t = traced.contains(&k);
                (index, k, t)
            }));
        }
        Ok(all)
    }

    /// The plain description of every episode, in the global order ([`Plan::episodes`]).
    pub fn specs(&self) -> Result<Vec<EpisodeSpec>, String> {
        let grid = self.fingerprint("");
        Ok(self
            .episodes()?
            .into_iter()
            .map(|(index, key, record_belief)| {
                let si = self
                    .scenes
                    .iter()
                    .position(|s| s.name == key.scene)
                    .expect("a key's scene is the plan's");
                let (file, variant) = self.origins[si].clone();
                EpisodeSpec {
                    setting_index: index,
                    params_text: self.settings[index].text.clone(),
                    scene_file: file,
                    variant,
                    backend: self.options.backend,
                    timeout: self.options.timeout,
                    mapping: self.options.mapping.clone(),
                    record_belief,
                    hypotheses: self.scenes[si]
                        .targets
                        .iter()
                        .map(|t| t.name.clone())
                        .collect(),
                    grid: grid.clone(),
                    total: self.total,
                    key,
                }
            })
            .collect())
    }

    /// The identity of the evaluation, for its journal and its shards: `build` (a hash of
    /// the program), the options that shape the grid, the parameter file, and what each
    /// scene is (its file, its robot file, and the loaded world and robot a randomised
    /// variant differs by).
    pub fn fingerprint(&self, build: &str) -> String {
        let o = &self.options;
        let mut text = String::from(build);
        let _ = writeln!(
            text,
            "{:?}",
            (
                &o.scenes,
                o.methods.iter().map(|m| m.name()).collect::<Vec<_>>(),
                o.operators.iter().map(|p| p.name).collect::<Vec<_>>(),
                &o.action_spaces,
                &o.likelihoods,
                o.seeds,
                &o.backend,
                o.timeout.to_bits(),
                o.randomize,
                &o.sweep,
                &o.mapping,
            )
        );
        for s in &self.settings {
            text.push_str(&s.text);
        }
        for s in &self.scenes {
            for file in [&s.file, &s.robot.urdf] {
                if let Ok(t) = spin_model::files::read_text(file, 1 << 26, "a scene or robot file")
                {
                    text.push_str(&t);
                }
            }
            let r = &s.robot;
            let _ = writeln!(
                text,
                "{:?}",
                (
                    &s.name,
                    &s.base,
                    &s.start,
                    &s.obstacles,
                    &s.targets,
                    s.true_target,
                    (
                        r.tcp,
                        &r.home,
                        &r.spheres,
                        &r.gripper,
                        &r.hand,
                        &r.self_pairs
                    ),
                )
            );
        }
        fnv1a(&text)
    }
}

/// An error naming `what` if a name comes twice.
fn once<'a>(what: &str, names: impl Iterator<Item = &'a str>) -> Result<(), String> {
    let names: Vec<&str> = names.collect();
    match names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        Some((_, n)) => Err(format!("{what}: '{n}' is given twice")),
        None => Ok(()),
    }
}

/// Loads one scene for an evaluation (it needs targets and a true target), or its random
/// variant `variant`.
fn load_scene(file: &Path, variant: Option<u64>, name: &str) -> Result<Scene, String> {
    let s = Scene::load(file).map_err(|e| e.to_string())?;
    if s.targets.is_empty() || s.true_target.is_none() {
        return Err(format!(
            "scene '{name}': an evaluation needs targets and a true_target"
        ));
    }
    match variant {
        None => Ok(s),
        Some(k) => variant_of(&s, k),
    }
}

/// Random variant `k` of a scene (obstacles and targets moved, start joints perturbed).
fn variant_of(s: &Scene, k: u64) -> Result<Scene, String> {
    s.randomized(k, VARIANT_SHIFT, VARIANT_JOINT_NOISE)
        .ok_or_else(|| {
            format!(
                "scene '{}': no valid random variant {k} in 50 draws",
                s.name
            )
        })
}

/// The scenes of the options, then `randomize` variants of each; a name given twice is
/// refused (rows are told apart by it).
fn load_scenes(o: &Options) -> Result<(Vec<Scene>, Vec<Origin>), String> {
    let mut origins: Vec<Origin> = o.scenes.iter().map(|n| (scene_path(n), None)).collect();
    let mut scenes = origins
        .iter()
        .zip(&o.scenes)
        .map(|((file, _), name)| load_scene(file, None, name))
        .collect::<Result<Vec<_>, String>>()?;
    for i in 0..scenes.len() {
        for k in 0..o.randomize {
            let v = variant_of(&scenes[i], k)?;
            origins.push((origins[i].0.clone(), Some(k)));
            scenes.push(v);
        }
    }
    for (i, s) in scenes.iter().enumerate() {
        if scenes[..i].iter().any(|o| o.name == s.name) {
            return Err(format!(
                "scene '{}' is given twice (scenes are told apart by their names)",
                s.name
            ));
        }
    }
    Ok((scenes, origins))
}

/// The parameter texts of the sweeps `KEY=V1,V2,...`: the base file with the value at each
/// dotted path `KEY` replaced by each `Vi` (numbers, or strings for string-valued keys), every
/// combination, labelled `KEY=V; KEY=V`. No sweep: the base file, unlabelled.
fn sweep_settings(base: &str, specs: &[String]) -> Result<Vec<Setting>, String> {
    if specs.is_empty() {
        return Ok(vec![Setting {
            label: String::new(),
            text: base.to_string(),
        }]);
    }
    let doc: toml::Table = base.parse().map_err(|e| format!("parameter file: {e}"))?;
    let mut settings = vec![(Vec::<String>::new(), doc)];
    for spec in specs {
        let (key, values) = spec
            .split_once('=')
            .ok_or_else(|| format!("--sweep '{spec}': expected KEY=V1,V2,..."))?;
        let path: Vec<&str> = key.split('.').collect();
        let values: Vec<&str> = values
            .split(',')
            .map(str::trim)
            .filter(|v| !v.is_empty())
            .collect();
        if values.is_empty() {
            return Err(format!("--sweep '{spec}': no values"));
        }
        let mut next = Vec::new();
        for (label, d) in &settings {
            for v in &values {
                let mut d = d.clone();
                set_path(&mut d, &path, v).map_err(|e| format!("--sweep {key}: {e}"))?;
                let mut label = label.clone();
                label.push(format!("{key}={v}"));
                next.push((label, d));
            }
        }
        settings = next;
    }
    settings
        .into_iter()
        .map(|(label, d)| {
            Ok(Setting {
                label: label.join("; "),
                text: toml::to_string(&d).map_err(|e| e.to_string())?,
            })
        })
        .collect()
}

/// Sets the value at `path` in `table` to `v`, keeping its type (number or string).
fn set_path(table: &mut toml::Table, path: &[&str], v: &str) -> Result<(), String> {
    let (first, rest) = path.split_first().ok_or("empty key")?;
    let entry = table
        .get_mut(*first)
        .ok_or_else(|| format!("the parameter file has no key '{first}'"))?;
    if rest.is_empty() {
        *entry = match entry {
            toml::Value::Float(_) | toml::Value::Integer(_) => toml::Value::Float(
                v.parse::<f64>()
                    .map_err(|_| format!("'{v}' is not a number"))?,
            ),
            toml::Value::String(_) => toml::Value::String(v.to_string()),
            other => return Err(format!("cannot sweep a {}", other.type_str())),
        };
        Ok(())
    } else {
        set_path(
            entry
                .as_table_mut()
                .ok_or_else(|| format!("'{first}' is not a table"))?,
            rest,
            v,
        )
    }
}

/// One episode of a plan as plain data: everything [`run_episode`] needs, with nothing
/// shared with the process that planned it but the scene and robot files.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeSpec {
    /// Its identity (and its row's sort key).
    pub key: RowKey,
    /// Its setting's place among the plan's settings (rows are written setting by setting).
    pub setting_index: usize,
    /// The parameter file's text under its setting.
    pub params_text: String,
    /// The scene's file.
    pub scene_file: PathBuf,
    /// The random variant of the scene, if it is one.
    pub variant: Option<u64>,
    /// Backend.
    pub backend: BackendKind,
    /// Timeout (s).
    pub timeout: f64,
    /// The mapping preset.
    pub mapping: String,
    /// Whether its row keeps its belief trace (the belief figure's episodes).
    pub record_belief: bool,
    /// The scene's targets, in order (the belief figure's labels).
    pub hypotheses: Vec<String>,
    /// The grid's identity ([`Plan::fingerprint`] without a build), so rows of different
    /// grids are not written as one.
    pub grid: String,
    /// Episodes in the whole grid, so a partial set of rows is not written as whole.
    pub total: u64,
}

/// A scene as [`run_episode`] keeps it between episodes of one process: loaded (its variant
/// drawn) and its shared route map and field built.
type Prepared = std::sync::Arc<(Scene, eval::SceneShared)>;

/// The scenes [`run_episode`] has prepared in this process, by (file, variant, parameter
/// text's hash, whether a geodesic field is built): a worker that runs many episodes of a
/// scene loads it and builds its route map and field once, as a whole run does. It holds at
/// most one entry per scene, variant and setting of the grids the process runs.
fn prepared(
    spec: &EpisodeSpec,
    assist: &spin_assist::AssistParams,
    needs_field: bool,
) -> Result<Prepared, String> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type Key = (PathBuf, Option<u64>, String, bool);
    static CACHE: OnceLock<Mutex<HashMap<Key, Prepared>>> = OnceLock::new();
    let key = (
        spec.scene_file.clone(),
        spec.variant,
        fnv1a(&spec.params_text),
        needs_field,
    );
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(p) = cache.lock().unwrap_or_else(|p| p.into_inner()).get(&key) {
        return Ok(p.clone());
    }
    // Built outside the lock: other workers' episodes go on meanwhile (two building one
    // scene at once build the same thing).
    let scene = load_scene(&spec.scene_file, spec.variant, &spec.key.scene)?;
    if scene.name != spec.key.scene {
        return Err(format!(
            "{}: the scene is '{}', the episode is of '{}'",
            spec.scene_file.display(),
            scene.name,
            spec.key.scene
        ));
    }
    let shared = eval::SceneShared::new(&scene, needs_field, assist);
    let p = std::sync::Arc::new((scene, shared));
    cache
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .insert(key, p.clone());
    Ok(p)
}

/// Runs one episode of a plan by itself — loading its scene, parameters and mapping, and
/// building the operator's route map and the geodesic field as a whole run builds them once
/// per scene (kept for the process's next episodes of that scene) — and gives the same row,
/// bit for bit.
pub fn run_episode(spec: &EpisodeSpec) -> Result<Row, String> {
    let k = &spec.key;
    let params = Params::parse(spec.params_text.clone(), "the episode's parameters")?;
    let presets = spin_session::spec::presets(None)?;
    let mapping = spin_session::spec::pick(&presets, &spec.mapping)?;
    let method = Method::parse(k.method).map_err(|e| e.to_string())?;
    let likelihood = Likelihood::parse(k.likelihood).map_err(|e| e.to_string())?;
    let operator = profile(k.operator)?;
    let action_space = ActionSpace::parse(k.action_space).map_err(|e| e.to_string())?;
    let needs_field = eval::needs_field(std::slice::from_ref(&likelihood), &params.assist);
    let prepared = prepared(spec, &params.assist, needs_field)?;
    let (scene, shared) = &*prepared;
    let grid = Grid {
        scenes: std::slice::from_ref(scene),
        methods: std::slice::from_ref(&method),
        operators: std::slice::from_ref(&operator),
        action_spaces: &[Some(action_space)],
        likelihoods: std::slice::from_ref(&likelihood),
        seeds: k.seed + 1,
        backend: spec.backend,
        episode: EpisodeConfig {
            timeout: spec.timeout,
            ..EpisodeConfig::default()
        },
        params: &params,
        mapping,
        setting: &k.setting,
        // The trace is kept by the whole grid for the first episode (in key order) of each
        // inferring method and likelihood on the first scene: seed 0, which is also the first
        // of this grid's `0..=seed`, so this grid keeps it for the same episode.
        belief_traces: spec.record_belief,
    };
    let mut rows = eval::run_shared(
        &grid,
        &eval::Hooks {
            skip: &|key| key != k,
            on_row: &|_| {},
            stop: &std::sync::atomic::AtomicBool::new(false),
        },
        std::slice::from_ref(shared),
    );
    rows.pop()
        .ok_or_else(|| "the episode is not in its own grid".to_string())
}
