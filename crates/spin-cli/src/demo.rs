//! `spin demo`: one assisted episode on the built-in defaults, with its metrics.

use crate::emit;
use spin_assist::{AssistParams, Controller, Method};
use spin_rmp::{ActionSpace, RmpParams};
use spin_scene::Scene;
use spin_sim::episode::{self, EpisodeConfig, Outcome};
use spin_sim::operators::{profile, Operator};
use spin_sim::route::RouteMap;
use spin_sim::{Backend, DynamicSim, KinematicSim, Mismatch};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

/// The bundled scene of the demo.
const DEFAULT_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/shelf-l.toml");

#[derive(clap::Args)]
pub struct Args {
    /// Scene (default: the bundled shelf-l, where a myopic assistant stalls).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Arbitration method: B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE.
    #[arg(long, default_value = "B-SPIN")]
    method: String,
    /// Synthetic operator profile: planner, direct, hesitant, eager, fickle, novice.
    #[arg(long, default_value = "direct")]
    operator: String,
    /// Random seed of the operator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulation backend: kinematic, or dynamic (computed torque on a plant with 5 % heavier
    /// links and joint friction).
    #[arg(long, default_value = "dynamic")]
    backend: String,
    /// Episode timeout (s).
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// Output folder (the belief over time is written there as CSV).
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<(), String> {
    let path = args
        .scene
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_SCENE));
    let scene = Scene::load(&path).map_err(|e| e.to_string())?;
    if scene.targets.is_empty() {
        return Err(format!("{}: the scene has no targets", path.display()));
    }
    let method = Method::parse(&args.method)?;
    let profile = profile(&args.operator)?;
    if !args.timeout.is_finite() || args.timeout <= 0.0 {
        return Err("--timeout must be > 0".into());
    }
    let cfg = EpisodeConfig {
        timeout: args.timeout,
        action_space: ActionSpace::Translation,
        ..EpisodeConfig::default()
    };
    let mut controller = Controller::new(
        &scene,
        method,
        cfg.action_space,
        RmpParams::default(),
        AssistParams::default(),
        scene.true_target,
    );
    let map = Arc::new(RouteMap::new(&scene));
    let mut operator = Operator::new(profile, &scene, map, cfg.action_space, args.seed);
    let mut backend: Box<dyn Backend> = match args.backend.as_str() {
        "kinematic" => Box::new(KinematicSim::new(scene.start.clone(), cfg.dt)),
        "dynamic" => Box::new(DynamicSim::new(
            &scene.robot.robot,
            scene.start.clone(),
            cfg.dt,
            Mismatch {
                inertia_scale: 1.05,
                viscous: 0.05,
                coulomb: 0.02,
            },
        )),
        other => {
            return Err(format!(
                "unknown backend '{other}'; valid backends: kinematic, dynamic"
            ))
        }
    };
    let started = std::time::Instant::now();
    let result = episode::run(
        &scene,
        &mut controller,
        &mut operator,
        backend.as_mut(),
        &cfg,
    );
    let wall = started.elapsed().as_secs_f64();

    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let belief_path = args.out.join("belief.csv");
    let mut csv = String::from("t");
    if method.models_user() {
        csv += ",user";
    }
    for t in &scene.targets {
        let _ = write!(csv, ",{}", t.name);
    }
    csv.push('\n');
    for (t, b) in &result.belief {
        let _ = write!(csv, "{t:.3}");
        for p in b {
            let _ = write!(csv, ",{p:.6}");
        }
        csv.push('\n');
    }
    // Write whole or not at all: a temporary file renamed into place.
    let tmp = belief_path.with_extension("csv.partial");
    std::fs::write(&tmp, csv)
        .and_then(|()| std::fs::rename(&tmp, &belief_path))
        .map_err(|e| format!("{}: {e}", belief_path.display()))?;

    let m = &result.metrics;
    let true_name = scene
        .true_target
        .map_or("(none)".to_string(), |i| scene.targets[i].name.clone());
    let mut o = String::new();
    let _ = writeln!(
        o,
        "scene '{}', method {method}, operator '{}' (seed {}), {} backend",
        scene.name, profile.name, args.seed, args.backend
    );
    let _ = writeln!(
        o,
        "true target: {true_name} (known to the operator, not to the controller)"
    );
    let outcome = match &result.outcome {
        Outcome::Success { time } => format!("success at {time:.2} s"),
        Outcome::Collision { time, depth } => format!(
            "failure: collision at {time:.2} s ({:.1} mm deep)",
            depth * 1e3
        ),
        Outcome::Fault { time, cause } => format!("failure at {time:.2} s: {cause}"),
        Outcome::Timeout => format!("failure: timeout after {:.0} s", args.timeout),
    };
    let _ = writeln!(o, "outcome: {outcome}");
    let _ = writeln!(
        o,
        "metrics: TCT {}  TS {:.2}  SPARC {:.3}  AL {}  OE {:.2} s  min clearance {:.1} mm",
        m.tct.map_or("-".into(), |t| format!("{t:.2} s")),
        m.ts,
        m.sparc,
        m.alignment_linear.map_or("-".into(), |a| format!("{a:.2}")),
        m.effort,
        m.min_clearance * 1e3
    );
    if let Some((_, last)) = result.belief.last() {
        let names: Vec<String> = (if method.models_user() {
            Some("user".to_string())
        } else {
            None
        })
        .into_iter()
        .chain(scene.targets.iter().map(|t| t.name.clone()))
        .collect();
        let b: Vec<String> = names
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
    emit(&o)
}
