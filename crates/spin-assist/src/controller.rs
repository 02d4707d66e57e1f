//! One control step of shared autonomy: observation in, joint acceleration out.
//!
//! The stages, in order (MuJoCo-style, each a method below):
//!
//! 1. **state** — kinematics, distances, the geometry and joint-space leaves, evaluated once
//!    ([`Policy::prepare`]);
//! 2. **guidance** — each goal's attractor point: a look-ahead point on the geodesic field's
//!    way in, low-passed, and the goal's fade (0 where the field has no way) ([`crate::geodesic`]);
//! 3. **belief** — at the operator's input rate: each goal's predicted tool velocity (its
//!    guided attractor added to the shared state, one resolve: [`Policy::predict_goal`]),
//!    compared with the operator's twist; the tracking deficit as the `user` evidence
//!    ([`crate::likelihood`]); the mirror-descent update ([`crate::belief`]); for E-SPIN, the
//!    operator's explicit selection as an exact Bayes step ([`crate::confirmation`]);
//! 4. **arbitration** — belief → leaf weights, by the method ([`crate::methods`]);
//! 5. **resolve** — the operator and goal leaves added to the shared state, one resolve
//!    ([`Policy::finish`]).
//!
//! The controller knows the scene's geometry and targets, never the operator model, its route
//! or the true target (ORACLE alone is *told* the true target by whoever runs it). It
//! allocates nothing per step.

use crate::belief::Belief;
use crate::confirmation::{pointed_target, Confirmations, Selection};
use crate::geodesic::GeodesicField;
use crate::likelihood::{goal_cost, tracking_deficit, user_cost, LikelihoodParams};
use crate::methods::{leaf_weights, FixedTargets, Method};
use crate::params::{AssistParams, Attractor, GuidanceParams, Likelihood};
use nalgebra::{DVector, Vector3, Vector6};
use spin_rmp::{ActionSpace, LeafWeights, NoClock, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::World;
use std::sync::Arc;

/// Within this distance (m, on the Panda; times the robot's `length_scale`, as the next two)
/// of a target's grasp point the gripper is "at" that target.
const AT_TARGET: f64 = 0.05;
/// The approach corridor of a target: within this distance (m) of the grasp point's
/// approach axis, and up to [`CORRIDOR_LENGTH`] back along it, the gripper is coming in to
/// grasp that target (the fingers straddle the object before they reach the grasp point).
const CORRIDOR_RADIUS: f64 = 0.02;
/// Length of the approach corridor behind the grasp point (m).
const CORRIDOR_LENGTH: f64 = 0.15;

/// The geodesic field of `scene` with guidance `g` (already scaled to the robot's size).
fn field_for(scene: &World, tool: &Vector3<f64>, g: &GuidanceParams) -> GeodesicField {
    GeodesicField::new(scene, tool, g.cell, g.clearance, g.pregrasp)
}

/// What the controller observes at one control step.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'a> {
    /// Time (s).
    pub t: f64,
    /// Joint positions.
    pub q: &'a [f64],
    /// Joint velocities.
    pub qd: &'a [f64],
    /// The operator's twist `[v; ω]` (base frame), `None` without input.
    pub operator_twist: Option<Vector6<f64>>,
    /// The device's normalised deflection `s ∈ [0, 1]` behind that twist.
    pub deflection: f64,
    /// The grasp command: the operator has closed the hand.
    pub grasp: bool,
    /// An explicit selection pressed at this step (E-SPIN's evidence; other methods ignore
    /// it).
    pub select: Option<Selection>,
}

/// The shared-autonomy controller of one scene and method.
#[derive(Clone, Debug)]
pub struct Controller {
    policy: Policy,
    data: PolicyData,
    method: Method,
    action_space: ActionSpace,
    params: AssistParams,
    belief: Belief,
    costs: Vec<f64>,
    weights: LeafWeights,
    fixed: FixedTargets,
    goal_positions: Vec<Vector3<f64>>,
    /// Each target's approach axis (the grasp pose's z, towards the object).
    approach_axes: Vec<Vector3<f64>>,
    /// Each goal's attractor point (low-passed look-ahead point, or the grasp point).
    goal_points: Vec<Vector3<f64>>,
    /// Each goal's fade ∈ [0, 1]: 0 where the field has no way from the tool.
    fade: Vec<f64>,
    /// Whether each goal's field had a way at the last guidance update.
    has_way: Vec<bool>,
    /// The low-passed tracking deficit δ̄ of the `user` evidence.
    deficit: f64,
    last_update: Option<f64>,
    last_step: Option<f64>,
    /// While the hand is closed: the target it closed at (its object is in the hand).
    holding: Option<Option<usize>>,
    /// The geodesic field (built at the first reset, or given).
    field: Option<Arc<GeodesicField>>,
    world: Option<Box<World>>,
    /// The robot's `length_scale`.
    size: f64,
    /// The target the operator points at, at the last step ([`pointed_target`]).
    pointed: Option<usize>,
    /// E-SPIN's selections.
    confirmations: Confirmations,
    /// Scratch: each hypothesis' log-likelihood of a selection.
    selection_evidence: Vec<f64>,
}

