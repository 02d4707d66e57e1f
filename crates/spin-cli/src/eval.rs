//! `spin-sa eval`: the paper-style comparison of the arbitration methods.

use crate::{choice, emit, scene_path};
use indicatif::{ProgressBar, ProgressStyle};
use spin_assist::{Likelihood, Method};
use spin_eval::eval::{self, Grid};
use spin_eval::journal::Journal;
use spin_eval::report;
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::EpisodeConfig;
use spin_session::operators::{profile, Profile, PROFILES};
use spin_session::spec::{fnv1a, fnv1a_bytes};
use spin_session::Params;
use spin_sim::BackendKind;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by Ctrl-C, SIGTERM or SIGHUP: no more episodes are started.
static STOP: AtomicBool = AtomicBool::new(false);

/// The most episodes one `spin-sa eval` runs (its rows are kept in memory until written).
const MAX_EPISODES: u64 = 1_000_000;

#[derive(clap::Args)]
pub struct Args {
    /// Scenes: names of bundled scenes or paths to scene files, comma-separated.
    #[arg(
        long,
        default_value = "toy,l-toy,shelf-toy,shelf-l,clutter",
        value_delimiter = ','
    )]
    scenes: Vec<String>,
    /// Methods (comma-separated, case-insensitive), or all.
    #[arg(long, default_value = "all", value_delimiter = ',', value_parser = choice::or::<Method>("all"))]
    methods: Vec<Option<Method>>,
    /// Operator profiles (comma-separated), or "all".
    #[arg(long, default_value = "all", value_delimiter = ',')]
    operators: Vec<String>,
    /// Action spaces: translation, se3, or native (comma-separated). native is each scene's
    /// own task as the paper pairs them: se3 where the tool can turn (the arm, the SE(2)
    /// body), translation where it cannot (the R² point robot).
    #[arg(long, default_value = "translation", value_delimiter = ',', value_parser = choice::or::<ActionSpace>("native"))]
    action_spaces: Vec<Option<ActionSpace>>,
    /// Likelihoods to compare (comma-separated); methods that do not infer a goal run once.
    #[arg(long, default_value = "myopic,geodesic,javdani", value_delimiter = ',', value_parser = choice::one::<Likelihood>())]
    likelihoods: Vec<Likelihood>,
    /// Seeds per cell (0..N).
    #[arg(long, default_value_t = 2)]
    seeds: u64,
    /// Backend: kinematic, dynamic (5 % heavier plant with joint friction), or rapier (physics:
    /// contacts, the targets' objects as bodies; success is lifting the true target 5 cm,
    /// lifting another is a wrong-object failure).
    #[arg(long, default_value = "kinematic", value_parser = choice::one::<BackendKind>())]
    backend: BackendKind,
    /// Episode timeout (s).
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// The device mapping the synthetic operators move (crates/spin-io/presets.toml): e.g.
    /// spin-smooth, the default's twist through a critically damped filter of τ = 0.05 s.
    #[arg(long, default_value = spin_io::mapping::DEFAULT_PRESET)]
    mapping: String,
    /// Add N random variants of every scene (obstacles and targets moved by up to 3 cm,
    /// start joints by up to 0.1 rad; invalid draws are redrawn).
    /// At most 1000.
    #[arg(long, default_value_t = 0, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=1000))]
    randomize: u64,
    /// A parameter file to use instead of the bundled params/spin.toml.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// A sensitivity sweep: run the whole grid once per value of one parameter, named by its
    /// dotted path in the parameter file, e.g. belief.user_threshold=0.3,0.6,0.9 or
    /// arbitration.kappa=0,0.1,0.3 or rmp.operator.metric_linear=5000,20000,80000. Repeat it
    /// to sweep several parameters jointly (every combination); summary.md then ranks the
    /// settings per method (TSR over all episodes, then mean TCT) — the calibration table.
    #[arg(long, value_name = "KEY=V1,V2,...")]
    sweep: Vec<String>,
    /// Output folder: results.csv, summary.md and the figures (tsr, tct, ts, al, oe, belief;
    /// SVG and PNG). While the evaluation runs, each finished episode's row is appended to
    /// its journal there (episodes.journal), removed once the outputs are written.
    #[arg(long, default_value = "out/eval")]
    out: PathBuf,
    /// Go on with the evaluation a stopped run (killed, crashed, Ctrl-C) left in --out: the
    /// episodes in its journal are not run again, the rest are, and the outputs are the same,
    /// byte for byte, as an uninterrupted run's. The journal must be of the same grid,
    /// parameter file and build (it says so otherwise). Without --resume, a journal in --out
    /// is an error rather than thrown away.
    #[arg(long)]
    resume: bool,
}

