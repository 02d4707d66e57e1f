//! Synthetic operators standing in for the paper's participants. They live *outside* the
//! controller: each knows its true target and plans its own route round the obstacles
//! ([`crate::route`]); the controller sees only the device samples they produce.
//!
//! An operator turns an intended tool velocity into a deflection `u ∈ [−1, 1]⁶` of the
//! mapping's full scale (saturated, with the person's own deadband; rotation only in the `se3`
//! action space, towards the nearer of the target's grasp orientations), and moves the device
//! so that the episode's [`Mapping`] reports that twist ([`Mapping::deflection_for`]): synthetic
//! input takes the same path as a live device or a log, at [`INPUT_RATE`]. Each
//! keeps its own clearance margin on its route, drawn per seed from [`MARGIN`]. Profiles differ
//! in how they get there:
//!
//! | profile | route | delay | noise (OU σ) | eases off | changes mind | confirms |
//! |---|---|---|---|---|---|---|
//! | `planner` | plans a route round the obstacles from the start | 0.15 s | 0.05 | yes | no | yes |
//! | `direct` | straight; plans a detour from where it is once stalled for 0.5 s | 0.2 s | 0.05 | yes | no | yes |
//! | `hesitant` | plans from the start, slow (60 %), wide deadband, nudging where its push would fall under it | 0.35 s | 0.03 | yes | no | yes |
//! | `eager` | straight, then a detour once stalled; always full deflection | 0.15 s | 0.05 | never | no | yes |
//! | `fickle` | heads for another target first, switches for good at 40 % of the way and plans from there | 0.2 s | 0.05 | yes | yes | each aim |
//! | `novice` | straight, then a detour; noisy, overshooting (high gain, no slow-down) | 0.3 s | 0.2 | no | no | never |
//!
//! **Confirming** (E-SPIN's explicit selection; every method sees the press, the others
//! ignore it): an operator who confirms sees the target the tool points at or heads to — the
//! cursor the teleop status line shows, [`pointed_target`] of the tool as they see it and
//! their own push — and presses the mapping's `confirm` button once, when that cursor has
//! rested on the target they head for for [`CONFIRM_DWELL`] (a person presses when the
//! highlight is clearly on their target, not as it sweeps past). A `fickle` operator
//! confirms the decoy it heads for first, and then, after changing its mind, the true
//! target. With a mapping without a `confirm` button nothing is pressed.
//!
//! Where the target has an object to close the fingers round, an operator (of any profile:
//! straight-line ones head straight for the point above the object, [`pre_grasp_point`])
//! lines the tool up within [`LINE_UP`] above the object before descending (the
//! open fingers clear a 6 cm mug by 9 mm a side) and descends slowly centring the fingers on
//! the object ([`DESCENT`]), on every backend: the grasp test judges the open hand round the
//! object, and a person brings it down the approach axis rather than in from the side. Where
//! the task is also to pick the object up ([`Operator::grasping`], the rapier backend), it
//! presses the mapping's grasp button once the tool has been at the
//! grasp point ([`placed_for_grasp`]: or up to [`GRASP_DEPTH`] short of it, where the arm
//! stops) and nearly still for its reaction delay, waits [`CLOSE_WAIT`]
//! for the hand to close, then lifts straight up at half speed.
//!
//! The lengths below are a person's on the Panda. On another arm every length an operator
//! chooses — how far back it lines up, its clearance margin, how well it centres, when it is
//! "far" or has "passed" a waypoint, its route map ([`RouteMap::new`]) — is that times the
//! arm's `length_scale` (the robot file's, its reach over the Panda's): a person lines a small
//! arm up a few centimetres above its small objects, not 10 cm. What the judge fixes is not
//! scaled (the press tolerances [`GRASP_RADIUS`] and [`GRASP_DEPTH`], the grasp test's), nor
//! speeds (the device's full scale).

use crate::episode::InputSource;
use crate::route::RouteMap;
use nalgebra::{Vector3, Vector6};
use spin_assist::confirmation::pointed_target;
use spin_io::log::Sample;
use spin_io::mapping::{ButtonAction, Mapping};
use spin_model::lie::so3_log;
use spin_model::sample::SplitMix64;
use spin_model::spatial::Se3;
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use std::collections::VecDeque;
use std::sync::Arc;