impl Controller {
    /// A controller for `world` (its geometry and candidate targets) with `method`. It is not
    /// told which target the operator wants (a [`World`] does not hold it); ORACLE is, by
    /// [`Controller::with_oracle_target`]. The guidance's lengths are scaled to the robot's
    /// size ([`GuidanceParams::scaled`] by its `length_scale`), as the policy's collision
    /// leaves and goal attractors are, and so are [`AT_TARGET`] and the approach corridor.
    ///
    /// [`GuidanceParams::scaled`]: crate::params::GuidanceParams::scaled
    pub fn new(
        world: &World,
        method: Method,
        action_space: ActionSpace,
        rmp: RmpParams,
        mut params: AssistParams,
    ) -> Self {
        params.guidance = params.guidance.scaled(world.robot.length_scale);
        let policy = Policy::new(world, rmp);
        let m = world.targets.len();
        let hypotheses = if method.models_user() { m + 1 } else { m };
        let goal_positions: Vec<Vector3<f64>> =
            world.targets.iter().map(|t| t.pose.trans).collect();
        let needs_field = params.likelihood == Likelihood::Geodesic
            || params.guidance.attractor == Attractor::Geodesic;
        Controller {
            data: PolicyData::new(&policy),
            method,
            action_space,
            params,
            belief: Belief::uniform(hypotheses.max(1)),
            costs: vec![0.0; hypotheses.max(1)],
            weights: LeafWeights::operator_only(m),
            fixed: FixedTargets {
                nearest_at_start: 0,
                true_target: None,
            },
            goal_points: goal_positions.clone(),
            fade: vec![1.0; m],
            has_way: vec![true; m],
            goal_positions,
            approach_axes: world
                .targets
                .iter()
                .map(|t| t.pose.rot.column(2).into())
                .collect(),
            deficit: 0.0,
            last_update: None,
            last_step: None,
            holding: None,
            field: None,
            world: needs_field.then(|| Box::new(world.clone())),
            size: world.robot.length_scale,
            pointed: None,
            confirmations: Confirmations::new(m),
            selection_evidence: vec![0.0; hypotheses.max(1)],
            policy,
        }
    }

    /// Uses a prebuilt geodesic field (an evaluation builds one per scene and shares it).
    pub fn with_geodesic_field(mut self, field: Arc<GeodesicField>) -> Self {
        self.field = Some(field);
        self.world = None; // kept only to build the field
        self
    }

    /// ORACLE's target, told by whoever runs it (the definition of ORACLE: the true goal,
    /// not inferred). A controller of any other method does not keep it.
    pub fn with_oracle_target(mut self, target: Option<usize>) -> Self {
        if self.method == Method::Oracle {
            self.fixed.true_target = target;
        }
        self
    }

    /// The geodesic field of `scene` as the controller builds it from `params` (scaled to the
    /// robot's size), with the tool at `tool` (for an evaluation to build once per scene and
    /// share).
    pub fn geodesic_field(
        scene: &World,
        tool: &Vector3<f64>,
        params: &AssistParams,
    ) -> GeodesicField {
        field_for(
            scene,
            tool,
            &params.guidance.scaled(scene.robot.length_scale),
        )
    }

