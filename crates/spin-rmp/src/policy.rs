//! The motion policy of one robot in one scene: task maps of every leaf, pulled back and
//! resolved into a joint acceleration (the RMPflow tree with one level of leaves).
//!
//! One [`Policy::step`] reads as a pipeline (MuJoCo-style stages, each a method below):
//! kinematics → spheres → collision leaves → self-collision leaves → joint-space leaves
//! (together the *base* RMP, [`Policy::prepare`]) → operator leaf → goal leaves → resolve
//! ([`Policy::finish`]). Goal predictions ([`Policy::predict_goal`]) reuse the base RMP: the
//! state is evaluated once per step, each hypothesis adds only its own leaves and a resolve.
//! It allocates nothing: every buffer is in [`PolicyData`], made once by [`PolicyData::new`].

use crate::params::RmpParams;
use crate::rmp::{JointRmp, ResolveReport};
use crate::{leaves, maps};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Matrix6, Matrix6xX, Vector3, Vector6};
use spin_model::spatial::{skew, Se3};
use spin_model::{
    forward_kinematics_with_velocity, jacobian_dot_qdot, link_pose, point_jacobian, Robot,
    RobotData,
};
use spin_scene::geometry::Part;
use spin_scene::spheres::LinkSphere;
use spin_scene::{Hand, World};

/// What the operator commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionSpace {
    /// Linear velocity only; the tool's orientation is held (the arm's counterpart of R²).
    Translation,
    /// The full twist (the arm's counterpart of SE(2)).
    Se3,
}

impl ActionSpace {
    /// Both, in the order help texts list them.
    pub const ALL: [ActionSpace; 2] = [ActionSpace::Translation, ActionSpace::Se3];

    /// The name files and command lines use: `translation` or `se3`.
    pub fn name(self) -> &'static str {
        match self {
            ActionSpace::Translation => "translation",
            ActionSpace::Se3 => "se3",
        }
    }

    /// By [`ActionSpace::name`]; the error lists the valid names.
    pub fn parse(name: &str) -> Result<ActionSpace, String> {
        Self::ALL
            .into_iter()
            .find(|a| a.name() == name)
            .ok_or_else(|| format!("unknown action space '{name}'; valid: translation, se3"))
    }
}

/// The stages of a step, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Forward kinematics, tool pose and Jacobian, sphere centres.
    Kinematics,
    /// Sphere ↔ obstacle distance queries and their leaves.
    Collision,
    /// Sphere ↔ sphere self-collision leaves.
    SelfCollision,
    /// Orientation hold (`translation`), joint limits, velocity cap, c-space, damping, mimic.
    JointLeaves,
    /// Operator and goal leaves.
    TaskLeaves,
    /// Cholesky resolve.
    Resolve,
}

impl Stage {
    /// All stages in order.
    pub const ALL: [Stage; 6] = [
        Stage::Kinematics,
        Stage::Collision,
        Stage::SelfCollision,
        Stage::JointLeaves,
        Stage::TaskLeaves,
        Stage::Resolve,
    ];

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Kinematics => "kinematics",
            Stage::Collision => "collision",
            Stage::SelfCollision => "self_collision",
            Stage::TaskLeaves => "task_leaves",
            Stage::JointLeaves => "joint_leaves",
            Stage::Resolve => "resolve",
        }
    }
}

/// Told when each stage of [`Policy::step_with`] ends.
pub trait StageClock {
    /// `stage` has just finished.
    fn lap(&mut self, stage: Stage);
}

/// A clock that does nothing (what [`Policy::step`] uses).
pub struct NoClock;

impl StageClock for NoClock {
    #[inline(always)]
    fn lap(&mut self, _: Stage) {}
}

/// One grasp goal as the attractor sees it.
#[derive(Clone, Debug)]
struct Goal {
    position: Vector3<f64>,
    approach: Vector3<f64>,
    x_axis: Vector3<f64>,
    symmetric: bool,
}

/// Leaf weights chosen by the arbitration (geometry leaves always weigh 1).
#[derive(Clone, Debug, PartialEq)]
pub struct LeafWeights {
    /// Weight of the operator's twist-tracking leaf.
    pub operator: f64,
    /// Weight of each goal's attractor (position and orientation), one per scene target.
    pub goals: Vec<f64>,
}

impl LeafWeights {
    /// Operator only (pure teleoperation).
    pub fn operator_only(targets: usize) -> Self {
        LeafWeights {
            operator: 1.0,
            goals: vec![0.0; targets],
        }
    }

    /// One goal's attractor only (full autonomy towards it).
    pub fn goal_only(targets: usize, goal: usize) -> Self {
        let mut goals = vec![0.0; targets];
        goals[goal] = 1.0;
        LeafWeights {
            operator: 0.0,
            goals,
        }
    }
}

/// The inputs of one control step besides the joint state.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// Time since the previous step (s), for the operator's reference pose.
    pub dt: f64,
    /// Operator twist `[v; ω]` in the base frame; `None` when there is no input.
    pub operator_twist: Option<Vector6<f64>>,
    /// What the operator commands.
    pub action_space: ActionSpace,
    /// Leaf weights.
    pub weights: &'a LeafWeights,
    /// The grasp target whose object the gripper may approach.
    pub active_target: Option<usize>,
    /// The grasp command: the hand's fingers closing (else opening).
    pub grasp: bool,
    /// Where each goal's position attractor pulls, one point per target (base frame): a
    /// guide's look-ahead point on the way to the grasp (see `spin_assist::geodesic`); `None`
    /// pulls straight at each target's grasp point (the paper's attractor).
    pub goal_points: Option<&'a [Vector3<f64>]>,
}

