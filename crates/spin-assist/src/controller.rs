//! One control step of shared autonomy: observation in, joint acceleration out.
//!
//! The stages, in order: **belief** (at the operator's input rate: predict each goal's tool
//! motion with a resolve of that goal's attractor and the geometry leaves, compare with the
//! operator's twist, update the belief) → **arbitration** (belief → leaf weights, by the
//! method) → **resolve** (one policy step with those weights). The controller knows the
//! scene's geometry and targets, never the operator model, its route or the true target
//! (ORACLE alone is *told* the true target by whoever runs it). It allocates nothing per step.

use crate::belief::Belief;
use crate::geodesic::GeodesicField;
use crate::likelihood::{goal_cost, user_cost, LikelihoodParams};
use crate::methods::{leaf_weights, FixedTargets, Method};
use crate::params::{AssistParams, Likelihood};
use nalgebra::{DVector, Vector6};
use spin_rmp::{ActionSpace, LeafWeights, Policy, PolicyData, RmpParams, StepInput};
use spin_scene::Scene;
use std::sync::Arc;

/// Within this distance (m) of a target's grasp point the gripper is "at" that target.
const AT_TARGET: f64 = 0.05;
/// The approach corridor of a target: within this distance (m) of the grasp point's
/// approach axis, and up to [`CORRIDOR_LENGTH`] back along it, the gripper is coming in to
/// grasp that target (the fingers straddle the object before they reach the grasp point).
const CORRIDOR_RADIUS: f64 = 0.02;
/// Length of the approach corridor behind the grasp point (m).
const CORRIDOR_LENGTH: f64 = 0.15;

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
}

/// The shared-autonomy controller of one scene and method.
#[derive(Clone, Debug)]
pub struct Controller {
    policy: Policy,
    data: PolicyData,
    predict: PolicyData,
    method: Method,
    action_space: ActionSpace,
    params: AssistParams,
    belief: Belief,
    costs: Vec<f64>,
    weights: LeafWeights,
    goal_only: LeafWeights,
    fixed: FixedTargets,
    goal_positions: Vec<nalgebra::Vector3<f64>>,
    /// Each target's approach axis (the grasp pose's z, towards the object).
    approach_axes: Vec<nalgebra::Vector3<f64>>,
    last_update: Option<f64>,
    last_step: Option<f64>,
    /// While the hand is closed: the target it closed at (its object is in the hand).
    holding: Option<Option<usize>>,
    /// The geodesic likelihood's field (built at the first reset, or given).
    field: Option<Arc<GeodesicField>>,
    scene: Option<Box<Scene>>,
}

impl Controller {
    /// A controller for `scene` (its geometry and targets) with `method`. `true_target` is
    /// used by ORACLE only (and ignored by the others).
    pub fn new(
        scene: &Scene,
        method: Method,
        action_space: ActionSpace,
        rmp: RmpParams,
        params: AssistParams,
        true_target: Option<usize>,
    ) -> Self {
        let policy = Policy::new(scene, rmp);
        let m = scene.targets.len();
        let hypotheses = if method.models_user() { m + 1 } else { m };
        Controller {
            data: PolicyData::new(&policy),
            predict: PolicyData::new(&policy),
            method,
            action_space,
            params,
            belief: Belief::uniform(hypotheses.max(1)),
            costs: vec![0.0; hypotheses.max(1)],
            weights: LeafWeights::operator_only(m),
            goal_only: LeafWeights::operator_only(m),
            fixed: FixedTargets {
                nearest_at_start: 0,
                true_target,
            },
            goal_positions: scene.targets.iter().map(|t| t.pose.trans).collect(),
            approach_axes: scene
                .targets
                .iter()
                .map(|t| t.pose.rot.column(2).into())
                .collect(),
            last_update: None,
            last_step: None,
            holding: None,
            field: None,
            scene: (params.likelihood == Likelihood::Geodesic).then(|| Box::new(scene.clone())),
            policy,
        }
    }

    /// Uses a prebuilt geodesic field (an evaluation builds one per scene and shares it).
    pub fn with_geodesic_field(mut self, field: Arc<GeodesicField>) -> Self {
        self.field = Some(field);
        self
    }

    /// Starts an episode at `q`: uniform belief, no operator reference, and PA's guess (the
    /// target nearest the tool now); with the geodesic likelihood and no field yet, builds it.
    pub fn reset(&mut self, q: &[f64]) {
        self.belief.reset();
        self.policy.reset(&mut self.data);
        self.last_update = None;
        self.last_step = None;
        self.holding = None;
        let zero = vec![0.0; q.len()];
        let input = StepInput {
            dt: 0.0,
            operator_twist: None,
            action_space: self.action_space,
            weights: &self.goal_only,
            active_target: None,
            grasp: false,
        };
        self.policy.step(&mut self.predict, q, &zero, &input);
        let tool = self.predict.tcp_pose().trans;
        if self.field.is_none() {
            if let Some(scene) = &self.scene {
                self.field = Some(Arc::new(GeodesicField::new(
                    scene,
                    &tool,
                    self.params.geodesic_cell,
                    self.params.geodesic_clearance,
                )));
            }
        }
        self.fixed.nearest_at_start = (0..self.goal_positions.len())
            .min_by(|&a, &b| {
                (self.goal_positions[a] - tool)
                    .norm()
                    .total_cmp(&(self.goal_positions[b] - tool).norm())
            })
            .unwrap_or(0);
    }