    /// Starts an episode at `q`: uniform belief, no operator hold, attractors at their way
    /// points, and PA's guess (the target nearest the tool now); with a geodesic likelihood or
    /// attractor and no field yet, builds the field.
    pub fn reset(&mut self, q: &[f64]) {
        self.belief.reset();
        self.policy.reset(&mut self.data);
        self.last_update = None;
        self.last_step = None;
        self.holding = None;
        self.deficit = 0.0;
        self.confirmations.reset();
        self.pointed = None;
        self.weights.operator = 1.0;
        self.weights.goals.fill(0.0);
        let zero = vec![0.0; q.len()];
        let input = StepInput {
            dt: 0.0,
            operator_twist: None,
            action_space: self.action_space,
            weights: &self.weights,
            active_target: None,
            grasp: false,
            goal_points: None,
        };
        self.policy
            .prepare(&mut self.data, q, &zero, &input, &mut NoClock);
        self.policy.reset(&mut self.data);
        let tool = self.data.tcp_pose().trans;
        if self.field.is_none() {
            if let Some(scene) = &self.world {
                self.field = Some(Arc::new(field_for(scene, &tool, &self.params.guidance)));
            }
        }
        self.fade.fill(1.0);
        self.update_guidance(&tool, None);
        self.fixed.nearest_at_start = (0..self.goal_positions.len())
            .min_by(|&a, &b| {
                (self.goal_positions[a] - tool)
                    .norm()
                    .total_cmp(&(self.goal_positions[b] - tool).norm())
            })
            .unwrap_or(0);
    }

    /// Whether the tool at `tool` is in target `i`'s approach corridor.
    fn in_corridor(&self, i: usize, tool: &Vector3<f64>) -> bool {
        let d = tool - self.goal_positions[i];
        let back = -d.dot(&self.approach_axes[i]);
        let off_axis = (d + self.approach_axes[i] * back).norm();
        let s = self.size;
        (-AT_TARGET * s..=CORRIDOR_LENGTH * s).contains(&back) && off_axis < CORRIDOR_RADIUS * s
    }

    /// The target whose object the gripper may approach — geometry, not the true target: the
    /// one whose approach corridor the tool is in (coming down onto it), else the one the tool
    /// is already at (within [`AT_TARGET`] of its grasp point, so that a shift of the weights
    /// never turns the object in the hand into an obstacle), else the most weighted goal of
    /// the last step, else (PT: none weighted) the nearest.
    fn active_target(&self, tool: &Vector3<f64>) -> Option<usize> {
        let distance = |i: usize| (self.goal_positions[i] - tool).norm();
        let nearest =
            (0..self.goal_positions.len()).min_by(|&a, &b| distance(a).total_cmp(&distance(b)));
        let weighted = (0..self.weights.goals.len())
            .filter(|&i| self.weights.goals[i] > 0.0)
            .max_by(|&a, &b| self.weights.goals[a].total_cmp(&self.weights.goals[b]));
        let coming_in = (0..self.goal_positions.len())
            .filter(|&i| self.in_corridor(i, tool))
            .min_by(|&a, &b| distance(a).total_cmp(&distance(b)));
        match (coming_in, nearest) {
            (Some(i), _) => Some(i),
            (None, Some(i)) if distance(i) < AT_TARGET * self.size => Some(i),
            _ => weighted.or(nearest),
        }
    }

    /// One control step; returns `q̈`. While the hand is closed ([`Observation::grasp`]) the
    /// operator has taken the grasp: the goal attractors are off (the operator's leaf alone
    /// carries what is in the hand, for every method, its hold re-anchored at the tool when
    /// the hand closes) and the target the hand closed at stays the one whose object the
    /// gripper may touch.
    pub fn step(&mut self, obs: &Observation) -> &DVector<f64> {
        let tool = self.data.tcp_pose().trans;
        let active = self.active_target(&tool);
        let active = if obs.grasp {
            if self.holding.is_none() {
                self.policy.reanchor(&mut self.data);
            }
            *self.holding.get_or_insert(active)
        } else {
            self.holding = None;
            active
        };
        let dt = self.last_step.map_or(0.0, |t| (obs.t - t).max(0.0));
        self.last_step = Some(obs.t);
        let twist = obs
            .operator_twist
            .filter(|_| obs.deflection >= self.params.deadband);
        // Stage 1: the state, once.
        let shared = StepInput {
            dt,
            operator_twist: twist,
            action_space: self.action_space,
            weights: &self.weights,
            active_target: active,
            grasp: obs.grasp,
            goal_points: None,
        };
        self.policy
            .prepare(&mut self.data, obs.q, obs.qd, &shared, &mut NoClock);
        let tool = self.data.tcp_pose().trans;
        self.select(obs, twist.as_ref());
        // Stages 2–3 at the input rate; the fades at every step.
        let period = self.params.update_period;
        let due = match self.last_update {
            Some(t) => obs.t - t >= period,
            None => true,
        };
        if due {
            let elapsed = self.last_update.map_or(period, |t| obs.t - t);
            self.last_update = Some(obs.t);
            self.update_guidance(&tool, Some(elapsed));
            self.update_belief(obs, twist, elapsed);
        }
        self.advance_fades(dt);
        // Stage 4: arbitration.
        leaf_weights(
            self.method,
            self.belief.probs(),
            &self.params.arbitration,
            &self.fixed,
            &mut self.weights,
        );
        for (w, f) in self.weights.goals.iter_mut().zip(&self.fade) {
            *w *= f;
        }
        if obs.grasp {
            self.weights.operator = 1.0;
            self.weights.goals.fill(0.0);
        }
        // Stage 5: the resolve.
        let guided = self.params.guidance.attractor == Attractor::Geodesic;
        let input = StepInput {
            dt,
            operator_twist: twist,
            action_space: self.action_space,
            weights: &self.weights,
            active_target: active,
            grasp: obs.grasp,
            goal_points: guided.then_some(self.goal_points.as_slice()),
        };
        self.policy.finish(&mut self.data, &input, &mut NoClock)
    }