/// What the last step found, beyond `q̈`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The resolve's regulariser and clipping.
    pub resolve: ResolveReport,
    /// Smallest sphere ↔ obstacle signed distance among pairs within the leaf radius (∞ if
    /// none); self-collision pairs excluded.
    pub min_clearance: f64,
    /// Smallest self-collision sphere distance within the leaf radius (∞ if none).
    pub min_self_clearance: f64,
    /// Number of active (within radius) sphere ↔ obstacle pairs.
    pub active_pairs: usize,
}

/// The immutable part: robot, collision model, obstacles, goals and parameters.
#[derive(Clone, Debug)]
pub struct Policy {
    /// Parameters.
    pub params: RmpParams,
    robot: Robot,
    tcp: usize,
    home: Vec<f64>,
    /// The hand, if the robot has one; per joint, its finger slot in the hand.
    hand: Option<Hand>,
    hand_slot: Vec<Option<usize>>,
    spheres: Vec<LinkSphere>,
    /// Spheres that move (on links that are not fixed to the base).
    moving: Vec<bool>,
    gripper_sphere: Vec<bool>,
    /// Spheres grouped by link: (link, sphere range, bounding sphere centre in the link frame,
    /// bounding radius) — one test against a part or another link culls the whole group.
    groups: Vec<LinkGroup>,
    /// The group of each sphere.
    sphere_group: Vec<usize>,
    /// Self-collision pairs sorted by link pair, with each link pair's groups and range.
    self_pairs: Vec<(usize, usize)>,
    self_groups: Vec<(usize, usize, std::ops::Range<usize>)>,
    obstacle_parts: Vec<Part>,
    target_parts: Vec<(usize, Part)>,
    goals: Vec<Goal>,
}

/// The part of the reference error `e` that lies behind the tool along the command `c`:
/// `min(0, ĉᵀe) ĉ` (zero without a command) — what the operator leaf must not pull back.
fn not_ahead(c: &Vector3<f64>, e: &Vector3<f64>) -> Vector3<f64> {
    match c.try_normalize(1e-12) {
        Some(dir) => dir * dir.dot(e).min(0.0),
        None => Vector3::zeros(),
    }
}

/// One tool axis `n = R e_k` as a task map: its Jacobian `−[n]× J_ω`, rate `ṅ` and curvature.
#[derive(Clone, Debug)]
struct AxisMap {
    jac: Matrix3xX<f64>,
    n: Vector3<f64>,
    n_dot: Vector3<f64>,
    jdqd: Vector3<f64>,
}

impl AxisMap {
    fn new(dof: usize) -> Self {
        AxisMap {
            jac: Matrix3xX::zeros(dof),
            n: Vector3::zeros(),
            n_dot: Vector3::zeros(),
            jdqd: Vector3::zeros(),
        }
    }
}

/// The leaves that share a task map, summed in its task space before one pullback: for
/// leaves `(fᵢ, Mᵢ)` of weights `wᵢ` on the same map `(J, J̇q̇)`,
/// `Σ wᵢ Jᵀ(fᵢ − Mᵢ J̇q̇) = Jᵀ(F − M J̇q̇)` and `Σ wᵢ JᵀMᵢJ = Jᵀ M J` with `F = Σ wᵢ fᵢ`,
/// `M = Σ wᵢ Mᵢ` — the same RMP as one pullback per leaf, at one pullback per map (the
/// operator's linear leaf and every goal's position attractor share the tool position; every
/// goal's axis leaves and the orientation hold share the tool's two axes).
#[derive(Clone, Debug, Default)]
struct TaskSums {
    position_f: Vector3<f64>,
    position_m: Matrix3<f64>,
    axis_f: [Vector3<f64>; 2],
    axis_m: [Matrix3<f64>; 2],
}

impl TaskSums {
    fn add_position(&mut self, w: f64, f: &Vector3<f64>, m: &Matrix3<f64>) {
        self.position_f += f * w;
        self.position_m += m * w;
    }
}

/// The spheres of one link and a sphere bounding them all.
#[derive(Clone, Debug)]
struct LinkGroup {
    link: usize,
    spheres: std::ops::Range<usize>,
    centre: Vector3<f64>,
    radius: f64,
}

/// Groups consecutive spheres of the same link (the robot model sorts them by link).
fn link_groups(spheres: &[LinkSphere]) -> Vec<LinkGroup> {
    let mut groups: Vec<LinkGroup> = Vec::new();
    let mut start = 0;
    for k in 1..=spheres.len() {
        if k == spheres.len() || spheres[k].link != spheres[start].link {
            let members = &spheres[start..k];
            let centre =
                members.iter().map(|s| s.center).sum::<Vector3<f64>>() / members.len() as f64;
            let radius = members
                .iter()
                .map(|s| (s.center - centre).norm() + s.radius)
                .fold(0.0, f64::max);
            groups.push(LinkGroup {
                link: spheres[start].link,
                spheres: start..k,
                centre,
                radius,
            });
            start = k;
        }
    }
    groups
}