pub use crate::profiles::{profile, Profile, PROFILES};

/// How far back along the approach axis an operator lines the tool up before closing in on
/// an object (m, on the Panda; times the arm's `length_scale`), where the arm can put the
/// tool there ([`pre_grasp_point`]).
pub const APPROACH: f64 = 0.1;
/// The least an operator backs off along the approach axis to line up, on an arm that cannot
/// reach [`APPROACH`] (m), and the step it comes down by to find where the arm can.
pub const APPROACH_MIN: f64 = 0.02;
const APPROACH_STEP: f64 = 0.01;
/// An operator who eases off halves the deflection while the tool already moves their way
/// faster than this multiple of what they ask for (the assistance is doing it for them).
pub const EASE_OFF: f64 = 1.25;
/// The range an operator's clearance margin is drawn from, per seed (m, on the Panda; times
/// the arm's `length_scale`).
pub const MARGIN: (f64, f64) = (0.06, 0.1);

/// How close to the approach axis above the object an operator brings the tool
/// (slowing down as on a final approach to the pre-grasp point) before the descent, and the
/// lateral error at which the descent stops to centre the fingers first (m, on the Panda;
/// times the arm's `length_scale`, as are its objects).
pub const LINE_UP: f64 = 0.007;
/// The fraction of full deflection an operator descends onto the object at, at most;
/// it centres the fingers first, descending only as the lateral error falls below
/// [`LINE_UP`].
pub const DESCENT: f64 = 0.3;
/// How close to the grasp's approach axis the tool must be, and how far past the grasp point
/// it may be, moving slower than [`STILL`], before a grasping operator presses grasp (m; on
/// every arm, as the grasp test's tolerances).
pub const GRASP_RADIUS: f64 = 0.01;
/// How far short of the grasp point along the approach axis a grasping operator also presses
/// grasp, once the descent has stopped there (m): the open jaws already reach round the
/// object, and a person closes them where the arm stops rather than pushing on. On the SO-101
/// (its objects 4 cm tall) the arm keeps its jaws' collision spheres 1–2 cm off the table,
/// 1.3–1.6 cm above the grasp point. The same 2 cm as the grasp test's depth tolerance.
pub const GRASP_DEPTH: f64 = 0.02;
/// "Nearly still" (m/s).
pub const STILL: f64 = 0.02;
/// How long a grasping operator waits after the press before lifting (s): the hand closes
/// onto a 6 cm mug (0.9 cm a finger at 5 cm/s) in 0.2 s, onto a 4 cm can in 0.4 s, all the
/// way (3.9 cm) in 0.8 s.
pub const CLOSE_WAIT: f64 = 0.8;

/// Where a grasping operator is in the pick.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Pick {
    /// Not grasping yet (or the task is only to reach).
    Reaching,
    /// Grasp pressed at this time; the hand is closing.
    Closing(f64),
    /// Lifting.
    Lifting,
}

/// How long the target pointed at must have been the one an operator heads for before a
/// confirming operator presses `confirm` (s): longer than a cursor sweeping past a target
/// rests on it, the time a person takes to see that the highlight has settled.
pub const CONFIRM_DWELL: f64 = 0.3;

/// Input samples per second of a synthetic operator (a SpaceMouse reports at 60–120 Hz).
pub const INPUT_RATE: f64 = 100.0;