    /// Stage 2: each goal's attractor point and whether its field has a way from `tool`. The
    /// point is the grasp point itself in the goal's approach corridor (or with a straight
    /// attractor); elsewhere the look-ahead point on the field's way in, low-passed with the
    /// time constant `smoothing` over `elapsed` seconds. `None` (a reset): the point is set to
    /// it exactly — `x + (t − x)·1` is not `t` in floating point, and a controller reset twice
    /// must not differ from one reset once (a live session and its replay).
    fn update_guidance(&mut self, tool: &Vector3<f64>, elapsed: Option<f64>) {
        let g = self.params.guidance;
        let field = self
            .field
            .as_ref()
            .filter(|_| g.attractor == Attractor::Geodesic);
        for i in 0..self.goal_positions.len() {
            let target = match field {
                _ if self.in_corridor(i, tool) => Some(self.goal_positions[i]),
                Some(field) => field.lookahead(i, tool, g.lookahead),
                None => Some(self.goal_positions[i]),
            };
            self.has_way[i] = target.is_some();
            match (target, elapsed) {
                (Some(target), Some(dt)) if g.smoothing > 0.0 => {
                    let delta = (target - self.goal_points[i]) * (1.0 - (-dt / g.smoothing).exp());
                    self.goal_points[i] += delta;
                }
                (Some(target), _) => self.goal_points[i] = target,
                (None, _) => {}
            }
            if elapsed.is_none() {
                self.fade[i] = if self.has_way[i] { 1.0 } else { 0.0 };
            }
        }
    }

    /// Moves each goal's fade towards 1 where its field has a way, 0 where not, at the rate
    /// `1/fade_time`.
    fn advance_fades(&mut self, dt: f64) {
        let rate = if self.params.guidance.fade_time > 0.0 {
            dt / self.params.guidance.fade_time
        } else {
            1.0
        };
        for (f, &way) in self.fade.iter_mut().zip(&self.has_way) {
            let target = if way { 1.0 } else { 0.0 };
            *f += (target - *f).clamp(-rate, rate);
        }
    }

    /// The target pointed at now (from the operator's twist above the deadband, else the
    /// tool's approach axis), and, for a method that confirms, the operator's selection
    /// pressed at this step.
    fn select(&mut self, obs: &Observation, twist: Option<&Vector6<f64>>) {
        let tcp = self.data.tcp_pose();
        let axis: Vector3<f64> = tcp.rot.column(2).into();
        let push = twist.map_or_else(Vector3::zeros, |w| w.fixed_rows::<3>(0).into_owned());
        self.pointed = pointed_target(&tcp.trans, &axis, &push, &self.goal_positions);
        if let (Some(selection), true) = (obs.select, self.method.confirms()) {
            let offset = usize::from(self.method.models_user());
            let goals = &self.belief.probs()[offset..];
            let decay = self.params.confirmation.decay;
            self.confirmations
                .press(selection, obs.t, self.pointed, goals, decay);
        }
    }