/// Every buffer the policy writes, allocated once.
#[derive(Clone, Debug)]
pub struct PolicyData {
    model: RobotData,
    rmp: JointRmp,
    /// The last joint acceleration.
    pub qdd: DVector<f64>,
    /// The last step's report.
    pub report: StepReport,
    jac6: Matrix6xX<f64>,
    tcp_lin: Matrix3xX<f64>,
    tcp_ang: Matrix3xX<f64>,
    /// The tool's x and z axes as task maps ([`maps::axis`]), evaluated once per step.
    axes: [AxisMap; 2],
    /// Task-space sums of the leaves on the tool position and axes, pulled back once each.
    sums: TaskSums,
    row: Vec<f64>,
    tcp_pose: Se3,
    tcp_twist: Vector6<f64>,
    tcp_jdqd: Vector6<f64>,
    centre: Vec<Vector3<f64>>,
    centre_dot: Vec<Vector3<f64>>,
    centre_jdqd: Vec<Vector3<f64>>,
    has_kinematics: Vec<bool>,
    sphere_f: Vec<Vector3<f64>>,
    sphere_m: Vec<Matrix3<f64>>,
    sphere_hit: Vec<bool>,
    group_centre: Vec<Vector3<f64>>,
    /// Per link group: Jacobian of the link origin (6 × n, `[v; ω]`), its twist and
    /// position, computed once per step when a sphere of the link is near something.
    group_jac: Vec<Matrix6xX<f64>>,
    group_twist: Vec<Vector6<f64>>,
    group_origin: Vec<Vector3<f64>>,
    group_has_jac: Vec<bool>,
    /// The link's spheres' collision RMPs gathered at the link origin (`Σ Gᵀ(f − M J̇q̇_c)`,
    /// `Σ Gᵀ M G`, `G = [I, −[r]×]`).
    group_f: Vec<Vector6<f64>>,
    group_m: Vec<Matrix6<f64>>,
    /// The base RMP of the step ([`Policy::prepare`]): geometry and joint-space leaves.
    base_f: DVector<f64>,
    base_m: DMatrix<f64>,
    /// The last goal prediction's `q̈_g` ([`Policy::predict_goal`]).
    predicted_qdd: DVector<f64>,
    /// The operator's reference pose, when anchored.
    reference: Option<Se3>,
    operator_was_active: bool,
    /// Tool x and z axes held in `translation` mode.
    held_axes: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl Policy {
    /// The policy for `scene`'s robot among its obstacles and targets.
    pub fn new(scene: &World, params: RmpParams) -> Policy {
        let rm = &scene.robot;
        let links = rm.robot.links();
        let moving = rm
            .spheres
            .iter()
            .map(|s| links[s.link].joint.is_some())
            .collect();
        let gripper_sphere = rm.spheres.iter().map(|s| rm.gripper[s.link]).collect();
        let obstacle_parts = scene
            .obstacles
            .iter()
            .flat_map(|o| o.parts.iter().cloned())
            .collect();
        let target_parts = scene
            .targets
            .iter()
            .enumerate()
            .flat_map(|(i, t)| t.object.iter().map(move |p| (i, p.clone())))
            .collect();
        assert!(
            rm.spheres.windows(2).all(|w| w[0].link <= w[1].link),
            "spheres are sorted by link"
        );
        let groups = link_groups(&rm.spheres);
        let group_of = |sphere: usize| {
            groups
                .iter()
                .position(|g| g.spheres.contains(&sphere))
                .expect("every sphere is in a group")
        };
        let mut self_pairs = rm.self_pairs.clone();
        self_pairs.sort_by_key(|&(i, j)| (group_of(i), group_of(j)));
        let mut self_groups: Vec<(usize, usize, std::ops::Range<usize>)> = Vec::new();
        for (k, &(i, j)) in self_pairs.iter().enumerate() {
            let key = (group_of(i), group_of(j));
            match self_groups.last_mut() {
                Some((a, b, r)) if (*a, *b) == key => r.end = k + 1,
                _ => self_groups.push((key.0, key.1, k..k + 1)),
            }
        }
        let goals = scene
            .targets
            .iter()
            .map(|t| Goal {
                position: t.pose.trans,
                approach: t.pose.rot.column(2).into(),
                x_axis: t.pose.rot.column(0).into(),
                symmetric: t.symmetric,
            })
            .collect();
        Policy {
            params,
            robot: rm.robot.clone(),
            tcp: rm.tcp,
            home: rm.home.clone(),
            hand: rm.hand.clone(),
            hand_slot: (0..rm.robot.dof())
                .map(|j| rm.hand.as_ref()?.joints.iter().position(|&h| h == j))
                .collect(),
            spheres: rm.spheres.clone(),
            moving,
            gripper_sphere,
            sphere_group: (0..rm.spheres.len()).map(group_of).collect(),
            groups,
            self_pairs,
            self_groups,
            obstacle_parts,
            target_parts,
            goals,
        }
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The tool link.
    pub fn tcp(&self) -> usize {
        self.tcp
    }

    /// Number of grasp goals.
    pub fn goal_count(&self) -> usize {
        self.goals.len()
    }

    /// One control step: `q̈` for the state `(q, q̇)` and `input`, written to `data.qdd`.
    pub fn step<'d>(
        &self,
        data: &'d mut PolicyData,
        q: &[f64],
        qd: &[f64],
        input: &StepInput,
    ) -> &'d DVector<f64> {
        self.step_with(data, q, qd, input, &mut NoClock)
    }

