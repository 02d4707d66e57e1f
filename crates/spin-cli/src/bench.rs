//! `spin-sa bench`: median time per call of each kinematics and dynamics kernel.

use crate::{emit, load_robot, tcp_link};
use nalgebra::Vector3;
use serde_json::json;
use spin_model::sample::{random_configuration, random_velocity, SplitMix64};
use spin_model::{Robot, RobotData};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// URDF file (default: the bundled Panda, robots/panda.urdf).
    robot: Option<PathBuf>,
    /// Timed samples per kernel; each sample runs the kernel once on each of 64 random states.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// Also time one full policy evaluation + resolve (`policy_step`) in this scene, with every
    /// goal attractor and the operator leaf active, and where its time goes by stage; and
    /// B-SPIN's whole `controller_step` at 1 kHz, timed one step at a time (median, p10, p90,
    /// p99, max: its belief update, every 10th step, is in the tail). The robot is the
    /// scene's (a ROBOT argument, if given, must be the same URDF).
    #[arg(long, value_name = "SCENE.toml")]
    scene: Option<PathBuf>,
    /// Print JSON: {"robot", "dof", "kernels": {name: {"median_ns", "p10_ns", "p90_ns"}}}.
    #[arg(long)]
    json: bool,
}

/// Number of distinct random states cycled through in one sample.
const STATES: usize = 64;

struct Inputs {
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
}

/// The kernels in the order they are reported, each as (name, one call on state k).
type Kernel = (
    &'static str,
    fn(&Robot, &mut RobotData, &Inputs, usize, usize),
);

const KERNELS: [Kernel; 6] = [
    ("fk", |r, d, x, k, _| {
        spin_model::forward_kinematics(r, d, &x.q[k])
    }),
    ("jacobians", |r, d, x, k, _| {
        spin_model::compute_joint_jacobians(r, d, &x.q[k])
    }),
    ("jacobian_dot_qdot", |r, d, x, k, tcp| {
        spin_model::forward_kinematics_with_velocity(r, d, &x.q[k], &x.qd[k]);
        black_box(spin_model::jacobian_dot_qdot(r, d, tcp, &Vector3::zeros()));
    }),
    ("rnea", |r, d, x, k, _| {
        black_box(spin_model::rnea(r, d, &x.q[k], &x.qd[k], &x.tau[k]));
    }),
    ("crba", |r, d, x, k, _| {
        black_box(spin_model::crba(r, d, &x.q[k]));
    }),
    ("aba", |r, d, x, k, _| {
        // A massless subtree makes ABA fail; the timing then covers the failing path,
        // which `run` reports up front instead.
        let _ = black_box(spin_model::aba(r, d, &x.q[k], &x.qd[k], &x.tau[k]));
    }),
];

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Median, 10th and 90th percentile of per-call times.
fn summary(mut per_call: Vec<f64>) -> (f64, f64, f64) {
    per_call.sort_by(f64::total_cmp);
    (
        percentile(&per_call, 0.5),
        percentile(&per_call, 0.1),
        percentile(&per_call, 0.9),
    )
}

/// Times `spin_rmp::Policy::step` in `scene`: (whole step, per stage) per-call samples.
fn policy_samples(scene: &spin_scene::Scene, samples: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    use spin_rmp::{
        ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, Stage, StageClock, StepInput,
    };
    struct Laps {
        last: Instant,
        ns: [f64; 6],
    }
    impl StageClock for Laps {
        fn lap(&mut self, stage: Stage) {
            let now = Instant::now();
            let k = Stage::ALL.iter().position(|s| *s == stage).unwrap_or(0);
            self.ns[k] += (now - self.last).as_nanos() as f64;
            self.last = now;
        }
    }
    let policy = Policy::new(scene, RmpParams::default());
    let mut data = PolicyData::new(&policy);
    let weights = LeafWeights {
        operator: 0.5,
        goals: vec![0.5 / scene.targets.len().max(1) as f64; scene.targets.len()],
    };
    let mut rng = SplitMix64::new(7);
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..STATES)
        .map(|_| {
            let dq = random_velocity(policy.robot(), &mut rng, 0.3);
            (
                scene.start.iter().zip(&dq).map(|(a, b)| a + b).collect(),
                random_velocity(policy.robot(), &mut rng, 0.5),
            )
        })
        .collect();
    let twist = Some(nalgebra::Vector6::new(0.05, -0.02, -0.05, 0.0, 0.1, 0.0));
    let input = StepInput {
        dt: 1e-3,
        operator_twist: twist,
        action_space: ActionSpace::Se3,
        weights: &weights,
        active_target: Some(0),
        grasp: false,
        goal_points: None,
    };
    let mut whole = Vec::with_capacity(samples);
    let mut stages: Vec<Vec<f64>> = (0..6).map(|_| Vec::with_capacity(samples)).collect();
    for warm in [true, false] {
        for _ in 0..if warm {
            (samples / 10).max(10)
        } else {
            samples
        } {
            let start = Instant::now();
            for (q, qd) in &states {
                black_box(policy.step(&mut data, q, qd, &input));
            }
            let elapsed = start.elapsed().as_nanos() as f64 / STATES as f64;
            let mut laps = Laps {
                last: Instant::now(),
                ns: [0.0; 6],
            };
            for (q, qd) in &states {
                laps.last = Instant::now();
                black_box(policy.step_with(&mut data, q, qd, &input, &mut laps));
            }
            if !warm {
                whole.push(elapsed);
                for (k, v) in laps.ns.iter().enumerate() {
                    stages[k].push(v / STATES as f64);
                }
            }
        }
    }
    (whole, stages)
}

