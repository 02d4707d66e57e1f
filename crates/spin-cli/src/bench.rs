//! `spin bench`: median time per call of each kinematics and dynamics kernel.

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

pub fn run(args: Args) -> Result<(), String> {
    let (robot, path) = load_robot(args.robot.as_deref())?;
    if args.samples == 0 {
        return Err("--samples must be at least 1".into());
    }
    let tcp = tcp_link(&robot, None)?;
    let mut rng = SplitMix64::new(42);
    let mut inputs = Inputs {
        q: vec![],
        qd: vec![],
        tau: vec![],
    };
    for _ in 0..STATES {
        inputs.q.push(random_configuration(&robot, &mut rng));
        inputs.qd.push(random_velocity(&robot, &mut rng, 2.0));
        inputs.tau.push(random_velocity(&robot, &mut rng, 10.0));
    }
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
    let mut results = Vec::new();
    for (name, kernel) in KERNELS {
        let mut per_call = Vec::with_capacity(args.samples);
        for warm in [true, false] {
            let count = if warm {
                (args.samples / 10).max(10)
            } else {
                args.samples
            };
            for _ in 0..count {
                let start = Instant::now();
                for k in 0..STATES {
                    kernel(&robot, &mut data, &inputs, k, tcp);
                }
                if !warm {
                    per_call.push(start.elapsed().as_nanos() as f64 / STATES as f64);
                }
            }
        }
        per_call.sort_by(f64::total_cmp);
        results.push((
            name,
            percentile(&per_call, 0.5),
            percentile(&per_call, 0.1),
            percentile(&per_call, 0.9),
        ));
    }
    if args.json {
        let kernels: serde_json::Map<String, serde_json::Value> = results
            .iter()
            .map(|(n, med, p10, p90)| {
                (
                    n.to_string(),
                    json!({"median_ns": med, "p10_ns": p10, "p90_ns": p90}),
                )
            })
            .collect();
        let out = json!({
            "robot": robot.name(), "file": path, "dof": robot.dof(),
            "optimized": !cfg!(debug_assertions), "samples": args.samples, "states": STATES,
            "kernels": kernels,
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
        ))
    } else {
        if cfg!(debug_assertions) {
            eprintln!(
                "warning: this is a debug build; build with --release for meaningful timings"
            );
        }
        let mut s = format!(
            "robot '{}' ({} dof), {} samples × {STATES} random states per kernel\n  {:<18} {:>10} {:>10} {:>10}\n",
            robot.name(), robot.dof(), args.samples, "kernel", "median ns", "p10", "p90"
        );
        for (n, med, p10, p90) in results {
            s += &format!("  {n:<18} {med:>10.1} {p10:>10.1} {p90:>10.1}\n");
        }
        emit(&s)
    }
}
