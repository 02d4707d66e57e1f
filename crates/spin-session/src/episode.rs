//! One episode: an input source (a synthetic operator, a log, a live device), the controller
//! and a backend in closed loop until success, collision, a fault, the end of the input or the
//! timeout — with the cause recorded and the metrics. Every source goes through the same
//! device [`Mapping`], so a session replayed from its log is the session.
//!
//! Success: the open hand placed to grasp the true target's object — the
//! [`GraspTest`]: approach axis within `success_angle` of the grasp's (in `se3` the whole
//! rotation, either of the two π-symmetric grasps), the tool off the approach axis by no more
//! than the open hand's clearance round the object, within `success_radius` of the grasp
//! point along it, the gripper not in the object — for `hold` seconds; TCT is the time that
//! hold began. A target without an object keeps the reach test (within `success_radius`).
//! The open hand touching the true target's object before the grasp ends the episode
//! ([`Outcome::TouchedObject`]): a real hand would have pushed it. Where the backend
//! simulates the true target's object as a body ([`Backend::has_object`], the rapier
//! backend), the physics decides instead: success is that object held between the fingers
//! and lifted [`crate::judge::LIFT_HEIGHT`] (TCT: that moment), and lifting another target's object
//! ends the episode as a failure ([`Outcome::WrongObject`]).
//! The grasp command toggles at each press of a button the mapping calls `grasp`, in the
//! samples themselves, so a replayed log grasps where the session did; a press of `confirm`
//! or `cycle` is handed to the controller at the next step (E-SPIN's evidence), so a replay
//! selects where the session did. Failure: a link sphere penetrating an obstacle or
//! another link (clearance < 0), a non-finite state, an arm joint faster than its URDF limit, or
//! the timeout.

use crate::judge::lifted;
use crate::metrics::{log_dimensionless_jerk, resample, sparc, Alignment, Effort};
use nalgebra::Vector6;
use spin_assist::{Controller, Observation, Selection};
use spin_io::log::{Sample, StepState};
use spin_io::mapping::{ButtonAction, Mapping};
use spin_io::smoothing::TwistFilter;
use spin_model::spatial::Se3;
use spin_rmp::ActionSpace;
use spin_scene::{GraspTarget, GraspTest, Scene};
use spin_sim::Backend;

pub use crate::outcome::{millimetres, EpisodeMetrics, EpisodeResult, Outcome, Trace};

/// The joint positions and velocities a sample arrived at (for the trace).
type Arrival = (Vec<f64>, Vec<f64>);

/// The longest episode simulated (s): one day. Timeouts, session durations and the time span
/// of a replayed log beyond it are refused ([`check_duration`]): an episode's cost follows
/// its simulated time.
pub const MAX_DURATION: f64 = 86_400.0;

/// `Ok` if `seconds` is a finite duration in `(0, MAX_DURATION]`; else an error naming `what`.
pub fn check_duration(what: &str, seconds: f64) -> Result<(), String> {
    if seconds.is_finite() && seconds > 0.0 && seconds <= MAX_DURATION {
        Ok(())
    } else {
        Err(format!(
            "{what} is {seconds:e} s; it must be > 0 and at most {MAX_DURATION} s (one day)"
        ))
    }
}

/// Episode settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeConfig {
    /// Control period (s).
    pub dt: f64,
    /// Give up after this long (s).
    pub timeout: f64,
    /// Position tolerance of success along the approach axis, and of the reach test for a
    /// target without an object (m).
    pub success_radius: f64,
    /// Orientation tolerance of success (rad): the approach axis, in `se3` the rotation.
    pub success_angle: f64,
    /// How long the tolerance must hold (s).
    pub hold: f64,
    /// The operator's action space.
    pub action_space: ActionSpace,
    /// Record the [`Trace`] (state at every input sample).
    pub record_trace: bool,
    /// Record [`EpisodeResult::belief`] (the belief at every input sample).
    pub record_belief: bool,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            dt: 1e-3,
            timeout: 30.0,
            success_radius: 0.02,
            success_angle: 0.15,
            hold: 0.3,
            action_space: ActionSpace::Translation,
            record_trace: false,
            record_belief: true,
        }
    }
}

