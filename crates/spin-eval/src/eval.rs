//! The evaluation harness: methods × scenes × action spaces × operators × seeds, run in
//! parallel, written as `results.csv` (one row per episode) and `summary.md` (per scene and
//! method: TSR, and mean ± std with a 95 % confidence interval of TCT, TS, SPARC, AL, OE;
//! with PT in the grid, each method against PT over paired episodes).
//!
//! Rows are sorted by their key before writing and numbers printed with fixed precision, so
//! the same grid and seeds give a byte-identical CSV whatever the thread count. Files are
//! written whole or not at all ([`spin_model::files::write_atomic`]): no partial output is
//! left as if whole, and no link planted at a name is written through.

use rayon::prelude::*;
use spin_assist::geodesic::GeodesicField;
use spin_assist::{Attractor, Controller, Likelihood, Method};
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::{self, EpisodeConfig};
use spin_session::operators::Profile;
use spin_session::route::RouteMap;
use spin_session::spec::fnv1a;
use spin_session::{Params, SessionSpec, Synthetic};
use spin_sim::BackendKind;
use std::sync::Arc;

/// The action space of a scene's own task, as the paper pairs them: `se3` when the tool can
/// turn (a revolute joint moves it: the arm, the SE(2) body), `translation` when it cannot
/// (the R² point robot).
pub fn native_action_space(scene: &Scene) -> ActionSpace {
    let robot = &scene.robot.robot;
    let turns = robot.joints().iter().enumerate().any(|(j, joint)| {
        matches!(joint.kind, spin_model::JointKind::Revolute { .. })
            && robot.supports(j, scene.robot.tcp)
    });
    if turns {
        ActionSpace::Se3
    } else {
        ActionSpace::Translation
    }
}

/// The grid of an evaluation.
pub struct Grid<'a> {
    /// Scenes (each with a true target).
    pub scenes: &'a [Scene],
    /// Methods.
    pub methods: &'a [Method],
    /// Operator profiles.
    pub operators: &'a [Profile],
    /// Action spaces; `None` is the scene's [`native_action_space`].
    pub action_spaces: &'a [Option<ActionSpace>],
    /// Likelihoods to compare (methods that do not infer run once, with the first).
    pub likelihoods: &'a [Likelihood],
    /// Seeds `0..seeds` per cell.
    pub seeds: u64,
    /// Backend.
    pub backend: BackendKind,
    /// Episode settings (its action space is overridden per cell).
    pub episode: EpisodeConfig,
    /// The parameter file (its hash is recorded in every row).
    pub params: &'a Params,
    /// The device mapping the operators move (its command smoothing included).
    pub mapping: &'a spin_io::mapping::Mapping,
    /// A label of the parameter setting (a sweep's `key=value`; empty otherwise).
    pub setting: &'a str,
    /// Whether rows keep the belief traces the belief figure draws: one per inferring method
    /// and likelihood, the first episode of the first scene by name.
    /// Every other row drops its trace, so a grid's memory grows with its rows, not with
    /// their length. `false` in the later settings of a sweep (the figure shows the first).
    pub belief_traces: bool,
}

/// An episode's identity in a grid: what its seed and result are a function of.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RowKey {
    /// The parameter setting's label.
    pub setting: String,
    /// Scene name.
    pub scene: String,
    /// Method name.
    pub method: &'static str,
    /// Likelihood name.
    pub likelihood: &'static str,
    /// Operator profile name.
    pub operator: &'static str,
    /// Action space name.
    pub action_space: &'static str,
    /// Seed.
    pub seed: u64,
}

/// How [`run_with`] is driven from outside: episodes to leave out, a call per finished row,
/// and a stop flag.
pub struct Hooks<'a> {
    /// Episodes not to run (those a resumed evaluation already has).
    pub skip: &'a (dyn Fn(&RowKey) -> bool + Sync),
    /// Called with each row as its episode finishes (from the worker threads).
    pub on_row: &'a (dyn Fn(&Row) + Sync),
    /// Once set (Ctrl-C), no more episodes are started.
    pub stop: &'a std::sync::atomic::AtomicBool,
}