/// Times B-SPIN's `Controller::step` at 1 kHz with operator input at 100 Hz, **one step per
/// sample** (`samples × 64` steps): a belief update (every 10th step, one prediction resolve
/// per goal) is in the distribution as it comes, so the p90 and the tail show its cost.
fn controller_samples(scene: &spin_scene::Scene, samples: usize) -> Vec<f64> {
    use spin_assist::{AssistParams, Controller, Method, Observation};
    let mut c = Controller::new(
        scene,
        Method::BSpin,
        spin_rmp::ActionSpace::Se3,
        spin_rmp::RmpParams::default(),
        AssistParams::default(),
    );
    c.reset(&scene.start);
    let qd = vec![0.1; scene.start.len()];
    let mut obs = Observation {
        t: 0.0,
        q: &scene.start,
        qd: &qd,
        operator_twist: Some(nalgebra::Vector6::new(0.05, 0.02, -0.05, 0.0, 0.0, 0.1)),
        deflection: 0.5,
        grasp: false,
        select: None,
    };
    let steps = samples * STATES;
    let mut out = Vec::with_capacity(steps);
    for warm in [true, false] {
        for _ in 0..if warm { (steps / 10).max(10) } else { steps } {
            obs.t += 1e-3;
            let start = Instant::now();
            black_box(c.step(&obs));
            if !warm {
                out.push(start.elapsed().as_nanos() as f64);
            }
        }
    }
    out
}

