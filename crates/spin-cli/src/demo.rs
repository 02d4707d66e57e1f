//! `spin-sa demo`: one assisted episode on the built-in defaults, with its metrics.

use crate::{choice, emit};
use spin_assist::Method;
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::{EpisodeConfig, EpisodeResult, Outcome};
use spin_session::operators::profile;
use spin_session::route::RouteMap;
use spin_session::{Input, Params, SessionSpec, Synthetic};
use spin_sim::BackendKind;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

/// The bundled scene of the demo.
const DEFAULT_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/shelf-l.toml");

#[derive(clap::Args)]
pub struct Args {
    /// Scene: a bundled scene's name (toy, l-toy, shelf-toy, shelf-l, clutter, …) or a scene
    /// file (default: the bundled shelf-l, where a myopic assistant stalls).
    #[arg(long)]
    scene: Option<String>,
    /// A parameter file instead of the bundled params/spin.toml (its hash goes into the log).
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Arbitration method (case-insensitive).
    #[arg(long, default_value = "B-SPIN", value_parser = choice::one::<Method>())]
    method: Method,
    /// Synthetic operator profile: planner, direct, hesitant, eager, fickle, novice.
    #[arg(long, default_value = "direct")]
    operator: String,
    /// Random seed of the operator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulation backend: kinematic, dynamic (computed torque on a plant with 5 % heavier
    /// links and joint friction), or rapier (physics: the arm touches the scene, the targets'
    /// objects are bodies, and success is picking the true target up — the operator presses
    /// grasp at it and lifts).
    #[arg(long, default_value = "dynamic", value_parser = choice::one::<BackendKind>())]
    backend: BackendKind,
    /// Action space of the operator: translation, or se3 (the operator turns the tool too).
    #[arg(long, default_value = "translation", value_parser = choice::one::<ActionSpace>())]
    action_space: ActionSpace,
    /// Episode timeout (s).
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// The device mapping the synthetic operator moves (crates/spin-io/presets.toml): e.g.
    /// spin-smooth, the default's twist through a critically damped filter of τ = 0.05 s.
    #[arg(long, default_value = spin_io::mapping::DEFAULT_PRESET)]
    mapping: String,
    /// Output folder: the belief over time (belief.csv) and the session log (session.csv:
    /// the operator's device samples with the state after each; `spin-sa replay` replays it).
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Where to write the session log instead (.csv, .jsonl, or .mcap: JSON channels
    /// /spin/input and /spin/state that Foxglove opens).
    #[arg(long)]
    log: Option<PathBuf>,
    /// Also write a recording for the Rerun viewer (.rrd; build with --features rerun);
    /// open it with `rerun FILE`.
    #[arg(long, value_name = "FILE")]
    rerun: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<(), String> {
    let path = args
        .scene
        .as_deref()
        .map_or_else(|| PathBuf::from(DEFAULT_SCENE), crate::scene_path);
    let scene = Scene::load(&path).map_err(|e| e.to_string())?;
    if scene.targets.is_empty() {
        return Err(format!("{}: the scene has no targets", path.display()));
    }
    let method = args.method;
    let profile = profile(&args.operator)?;
    spin_session::episode::check_duration("--timeout", args.timeout)?;
    let params = Params::load(args.params.as_deref())?;
    spin_model::files::prepare_output_dir(&args.out)
        .map_err(|e| format!("{}: {e} (the output folder)", args.out.display()))?;
    let _lock = spin_model::files::FolderLock::take(&args.out)
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    // The session of the matching `spin-sa eval` row: the same spec, operator seed and run.
    let presets = spin_session::spec::presets(None)?;
    let mapping =
        spin_session::spec::for_world(spin_session::spec::pick(&presets, &args.mapping)?, &scene)?;
    let session = SessionSpec {
        action_space: args.action_space,
        timeout: args.timeout,
        mapping: &mapping,
        ..SessionSpec::new(&path, &scene, method, &params, args.backend)
    };
    let operator = Synthetic {
        profile,
        seed: args.seed,
    };
    let cfg = EpisodeConfig {
        record_trace: true,
        ..session.episode_config()
    };
    let started = std::time::Instant::now();
    let result = session.run_synthetic(operator, &cfg, Arc::new(RouteMap::new(&scene)), None);
    let wall = started.elapsed().as_secs_f64();
    let log_path = args
        .log
        .clone()
        .unwrap_or_else(|| args.out.join("session.csv"));
    // The belief and the session log are two files renamed in turn: the previous run's are
    // removed first, so an interrupted run leaves one file missing, never a new log beside an
    // old belief.
    let belief_path = args.out.join("belief.csv");
    for old in [&belief_path, &log_path] {
        spin_model::files::remove_if_present(old).map_err(|e| format!("{}: {e}", old.display()))?;
    }
    let trace = result
        .trace
        .as_ref()
        .ok_or("the demo's episode recorded no trace")?;
    if let Some(rrd) = &args.rerun {
        crate::write_recording(rrd, &scene, trace, method.models_user())?;
    }
    let metadata = session.metadata(Input::Operator(operator))?;
    let log_path = spin_session::spec::write_log(&log_path, &metadata, trace)?;

    let csv = belief_csv(&result, method, &scene);
    // Write whole or not at all: a temporary file renamed into place.
    spin_model::files::write_atomic(&belief_path, csv.as_bytes())
        .map_err(|e| format!("{}: {e}", belief_path.display()))?;

    emit(&report(
        &args,
        &scene,
        method,
        &session.success_rule(),
        &result,
        wall,
        [&belief_path, &log_path],
    ))
}

/// The hypotheses the belief is over: `user` for a method that models it, then the targets.
fn hypotheses(method: Method, scene: &Scene) -> Vec<String> {
    method
        .models_user()
        .then(|| "user".to_string())
        .into_iter()
        .chain(scene.targets.iter().map(|t| t.name.clone()))
        .collect()
}

/// The belief over time as CSV: `t` then one column per hypothesis.
fn belief_csv(result: &EpisodeResult, method: Method, scene: &Scene) -> String {
    let header = std::iter::once("t".to_string())
        .chain(hypotheses(method, scene))
        .collect::<Vec<_>>();
    spin_eval::report::csv_text(std::iter::once(header).chain(result.belief.iter().map(
        |(t, b)| {
            std::iter::once(format!("{t:.3}"))
                .chain(b.iter().map(|p| format!("{p:.6}")))
                .collect::<Vec<_>>()
        },
    )))
}

/// What the demo prints: the session, the outcome, the metrics (as its `eval` row has
/// them), the final belief, and where its files are.
fn report(
    args: &Args,
    scene: &Scene,
    method: Method,
    success_rule: &str,
    result: &EpisodeResult,
    wall: f64,
    [belief_path, log_path]: [&PathBuf; 2],
) -> String {
    let m = &result.metrics;
    let true_name = scene
        .true_target
        .map_or("(none)".to_string(), |i| scene.targets[i].name.clone());
    let mut o = String::new();
    let _ = writeln!(
        o,
        "scene '{}', method {method}, operator '{}' (seed {}), {} backend",
        scene.name,
        args.operator,
        args.seed,
        args.backend.name()
    );
    let _ = writeln!(
        o,
        "true target: {true_name} (known to the operator, not to the controller)"
    );
    let _ = writeln!(o, "success: {success_rule}");
    let outcome = match &result.outcome {
        Outcome::Success { time } => format!("success at {time:.2} s"),
        other => format!("failure: {}", other.cause()),
    };
    let _ = writeln!(o, "outcome: {outcome}");
    let _ = writeln!(o, "metrics: {}", m.line());
    if let Some((_, last)) = result.belief.last() {
        let b: Vec<String> = hypotheses(method, scene)
            .iter()
            .zip(last)
            .map(|(n, p)| format!("{n} {p:.2}"))
            .collect();
        let _ = writeln!(o, "final belief: {}", b.join(", "));
    }
    let _ = writeln!(
        o,
        "simulated {:.2} s in {:.2} s ({:.0}× real time); belief over time: {}",
        result.duration,
        wall,
        result.duration / wall.max(1e-9),
        belief_path.display()
    );
    let _ = writeln!(
        o,
        "session log: {} (replay it: spin-sa replay {})",
        log_path.display(),
        log_path.display()
    );
    if let Some(rrd) = &args.rerun {
        let _ = writeln!(
            o,
            "Rerun recording: {} (open it: rerun {})",
            rrd.display(),
            rrd.display()
        );
    }
    o
}