/// One episode's row.
#[derive(Clone, Debug)]
pub struct Row {
    /// Scene name.
    pub scene: String,
    /// Method.
    pub method: Method,
    /// Operator profile name.
    pub operator: &'static str,
    /// Action space.
    pub action_space: ActionSpace,
    /// Likelihood.
    pub likelihood: Likelihood,
    /// Seed.
    pub seed: u64,
    /// The parameter setting's label (empty without a sweep).
    pub setting: String,
    /// The parameter file's hash.
    pub params_hash: String,
    /// The episode.
    pub result: episode::EpisodeResult,
}

impl Row {
    /// The row's [`RowKey`].
    pub fn key(&self) -> RowKey {
        RowKey {
            setting: self.setting.clone(),
            scene: self.scene.clone(),
            method: self.method.name(),
            likelihood: self.likelihood.name(),
            operator: self.operator,
            action_space: self.action_space.name(),
            seed: self.seed,
        }
    }

    /// The method's label: with its likelihood in parentheses when `several` are compared
    /// and the method infers a goal.
    pub fn label(&self, several: bool) -> String {
        if several && self.method.updates_belief() {
            format!("{} ({})", self.method, self.likelihood.name())
        } else {
            self.method.to_string()
        }
    }
}

/// Whether the rows compare the two likelihoods (then labels name them).
pub fn compares_likelihoods(rows: &[Row]) -> bool {
    let mut seen = rows
        .iter()
        .filter(|r| r.method.updates_belief())
        .map(|r| r.likelihood);
    seen.next().is_some_and(|first| seen.any(|l| l != first))
}

/// Runs every cell of the grid, in parallel; `progress` is called after each episode.
pub fn run(grid: &Grid, progress: &(dyn Fn() + Sync)) -> Vec<Row> {
    run_with(
        grid,
        &Hooks {
            skip: &|_| false,
            on_row: &|_| progress(),
            stop: &std::sync::atomic::AtomicBool::new(false),
        },
    )
}

/// One episode of a grid, before it runs.
#[derive(Clone, Copy)]
struct Cell {
    scene: usize,
    method: Method,
    likelihood: Likelihood,
    operator: Profile,
    action_space: ActionSpace,
    seed: u64,
}

impl Grid<'_> {
    /// Every episode of the grid, in the order of its loops.
    fn cells(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        for (si, scene) in self.scenes.iter().enumerate() {
            for &method in self.methods {
                let likelihoods = if method.updates_belief() {
                    self.likelihoods
                } else {
                    &self.likelihoods[..1]
                };
                for &likelihood in likelihoods {
                    for &operator in self.operators {
                        for space in self.action_spaces {
                            let action_space = space.unwrap_or_else(|| native_action_space(scene));
                            for seed in 0..self.seeds {
                                cells.push(Cell {
                                    scene: si,
                                    method,
                                    likelihood,
                                    operator,
                                    action_space,
                                    seed,
                                });
                            }
                        }
                    }
                }
            }
        }
        cells
    }

    /// Every episode's key, in the order of the grid's loops (scene, method, likelihood,
    /// operator, action space, seed).
    pub fn keys(&self) -> Vec<RowKey> {
        self.cells().iter().map(|c| self.key(c)).collect()
    }

    fn key(&self, c: &Cell) -> RowKey {
        RowKey {
            setting: self.setting.to_string(),
            scene: self.scenes[c.scene].name.clone(),
            method: c.method.name(),
            likelihood: c.likelihood.name(),
            operator: c.operator.name,
            action_space: c.action_space.name(),
            seed: c.seed,
        }
    }

    /// The episodes whose rows keep their belief traces (with [`Grid::belief_traces`]): each
    /// inferring method's and likelihood's first episode, in the rows' order, of the first
    /// scene by name — those the belief figure draws.
    pub fn belief_keys(&self) -> Vec<RowKey> {
        let mut keys: Vec<RowKey> = Vec::new();
        if !self.belief_traces {
            return keys;
        }
        let Some(first_scene) = self.scenes.iter().map(|s| s.name.as_str()).min() else {
            return keys;
        };
        for c in self.cells() {
            let k = self.key(&c);
            if !c.method.updates_belief() || k.scene != first_scene {
                continue;
            }
            match keys
                .iter_mut()
                .find(|e| e.method == k.method && e.likelihood == k.likelihood)
            {
                Some(e) if k < *e => *e = k,
                Some(_) => {}
                None => keys.push(k),
            }
        }
        keys
    }
}