/// One row of the report: a kernel's name and its median, p10 and p90 (ns per call).
type Row = (&'static str, f64, f64, f64);

/// Everything timed: the kernels (then, with a scene, `policy_step` and `controller_step`),
/// the policy's stages (median ns), and the controller step's p99 and max.
struct Timings {
    results: Vec<Row>,
    stages: Vec<(&'static str, f64)>,
    tail: Option<(f64, f64)>,
}

pub fn run(args: Args) -> Result<(), String> {
    let scene = match &args.scene {
        Some(p) => Some(spin_scene::Scene::load(p).map_err(|e| e.to_string())?),
        None => None,
    };
    let (robot, path) = bench_robot(&args, scene.as_ref())?;
    if !(1..=1_000_000).contains(&args.samples) {
        return Err("--samples must be between 1 and 1 000 000".into());
    }
    let tcp = tcp_link(&robot, None)?;
    let inputs = random_inputs(&robot);
    let mut data = RobotData::new(&robot);
    if let Err(e) = spin_model::aba(
        &robot,
        &mut data,
        &inputs.q[0],
        &inputs.qd[0],
        &inputs.tau[0],
    ) {
        return Err(format!(
            "{}: forward dynamics is undefined for this robot: {e}",
            path
        ));
    }
    let mut timings = Timings {
        results: time_kernels(&robot, &mut data, &inputs, tcp, args.samples),
        stages: Vec::new(),
        tail: None,
    };
    if let Some(s) = &scene {
        time_scene(s, args.samples, &mut timings);
    }
    if args.json {
        emit(&json_form(&args, &robot, &path, scene.as_ref(), &timings)?)
    } else {
        if cfg!(debug_assertions) {
            eprintln!(
                "warning: this is a debug build; build with --release for meaningful timings"
            );
        }
        emit(&text_form(&args, &robot, timings))
    }
}

/// The robot timed and the name to show: the scene's (a ROBOT argument must then be the same
/// file), else the ROBOT argument or the bundled Panda.
fn bench_robot(args: &Args, scene: Option<&spin_scene::Scene>) -> Result<(Robot, String), String> {
    match (scene, &args.robot) {
        (Some(s), robot_arg) => {
            if let Some(r) = robot_arg {
                let same =
                    std::fs::canonicalize(r).ok() == std::fs::canonicalize(&s.robot.urdf).ok();
                if !same {
                    return Err(format!(
                        "{} is not the robot of scene {} ({})",
                        r.display(),
                        s.file.display(),
                        s.robot.urdf.display()
                    ));
                }
            }
            Ok((s.robot.robot.clone(), s.robot.urdf.display().to_string()))
        }
        (None, r) => load_robot(r.as_deref()),
    }
}

/// The [`STATES`] random states the kernels cycle through (seeded: the same every run).
fn random_inputs(robot: &Robot) -> Inputs {
    let mut rng = SplitMix64::new(42);
    let mut inputs = Inputs {
        q: vec![],
        qd: vec![],
        tau: vec![],
    };
    for _ in 0..STATES {
        inputs.q.push(random_configuration(robot, &mut rng));
        inputs.qd.push(random_velocity(robot, &mut rng, 2.0));
        inputs.tau.push(random_velocity(robot, &mut rng, 10.0));
    }
    inputs
}

/// Times each of [`KERNELS`]: `samples` timed samples after a warm-up, each one call on each
/// state.
fn time_kernels(
    robot: &Robot,
    data: &mut RobotData,
    inputs: &Inputs,
    tcp: usize,
    samples: usize,
) -> Vec<Row> {
    let mut results = Vec::new();
    for (name, kernel) in KERNELS {
        let mut per_call = Vec::with_capacity(samples);
        for warm in [true, false] {
            let count = if warm {
                (samples / 10).max(10)
            } else {
                samples
            };
            for _ in 0..count {
                let start = Instant::now();
                for k in 0..STATES {
                    kernel(robot, data, inputs, k, tcp);
                }
                if !warm {
                    per_call.push(start.elapsed().as_nanos() as f64 / STATES as f64);
                }
            }
        }
        let (med, p10, p90) = summary(per_call);
        results.push((name, med, p10, p90));
    }
    results
}

/// Times the policy step (and its stages) and the controller step in scene `s`, into
/// `timings`.
fn time_scene(s: &spin_scene::Scene, samples: usize, timings: &mut Timings) {
    let (whole, per_stage) = policy_samples(s, samples);
    let (med, p10, p90) = summary(whole);
    timings.results.push(("policy_step", med, p10, p90));
    for (stage, samples) in spin_rmp::Stage::ALL.iter().zip(per_stage) {
        timings.stages.push((stage.name(), summary(samples).0));
    }
    let mut steps = controller_samples(s, samples);
    steps.sort_by(f64::total_cmp);
    timings.tail = Some((percentile(&steps, 0.99), steps[steps.len() - 1]));
    let (med, p10, p90) = summary(steps);
    timings.results.push(("controller_step", med, p10, p90));
}

/// The JSON form (pretty-printed, with a final newline).
fn json_form(
    args: &Args,
    robot: &Robot,
    path: &str,
    scene: Option<&spin_scene::Scene>,
    timings: &Timings,
) -> Result<String, String> {
    let kernels: serde_json::Map<String, serde_json::Value> = timings
        .results
        .iter()
        .map(|(n, med, p10, p90)| {
            (
                n.to_string(),
                json!({"median_ns": med, "p10_ns": p10, "p90_ns": p90}),
            )
        })
        .collect();
    let mut out = json!({
        "robot": robot.name(), "file": path, "dof": robot.dof(),
        "optimized": !cfg!(debug_assertions), "samples": args.samples, "states": STATES,
        "kernels": kernels,
    });
    if let Some(s) = scene {
        out["scene"] = json!(s.file.display().to_string());
        out["policy_stages_median_ns"] = timings
            .stages
            .iter()
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect::<serde_json::Map<_, _>>()
            .into();
    }
    if let Some((p99, worst)) = timings.tail {
        out["controller_step_p99_ns"] = json!(p99);
        out["controller_step_max_ns"] = json!(worst);
    }
    Ok(format!(
        "{}\n",
        serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
    ))
}

/// The text form: the table of kernels, the controller step's tail, the policy's stages.
fn text_form(args: &Args, robot: &Robot, timings: Timings) -> String {
    let mut s = format!(
        "robot '{}' ({} dof), {} samples × {STATES} random states per kernel\n  {:<18} {:>10} {:>10} {:>10}\n",
        robot.name(), robot.dof(), args.samples, "kernel", "median ns", "p10", "p90"
    );
    for (n, med, p10, p90) in timings.results {
        s += &format!("  {n:<18} {med:>10.1} {p10:>10.1} {p90:>10.1}\n");
    }
    if let Some((p99, worst)) = timings.tail {
        s += &format!(
            "  controller_step is per single step (its belief update every 10th): p99 {p99:.1}, max {worst:.1}\n"
        );
    }
    if !timings.stages.is_empty() {
        s += "  policy_step by stage (median ns, timed separately):\n";
        for (n, v) in &timings.stages {
            s += &format!("    {n:<16} {v:>10.1}\n");
        }
    }
    s
}