/// A source of device samples: a synthetic operator, a log, a live device.
pub trait InputSource {
    /// The sample due at time `t` (s from the episode start), if a new one is (else the last
    /// one stands); the tool is at `tool` moving with `tool_twist` (base frame). `mapping` is
    /// the device mapping the episode applies (a synthetic operator inverts it to know which
    /// deflection gives the twist it wants).
    fn poll(
        &mut self,
        t: f64,
        tool: &Se3,
        tool_twist: &Vector6<f64>,
        mapping: &Mapping,
    ) -> Option<Sample>;

    /// Whether the input has ended at `t` (a log played out); a live operator never ends.
    fn ended(&self, _t: f64) -> bool {
        false
    }
}

/// Runs one episode to its end. `controller` must be built for `scene`; it is reset to the
/// backend's start state. Success is judged against `scene`'s true target (the first target
/// if none is named).
pub fn run(
    scene: &Scene,
    controller: &mut Controller,
    input: &mut dyn InputSource,
    mapping: &Mapping,
    backend: &mut dyn Backend,
    cfg: &EpisodeConfig,
) -> EpisodeResult {
    let mut episode = Episode::new(scene, controller, backend, *cfg);
    while episode.step(controller, input, mapping, backend).is_none() {}
    episode.finish()
}

/// An episode advanced one control step at a time (for live loops that pace, show and switch
/// between steps); [`run`] runs one through.
pub struct Episode<'s> {
    cfg: EpisodeConfig,
    target: &'s GraspTarget,
    /// The grasp test of the true target (an error if its object cannot fit the open hand:
    /// the episode then ends at its first step with that fault).
    grasp_test: Result<GraspTest, String>,
    /// Success is lifting the true target's object (the backend simulates it).
    lift: bool,
    /// The grasp command, and the buttons of the last sample (presses toggle it).
    grasp: bool,
    buttons: u32,
    /// A `confirm` or `cycle` press not yet handed to the controller.
    select: Option<Selection>,
    steps: usize,
    k: usize,
    times: Vec<f64>,
    speeds: Vec<f64>,
    alignment_linear: Alignment,
    alignment_angular: Alignment,
    effort: Effort,
    belief: Vec<(f64, Vec<f64>)>,
    trace: Option<Trace>,
    sample: Sample,
    twist: Vector6<f64>,
    /// The mapping's command smoothing of `twist` (set at the first step: the mapping
    /// comes with the steps).
    smoothing: Option<TwistFilter>,
    /// The twist the controller was given at the last step (`twist` smoothed).
    given: Vector6<f64>,
    deflection: [f64; 6],
    qdd: Vec<f64>,
    min_clearance: f64,
    hold_start: Option<f64>,
    outcome: Option<Outcome>,
    tool: Se3,
    tool_twist: Vector6<f64>,
    /// Simulated time after the last step (s).
    now: f64,
    scene: &'s Scene,
}