    /// [`Policy::step`], calling `clock.lap(stage)` as each stage ends (for benchmarks).
    /// Equivalent to [`Policy::prepare`] then [`Policy::finish`].
    pub fn step_with<'d>(
        &self,
        data: &'d mut PolicyData,
        q: &[f64],
        qd: &[f64],
        input: &StepInput,
        clock: &mut impl StageClock,
    ) -> &'d DVector<f64> {
        self.prepare(data, q, qd, input, clock);
        self.finish(data, input, clock)
    }

    /// The part of a step every hypothesis shares: kinematics, the geometry leaves
    /// (collision, self-collision, the orientation hold of `translation` mode) and the
    /// joint-space leaves, accumulated once into `data` (the *base* RMP). Then
    /// [`Policy::predict_goal`] any number of times and [`Policy::finish`] once, each adding
    /// its own leaves to a copy of the base: the state is evaluated once per step, however
    /// many goals are predicted (DESIGN §6). Reads `input.active_target`, `input.grasp` and
    /// `input.action_space`.
    pub fn prepare(
        &self,
        data: &mut PolicyData,
        q: &[f64],
        qd: &[f64],
        input: &StepInput,
        clock: &mut impl StageClock,
    ) {
        data.rmp.clear();
        data.report = StepReport {
            min_clearance: f64::INFINITY,
            min_self_clearance: f64::INFINITY,
            ..StepReport::default()
        };
        self.kinematics(data, q, qd);
        clock.lap(Stage::Kinematics);
        self.collision_leaves(data, qd, input.active_target);
        clock.lap(Stage::Collision);
        self.self_collision_leaves(data, qd);
        clock.lap(Stage::SelfCollision);
        if input.action_space == ActionSpace::Translation {
            self.orientation_hold(data);
            data.flush_sums();
        }
        self.joint_leaves(data, q, qd, input.grasp);
        clock.lap(Stage::JointLeaves);
        data.base_f.copy_from(&data.rmp.f);
        data.base_m.copy_from(&data.rmp.m);
    }

    /// The rest of a step after [`Policy::prepare`] at the same state: the operator's leaf
    /// and the goal leaves with `input.weights`, added to the base RMP, and the resolve into
    /// `data.qdd`.
    pub fn finish<'d>(
        &self,
        data: &'d mut PolicyData,
        input: &StepInput,
        clock: &mut impl StageClock,
    ) -> &'d DVector<f64> {
        assert_eq!(
            input.weights.goals.len(),
            self.goals.len(),
            "one goal weight per target"
        );
        data.restore_base();
        self.operator_leaf(data, input);
        for g in 0..self.goals.len() {
            let point = input.goal_points.map(|p| p[g]);
            self.goal_leaf(data, g, input.weights.goals[g], point.as_ref());
        }
        data.flush_sums();
        clock.lap(Stage::TaskLeaves);
        data.report.resolve = data.rmp.resolve(
            self.params.regularization,
            self.params.max_joint_acceleration,
            &mut data.qdd,
        );
        clock.lap(Stage::Resolve);
        &data.qdd
    }

    /// The tool twist goal `g`'s policy would produce, after [`Policy::prepare`] at the same
    /// state: the base RMP plus goal `g`'s leaves alone (position attractor at `point`, or
    /// the grasp point), resolved to `q̈_g`, and the tool velocity that `q̈_g` reaches after
    /// the horizon `h`: `V_g = J (q̇ + h q̈_g)` (rows `[v; ω]`).
    ///
    /// With `h = 1/k_d` of the position attractor this is the attractor's own desired
    /// velocity, `k_p/k_d · (x₀ − x)/(‖x₀ − x‖ + ε)`, wherever the attractor acts alone (its
    /// braking term `−k_d ẋ` cancels the current velocity), and that velocity as the geometry
    /// leaves bend it elsewhere: a velocity, comparable with the operator's twist, not an
    /// acceleration (DESIGN §6).
    pub fn predict_goal(
        &self,
        data: &mut PolicyData,
        g: usize,
        point: Option<&Vector3<f64>>,
        h: f64,
    ) -> Vector6<f64> {
        data.restore_base();
        self.goal_leaf(data, g, 1.0, point);
        data.flush_sums();
        data.rmp.resolve(
            self.params.regularization,
            self.params.max_joint_acceleration,
            &mut data.predicted_qdd,
        );
        let lin = &data.tcp_lin * &data.predicted_qdd;
        let ang = &data.tcp_ang * &data.predicted_qdd;
        data.tcp_twist + Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z) * h
    }

    /// Forgets the operator reference and the held orientation (start of an episode).
    pub fn reset(&self, data: &mut PolicyData) {
        data.reference = None;
        data.operator_was_active = false;
        data.held_axes = None;
    }

    /// Re-anchors the operator's reference at the tool at the next step (control handed to
    /// the operator: what the assistance did is not undone).
    pub fn reanchor(&self, data: &mut PolicyData) {
        data.reference = None;
    }

    /// Stage 1: forward kinematics with velocities, the tool's pose, Jacobian, twist, J̇q̇,
    /// and every sphere centre.
    fn kinematics(&self, data: &mut PolicyData, q: &[f64], qd: &[f64]) {
        forward_kinematics_with_velocity(&self.robot, &mut data.model, q, qd);
        data.tcp_pose = link_pose(&self.robot, &data.model, self.tcp);
        point_jacobian(
            &self.robot,
            &data.model,
            self.tcp,
            &Vector3::zeros(),
            &mut data.jac6,
        );
        data.tcp_lin.copy_from(&data.jac6.fixed_rows::<3>(0));
        data.tcp_ang.copy_from(&data.jac6.fixed_rows::<3>(3));
        let qdv = nalgebra::DVectorView::from_slice(qd, qd.len());
        data.tcp_twist = &data.jac6 * qdv;
        data.tcp_jdqd = jacobian_dot_qdot(&self.robot, &data.model, self.tcp, &Vector3::zeros());
        let omega = data.tcp_twist.fixed_rows::<3>(3).into_owned();
        let alpha = data.tcp_jdqd.fixed_rows::<3>(3).into_owned();
        for (axis, k) in data.axes.iter_mut().zip([0, 2]) {
            (axis.n, axis.n_dot, axis.jdqd) = maps::axis(
                &data.tcp_pose.rot,
                k,
                &data.tcp_ang,
                &omega,
                &alpha,
                &mut axis.jac,
            );
        }
        for (g, group) in self.groups.iter().enumerate() {
            let pose = link_pose(&self.robot, &data.model, group.link);
            data.group_centre[g] = pose.transform_point(&group.centre);
            data.group_origin[g] = pose.trans;
            data.group_has_jac[g] = false;
            for k in group.spheres.clone() {
                data.centre[k] = pose.transform_point(&self.spheres[k].center);
                data.has_kinematics[k] = false;
                data.sphere_hit[k] = false;
            }
        }
    }

    /// The Jacobian and twist of group `g`'s link origin, computed once per step.
    fn group_kinematics(&self, data: &mut PolicyData, g: usize, qd: &[f64]) {
        if data.group_has_jac[g] {
            return;
        }
        point_jacobian(
            &self.robot,
            &data.model,
            self.groups[g].link,
            &Vector3::zeros(),
            &mut data.group_jac[g],
        );
        let qdv = nalgebra::DVectorView::from_slice(qd, qd.len());
        data.group_twist[g] = &data.group_jac[g] * qdv;
        data.group_has_jac[g] = true;
    }

    /// The velocity `ċ = v_o + ω × r` and `J̇q̇` of sphere `k`'s centre (`r = c − o`, the
    /// offset from its link's origin), computed once per step.
    fn sphere_kinematics(&self, data: &mut PolicyData, k: usize, qd: &[f64]) {
        if data.has_kinematics[k] {
            return;
        }
        let g = self.sphere_group[k];
        self.group_kinematics(data, g, qd);
        let s = &self.spheres[k];
        let r = data.centre[k] - data.group_origin[g];
        let twist = &data.group_twist[g];
        data.centre_dot[k] = twist.fixed_rows::<3>(0) + twist.fixed_rows::<3>(3).cross(&r);
        data.centre_jdqd[k] = jacobian_dot_qdot(&self.robot, &data.model, s.link, &s.center)
            .fixed_rows::<3>(0)
            .into_owned();
        data.has_kinematics[k] = true;
    }

    /// The 6-vector `Gᵀ v = [v; r × v]` that maps a point quantity at offset `r` from a link's
    /// origin onto the link's `[v; ω]` Jacobian rows (`J_c = G J_o`, `G = [I, −[r]×]`).
    #[inline]
    fn at_origin(r: &Vector3<f64>, v: &Vector3<f64>) -> Vector6<f64> {
        let m = r.cross(v);
        Vector6::new(v.x, v.y, v.z, m.x, m.y, m.z)
    }

    /// Stage 2: collision leaves, per (sphere, part) on the distance, aggregated per sphere
    /// into one 3-D RMP at its centre (`f = Σ n m (a − ċᵀHċ)`, `M = Σ m n nᵀ`: the 1-D maps'
    /// `J = nᵀ J_c`, `J̇q̇ = nᵀ J̇_c q̇ + ċᵀ H ċ`, summed), then gathered per link at its origin
    /// (`J_c = G J_o`, `G = [I, −[r]×]`: force `Gᵀ(f − M J̇q̇_c)`, metric `Gᵀ M G`) and pulled
    /// back once per link through `J_o` — the same RMP as a pullback per sphere, with one
    /// Jacobian per link instead of one per sphere.
    fn collision_leaves(&self, data: &mut PolicyData, qd: &[f64], active_target: Option<usize>) {
        let p = &self.params.collision;
        let targets = self.target_parts.iter().map(|(t, part)| (Some(*t), part));
        for (g, group) in self.groups.iter().enumerate() {
            if !self.moving[group.spheres.start] {
                continue;
            }
            let reach = p.radius + group.radius;
            for (owner, part) in self
                .obstacle_parts
                .iter()
                .map(|part| (None, part))
                .chain(targets.clone())
            {
                if part.aabb_distance_squared(&data.group_centre[g]) > reach * reach {
                    continue;
                }
                for k in group.spheres.clone() {
                    if owner.is_some() && self.gripper_sphere[k] && owner == active_target {
                        continue;
                    }
                    self.sphere_obstacle(data, k, part, qd);
                }
            }
            // Gather the link's sphere RMPs at its origin and pull back once per link.
            let mut any = false;
            data.group_f[g] = Vector6::zeros();
            data.group_m[g] = Matrix6::zeros();
            for k in group.spheres.clone() {
                if !data.sphere_hit[k] {
                    continue;
                }
                any = true;
                let r = data.centre[k] - data.group_origin[g];
                let m = data.sphere_m[k];
                let effective = data.sphere_f[k] - m * data.centre_jdqd[k];
                data.group_f[g] += Self::at_origin(&r, &effective);
                // Gᵀ M G with G = [I, −[r]×]: [[M, −M[r]×], [[r]×M, −[r]×M[r]×]].
                let rx = skew(&r);
                let m_rx = m * rx;
                let mut block = Matrix6::zeros();
                block.fixed_view_mut::<3, 3>(0, 0).copy_from(&m);
                block.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-m_rx));
                block.fixed_view_mut::<3, 3>(3, 0).copy_from(&(rx * m));
                block
                    .fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&(-(rx * m_rx)));
                data.group_m[g] += block;
            }
            if any {
                data.rmp
                    .add_pulled6(&data.group_jac[g], &data.group_f[g], &data.group_m[g]);
            }
        }
    }

    /// One (sphere, part) distance leaf, accumulated into the sphere's 3-D RMP.
    fn sphere_obstacle(&self, data: &mut PolicyData, k: usize, part: &Part, qd: &[f64]) {
        let p = &self.params.collision;
        let Some(prox) = part.sphere_proximity(&data.centre[k], self.spheres[k].radius, p.radius)
        else {
            return;
        };
        if prox.distance >= p.radius {
            return;
        }
        self.sphere_kinematics(data, k, qd);
        data.report.active_pairs += 1;
        data.report.min_clearance = data.report.min_clearance.min(prox.distance);
        let (d_dot, d_jdqd) =
            maps::obstacle_distance(&prox, &data.centre_dot[k], &data.centre_jdqd[k]);
        let (a, m) = leaves::barrier(p, prox.distance, d_dot);
        if m == 0.0 {
            return;
        }
        // The sphere's 3-D RMP is pulled back with the centre's own J̇q̇ (nᵀ of which is part of
        // d_jdqd), so only the normal-turning term is folded into the force here.
        let curvature = d_jdqd - prox.normal.dot(&data.centre_jdqd[k]);
        if !data.sphere_hit[k] {
            data.sphere_f[k] = Vector3::zeros();
            data.sphere_m[k] = Matrix3::zeros();
            data.sphere_hit[k] = true;
        }
        data.sphere_f[k] += prox.normal * (m * (a - curvature));
        data.sphere_m[k] += prox.normal * prox.normal.transpose() * m;
    }

    /// Stage 3: self-collision leaves between sphere pairs of non-adjacent links, on
    /// `d = ‖c_i − c_j‖ − r_i − r_j`: `J = nᵀ (J_i − J_j)`,
    /// `J̇q̇ = nᵀ (J̇_i q̇ − J̇_j q̇) + Δċᵀ (I − n nᵀ) Δċ / ‖c_i − c_j‖`.
    fn self_collision_leaves(&self, data: &mut PolicyData, qd: &[f64]) {
        let p = &self.params.self_collision;
        for (ga, gb, range) in &self.self_groups {
            let gap = (data.group_centre[*ga] - data.group_centre[*gb]).norm()
                - self.groups[*ga].radius
                - self.groups[*gb].radius;
            if gap >= p.radius {
                continue;
            }
            for &(i, j) in &self.self_pairs[range.clone()] {
                self.self_pair(data, i, j, qd);
            }
        }
    }

    /// One self-collision sphere pair.
    fn self_pair(&self, data: &mut PolicyData, i: usize, j: usize, qd: &[f64]) {
        let p = &self.params.self_collision;
        let delta = data.centre[i] - data.centre[j];
        let rho = delta.norm();
        let d = rho - self.spheres[i].radius - self.spheres[j].radius;
        if d >= p.radius || rho < 1e-9 {
            return;
        }
        self.sphere_kinematics(data, i, qd);
        self.sphere_kinematics(data, j, qd);
        data.report.min_self_clearance = data.report.min_self_clearance.min(d);
        let dv = data.centre_dot[i] - data.centre_dot[j];
        let (n, d_dot, jdqd) =
            maps::sphere_distance(&delta, &dv, &(data.centre_jdqd[i] - data.centre_jdqd[j]));
        let (a, m) = leaves::barrier(p, d, d_dot);
        if m == 0.0 {
            return;
        }
        let (gi, gj) = (self.sphere_group[i], self.sphere_group[j]);
        let wi = Self::at_origin(&(data.centre[i] - data.group_origin[gi]), &n);
        let wj = Self::at_origin(&(data.centre[j] - data.group_origin[gj]), &n);
        for c in 0..data.row.len() {
            data.row[c] =
                data.group_jac[gi].column(c).dot(&wi) - data.group_jac[gj].column(c).dot(&wj);
        }
        let row = std::mem::take(&mut data.row);
        data.rmp.add_scalar(&row, jdqd, 1.0, a, m);
        data.row = row;
    }

    /// Stage 4: the operator's twist-tracking leaf (the paper's velocity-tracking policy in
    /// the tool's tangent space): `a = K_v (V_h − V_ee) + K_p e(X_ref, X_ee)`, metric
    /// `diag(μ_v I₃, μ_ω I₃)` (in `translation` mode the linear part only).
    ///
    /// `X_ref` is anchored at the tool when input (re)starts, integrated from the operator's
    /// twist while it lasts and held when it stops (zero input holds the pose), kept within
    /// `e_max` of the tool (no wind-up) — and **never ahead of the tool along the operator's
    /// own direction**: where the tool has gone further along `ĥ = v_h/‖v_h‖` than the
    /// reference (the assistance adds speed the operator's way), the reference moves up to it
    /// (`e ← e − min(0, ĥᵀe) ĥ`, and likewise about `ω̂_h`). So the leaf pushes a tool that
    /// lags behind the command and pulls a tool pushed off the operator's line back towards
    /// it (integral action against resisting leaves and an imperfect plant), but does not
    /// pull back motion the assistance adds along the operator's direction: with the
    /// first reference, in steady state the tool moved at exactly the operator's speed, so
    /// assistance could never be faster than the operator (DESIGN §5).
    fn operator_leaf(&self, data: &mut PolicyData, input: &StepInput) {
        let po = &self.params.operator;
        let pose = data.tcp_pose;
        let twist = input.operator_twist.filter(|t| t.iter().any(|v| *v != 0.0));
        if data.reference.is_none() || (twist.is_some() && !data.operator_was_active) {
            data.reference = Some(pose);
        }
        data.operator_was_active = twist.is_some();
        let mut v_h = twist.unwrap_or_else(Vector6::zeros);
        if input.action_space == ActionSpace::Translation {
            v_h.fixed_rows_mut::<3>(3).fill(0.0);
        }
        let mut reference = data.reference.unwrap_or(pose);
        reference.trans += v_h.fixed_rows::<3>(0) * input.dt;
        reference.rot =
            spin_model::lie::so3_exp(&(v_h.fixed_rows::<3>(3) * input.dt)) * reference.rot;
        let mut e_p = reference.trans - pose.trans;
        e_p -= not_ahead(&v_h.fixed_rows::<3>(0).into_owned(), &e_p);
        if e_p.norm() > po.max_position_error {
            e_p *= po.max_position_error / e_p.norm();
        }
        reference.trans = pose.trans + e_p;
        let mut e_r = spin_model::lie::so3_log(&(reference.rot * pose.rot.transpose()));
        e_r -= not_ahead(&v_h.fixed_rows::<3>(3).into_owned(), &e_r);
        if e_r.norm() > po.max_rotation_error {
            e_r *= po.max_rotation_error / e_r.norm();
        }
        reference.rot = spin_model::lie::so3_exp(&e_r) * pose.rot;
        data.reference = Some(reference);
        let mut error = Vector6::zeros();
        error.fixed_rows_mut::<3>(0).copy_from(&e_p);
        if input.action_space == ActionSpace::Se3 {
            error.fixed_rows_mut::<3>(3).copy_from(&e_r);
        }
        let (a, m) = leaves::operator_twist(po, &error, &data.tcp_twist, &v_h);
        let w = input.weights.operator;
        let m_l: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        data.sums
            .add_position(w, &(m_l * a.fixed_rows::<3>(0)), &m_l);
        if input.action_space == ActionSpace::Se3 {
            let m_a: Matrix3<f64> = m.fixed_view::<3, 3>(3, 3).into_owned();
            let jd_a = data.tcp_jdqd.fixed_rows::<3>(3).into_owned();
            data.rmp
                .add_natural3(&data.tcp_ang, &jd_a, w, &(m_a * a.fixed_rows::<3>(3)), &m_a);
        }
    }

    /// The orientation-hold leaf of `translation` mode (geometry weight): the tool's x and z
    /// axes held at their directions at the first step of the episode.
    fn orientation_hold(&self, data: &mut PolicyData) {
        let pose = data.tcp_pose;
        let held = *data
            .held_axes
            .get_or_insert((pose.rot.column(0).into(), pose.rot.column(2).into()));
        let ph = &self.params.orientation_hold;
        for (slot, goal) in [(0, held.0), (1, held.1)] {
            data.axis_target(slot, &goal, 1.0, ph.kp, ph.kd, ph.metric);
        }
    }

    /// Stage 5: goal `g`'s attractor at weight `w` — tool position (soft-normalised,
    /// directional far metric) towards `point` (default: the grasp point), and the approach
    /// and x axes (the nearer of the two π-symmetric grasps), whose metric grows as the tool
    /// nears the grasp point itself. Accumulated in task space ([`TaskSums`]).
    fn goal_leaf(&self, data: &mut PolicyData, g: usize, w: f64, point: Option<&Vector3<f64>>) {
        if w == 0.0 {
            return;
        }
        let goal = &self.goals[g];
        let pp = &self.params.goal_position;
        let po = &self.params.goal_orientation;
        let x = data.tcp_pose.trans;
        let x_dot = data.tcp_twist.fixed_rows::<3>(0).into_owned();
        let (a, m) = leaves::goal_position(
            pp,
            &x,
            &x_dot,
            point.unwrap_or(&goal.position),
            point.is_none(),
        );
        data.sums.add_position(w, &(m * a), &m);
        let scale = leaves::goal_orientation_scale(po, (goal.position - x).norm());
        let current_x: Vector3<f64> = data.tcp_pose.rot.column(0).into();
        let x_goal = if goal.symmetric && current_x.dot(&goal.x_axis) < 0.0 {
            -goal.x_axis
        } else {
            goal.x_axis
        };
        data.axis_target(1, &goal.approach, w, po.kp, po.kd, po.metric * scale);
        data.axis_target(0, &x_goal, w, po.kp, po.kd, po.metric * scale);
    }

    /// Stage 6: joint limits (both sides, normalised), velocity cap, c-space target (the
    /// hand's servo for finger joints, towards closed while `grasp`, else open) and damping,
    /// and mimic relations — all joint-space leaves.
    fn joint_leaves(&self, data: &mut PolicyData, q: &[f64], qd: &[f64], grasp: bool) {
        let p = &self.params;
        let error_norm = q
            .iter()
            .zip(&self.home)
            .zip(&self.hand_slot)
            .filter(|(_, slot)| slot.is_none())
            .map(|((a, b), _)| (b - a).powi(2))
            .sum::<f64>()
            .sqrt();
        let cap = if error_norm > p.cspace.theta_cap {
            p.cspace.theta_cap / error_norm
        } else {
            1.0
        };
        for (i, joint) in self.robot.joints().iter().enumerate() {
            let lim = &joint.limits;
            if lim.lower.is_finite() && lim.upper.is_finite() {
                let range = lim.upper - lim.lower;
                // Lower side x = (q − q_lo)/range (J = 1/range), upper side x = (q_up − q)/range
                // (J = −1/range); in joint space m_q = m/range², a_q = ±a·range.
                let (a, m) =
                    leaves::joint_limit(&p.joint_limits, (q[i] - lim.lower) / range, qd[i] / range);
                data.rmp.add_joint(i, 1.0, a * range, m / (range * range));
                let (a, m) = leaves::joint_limit(
                    &p.joint_limits,
                    (lim.upper - q[i]) / range,
                    -qd[i] / range,
                );
                data.rmp.add_joint(i, 1.0, -a * range, m / (range * range));
            }
            let (a, m) = leaves::velocity_cap(&p.velocity_cap, qd[i], lim.velocity);
            data.rmp.add_joint(i, 1.0, a, m);
            let (a, m) = match (&self.hand, self.hand_slot[i]) {
                (Some(hand), Some(k)) => {
                    let target = if grasp { hand.closed[k] } else { hand.open[k] };
                    leaves::hand(&p.hand, target, q[i], qd[i], hand.speed)
                }
                _ => leaves::cspace(&p.cspace, (self.home[i] - q[i]) * cap, qd[i]),
            };
            data.rmp.add_joint(i, 1.0, a, m);
            let (a, m) = leaves::damping(&p.damping, qd[i]);
            data.rmp.add_joint(i, 1.0, a, m);
            if let Some(mimic) = joint.mimic {
                let l = mimic.leader;
                let x = q[i] - (mimic.multiplier * q[l] + mimic.offset);
                let x_dot = qd[i] - mimic.multiplier * qd[l];
                data.row.fill(0.0);
                data.row[i] = 1.0;
                data.row[l] = -mimic.multiplier;
                let row = std::mem::take(&mut data.row);
                data.rmp.add_scalar(
                    &row,
                    0.0,
                    1.0,
                    -p.mimic.kp * x - p.mimic.kd * x_dot,
                    p.mimic.metric,
                );
                data.row = row;
            }
        }
    }
}