/// A synthetic operator in one episode.
#[derive(Clone, Debug)]
pub struct Operator {
    profile: Profile,
    action_space: ActionSpace,
    map: Arc<RouteMap>,
    /// The arm's `length_scale`: this operator's lengths are the Panda's times it.
    size: f64,
    /// Clearance this operator keeps from obstacles on its route (m), drawn per seed.
    margin: f64,
    rng: SplitMix64,
    noise: Vector6<f64>,
    /// (time, tool pose) the operator has seen, for the delay.
    seen: VecDeque<(f64, Se3)>,
    /// Grasp poses of the true target, and of the decoy a `fickle` operator heads for first.
    goal: Vec<Se3>,
    decoy: Option<Vec<Se3>>,
    /// Whether a `fickle` operator has changed its mind (for good: heading back towards the
    /// true target past its start does not make it head for the decoy again).
    changed_mind: bool,
    /// Where the final approach starts, on the grasp's approach axis ([`pre_grasp_point`]),
    /// for a target with an object to close the fingers round (`None` for a bare point).
    pre_grasp: Option<Vector3<f64>>,
    /// The planned route (waypoints, ending at the goal) and the leg being followed.
    route: Option<Vec<Vector3<f64>>>,
    next: usize,
    stalled_since: Option<f64>,
    start_distance: f64,
    start: Option<Vector3<f64>>,
    /// When the next sample is due (s).
    next_sample: f64,
    /// Whether the task is to pick the object up, and how far the pick has got.
    grasps: bool,
    pick: Pick,
    /// Whether the route was planned on the map (else it is straight, or none).
    planned: bool,
    /// Since when the tool has been at the grasp point, nearly still.
    settled_since: Option<f64>,
    /// Every target's grasp point (what the cursor can point at), the true target's index
    /// and the decoy's.
    grasp_points: Vec<Vector3<f64>>,
    target: usize,
    decoy_target: Option<usize>,
    /// Since when the cursor has rested on the aim, and the aim last confirmed.
    pointing_since: Option<f64>,
    confirmed: Option<usize>,
}

/// Whether a tool at `at` is where a grasping operator closes the hand on an object grasped
/// at `grasp`: within [`GRASP_RADIUS`] of its approach axis, from [`GRASP_DEPTH`] short of
/// the grasp point to [`GRASP_RADIUS`] past it.
pub fn placed_for_grasp(grasp: &Se3, at: &Vector3<f64>) -> bool {
    let axis: Vector3<f64> = grasp.rot.column(2).into();
    let along = (at - grasp.trans).dot(&axis);
    let lateral = (at - grasp.trans - axis * along).norm();
    lateral < GRASP_RADIUS && (-GRASP_DEPTH..GRASP_RADIUS).contains(&along)
}

/// Where an operator lines the tool up above an object grasped at `grasp`: [`APPROACH`]
/// (times the arm's `length_scale`, as every length below) back along its approach axis, or,
/// if the arm cannot put the tool there in the grasp's
/// orientation (IK from the scene's start and 10 random postures fails: the SO-101's
/// tool-down reach ends a few centimetres above its table), the highest point below that,
/// in 1 cm steps down to [`APPROACH_MIN`], that it can — a person lines up where they see
/// the arm go, not where it cannot. Where none is reachable, [`APPROACH`] as before. The
/// check is the arm's reach only, not its clearance: at 2 cm back the open fingers may
/// already reach past the top of a tall object.
pub fn pre_grasp_point(scene: &Scene, grasp: &Se3) -> Vector3<f64> {
    let rm = &scene.robot;
    let size = rm.length_scale;
    let solver = spin_scene::reach::ReachSolver::new(&rm.robot, rm.tcp);
    let axis = grasp.rot.column(2).into_owned();
    let back = |d: f64| Se3::new(grasp.rot, grasp.trans - axis * d);
    let steps = ((APPROACH - APPROACH_MIN) / APPROACH_STEP).round() as usize;
    // The same random restarts for every height: whether one is reachable does not depend
    // on the heights tried before it.
    let reachable = (0..=steps)
        .map(|k| (APPROACH - k as f64 * APPROACH_STEP) * size)
        .find(|&d| {
            let mut rng = SplitMix64::new(1);
            solver
                .reach(&back(d), &scene.start, 10, &mut rng, &rm.robot)
                .q
                .is_some()
        });
    back(reachable.unwrap_or(APPROACH * size)).trans
}