impl<'s> Episode<'s> {
    /// Starts an episode: resets `controller` to the backend's state.
    pub fn new(
        scene: &'s Scene,
        controller: &mut Controller,
        backend: &dyn Backend,
        cfg: EpisodeConfig,
    ) -> Episode<'s> {
        controller.reset(backend.q());
        let steps = (cfg.timeout.min(MAX_DURATION) / cfg.dt).round() as usize;
        // Reserved for a minute at first, grown as needed: the timeout is a bound, not a
        // promise.
        let reserve = steps.min((60.0 / cfg.dt) as usize);
        let true_target = scene.true_target.unwrap_or(0);
        let target = &scene.targets[true_target];
        let full_rotation = cfg.action_space != ActionSpace::Translation;
        Episode {
            cfg,
            target,
            grasp_test: GraspTest::new(
                &scene.robot,
                target,
                cfg.success_radius,
                cfg.success_angle,
                full_rotation,
            ),
            lift: backend.has_object(true_target),
            grasp: false,
            buttons: 0,
            select: None,
            steps,
            k: 0,
            times: Vec::with_capacity(reserve),
            speeds: Vec::with_capacity(reserve),
            alignment_linear: Alignment::new(1e-6),
            alignment_angular: Alignment::new(1e-6),
            effort: Effort::default(),
            belief: Vec::new(),
            trace: cfg.record_trace.then(Trace::default),
            sample: Sample {
                t: 0.0,
                axes: [0.0; 6],
                buttons: 0,
            },
            twist: Vector6::zeros(),
            smoothing: None,
            given: Vector6::zeros(),
            deflection: [0.0; 6],
            qdd: vec![0.0; scene.robot.robot.dof()],
            min_clearance: f64::INFINITY,
            hold_start: None,
            outcome: None,
            tool: scene.tool_pose(backend.q()),
            tool_twist: Vector6::zeros(),
            now: backend.t(),
            scene,
        }
    }

    /// The last sample received.
    pub fn sample(&self) -> &Sample {
        &self.sample
    }

    /// The operator twist now (base frame).
    pub fn operator_twist(&self) -> &Vector6<f64> {
        &self.twist
    }

    /// The tool pose after the last step.
    pub fn tool(&self) -> &Se3 {
        &self.tool
    }

    /// The trace so far (when [`EpisodeConfig::record_trace`] is set): a live session writes
    /// its log from it as it grows.
    pub fn trace(&self) -> Option<&Trace> {
        self.trace.as_ref()
    }

    /// Whether the grasp command is on (the hand closing or closed).
    pub fn grasp(&self) -> bool {
        self.grasp
    }

    /// The smallest clearance so far (m).
    pub fn min_clearance(&self) -> f64 {
        self.min_clearance
    }

    /// One control step; `Some(outcome)` once the episode has ended (then it stays ended).
    ///
    /// Its stages, in order: *poll* the input, *control* (the controller's q̈ for the state
    /// now), *record* what the metrics and the trace keep, *judge* the state the controller
    /// saw (collision, touch, grasp hold), *advance* the backend, and judge the *motion* it
    /// made (a lift, a wrong object, a joint too fast) — each a private method of that name.
    pub fn step(
        &mut self,
        controller: &mut Controller,
        input: &mut dyn InputSource,
        mapping: &Mapping,
        backend: &mut dyn Backend,
    ) -> Option<&Outcome> {
        if self.outcome.is_some() || self.k >= self.steps {
            return Some(self.outcome.get_or_insert(Outcome::Timeout));
        }
        self.k += 1;
        let t = backend.t();
        self.now = t;
        let ended = self.stages(controller, input, mapping, backend, t);
        ended.map(|o| &*self.outcome.insert(o))
    }

    fn stages(
        &mut self,
        controller: &mut Controller,
        input: &mut dyn InputSource,
        mapping: &Mapping,
        backend: &mut dyn Backend,
        t: f64,
    ) -> Option<Outcome> {
        if input.ended(t) {
            return Some(Outcome::InputEnded { time: t });
        }
        let fresh = self.poll(input, mapping, backend, t);
        // The state a sample arrives at, for the trace.
        let q0 = (fresh.is_some() && self.trace.is_some())
            .then(|| (backend.q().to_vec(), backend.qd().to_vec()));
        self.control(controller, backend, mapping, t);
        self.record(fresh.zip(Some(q0)), controller, backend, t);
        if let Some(o) = self.judge(controller, t) {
            return Some(o);
        }
        if let Some(o) = self.advance(backend) {
            return Some(o);
        }
        self.judge_motion(backend)
    }

    /// The input's sample due now, if a new one is: mapped to the deflection and twist (zero
    /// while the mapping's clutch is released: [`Mapping::engaged`]), its effort counted, a
    /// press of the grasp button toggling the grasp, one of `confirm` or `cycle` kept for the
    /// controller (`confirm` first, if both).
    fn poll(
        &mut self,
        input: &mut dyn InputSource,
        mapping: &Mapping,
        backend: &mut dyn Backend,
        t: f64,
    ) -> Option<Sample> {
        let s = input.poll(t, &self.tool, &self.tool_twist, mapping)?;
        self.sample = s;
        if mapping.engaged(s.buttons) {
            self.deflection = mapping.deflection(&s.axes);
            self.twist = mapping.twist(&s.axes, &self.tool.rot);
        } else {
            self.deflection = [0.0; 6];
            self.twist = Vector6::zeros();
        }
        self.effort.push(t, &self.deflection);
        let pressed = s.buttons & !self.buttons;
        self.buttons = s.buttons;
        let pressed_to =
            |action| (0..32).any(|b| pressed & (1 << b) != 0 && mapping.button(b) == Some(action));
        if pressed_to(ButtonAction::Grasp) {
            self.grasp = !self.grasp;
            backend.set_grasp(self.grasp);
        }
        if pressed_to(ButtonAction::Confirm) {
            self.select = Some(Selection::Confirm);
        } else if pressed_to(ButtonAction::Cycle) {
            self.select = Some(Selection::Cycle);
        }
        Some(s)
    }

    /// The controller's q̈ for the backend's state and the operator's twist (through the
    /// mapping's command smoothing, advanced one control period); the tool's pose and twist
    /// after it.
    fn control(
        &mut self,
        controller: &mut Controller,
        backend: &dyn Backend,
        mapping: &Mapping,
        t: f64,
    ) {
        let dt = self.cfg.dt;
        let twist = self
            .smoothing
            .get_or_insert_with(|| TwistFilter::new(mapping.smoothing))
            .step(&self.twist, dt);
        self.given = twist;
        let magnitude = self
            .deflection
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
            .min(1.0);
        let obs = Observation {
            t,
            q: backend.q(),
            qd: backend.qd(),
            operator_twist: Some(twist),
            deflection: magnitude,
            grasp: self.grasp,
            select: self.select.take(),
        };
        self.qdd.copy_from_slice(controller.step(&obs).as_slice());
        let data = controller.policy_data();
        self.tool = *data.tcp_pose();
        self.tool_twist = *data.tcp_twist();
    }

    /// What the metrics keep of every step (the tool speed), and of a step with a fresh
    /// sample (`fresh`: it and the joint positions and velocities it arrived at, when traced): the belief,
    /// the alignment of operator and executed velocity, the trace.
    fn record(
        &mut self,
        fresh: Option<(Sample, Option<Arrival>)>,
        controller: &Controller,
        backend: &dyn Backend,
        t: f64,
    ) {
        self.times.push(t);
        self.speeds.push(self.tool_twist.fixed_rows::<3>(0).norm());
        let Some((s, q0)) = fresh else { return };
        if self.cfg.record_belief {
            self.belief.push((t, controller.belief().to_vec()));
        }
        let pushes = |axes: &[f64]| axes.iter().map(|x| x * x).sum::<f64>().sqrt() > 0.05;
        let (op, ex) = (&self.twist, &self.tool_twist);
        if pushes(&self.deflection[..3]) {
            self.alignment_linear
                .push(&[op[0], op[1], op[2]], &[ex[0], ex[1], ex[2]]);
        }
        if pushes(&self.deflection[3..]) {
            self.alignment_angular
                .push(&[op[3], op[4], op[5]], &[ex[3], ex[4], ex[5]]);
        }
        let (Some(trace), Some((q, qd))) = (&mut self.trace, q0) else {
            return;
        };
        trace.samples.push(s);
        let w = controller.weights();
        trace.states.push(StepState {
            q,
            belief: controller.belief().to_vec(),
            twist: self.given.iter().copied().collect(),
            weights: std::iter::once(w.operator)
                .chain(w.goals.iter().copied())
                .collect(),
        });
        trace.qd.push(qd);
        trace.tool.push(self.tool.trans.into());
        let o = spin_scene::convert::quaternion(&self.tool.rot);
        trace.tool_orientation.push([o.i, o.j, o.k, o.w]);
        trace.executed_twist.push((*ex).into());
        trace.objects.push(backend.object_poses());
        trace.contacts.push(backend.contact_points());
        trace
            .selections
            .push((controller.pointed_target(), controller.selection()));
    }

    /// The state the controller just saw: a penetration ends the episode; where nothing
    /// simulates the object, so does the open hand touching it, and a grasp pose held for
    /// [`EpisodeConfig::hold`] is the success.
    fn judge(&mut self, controller: &Controller, t: f64) -> Option<Outcome> {
        let data = controller.policy_data();
        let report = data.report;
        self.min_clearance = self.min_clearance.min(report.min_clearance);
        let worst = report.min_clearance.min(report.min_self_clearance);
        if worst < 0.0 {
            return Some(Outcome::Collision {
                time: t,
                depth: -worst,
            });
        }
        if self.lift {
            return None;
        }
        let test = match &self.grasp_test {
            Ok(test) => test,
            Err(cause) => {
                return Some(Outcome::Fault {
                    time: t,
                    cause: cause.clone(),
                })
            }
        };
        let robot = &self.scene.robot.robot;
        let touching = !self.grasp && test.touching(|l| data.link_pose(robot, l));
        if touching {
            return Some(Outcome::TouchedObject {
                time: t,
                target: self.target.name.clone(),
            });
        }
        if test.check(&self.tool, touching).ready {
            let since = *self.hold_start.get_or_insert(t);
            if t - since >= self.cfg.hold {
                return Some(Outcome::Success { time: since });
            }
        } else {
            self.hold_start = None;
        }
        None
    }

    /// Advances the backend by the commanded q̈; a failed step is a fault.
    fn advance(&mut self, backend: &mut dyn Backend) -> Option<Outcome> {
        let stepped = backend.step(&self.qdd);
        self.now = backend.t();
        stepped.err().map(|fault| Outcome::Fault {
            time: self.now,
            cause: fault.to_string(),
        })
    }

    /// The motion the step made: where the backend simulates the objects, lifting the true
    /// target is the success and lifting another a failure (even with the true one); an arm
    /// joint faster than its limit is a fault.
    fn judge_motion(&mut self, backend: &dyn Backend) -> Option<Outcome> {
        if self.lift && self.grasp {
            let truth = self.scene.true_target.unwrap_or(0);
            let targets = 0..self.scene.targets.len();
            if let Some(i) = targets
                .filter(|&i| i != truth)
                .find(|&i| lifted(backend, i))
            {
                return Some(Outcome::WrongObject {
                    time: self.now,
                    target: self.scene.targets[i].name.clone(),
                });
            }
            if lifted(backend, truth) {
                return Some(Outcome::Success { time: self.now });
            }
        }
        // The hand's fingers are its own servo's (and, in rapier, jolted by what they touch):
        // the limit is the controller's to keep on the arm.
        let robot = &self.scene.robot.robot;
        let hand = self.scene.robot.hand.as_ref();
        let (_, (j, v)) = robot
            .joints()
            .iter()
            .zip(backend.qd())
            .enumerate()
            .filter(|(i, _)| !hand.is_some_and(|h| h.joints.contains(i)))
            .find(|(_, (j, v))| v.abs() > 1.05 * j.limits.velocity)?;
        Some(Outcome::Fault {
            time: backend.t(),
            cause: format!(
                "joint '{}' at {v:.2} exceeds its velocity limit {}",
                j.name, j.limits.velocity
            ),
        })
    }

    /// The result: outcome (timeout if it has not ended), metrics and traces.
    pub fn finish(self) -> EpisodeResult {
        let outcome = self.outcome.unwrap_or(Outcome::Timeout);
        let duration = self.now;
        let profile = resample(&self.times, &self.speeds, 100.0);
        let metrics = EpisodeMetrics {
            tct: match outcome {
                Outcome::Success { time } => Some(time),
                _ => None,
            },
            ts: -log_dimensionless_jerk(&profile, 100.0),
            sparc: sparc(&profile, 100.0, 4, 10.0, 0.05),
            alignment_linear: self.alignment_linear.mean(),
            alignment_angular: self.alignment_angular.mean(),
            effort: self.effort.total(),
            min_clearance: self.min_clearance,
        };
        EpisodeResult {
            outcome,
            duration,
            metrics,
            belief: self.belief,
            trace: self.trace,
        }
    }
}