impl PolicyData {
    /// Buffers for `policy`.
    pub fn new(policy: &Policy) -> Self {
        let n = policy.robot.dof();
        let s = policy.spheres.len();
        PolicyData {
            model: RobotData::new(&policy.robot),
            rmp: JointRmp::new(n),
            qdd: DVector::zeros(n),
            report: StepReport::default(),
            jac6: Matrix6xX::zeros(n),
            tcp_lin: Matrix3xX::zeros(n),
            tcp_ang: Matrix3xX::zeros(n),
            axes: [AxisMap::new(n), AxisMap::new(n)],
            sums: TaskSums::default(),
            row: vec![0.0; n],
            tcp_pose: Se3::identity(),
            tcp_twist: Vector6::zeros(),
            tcp_jdqd: Vector6::zeros(),
            centre: vec![Vector3::zeros(); s],
            centre_dot: vec![Vector3::zeros(); s],
            centre_jdqd: vec![Vector3::zeros(); s],
            has_kinematics: vec![false; s],
            sphere_f: vec![Vector3::zeros(); s],
            sphere_m: vec![Matrix3::zeros(); s],
            sphere_hit: vec![false; s],
            group_centre: vec![Vector3::zeros(); policy.groups.len()],
            group_jac: vec![Matrix6xX::zeros(n); policy.groups.len()],
            group_twist: vec![Vector6::zeros(); policy.groups.len()],
            group_origin: vec![Vector3::zeros(); policy.groups.len()],
            group_has_jac: vec![false; policy.groups.len()],
            group_f: vec![Vector6::zeros(); policy.groups.len()],
            group_m: vec![Matrix6::zeros(); policy.groups.len()],
            base_f: DVector::zeros(n),
            base_m: DMatrix::zeros(n, n),
            predicted_qdd: DVector::zeros(n),
            reference: None,
            operator_was_active: false,
            held_axes: None,
        }
    }

