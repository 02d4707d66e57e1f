//! How an episode ended ([`Outcome`]), what it measured ([`EpisodeMetrics`]), and what it
//! recorded ([`Trace`]): its [`EpisodeResult`].

use spin_io::log::{Sample, StepState};
use spin_model::spatial::Se3;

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
    /// The input ended (a log played out) before success.
    InputEnded {
        /// When (s).
        time: f64,
    },
    /// The open hand touched the true target's object before the grasp (where nothing
    /// simulates the object, it would have passed through it).
    TouchedObject {
        /// When (s).
        time: f64,
        /// The target.
        target: String,
    },
    /// Another target's object was picked up.
    WrongObject {
        /// When (s).
        time: f64,
        /// The target lifted.
        target: String,
    },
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
            Outcome::InputEnded { time } => format!("the input ended at t = {time:.3} s"),
            Outcome::TouchedObject { time, target } => {
                format!("the open hand touched '{target}' before the grasp at t = {time:.3} s")
            }
            Outcome::WrongObject { time, target } => {
                format!("lifted '{target}', not the true target, at t = {time:.3} s")
            }
        }
    }

    /// A short label: `success`, `collision`, `fault`, `timeout`, `input-ended`,
    /// `touched-object`, `wrong-object`.
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Success { .. } => "success",
            Outcome::Collision { .. } => "collision",
            Outcome::Fault { .. } => "fault",
            Outcome::Timeout => "timeout",
            Outcome::InputEnded { .. } => "input-ended",
            Outcome::TouchedObject { .. } => "touched-object",
            Outcome::WrongObject { .. } => "wrong-object",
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

impl EpisodeMetrics {
    /// The metrics in one line, to the digits `results.csv` has (so a demo's line and its
    /// evaluation row read the same): `TCT 6.459 s  TS 17.4327  SPARC -2.1874  AL 0.9690
    /// OE 5.504 s  min clearance 12.35 mm`.
    pub fn line(&self) -> String {
        let opt = |v: Option<f64>, digits: usize, unit: &str| {
            v.map_or("-".to_string(), |x| format!("{x:.digits$}{unit}"))
        };
        format!(
            "TCT {}  TS {:.4}  SPARC {:.4}  AL {}  OE {:.3} s  min clearance {}",
            opt(self.tct, 3, " s"),
            self.ts,
            self.sparc,
            opt(self.alignment_linear, 4, ""),
            self.effort,
            millimetres(self.min_clearance)
        )
    }
}

/// A clearance for people: millimetres to the 0.01 mm `results.csv` keeps, or "none" when
/// nothing was near enough to measure.
pub fn millimetres(d: f64) -> String {
    if d.is_finite() {
        format!("{:.2} mm", d * 1e3)
    } else {
        "none (nothing to collide with)".into()
    }
}

/// The target pointed at after a step, and E-SPIN's selection in force (target, when
/// selected).
pub type Selections = (Option<usize>, Option<(usize, f64)>);

/// The state at every input sample: what a session log records after each sample, and what
/// replays and plots are made of.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// The samples as the episode received them.
    pub samples: Vec<Sample>,
    /// Joint positions when the sample arrived; the belief, the operator's twist the mapping
    /// made of the sample and the leaf weights of the step that used it.
    pub states: Vec<StepState>,
    /// Joint velocities when the sample arrived.
    pub qd: Vec<Vec<f64>>,
    /// Tool position then (base frame).
    pub tool: Vec<[f64; 3]>,
    /// Tool orientation then, a unit quaternion `(x, y, z, w)` (base frame).
    pub tool_orientation: Vec<[f64; 4]>,
    /// The tool's twist after that step.
    pub executed_twist: Vec<[f64; 6]>,
    /// The objects the backend simulates as bodies, by target name, and their poses after
    /// that step (empty without physics).
    pub objects: Vec<Vec<(String, Se3)>>,
    /// The contact points then (base frame; empty without physics).
    pub contacts: Vec<Vec<[f64; 3]>>,
    /// The target the operator pointed at after that step, and E-SPIN's selection in force
    /// (target, when selected): [`Controller::pointed_target`] and
    /// [`Controller::selection`].
    ///
    /// [`Controller::pointed_target`]: spin_assist::Controller::pointed_target
    /// [`Controller::selection`]: spin_assist::Controller::selection
    pub selections: Vec<Selections>,
}

impl Trace {
    /// Every `k`-th step and the last, for the smallest `k` that leaves at most `max` steps
    /// (`max` ≥ 2): what a figure of a long trace needs.
    pub fn thinned(&self, max: usize) -> Trace {
        let n = self.samples.len();
        let k = n.div_ceil(max.max(2) - 1).max(1);
        fn pick<T: Clone>(v: &[T], k: usize) -> Vec<T> {
            let mut out: Vec<T> = v.iter().step_by(k).cloned().collect();
            if !v.is_empty() && !(v.len() - 1).is_multiple_of(k) {
                out.push(v[v.len() - 1].clone());
            }
            out
        }
        Trace {
            samples: pick(&self.samples, k),
            states: pick(&self.states, k),
            qd: pick(&self.qd, k),
            tool: pick(&self.tool, k),
            tool_orientation: pick(&self.tool_orientation, k),
            executed_twist: pick(&self.executed_twist, k),
            objects: pick(&self.objects, k),
            contacts: pick(&self.contacts, k),
            selections: pick(&self.selections, k),
        }
    }
}

/// An episode's outcome, metrics and traces.
#[derive(Clone, Debug)]
pub struct EpisodeResult {
    /// How it ended.
    pub outcome: Outcome,
    /// When it ended (s).
    pub duration: f64,
    /// Metrics.
    pub metrics: EpisodeMetrics,
    /// `(t, belief)` at every input sample (empty unless [`record_belief`](crate::episode::EpisodeConfig::record_belief)).
    pub belief: Vec<(f64, Vec<f64>)>,
    /// The full trace, when [`record_trace`](crate::episode::EpisodeConfig::record_trace) is set.
    pub trace: Option<Trace>,
}