/// The journal's name in the output folder.
const JOURNAL: &str = "episodes.journal";

/// The identity of an evaluation, for its journal: a hash of this build (the executable's
/// bytes), the options that shape the grid, the parameter file, and what each scene is
/// (its file, its robot file, and the loaded world and robot sets a randomised variant
/// differs by).
fn fingerprint(args: &Args, params_text: &str, scenes: &[Scene]) -> Result<String, String> {
    let mut text = String::new();
    let exe = std::env::current_exe().map_err(|e| format!("this program's file: {e}"))?;
    let bytes = spin_model::files::read_bounded(&exe, 1 << 31, "this program")
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    text.push_str(&fnv1a_bytes(&bytes));
    let _ = writeln!(
        text,
        "{:?}",
        (
            &args.scenes,
            &args.methods,
            &args.operators,
            &args.action_spaces,
            &args.likelihoods,
            args.seeds,
            &args.backend,
            args.timeout.to_bits(),
            args.randomize,
            &args.sweep,
            &args.mapping,
        )
    );
    text.push_str(params_text);
    for s in scenes {
        for file in [&s.file, &s.robot.urdf] {
            if let Ok(t) = spin_model::files::read_text(file, 1 << 26, "a scene or robot file") {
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
    Ok(fnv1a(&text))
}

/// What an evaluation runs: its grid's axes, the parameter settings, and the episode count.
struct Plan {
    scenes: Vec<Scene>,
    methods: Vec<Method>,
    operators: Vec<Profile>,
    action_spaces: Vec<Option<ActionSpace>>,
    likelihoods: Vec<Likelihood>,
    backend: BackendKind,
    /// The parameter file's text, and per setting its label and text.
    base_text: String,
    settings: Vec<(String, String)>,
    total: u64,
    mapping: spin_io::mapping::Mapping,
}

/// What the settings' runs gave: every row (the journal's included), and the first error
/// writing the journal.
struct Ran {
    rows: Vec<eval::Row>,
    journal_error: Option<String>,
}

pub fn run(args: Args) -> Result<(), String> {
    let plan = plan(&args)?;
    // The output folder first: not found unwritable after the simulation, not shared with
    // another run, and without what an earlier run left that this one would not overwrite.
    let _lock = prepare_output(&args)?;
    // Ctrl-C (or SIGTERM) starts no more episodes; what finished is written as usual, marked.
    ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))
        .map_err(|e| format!("cannot catch Ctrl-C: {e}"))?;
    let identity = fingerprint(&args, &plan.base_text, &plan.scenes)?;
    let (journal, earlier) = open_journal(&args, &identity, plan.total)?;
    let done: HashSet<eval::RowKey> = earlier.iter().map(|r| r.key()).collect();
    let started = std::time::Instant::now();
    let ran = run_settings(&args, &plan, &journal, earlier, &done)?;
    let stopped = STOP.load(Ordering::SeqCst);
    let summary = write_outputs(&args, &plan, &ran, stopped, &done, started)?;
    emit(&summary)?;
    if stopped {
        return Err(format!(
            "stopped early{}: {} of {} episodes ran; their results are written, marked as \
             such, and --resume with the same options runs the rest (from {})",
            ran.journal_error
                .as_ref()
                .map_or(String::new(), |e| format!(" ({e})")),
            ran.rows.len(),
            plan.total,
            journal.path().display()
        ));
    }
    // Everything is written: the journal has served.
    spin_model::files::remove_if_present(journal.path())
        .map_err(|e| format!("{}: {e}", journal.path().display()))
}

/// The grid of `args`, checked: scenes (with their random variants, each name once),
/// methods, operators, action spaces, likelihoods, backend, settings, and the episode count
/// within [`MAX_EPISODES`].
fn plan(args: &Args) -> Result<Plan, String> {
    let scenes = load_scenes(args)?;
    let methods = choice::expand(&args.methods, Method::ALL);
    let operators = if args.operators.iter().any(|o| o == "all") {
        PROFILES.to_vec()
    } else {
        args.operators
            .iter()
            .map(|o| profile(o))
            .collect::<Result<_, _>>()?
    };
    let action_spaces = args.action_spaces.clone();
    let likelihoods = args.likelihoods.clone();
    if likelihoods.is_empty() {
        return Err("--likelihoods needs at least one of myopic, geodesic, javdani".into());
    }
    let backend = args.backend;
    if args.seeds == 0 {
        return Err("--seeds must be ≥ 1".into());
    }
    spin_session::episode::check_duration("--timeout", args.timeout)?;
    let base_text = Params::load(args.params.as_deref())?.text;
    let mapping =
        spin_session::spec::pick(&spin_session::spec::presets(None)?, &args.mapping)?.clone();
    let confirm = spin_io::mapping::ButtonAction::Confirm;
    if let Some(m) = methods.iter().find(|m| m.confirms()) {
        if mapping.button_bit(confirm) == 0 {
            return Err(format!(
                "{m} is B-SPIN with the operator's explicit confirmation, and mapping '{}' has \
                 no confirm button for the synthetic operators to press: use a preset that has \
                 one (spin, spin-view, spin-smooth, tool-frame) or leave {m} out",
                mapping.name
            ));
        }
    }
    let settings = sweep_settings(&base_text, &args.sweep)?;
    let inferring = methods.iter().filter(|m| m.updates_belief()).count();
    let variants = inferring * likelihoods.len() + (methods.len() - inferring);
    let total = (settings.len() * scenes.len() * variants * operators.len() * action_spaces.len())
        as u64
        * args.seeds;
    if total > MAX_EPISODES {
        return Err(format!(
            "the grid has {total} episodes; at most {MAX_EPISODES} are run at once (fewer \
             --seeds, scenes, methods, operators or settings)"
        ));
    }
    Ok(Plan {
        scenes,
        methods,
        operators,
        action_spaces,
        likelihoods,
        backend,
        base_text,
        settings,
        total,
        mapping,
    })
}

/// The scenes of `--scenes` (each with targets and a true target), then `--randomize`
/// variants of each; a name given twice is refused (rows are told apart by it).
fn load_scenes(args: &Args) -> Result<Vec<Scene>, String> {
    let scenes = args
        .scenes
        .iter()
        .map(|n| {
            let s = Scene::load(&scene_path(n)).map_err(|e| e.to_string())?;
            if s.targets.is_empty() || s.true_target.is_none() {
                return Err(format!(
                    "scene '{n}': an evaluation needs targets and a true_target"
                ));
            }
            Ok(s)
        })
        .collect::<Result<Vec<_>, String>>()?;
    let mut variants_of = Vec::new();
    for s in &scenes {
        for k in 0..args.randomize {
            variants_of.push(s.randomized(k, 0.03, 0.1).ok_or_else(|| {
                format!(
                    "scene '{}': no valid random variant {k} in 50 draws",
                    s.name
                )
            })?);
        }
    }
    let scenes: Vec<Scene> = scenes.into_iter().chain(variants_of).collect();
    for (i, s) in scenes.iter().enumerate() {
        if scenes[..i].iter().any(|o| o.name == s.name) {
            return Err(format!(
                "scene '{}' is given twice (scenes are told apart by their names)",
                s.name
            ));
        }
    }
    Ok(scenes)
}

/// The output folder made, probed, locked, and cleared of the results and figures an
/// earlier run left (the journal stays: it is for `--resume`).
fn prepare_output(args: &Args) -> Result<spin_model::files::FolderLock, String> {
    spin_model::files::prepare_output_dir(&args.out)
        .map_err(|e| format!("{}: {e} (the output folder)", args.out.display()))?;
    let lock = spin_model::files::FolderLock::take(&args.out)
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    let owned = ["results.csv".to_string(), "summary.md".to_string()]
        .into_iter()
        .chain(
            spin_eval::figures::FIGURE_STEMS
                .iter()
                .flat_map(|s| [format!("{s}.svg"), format!("{s}.png")]),
        );
    for name in owned {
        let old = args.out.join(name);
        spin_model::files::remove_if_present(&old)
            .map_err(|e| format!("{}: {e}", old.display()))?;
    }
    Ok(lock)
}

/// The journal to append to, and the rows an earlier run of this grid left in it
/// (`--resume`); a journal without `--resume` is an error, not thrown away.
fn open_journal(
    args: &Args,
    identity: &str,
    total: u64,
) -> Result<(Journal, Vec<eval::Row>), String> {
    let path = args.out.join(JOURNAL);
    if std::fs::symlink_metadata(&path).is_err() {
        if args.resume {
            eprintln!(
                "--resume: no journal in {}: nothing to resume, starting",
                args.out.display()
            );
        }
        return Ok((Journal::create(&path, identity)?, Vec::new()));
    }
    if !args.resume {
        return Err(format!(
            "{}: an earlier evaluation stopped here without finishing; --resume goes on with \
             it (the same options), or remove the file to start again",
            path.display()
        ));
    }
    let (journal, earlier) = Journal::resume(&path, identity)?;
    if !earlier.is_empty() {
        eprintln!(
            "--resume: {} of {total} episodes are in {}; running the other {}",
            earlier.len(),
            path.display(),
            total.saturating_sub(earlier.len() as u64)
        );
    }
    Ok((journal, earlier))
}

/// Runs every setting's grid but the episodes in `done`, each row appended to the journal
/// as it finishes (the first failure to append stops the run), merged with the journal's
/// rows of that setting and sorted.
fn run_settings(
    args: &Args,
    plan: &Plan,
    journal: &Journal,
    mut earlier: Vec<eval::Row>,
    done: &HashSet<eval::RowKey>,
) -> Result<Ran, String> {
    let journal_error = std::sync::Mutex::new(None::<String>);
    let bar = ProgressBar::new(plan.total);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} episodes ({eta} left)",
        )
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    bar.set_position(done.len() as u64);
    let mut rows = Vec::new();
    for (index, (setting, text)) in plan.settings.iter().enumerate() {
        let where_ = if setting.is_empty() {
            "the parameter file".to_string()
        } else {
            format!("--sweep {setting}")
        };
        let params = Params::parse(text.clone(), &where_)?;
        let grid = Grid {
            scenes: &plan.scenes,
            methods: &plan.methods,
            operators: &plan.operators,
            action_spaces: &plan.action_spaces,
            likelihoods: &plan.likelihoods,
            seeds: args.seeds,
            backend: plan.backend,
            episode: EpisodeConfig {
                timeout: args.timeout,
                ..EpisodeConfig::default()
            },
            params: &params,
            mapping: &plan.mapping,
            setting,
            belief_traces: index == 0,
        };
        let on_row = |row: &eval::Row| {
            bar.inc(1);
            if let Err(e) = journal.append(row) {
                journal_error
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .get_or_insert(e.to_string());
                STOP.store(true, Ordering::SeqCst);
            }
        };
        let hooks = eval::Hooks {
            skip: &|k| done.contains(k),
            on_row: &on_row,
            stop: &STOP,
        };
        let mut setting_rows = eval::run_with(&grid, &hooks);
        let (mine, others): (Vec<_>, Vec<_>) =
            earlier.into_iter().partition(|r| r.setting == *setting);
        earlier = others;
        setting_rows.extend(mine);
        eval::sort_rows(&mut setting_rows);
        rows.extend(setting_rows);
    }
    bar.finish_and_clear();
    Ok(Ran {
        rows,
        journal_error: journal_error
            .into_inner()
            .unwrap_or_else(|p| p.into_inner()),
    })
}