    /// The tool pose at the last step (base frame).
    pub fn tcp_pose(&self) -> &Se3 {
        &self.tcp_pose
    }

    /// The pose of `link` at the last step (base frame); `robot` is the policy's
    /// ([`Policy::robot`]).
    pub fn link_pose(&self, robot: &Robot, link: usize) -> Se3 {
        link_pose(robot, &self.model, link)
    }

    /// The tool twist `[v; ω]` at the last step.
    pub fn tcp_twist(&self) -> &Vector6<f64> {
        &self.tcp_twist
    }

    /// An axis-target leaf at weight `w` on tool axis `slot` (0: x, 1: z), added to its sum:
    /// `n̈ = kp (n₀ − n) − kd ṅ`, metric `μ I` ([`leaves::axis_target`]).
    fn axis_target(
        &mut self,
        slot: usize,
        goal: &Vector3<f64>,
        w: f64,
        kp: f64,
        kd: f64,
        metric: f64,
    ) {
        if w == 0.0 {
            return;
        }
        let axis = &self.axes[slot];
        let (a, m) = leaves::axis_target(kp, kd, metric, &axis.n, &axis.n_dot, goal);
        self.sums.axis_f[slot] += m * a * w;
        self.sums.axis_m[slot] += m * w;
    }

    /// Pulls back the task-space sums (tool position, the two axes) once each and clears
    /// them.
    fn flush_sums(&mut self) {
        let sums = std::mem::take(&mut self.sums);
        if sums.position_m != Matrix3::zeros() {
            let jd_l = self.tcp_jdqd.fixed_rows::<3>(0).into_owned();
            self.rmp.add_natural3(
                &self.tcp_lin,
                &jd_l,
                1.0,
                &sums.position_f,
                &sums.position_m,
            );
        }
        for (slot, axis) in self.axes.iter().enumerate() {
            if sums.axis_m[slot] != Matrix3::zeros() {
                self.rmp.add_natural3(
                    &axis.jac,
                    &axis.jdqd,
                    1.0,
                    &sums.axis_f[slot],
                    &sums.axis_m[slot],
                );
            }
        }
    }

    /// Puts the base RMP of [`Policy::prepare`] back into the accumulator.
    fn restore_base(&mut self) {
        self.rmp.f.copy_from(&self.base_f);
        self.rmp.m.copy_from(&self.base_m);
    }

    /// Sphere centres at the last step (base frame).
    pub fn sphere_centres(&self) -> &[Vector3<f64>] {
        &self.centre
    }
}