impl Operator {
    /// An operator of `profile` who wants `scene`'s true target (the first if none is named),
    /// acting in `action_space`, planning on `map` (the scene's), with its own random seed.
    pub fn new(
        profile: Profile,
        scene: &Scene,
        map: Arc<RouteMap>,
        action_space: ActionSpace,
        seed: u64,
    ) -> Operator {
        let target = scene.true_target.unwrap_or(0);
        let goal: Vec<Se3> = scene.targets[target].grasp_poses().collect();
        let pre_grasp =
            (!scene.targets[target].object.is_empty()).then(|| pre_grasp_point(scene, &goal[0]));
        let decoy_target = profile
            .changes_mind_at
            .and_then(|_| (0..scene.targets.len()).find(|&i| i != target));
        let decoy = decoy_target.map(|i| scene.targets[i].grasp_poses().collect());
        let mut rng = SplitMix64::new(seed);
        let size = scene.robot.length_scale;
        let margin = rng.uniform(MARGIN.0, MARGIN.1) * size;
        Operator {
            profile,
            action_space,
            map,
            size,
            margin,
            rng,
            noise: Vector6::zeros(),
            seen: VecDeque::new(),
            goal,
            decoy,
            changed_mind: false,
            pre_grasp,
            route: None,
            next: 0,
            stalled_since: None,
            start_distance: 0.0,
            start: None,
            next_sample: 0.0,
            grasps: false,
            pick: Pick::Reaching,
            planned: false,
            settled_since: None,
            grasp_points: scene.targets.iter().map(|t| t.pose.trans).collect(),
            target,
            decoy_target,
            pointing_since: None,
            confirmed: None,
        }
    }