/// Writes `results.csv`, `summary.md` (marked when the run stopped early) and the figures;
/// returns what to print: the summary and the run's account.
fn write_outputs(
    args: &Args,
    plan: &Plan,
    ran: &Ran,
    stopped: bool,
    done: &HashSet<eval::RowKey>,
    started: std::time::Instant,
) -> Result<String, String> {
    let rows = &ran.rows;
    let csv_path = args.out.join("results.csv");
    let md_path = args.out.join("summary.md");
    let mut summary = report::summary(rows);
    if stopped {
        summary.insert_str(
            0,
            &format!(
                "> **Stopped early** ({}): {} of {} episodes ran; every figure below is \
                 over those only. `spin-sa eval --resume` with the same options runs the rest.\n\n",
                if ran.journal_error.is_some() {
                    "the journal could not be written"
                } else {
                    "Ctrl-C or a termination signal"
                },
                rows.len(),
                plan.total
            ),
        );
    }
    spin_model::files::write_atomic(&csv_path, report::csv(rows).as_bytes())
        .map_err(|e| format!("{}: {e}", csv_path.display()))?;
    spin_model::files::write_atomic(&md_path, summary.as_bytes())
        .map_err(|e| format!("{}: {e}", md_path.display()))?;
    let hypotheses = |scene: &str, with_user: bool| -> Vec<String> {
        let targets = plan
            .scenes
            .iter()
            .find(|s| s.name == scene)
            .map(|s| s.targets.iter().map(|t| t.name.clone()).collect::<Vec<_>>())
            .unwrap_or_default();
        if with_user {
            std::iter::once("user".to_string()).chain(targets).collect()
        } else {
            targets
        }
    };
    let figures =
        spin_eval::figures::write_all(rows, &hypotheses, &args.out).map_err(|e| e.to_string())?;
    // The rate is of the episodes this run simulated, not of those it read from its journal.
    let simulated: f64 = rows
        .iter()
        .filter(|r| !done.contains(&r.key()))
        .map(|r| r.result.duration)
        .sum();
    let wall = started.elapsed().as_secs_f64();
    let threads = rayon::current_num_threads();
    Ok(format!(
        "{summary}\n{} episodes{}, {simulated:.0} s simulated in {wall:.1} s on {threads} threads ({:.0}× real time per thread)\nwrote {}, {} and {} figures (SVG and PNG) in {}\n",
        rows.len(),
        if done.is_empty() {
            String::new()
        } else {
            format!(" ({} of them from the journal)", done.len())
        },
        simulated / wall / threads as f64,
        csv_path.display(),
        md_path.display(),
        figures.len(),
        args.out.display()
    ))
}

/// The parameter texts of the sweeps `KEY=V1,V2,...`: the base file with the value at each
/// dotted path `KEY` replaced by each `Vi` (numbers, or strings for string-valued keys), every
/// combination, labelled `KEY=V; KEY=V`. No sweep: the base file, unlabelled.
fn sweep_settings(base: &str, specs: &[String]) -> Result<Vec<(String, String)>, String> {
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
    if specs.is_empty() {
        return Ok(vec![(String::new(), base.to_string())]);
    }
    settings
        .into_iter()
        .map(|(label, d)| {
            Ok((
                label.join("; "),
                toml::to_string(&d).map_err(|e| e.to_string())?,
            ))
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