    /// One control step; returns `q̈`. While the hand is closed ([`Observation::grasp`]) the
    /// operator has taken the grasp: the goal attractors are off (the operator's leaf alone
    /// carries what is in the hand, for every method, its reference re-anchored at the tool
    /// when the hand closes) and the target the hand closed at stays the one whose object the
    /// gripper may touch.
    pub fn step(&mut self, obs: &Observation) -> &DVector<f64> {
        self.update_belief(obs);
        leaf_weights(
            self.method,
            self.belief.probs(),
            &self.params.arbitration,
            &self.fixed,
            &mut self.weights,
        );
        // The target whose object the gripper may approach — geometry, not the true target:
        // the one whose approach corridor the tool is in (coming down onto it), else the one
        // the tool is already at (within AT_TARGET of its grasp point, so that a shift of the
        // weights never turns the object in the hand into an obstacle), else the most
        // weighted goal, else (PT: none weighted) the nearest.
        let tool = self.data.tcp_pose().trans;
        let distance = |i: usize| (self.goal_positions[i] - tool).norm();
        let nearest =
            (0..self.goal_positions.len()).min_by(|&a, &b| distance(a).total_cmp(&distance(b)));
        let weighted = (0..self.weights.goals.len())
            .filter(|&i| self.weights.goals[i] > 0.0)
            .max_by(|&a, &b| self.weights.goals[a].total_cmp(&self.weights.goals[b]));
        let in_corridor = |i: usize| {
            let d = tool - self.goal_positions[i];
            let back = -d.dot(&self.approach_axes[i]);
            let off_axis = (d + self.approach_axes[i] * back).norm();
            (-AT_TARGET..=CORRIDOR_LENGTH).contains(&back) && off_axis < CORRIDOR_RADIUS
        };
        let coming_in = (0..self.goal_positions.len())
            .filter(|&i| in_corridor(i))
            .min_by(|&a, &b| distance(a).total_cmp(&distance(b)));
        let active = match (coming_in, nearest) {
            (Some(i), _) => Some(i),
            (None, Some(i)) if distance(i) < AT_TARGET => Some(i),
            _ => weighted.or(nearest),
        };
        // The hand closed: the target is the one it closed at (chosen with the weights as they
        // were), and the operator takes over.
        let active = if obs.grasp {
            if self.holding.is_none() {
                self.policy.reanchor(&mut self.data);
            }
            self.weights.operator = 1.0;
            self.weights.goals.fill(0.0);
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
        let input = StepInput {
            dt,
            operator_twist: twist,
            action_space: self.action_space,
            weights: &self.weights,
            active_target: active,
            grasp: obs.grasp,
        };
        self.policy.step(&mut self.data, obs.q, obs.qd, &input)
    }

    /// Stage 1: the belief, at most once per `update_period` of time.
    fn update_belief(&mut self, obs: &Observation) {
        if !self.method.updates_belief() || self.goal_positions.is_empty() {
            return;
        }
        let period = self.params.update_period;
        let dt = match self.last_update {
            Some(t) if obs.t - t < period => return,
            Some(t) => obs.t - t,
            None => period,
        };
        self.last_update = Some(obs.t);
        let belief = &self.params.belief;
        let Some(twist) = obs
            .operator_twist
            .filter(|_| obs.deflection >= self.params.deadband)
        else {
            self.belief.predict(belief, dt);
            return;
        };
        let s = obs.deflection.min(1.0);
        let offset = usize::from(self.method.models_user());
        let lp = LikelihoodParams {
            user_threshold: self.params.user_threshold,
            angular_weight: self.params.angular_weight,
            min_norm: self.params.min_norm,
        };
        if offset == 1 {
            self.costs[0] = user_cost(&lp, s);
        }
        for g in 0..self.goal_positions.len() {
            self.goal_only.operator = 0.0;
            self.goal_only
                .goals
                .iter_mut()
                .enumerate()
                .for_each(|(i, w)| *w = if i == g { 1.0 } else { 0.0 });
            let input = StepInput {
                dt: 0.0,
                operator_twist: None,
                action_space: self.action_space,
                weights: &self.goal_only,
                active_target: Some(g),
                grasp: obs.grasp,
            };
            self.policy.step(&mut self.predict, obs.q, obs.qd, &input);
            let mut motion = self.predict.tool_motion(&self.predict.qdd);
            if let Some(field) = self
                .field
                .as_ref()
                .filter(|_| self.params.likelihood == Likelihood::Geodesic)
            {
                // Geodesic: the linear part from the cost-to-go's descent, scaled like the
                // myopic one (only its direction counts).
                let tool = self.predict.tcp_pose().trans;
                let d = field.direction(g, &tool, &self.goal_positions[g]);
                motion.fixed_rows_mut::<3>(0).copy_from(&d);
            }
            if self.params.likelihood == Likelihood::Javdani {
                let straight = self.goal_positions[g] - self.predict.tcp_pose().trans;
                motion.fixed_rows_mut::<3>(0).copy_from(&straight);
            }
            self.costs[g + offset] = goal_cost(
                &lp,
                &twist,
                s,
                &motion,
                self.action_space == ActionSpace::Se3,
            );
        }
        self.belief.update(belief, dt, &self.costs);
    }

    /// The belief: `(user, goals…)` for B-SPIN and A-SPIN, `(goals…)` for SC-SPIN and O-SA.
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
