//! One episode: a synthetic operator, the controller and a backend in closed loop until
//! success, collision, a fault or the timeout — with the cause recorded and the metrics.
//!
//! Success: the tool within `success_radius` of the true target (and, in `se3`, within
//! `success_angle` of its orientation, either of the two π-symmetric grasps) for `hold`
//! seconds; TCT is the time that hold began. Failure: a link sphere penetrating an obstacle or
//! another link (clearance < 0), a non-finite state, a joint faster than its URDF limit, or
//! the timeout.

use crate::metrics::{alignment, log_dimensionless_jerk, operator_effort, resample, sparc};
use crate::operators::Operator;
use crate::Backend;
use spin_assist::{Controller, Observation};
use spin_model::lie::so3_log;
use spin_rmp::ActionSpace;
use spin_scene::Scene;

/// Episode settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeConfig {
    /// Control period (s).
    pub dt: f64,
    /// Operator input period (s).
    pub input_period: f64,
    /// Give up after this long (s).
    pub timeout: f64,
    /// Position tolerance of success (m).
    pub success_radius: f64,
    /// Orientation tolerance of success in `se3` (rad).
    pub success_angle: f64,
    /// How long the tolerance must hold (s).
    pub hold: f64,
    /// The operator's action space.
    pub action_space: ActionSpace,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            dt: 1e-3,
            input_period: 0.01,
            timeout: 30.0,
            success_radius: 0.02,
            success_angle: 0.15,
            hold: 0.3,
            action_space: ActionSpace::Translation,
        }
    }
}

/// How an episode ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The true target reached and held; the time the hold began.
    Success {
        /// TCT (s).
        time: f64,
    },
    /// A link sphere penetrated an obstacle or another link.
    Collision {
        /// When (s).
        time: f64,
        /// The penetration depth (m, positive).
        depth: f64,
    },
    /// The simulation failed.
    Fault {
        /// When (s).
        time: f64,
        /// Why.
        cause: String,
    },
    /// Time ran out.
    Timeout,
}

impl Outcome {
    /// Why an unsuccessful episode ended, in words (empty for a success).
    pub fn cause(&self) -> String {
        match self {
            Outcome::Success { .. } => String::new(),
            Outcome::Collision { time, depth } => {
                format!("penetration {:.1} mm at t = {time:.3} s", depth * 1e3)
            }
            Outcome::Fault { time, cause } => format!("{cause} at t = {time:.3} s"),
            Outcome::Timeout => "timeout".into(),
        }
    }

    /// A short label: `success`, `collision`, `fault`, `timeout`.
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Success { .. } => "success",
            Outcome::Collision { .. } => "collision",
            Outcome::Fault { .. } => "fault",
            Outcome::Timeout => "timeout",
        }
    }
}

/// Per-episode metrics (DESIGN §7).
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeMetrics {
    /// Task completion time, successes only (s).
    pub tct: Option<f64>,
    /// Trajectory smoothness as the paper reads it: `−LDLJ` of the tool speed profile
    /// resampled at 100 Hz (higher = less smooth).
    pub ts: f64,
    /// SPARC of the same profile (padlevel 4, fc 10 Hz, threshold 0.05).
    pub sparc: f64,
    /// Mean cosine between operator and executed linear tool velocity while the operator
    /// pushes (translation deflection > 0.05).
    pub alignment_linear: Option<f64>,
    /// The same for the angular velocity while the operator turns (`se3` only).
    pub alignment_angular: Option<f64>,
    /// Operator effort `∫ ‖u‖ dt` (s).
    pub effort: f64,
    /// Smallest link-sphere clearance to obstacles seen (m).
    pub min_clearance: f64,
}

/// An episode's outcome, metrics and 100 Hz trace.
#[derive(Clone, Debug)]
pub struct EpisodeResult {
    /// How it ended.
    pub outcome: Outcome,
    /// When it ended (s).
    pub duration: f64,
    /// Metrics.
    pub metrics: EpisodeMetrics,
    /// `(t, belief)` at every input sample.
    pub belief: Vec<(f64, Vec<f64>)>,
}