/// What a scene's episodes share, built once per scene: the operators' route map and, when a
/// likelihood or the attractor needs it, the geodesic field.
#[derive(Clone)]
pub struct SceneShared {
    /// The synthetic operators' route map.
    pub map: Arc<RouteMap>,
    /// The geodesic field, if the grid needs one.
    pub field: Option<Arc<GeodesicField>>,
}

impl SceneShared {
    /// What the episodes of `grid` on `scene` share.
    pub fn of(grid: &Grid, scene: &Scene) -> SceneShared {
        SceneShared::new(
            scene,
            needs_field(grid.likelihoods, &grid.params.assist),
            &grid.params.assist,
        )
    }

    /// The route map of `scene`, and its geodesic field under `assist` if `field`.
    pub fn new(scene: &Scene, field: bool, assist: &spin_assist::AssistParams) -> SceneShared {
        SceneShared {
            map: Arc::new(RouteMap::new(scene)),
            field: field.then(|| {
                Arc::new(Controller::geodesic_field(
                    scene,
                    &scene.start_tool_pose().trans,
                    assist,
                ))
            }),
        }
    }
}

/// Whether episodes under `likelihoods` and `assist` need a geodesic field: the geodesic
/// likelihood or the geodesic attractor.
pub fn needs_field(likelihoods: &[Likelihood], assist: &spin_assist::AssistParams) -> bool {
    likelihoods.contains(&Likelihood::Geodesic) || assist.guidance.attractor == Attractor::Geodesic
}

/// [`run`] driven by `hooks`: the rows of the episodes that ran (not those skipped), sorted
/// by [`sort_rows`].
pub fn run_with(grid: &Grid, hooks: &Hooks) -> Vec<Row> {
    let shared: Vec<SceneShared> = grid
        .scenes
        .iter()
        .map(|s| SceneShared::of(grid, s))
        .collect();
    run_shared(grid, hooks, &shared)
}

/// [`run_with`] with what each scene's episodes share already built (`shared[i]` for
/// `grid.scenes[i]`, as [`SceneShared::of`] builds it).
pub fn run_shared(grid: &Grid, hooks: &Hooks, shared: &[SceneShared]) -> Vec<Row> {
    use std::sync::atomic::Ordering;
    let belief_keys = grid.belief_keys();
    let cells: Vec<(Cell, RowKey)> = grid
        .cells()
        .into_iter()
        .map(|c| (c, grid.key(&c)))
        .filter(|(_, k)| !(hooks.skip)(k))
        .collect();
    let params_hash = fnv1a(&grid.params.text);
    let mut rows: Vec<Row> = cells
        .par_iter()
        .filter(|_| !hooks.stop.load(Ordering::SeqCst))
        .map(|(c, key)| {
            let scene = &grid.scenes[c.scene];
            let spec = SessionSpec {
                likelihood: c.likelihood,
                action_space: c.action_space,
                timeout: grid.episode.timeout,
                mapping: grid.mapping,
                ..SessionSpec::new(&scene.file, scene, c.method, grid.params, grid.backend)
            };
            let cfg = EpisodeConfig {
                action_space: c.action_space,
                record_belief: belief_keys.contains(key),
                ..grid.episode
            };
            let operator = Synthetic {
                profile: c.operator,
                seed: c.seed,
            };
            let result = spec.run_synthetic(
                operator,
                &cfg,
                shared[c.scene].map.clone(),
                shared[c.scene].field.clone(),
            );
            let row = Row {
                scene: scene.name.clone(),
                method: c.method,
                operator: c.operator.name,
                action_space: c.action_space,
                likelihood: c.likelihood,
                seed: c.seed,
                setting: grid.setting.to_string(),
                params_hash: params_hash.clone(),
                result,
            };
            (hooks.on_row)(&row);
            row
        })
        .collect();
    sort_rows(&mut rows);
    rows
}

/// Sorts rows of one setting as every output lists them: by scene, method, likelihood,
/// operator, action space and seed.
pub fn sort_rows(rows: &mut [Row]) {
    rows.sort_by_cached_key(Row::key);
}