    /// Stage 3: the belief, from the operator's twist (above the deadband) over `dt` seconds,
    /// then (E-SPIN) the evidence of the selection in force up to now.
    fn update_belief(&mut self, obs: &Observation, twist: Option<Vector6<f64>>, dt: f64) {
        if !self.method.updates_belief() || self.goal_positions.is_empty() {
            return;
        }
        self.infer_belief(obs, twist, dt);
        if !self.method.confirms() {
            return;
        }
        if let Some((k, log_l)) = self
            .confirmations
            .evidence(obs.t, &self.params.confirmation)
        {
            let offset = usize::from(self.method.models_user());
            self.selection_evidence.fill(0.0);
            for (g, e) in self.selection_evidence[offset..].iter_mut().enumerate() {
                if g != k {
                    *e = log_l;
                }
            }
            if offset == 1 {
                // `user`'s likelihood is the goals' mean under the belief, Σ b_g ℓ_g / Σ b_g:
                // the press leaves P(user) as it is (it says which target, not who drives).
                let probs = self.belief.probs();
                let (mass, weighted) = probs[1..]
                    .iter()
                    .zip(&self.selection_evidence[1..])
                    .fold((0.0, 0.0), |(m, w), (b, e)| (m + b, w + b * e.exp()));
                if mass > 0.0 {
                    self.selection_evidence[0] = (weighted / mass).ln();
                }
            }
            let floor = self.params.belief.floor;
            self.belief.condition(&self.selection_evidence, floor);
        }
    }

    /// The inferred evidence: the operator's twist against each hypothesis, KL-bounded.
    fn infer_belief(&mut self, obs: &Observation, twist: Option<Vector6<f64>>, dt: f64) {
        let belief = &self.params.belief;
        let Some(twist) = twist else {
            self.belief.predict(belief, dt);
            return;
        };
        let s = obs.deflection.min(1.0);
        let lp = LikelihoodParams {
            user_threshold: self.params.user_threshold,
            angular_weight: self.params.angular_weight,
            min_norm: self.params.min_norm,
            min_speed: self.params.min_speed,
        };
        let offset = usize::from(self.method.models_user());
        if offset == 1 {
            let commanded = twist.fixed_rows::<3>(0).into_owned();
            let executed = self.data.tcp_twist().fixed_rows::<3>(0).into_owned();
            if let Some(d) = tracking_deficit(&lp, &commanded, &executed) {
                let k = 1.0 - (-dt / self.params.stall_time).exp();
                self.deficit += (d - self.deficit) * k;
            }
            self.costs[0] = user_cost(&lp, s, self.deficit);
        }
        // The horizon at which the attractor alone reaches its desired velocity.
        let horizon = 1.0 / self.policy.params.goal_position.kd;
        let guided = self.params.guidance.attractor == Attractor::Geodesic;
        let tool = self.data.tcp_pose().trans;
        for g in 0..self.goal_positions.len() {
            let mut v = if self.has_way[g] {
                let point = guided.then_some(&self.goal_points[g]);
                self.policy.predict_goal(&mut self.data, g, point, horizon)
            } else {
                Vector6::zeros()
            };
            match (self.params.likelihood, &self.field) {
                (Likelihood::Geodesic, Some(field)) => {
                    // The linear part from the cost-to-go's descent, at the predicted speed.
                    let d = field.direction(g, &tool, &self.goal_positions[g]);
                    let speed = v.fixed_rows::<3>(0).norm();
                    v.fixed_rows_mut::<3>(0).copy_from(&(d * speed));
                }
                (Likelihood::Javdani, _) => {
                    // The straight line to the goal, whatever the robot and the obstacles.
                    let straight = self.goal_positions[g] - tool;
                    v.fixed_rows_mut::<3>(0).copy_from(&straight);
                }
                _ => {}
            }
            self.costs[g + offset] =
                goal_cost(&lp, &twist, s, &v, self.action_space == ActionSpace::Se3);
        }
        self.belief.update(belief, dt, &self.costs);
    }

    /// The target the operator points at ([`pointed_target`]: along their push, else along
    /// the tool's approach axis), as of the last step: the one a `confirm` press selects.
    pub fn pointed_target(&self) -> Option<usize> {
        self.pointed
    }

    /// E-SPIN's selection in force: the target and when it was selected (`None` before any,
    /// and for every other method).
    pub fn selection(&self) -> Option<(usize, f64)> {
        self.confirmations.selected()
    }

    /// The low-passed tracking deficit δ̄ (the `user` evidence) at the last belief update.
    pub fn tracking_deficit(&self) -> f64 {
        self.deficit
    }

    /// Each goal's attractor point at the last step (base frame).
    pub fn goal_points(&self) -> &[Vector3<f64>] {
        &self.goal_points
    }

    /// The belief: `(user, goals…)` for B-SPIN, A-SPIN and E-SPIN, `(goals…)` for SC-SPIN and
    /// O-SA.
    pub fn belief(&self) -> &[f64] {
        self.belief.probs()
    }

    /// The leaf weights of the last step.
    pub fn weights(&self) -> &LeafWeights {
        &self.weights
    }

    /// The policy's buffers after the last step (tool pose and twist, report).
    pub fn policy_data(&self) -> &PolicyData {
        &self.data
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }
}