/// Runs one episode. `controller` must be built for `scene`; it is reset to the backend's
/// start state. The operator wants `scene`'s true target.
pub fn run(
    scene: &Scene,
    controller: &mut Controller,
    operator: &mut Operator,
    backend: &mut dyn Backend,
    cfg: &EpisodeConfig,
) -> EpisodeResult {
    let target = &scene.targets[scene.true_target.unwrap_or(0)];
    let robot = &scene.robot.robot;
    controller.reset(backend.q());
    let steps = (cfg.timeout / cfg.dt).round() as usize;
    let every = ((cfg.input_period / cfg.dt).round() as usize).max(1);
    let (mut times, mut speeds) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let (mut op_lin, mut exec_lin, mut op_ang, mut exec_ang) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut input_times, mut deflections, mut belief) = (Vec::new(), Vec::new(), Vec::new());
    let mut sample = None;
    let mut qdd = vec![0.0; robot.dof()];
    let mut min_clearance = f64::INFINITY;
    let mut hold_start: Option<f64> = None;
    let mut outcome = Outcome::Timeout;
    let mut tool = scene.tool_pose(backend.q());
    let mut tool_twist = nalgebra::Vector6::zeros();
    for k in 0..steps {
        let t = backend.t();
        if k % every == 0 {
            let s = operator.act(t, &tool, &tool_twist, cfg.input_period);
            input_times.push(t);
            deflections.push(s.deflection);
            sample = Some(s);
        }
        let s = sample.expect("sampled at k = 0");
        let obs = Observation {
            t,
            q: backend.q(),
            qd: backend.qd(),
            operator_twist: Some(s.twist),
            deflection: s.magnitude(),
        };
        qdd.copy_from_slice(controller.step(&obs).as_slice());
        let data = controller.policy_data();
        tool = *data.tcp_pose();
        tool_twist = *data.tcp_twist();
        times.push(t);
        speeds.push(tool_twist.fixed_rows::<3>(0).norm());
        if k % every == 0 {
            belief.push((t, controller.belief().to_vec()));
            let pushes = |axes: &[f64]| axes.iter().map(|x| x * x).sum::<f64>().sqrt() > 0.05;
            if pushes(&s.deflection[..3]) {
                op_lin.push([s.twist[0], s.twist[1], s.twist[2]]);
                exec_lin.push([tool_twist[0], tool_twist[1], tool_twist[2]]);
            }
            if pushes(&s.deflection[3..]) {
                op_ang.push([s.twist[3], s.twist[4], s.twist[5]]);
                exec_ang.push([tool_twist[3], tool_twist[4], tool_twist[5]]);
            }
        }
        let report = data.report;
        min_clearance = min_clearance.min(report.min_clearance);
        let worst = report.min_clearance.min(report.min_self_clearance);
        if worst < 0.0 {
            outcome = Outcome::Collision {
                time: t,
                depth: -worst,
            };
            break;
        }
        // Success bookkeeping on the state the controller just saw.
        let near = (tool.trans - target.pose.trans).norm() <= cfg.success_radius;
        let aligned = cfg.action_space == ActionSpace::Translation
            || target
                .grasp_poses()
                .any(|g| so3_log(&(g.rot * tool.rot.transpose())).norm() <= cfg.success_angle);
        if near && aligned {
            let since = *hold_start.get_or_insert(t);
            if t - since >= cfg.hold {
                outcome = Outcome::Success { time: since };
                break;
            }
        } else {
            hold_start = None;
        }
        if let Err(fault) = backend.step(&qdd) {
            outcome = Outcome::Fault {
                time: backend.t(),
                cause: fault.to_string(),
            };
            break;
        }
        if let Some((j, v)) = robot
            .joints()
            .iter()
            .zip(backend.qd())
            .find(|(j, v)| v.abs() > 1.05 * j.limits.velocity)
        {
            outcome = Outcome::Fault {
                time: backend.t(),
                cause: format!(
                    "joint '{}' at {v:.2} exceeds its velocity limit {}",
                    j.name, j.limits.velocity
                ),
            };
            break;
        }
    }
    let profile = resample(&times, &speeds, 100.0);
    let metrics = EpisodeMetrics {
        tct: match outcome {
            Outcome::Success { time } => Some(time),
            _ => None,
        },
        ts: -log_dimensionless_jerk(&profile, 100.0),
        sparc: sparc(&profile, 100.0, 4, 10.0, 0.05),
        alignment_linear: alignment(&op_lin, &exec_lin, 1e-6),
        alignment_angular: alignment(&op_ang, &exec_ang, 1e-6),
        effort: operator_effort(&input_times, &deflections),
        min_clearance,
    };
    EpisodeResult {
        outcome,
        duration: backend.t(),
        metrics,
        belief,
    }
}