    /// This operator picks the object up: grasp at the target, then lift (see the module
    /// docs). A target without an object is only reached. The press goes to the button the
    /// episode's mapping calls `grasp`; a mapping without one cannot close the hand.
    pub fn grasping(mut self, grasps: bool) -> Operator {
        self.grasps = grasps && self.pre_grasp.is_some();
        self
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The waypoints the operator follows, ending at the goal: its route planned on the map,
    /// or, for a straight-line profile heading for an object, the pre-grasp point then the
    /// goal. `None` while it heads straight for a bare target (or a decoy).
    pub fn route(&self) -> Option<&[Vector3<f64>]> {
        self.route.as_deref()
    }

    /// Whether the operator has planned its route on the map (a planning profile from the
    /// start, a straight-line one after a stall).
    pub fn planned(&self) -> bool {
        self.planned
    }

    /// A standard normal draw (Box–Muller).
    fn gaussian(&mut self) -> f64 {
        let u1 = self.rng.uniform(1e-12, 1.0);
        let u2 = self.rng.uniform(0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Plans the route to the goal from `from`, through the pre-grasp point if there is one;
    /// heads straight if the map has no way.
    fn plan(&mut self, from: &Vector3<f64>) {
        let goal = self.goal[0].trans;
        let via = self.pre_grasp.unwrap_or(goal);
        let mut route = self
            .map
            .plan(from, &via, self.margin)
            .unwrap_or_else(|| vec![via]);
        if via != goal {
            route.push(goal);
        }
        self.route = Some(route);
        self.next = 0;
        self.planned = true;
    }

    /// The device sample at time `t`, seeing the tool at `tool` moving with `tool_twist`
    /// (`[v; ω]`, base frame), with sample period `dt`, through `mapping`.
    ///
    /// As a person would: see the tool as it was a reaction delay ago, pick the aim (the
    /// decoy before a change of mind), follow the route's next waypoint, push towards it
    /// (centring then descending onto an object to grasp), turn towards the grasp
    /// orientation in `se3`, press grasp when settled and lift, and add their own noise.
    pub fn act(
        &mut self,
        t: f64,
        tool: &Se3,
        tool_twist: &Vector6<f64>,
        dt: f64,
        mapping: &Mapping,
    ) -> Sample {
        let seen = self.perceive(t, tool);
        let at = seen.trans;
        let on_decoy = self.choose_route(&at);
        let aim = if on_decoy {
            self.decoy.as_ref().expect("checked")[0]
        } else {
            self.goal[0]
        };
        let velocity = tool_twist.fixed_rows::<3>(0).into_owned();
        self.watch_for_stall(t, &at, &aim, &velocity, on_decoy);
        let target = self.waypoint(&at, &aim, on_decoy);
        let mut u = self.translate(&target, &at, &aim, &velocity, on_decoy, mapping);
        if self.action_space == ActionSpace::Se3 {
            self.turn(&mut u, &seen, tool_twist, on_decoy, mapping);
        }
        let buttons = if self.grasps && !on_decoy {
            self.pick_up(t, &at, &velocity, &mut u, mapping)
        } else {
            0
        };
        let deflection = self.with_noise(u, dt);
        let (full_linear, full_angular) = (mapping.linear_scale, mapping.angular_scale);
        let twist =
            Vector6::from_fn(|k, _| deflection[k] * if k < 3 { full_linear } else { full_angular });
        let aim_index = if on_decoy {
            self.decoy_target.unwrap_or(self.target)
        } else {
            self.target
        };
        let buttons = buttons | self.confirm(t, &seen, &twist, aim_index, mapping);
        Sample {
            t,
            axes: mapping.deflection_for(&twist, &seen.rot),
            buttons,
        }
    }

    /// The `confirm` press, once per aim, when the profile confirms: the target pointed at
    /// from the tool as seen, along the push `twist` it sends, has been `aim` for
    /// [`CONFIRM_DWELL`].
    fn confirm(
        &mut self,
        t: f64,
        seen: &Se3,
        twist: &Vector6<f64>,
        aim: usize,
        mapping: &Mapping,
    ) -> u32 {
        if !self.profile.confirms || self.confirmed == Some(aim) {
            return 0;
        }
        let axis: Vector3<f64> = seen.rot.column(2).into();
        let push = twist.fixed_rows::<3>(0).into_owned();
        if pointed_target(&seen.trans, &axis, &push, &self.grasp_points) != Some(aim) {
            self.pointing_since = None;
            return 0;
        }
        let since = *self.pointing_since.get_or_insert(t);
        if t - since < CONFIRM_DWELL {
            return 0;
        }
        self.confirmed = Some(aim);
        self.pointing_since = None;
        mapping.button_bit(ButtonAction::Confirm)
    }

    /// The tool as the operator sees it now: as it was a reaction delay ago.
    fn perceive(&mut self, t: f64, tool: &Se3) -> Se3 {
        self.seen.push_back((t, *tool));
        while self.seen.len() > 1 && self.seen[1].0 <= t - self.profile.delay {
            self.seen.pop_front();
        }
        self.seen.front().map_or(*tool, |s| s.1)
    }

    /// Whether the operator still heads for the decoy (a change of mind not yet reached);
    /// plans the route of a planning profile, or the straight line through the pre-grasp
    /// point of a grasping one, once heading for the true goal.
    fn choose_route(&mut self, at: &Vector3<f64>) -> bool {
        let p = self.profile;
        let start = *self.start.get_or_insert(*at);
        if self.start_distance == 0.0 {
            self.start_distance = (self.goal[0].trans - start).norm().max(1e-6);
        }
        // Mind change: the decoy until the switch point, then the true goal for good.
        let travelled = (at - start).norm() / self.start_distance;
        self.changed_mind |= p.changes_mind_at.is_some_and(|f| travelled >= f);
        let on_decoy = p.changes_mind_at.is_some() && !self.changed_mind && self.decoy.is_some();
        if p.plans_route && self.route.is_none() && !on_decoy {
            self.plan(at);
        }
        // Straight-line profiles head straight for the pre-grasp point of an object (not
        // through the object, from the side), then down.
        if self.route.is_none() && !on_decoy {
            if let Some(via) = self.pre_grasp {
                self.route = Some(vec![via, self.goal[0].trans]);
                self.next = 0;
            }
        }
        on_decoy
    }

    /// Stall detection (straight-line profiles): slow for 0.5 s while far → plan a detour
    /// from where the tool is.
    fn watch_for_stall(
        &mut self,
        t: f64,
        at: &Vector3<f64>,
        aim: &Se3,
        velocity: &Vector3<f64>,
        on_decoy: bool,
    ) {
        let far = (aim.trans - at).norm() > 0.05 * self.size;
        if far && velocity.norm() < 0.01 && t > 0.5 {
            let since = *self.stalled_since.get_or_insert(t);
            if t - since > 0.5 && !self.planned && !on_decoy {
                self.plan(at);
            }
        } else {
            self.stalled_since = None;
        }
    }

    /// The point to head for now: the route's next waypoint not yet passed, else the aim.
    fn waypoint(&mut self, at: &Vector3<f64>, aim: &Se3, on_decoy: bool) -> Vector3<f64> {
        match (&self.route, on_decoy) {
            (Some(route), false) => {
                // The descent onto an object starts once the tool is on the approach
                // axis above it (within LINE_UP of it, no higher than the pre-grasp
                // point): however it got there, at its own pace or the assistance's.
                let grasp = &self.goal[0];
                let axis: Vector3<f64> = grasp.rot.column(2).into();
                let passed = |w: &Vector3<f64>| {
                    if Some(*w) == self.pre_grasp {
                        let d = at - grasp.trans;
                        let back = -d.dot(&axis);
                        let pre = (grasp.trans - w).dot(&axis);
                        (d + axis * back).norm() < LINE_UP * self.size
                            && back <= pre + 0.01 * self.size
                    } else {
                        (w - at).norm() < 0.03 * self.size
                    }
                };
                while self.next + 1 < route.len() && passed(&route[self.next]) {
                    self.next += 1;
                }
                route[self.next]
            }
            _ => aim.trans,
        }
    }

    /// The linear deflection towards `target`: at the profile's speed, proportional on the
    /// final leg, eased off when the tool already moves that way fast; onto an object to
    /// grasp, centring first, then down, slowly.
    fn translate(
        &self,
        target: &Vector3<f64>,
        at: &Vector3<f64>,
        aim: &Se3,
        velocity: &Vector3<f64>,
        on_decoy: bool,
        mapping: &Mapping,
    ) -> Vector6<f64> {
        let p = self.profile;
        let full_linear = mapping.linear_scale;
        let error = target - at;
        let final_leg = *target == aim.trans || Some(*target) == self.pre_grasp;
        let speed = if final_leg {
            (p.gain * error.norm() / full_linear).min(p.speed)
        } else {
            p.speed
        };
        let mut u = Vector6::zeros();
        let descending = self.pre_grasp.is_some() && !on_decoy && *target == aim.trans;
        if descending {
            // Fingers round the object: centre first, then down, slowly.
            let axis: Vector3<f64> = aim.rot.column(2).into();
            let along = error.dot(&axis);
            let lateral = error - axis * along;
            let sideways = (lateral * (p.gain / full_linear)).cap_magnitude(DESCENT);
            let centred = (1.0 - lateral.norm() / (LINE_UP * self.size)).max(0.0);
            let down = (along * p.gain / full_linear).clamp(-DESCENT, DESCENT) * centred;
            u.fixed_rows_mut::<3>(0)
                .copy_from(&(sideways + axis * down));
        } else if let Some(dir) = error.try_normalize(1e-9) {
            let eases = p.eases_off && velocity.dot(&dir) > EASE_OFF * speed * full_linear;
            u.fixed_rows_mut::<3>(0)
                .copy_from(&(dir * speed * if eases { 0.5 } else { 1.0 }));
        }
        // A person who wants the tool to move makes a push they can produce: while it is
        // more than LINE_UP from where they head, a push whose largest axis is under their
        // deadband is made that large (a nudge; eased off or not, the tool moving or not).
        // Without it an operator with a wide deadband stops wherever its proportional push
        // falls under the deadband (the `hesitant`'s, 0.1 of 0.15 m/s at gain 2: 7.5 mm
        // off), short of lining up (7 mm on the Panda, 2.9 mm on the SO-101), and waits there
        // until the timeout. Every profile nudges; only the `hesitant`'s deadband is wider
        // than its push there (the others', 0.02, is under it within 1 mm). The nudged axis
        // sits at the deadband, so the noise drops about half of its samples under it
        // (`with_noise`): the mean push is about half the deadband.
        let peak = u.fixed_rows::<3>(0).amax();
        if error.norm() > LINE_UP * self.size && peak > 0.0 && peak < p.deadband {
            u.fixed_rows_mut::<3>(0).scale_mut(p.deadband / peak);
        }
        u
    }

    /// The angular deflection (`se3`): towards the nearer of the aim's grasp orientations,
    /// base frame, eased off like the linear one.
    fn turn(
        &self,
        u: &mut Vector6<f64>,
        seen: &Se3,
        tool_twist: &Vector6<f64>,
        on_decoy: bool,
        mapping: &Mapping,
    ) {
        let p = self.profile;
        let full_angular = mapping.angular_scale;
        let poses = if on_decoy {
            self.decoy.as_deref().expect("checked")
        } else {
            &self.goal
        };
        let e = poses
            .iter()
            .map(|g| so3_log(&(g.rot * seen.rot.transpose())))
            .min_by(|a, b| a.norm().total_cmp(&b.norm()))
            .expect("a target has a grasp pose");
        let rate = (p.gain * e.norm() / full_angular).min(p.speed);
        if let Some(axis) = e.try_normalize(1e-9) {
            let omega = tool_twist.fixed_rows::<3>(3).into_owned();
            let eases = p.eases_off && omega.dot(&axis) > EASE_OFF * rate * full_angular;
            u.fixed_rows_mut::<3>(3)
                .copy_from(&(axis * rate * if eases { 0.5 } else { 1.0 }));
        }
    }

    /// The pick: grasp pressed once settled at the grasp point for longer than the reaction
    /// delay, a wait while the hand closes, then straight up. The buttons held.
    fn pick_up(
        &mut self,
        t: f64,
        at: &Vector3<f64>,
        velocity: &Vector3<f64>,
        u: &mut Vector6<f64>,
        mapping: &Mapping,
    ) -> u32 {
        let p = self.profile;
        let mut buttons = 0;
        match self.pick {
            Pick::Reaching => {
                // At the grasp point and settled there for longer than the operator's
                // reaction delay (it acts on what it saw).
                let settled = placed_for_grasp(&self.goal[0], at) && velocity.norm() < STILL;
                let since = if settled {
                    *self.settled_since.get_or_insert(t)
                } else {
                    self.settled_since = None;
                    f64::INFINITY
                };
                if t - since > p.delay {
                    buttons = mapping.button_bit(ButtonAction::Grasp);
                    self.pick = Pick::Closing(t);
                }
            }
            Pick::Closing(since) => {
                if t - since >= CLOSE_WAIT {
                    self.pick = Pick::Lifting;
                }
            }
            Pick::Lifting => {
                *u = Vector6::zeros();
                u[2] = 0.5 * p.speed;
            }
        }
        buttons
    }

    /// `u` with the operator's Ornstein–Uhlenbeck noise (`dn = −θ n dt + σ dW`, on the
    /// axes they use), clipped to the device's range, below their deadband zeroed.
    fn with_noise(&mut self, u: Vector6<f64>, dt: f64) -> [f64; 6] {
        let p = self.profile;
        let axes = if self.action_space == ActionSpace::Se3 {
            6
        } else {
            3
        };
        for k in 0..axes {
            let draw = self.gaussian();
            self.noise[k] +=
                -self.noise[k] * (p.noise_theta * dt) + draw * (p.noise_sigma * dt.sqrt());
        }
        let u = u + self.noise;
        let mut deflection = [0.0; 6];
        for k in 0..axes {
            let v = u[k].clamp(-1.0, 1.0);
            deflection[k] = if v.abs() < p.deadband { 0.0 } else { v };
        }
        deflection
    }
}

impl InputSource for Operator {
    fn poll(
        &mut self,
        t: f64,
        tool: &Se3,
        tool_twist: &Vector6<f64>,
        mapping: &Mapping,
    ) -> Option<Sample> {
        let period = 1.0 / INPUT_RATE;
        if t + 1e-9 < self.next_sample {
            return None;
        }
        self.next_sample += period;
        Some(self.act(t, tool, tool_twist, period, mapping))
    }
}
