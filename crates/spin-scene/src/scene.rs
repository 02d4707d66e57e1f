//! The world a controller acts in and the scene around it: obstacles and grasp targets in the
//! robot base frame, the robot and its start, the evaluation-only true target; loading a scene
//! file and checking it (unique names, start within the limits and free, targets outside the
//! obstacles and reachable), and the queries on a loaded world.

use crate::error::{from_toml, SceneError};
use crate::file::{self, v3, Finite, Shape as ShapeSpec};
use crate::geometry::Part;
use crate::robot::{check_configuration, sphere_centres, RobotModel};
use crate::source::{finite_vec, read, Ctx};
use nalgebra::Vector3;
use spin_model::spatial::Se3;
use spin_model::{forward_kinematics, link_pose, RobotData};
use std::path::{Path, PathBuf};
use toml::Spanned;

/// A named obstacle made of convex parts, in the robot base frame.
#[derive(Clone, Debug)]
pub struct Obstacle {
    /// Name.
    pub name: String,
    /// Convex parts.
    pub parts: Vec<Part>,
}

/// A grasp target, in the robot base frame.
#[derive(Clone, Debug)]
pub struct GraspTarget {
    /// Name.
    pub name: String,
    /// TCP pose at the grasp (z = approach axis).
    pub pose: Se3,
    /// Whether turning by π about the approach axis grasps equally well.
    pub symmetric: bool,
    /// The object's parts (may be empty).
    pub object: Vec<Part>,
    /// The object's mass (kg), where it is simulated as a body.
    pub object_mass: f64,
    /// Its friction coefficient.
    pub object_friction: f64,
}

/// An object's mass when the scene does not give one (kg): a filled mug.
pub const DEFAULT_OBJECT_MASS: f64 = 0.3;
/// An object's friction coefficient when the scene does not give one (plastic on rubber).
pub const DEFAULT_OBJECT_FRICTION: f64 = 0.8;

/// Random IK restarts after the home posture when checking a target.
pub const REACH_RESTARTS: usize = 30;

impl GraspTarget {
    /// The grasp poses that count: the pose and, for a symmetric grasp, the pose turned by π
    /// about the approach axis.
    pub fn grasp_poses(&self) -> impl Iterator<Item = Se3> + '_ {
        let flipped = self.pose.compose(&Se3::from_xyz_rpy(
            [0.0; 3],
            [0.0, 0.0, std::f64::consts::PI],
        ));
        std::iter::once(self.pose).chain(self.symmetric.then_some(flipped))
    }
}

/// The obstacle a point is inside, and how deep (m); `None` if it is in free space.
pub(crate) fn obstacle_around<'o>(
    obstacles: &'o [Obstacle],
    point: &Vector3<f64>,
) -> Option<(&'o Obstacle, f64)> {
    obstacles.iter().find_map(|o| {
        o.parts
            .iter()
            .filter_map(|p| p.sphere_proximity(point, 0.0, 1.0))
            .find(|prox| prox.distance < 0.0)
            .map(|prox| (o, -prox.distance))
    })
}

/// Whether `target` is reachable by `solver` (from `model`'s home, then random starts), and
/// after how many IK starts.
pub fn reach_target(
    solver: &crate::reach::ReachSolver,
    target: &GraspTarget,
    model: &RobotModel,
    rng: &mut spin_model::sample::SplitMix64,
) -> Option<usize> {
    target.grasp_poses().find_map(|pose| {
        let r = solver.reach(&pose, &model.home, REACH_RESTARTS, rng, &model.robot);
        r.q.map(|_| r.attempts)
    })
}

/// What a controller may know of a scene: the robot, its start, the obstacles and the
/// candidate grasp targets, all in the robot base frame — everything but which target the
/// operator wants. The controller and the motion policy take a `World`; the evaluation-only
/// [`Scene::true_target`] stays out of their reach by type.
#[derive(Clone, Debug)]
pub struct World {
    /// Name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The scene file.
    pub file: PathBuf,
    /// The robot.
    pub robot: RobotModel,
    /// Pose of the robot base in the world.
    pub base: Se3,
    /// Start configuration.
    pub start: Vec<f64>,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Grasp targets.
    pub targets: Vec<GraspTarget>,
    /// The operator's view frame's rotation in the base frame (the scene's `[view]`), for
    /// device mappings in the `view` frame; `None` without one.
    pub view: Option<nalgebra::Matrix3<f64>>,
}

/// A validated scene: its [`World`] (which it dereferences to) and the target the operator
/// wants, known to the synthetic operators and the evaluation, never to the controller.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Robot, start, obstacles and targets.
    pub world: World,
    /// The target the operator wants (evaluation only).
    pub true_target: Option<usize>,
}

impl std::ops::Deref for Scene {
    type Target = World;

    fn deref(&self) -> &World {
        &self.world
    }
}

impl std::ops::DerefMut for Scene {
    fn deref_mut(&mut self) -> &mut World {
        &mut self.world
    }
}

impl Scene {
    /// The scene with the operator wanting target `name` instead (a study's trial, a
    /// teleoperation session's `--target`); an unknown name is an error listing the targets.
    pub fn with_true_target(mut self, name: &str) -> Result<Scene, String> {
        let index = self
            .targets
            .iter()
            .position(|t| t.name == name)
            .ok_or_else(|| {
                let names: Vec<&str> = self.targets.iter().map(|t| t.name.as_str()).collect();
                format!(
                    "scene '{}' has no target '{name}' (its targets: {})",
                    self.name,
                    names.join(", ")
                )
            })?;
        self.true_target = Some(index);
        Ok(self)
    }

    /// Reads and validates a scene file. Errors name the file, line and column.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let text = read(path)?;
        let spec: file::SceneFile =
            toml::from_str(&text).map_err(|e| from_toml(path, &text, &e))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let ctx = Ctx {
            path,
            text: &text,
            dir,
        };
        let base = Se3::from_xyz_rpy(v3(&spec.base.xyz), v3(&spec.base.rpy));
        let to_base = base.inverse();
        let robot = load_robot(&ctx, &spec.robot, &to_base)?;
        let start = finite_vec(spec.start.get_ref());
        check_configuration(&robot.robot, &start)
            .map_err(|m| ctx.err(spec.start.span().start, format!("start: {m}")))?;
        let (obstacles, targets) = read_obstacles_and_targets(&ctx, &spec, &to_base)?;
        let true_target = find_true_target(&ctx, &spec.true_target, &targets)?;
        check_targets(&ctx, &spec, &robot, &obstacles, &targets)?;
        let start_at = spec.start.span().start;
        let scene = Scene {
            world: World {
                name: spec.name,
                description: spec.description,
                file: path.to_path_buf(),
                robot,
                base,
                start,
                obstacles,
                targets,
                view: spec
                    .view
                    .map(|v| to_base.rot * Se3::from_xyz_rpy([0.0; 3], v3(&v.rpy)).rot),
            },
            true_target,
        };
        check_start_free(&ctx, start_at, &scene)?;
        Ok(scene)
    }
}

/// The scene's robot file (relative to the scene), its gravity turned into the base frame
/// (`to_base` is the inverse of the base pose): `g = R_to_base (0, 0, −9.81)`.
fn load_robot(ctx: &Ctx, robot: &Spanned<String>, to_base: &Se3) -> Result<RobotModel, SceneError> {
    let robot_path = ctx.dir.join(robot.get_ref());
    let mut model = RobotModel::load(&robot_path)
        .map_err(|e| ctx.err(robot.span().start, format!("robot: {e}")))?;
    model.robot.gravity = to_base.rot * Vector3::new(0.0, 0.0, -9.81);
    Ok(model)
}

/// The `[[obstacle]]`s in the base frame, each named, no name twice.
fn read_obstacles(
    ctx: &Ctx,
    obstacles: &[Spanned<ShapeSpec>],
    to_base: &Se3,
) -> Result<Vec<Obstacle>, SceneError> {
    let mut names = std::collections::HashSet::new();
    let mut out = Vec::new();
    for o in obstacles {
        let at = o.span().start;
        let name = o
            .get_ref()
            .name()
            .ok_or_else(|| ctx.err(at, "every obstacle needs a name"))?;
        if !names.insert(name.to_string()) {
            return Err(ctx.err(at, format!("a second obstacle is named '{name}'")));
        }
        out.push(Obstacle {
            name: name.to_string(),
            parts: ctx.parts(o.get_ref(), to_base, at, true)?,
        });
    }
    Ok(out)
}

/// The `[[target]]`s in the base frame, no name twice.
fn read_targets(
    ctx: &Ctx,
    targets: &[Spanned<file::Target>],
    to_base: &Se3,
) -> Result<Vec<GraspTarget>, SceneError> {
    let mut out = Vec::new();
    let mut target_names = std::collections::HashSet::new();
    for t in targets {
        let at = t.span().start;
        let spec_t = t.get_ref();
        if !target_names.insert(spec_t.name.clone()) {
            return Err(ctx.err(at, format!("a second target is named '{}'", spec_t.name)));
        }
        out.push(read_target(ctx, at, spec_t, to_base)?);
    }
    Ok(out)
}

/// One target (at byte `at`): its pose `to_base · T(xyz, rpy)`, its object (one unnamed
/// primitive posed relative to the target), its object's mass and friction (> 0, defaults
/// [`DEFAULT_OBJECT_MASS`] and [`DEFAULT_OBJECT_FRICTION`]).
fn read_target(
    ctx: &Ctx,
    at: usize,
    spec_t: &file::Target,
    to_base: &Se3,
) -> Result<GraspTarget, SceneError> {
    let pose = to_base.compose(&Se3::from_xyz_rpy(v3(&spec_t.xyz), v3(&spec_t.rpy)));
    let object = match &spec_t.object {
        Some(ShapeSpec::Halfspace { .. } | ShapeSpec::Compound { .. }) => {
            return Err(ctx.err(at, format!("target '{}': its object is one primitive (box, sphere, capsule, cylinder or mesh)", spec_t.name)));
        }
        Some(o) if o.name().is_some() => {
            return Err(ctx.err(at, "a target's object takes its name from the target"))
        }
        Some(o) => ctx.parts(o, &pose, at, false)?,
        None => Vec::new(),
    };
    let positive = |v: &Option<Finite>, default: f64, what: &str| match v {
        None => Ok(default),
        Some(Finite(x)) if *x > 0.0 => Ok(*x),
        Some(Finite(x)) => Err(ctx.err(
            at,
            format!("target '{}': {what} = {x} must be > 0", spec_t.name),
        )),
    };
    Ok(GraspTarget {
        name: spec_t.name.clone(),
        pose,
        symmetric: spec_t.symmetric,
        object,
        object_mass: positive(&spec_t.object_mass, DEFAULT_OBJECT_MASS, "object_mass")?,
        object_friction: positive(
            &spec_t.object_friction,
            DEFAULT_OBJECT_FRICTION,
            "object_friction",
        )?,
    })
}

/// The index of `true_target` among the targets, which must name one of them.
fn find_true_target(
    ctx: &Ctx,
    true_target: &Option<Spanned<String>>,
    targets: &[GraspTarget],
) -> Result<Option<usize>, SceneError> {
    let Some(name) = true_target else {
        return Ok(None);
    };
    let index = targets
        .iter()
        .position(|t| &t.name == name.get_ref())
        .ok_or_else(|| {
            ctx.err(
                name.span().start,
                format!(
                    "true_target '{}' is not one of the targets ({})",
                    name.get_ref(),
                    targets
                        .iter()
                        .map(|t| t.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })?;
    Ok(Some(index))
}

/// The first of `targets` that `robot` cannot reach: [`reach_target`] from the home posture
/// and [`REACH_RESTARTS`] random starts, drawn from one generator seeded 1, target after
/// target (what a scene file's load checks, and `scene init` before it writes one).
pub fn first_unreachable(robot: &RobotModel, targets: &[GraspTarget]) -> Option<usize> {
    let reach = crate::reach::ReachSolver::new(&robot.robot, robot.tcp);
    let mut rng = spin_model::sample::SplitMix64::new(1);
    targets
        .iter()
        .position(|t| reach_target(&reach, t, robot, &mut rng).is_none())
}

/// Every target has its grasp point outside the obstacles (IK ignores them) and is
/// reachable ([`first_unreachable`]); the error is the first target's, in the file's order.
fn check_targets(
    ctx: &Ctx,
    spec: &file::SceneFile,
    robot: &RobotModel,
    obstacles: &[Obstacle],
    targets: &[GraspTarget],
) -> Result<(), SceneError> {
    // IK ignores obstacles: a grasp point inside one was reported reachable.
    let inside = targets
        .iter()
        .enumerate()
        .find_map(|(i, t)| obstacle_around(obstacles, &t.pose.trans).map(|hit| (i, hit)));
    let unreachable = first_unreachable(robot, targets);
    match (inside, unreachable) {
        (Some((i, (o, depth))), u) if u.is_none_or(|u| i <= u) => Err(ctx.err(
            spec.targets[i].span().start,
            format!(
                "target '{}' has its grasp point inside obstacle '{}' ({:.1} mm deep)",
                targets[i].name,
                o.name,
                depth * 1e3
            ),
        )),
        (_, Some(i)) => Err(ctx.err(
            spec.targets[i].span().start,
            format!(
                "target '{}' is not reachable: inverse kinematics failed from the home posture and {REACH_RESTARTS} random starts (is it outside the workspace?)",
                targets[i].name
            ),
        )),
        _ => Ok(()),
    }
}

/// The start configuration does not penetrate anything ([`World::nearest_contact`] at it is
/// not below 0); the error points at `start` (byte `start_at`).
fn check_start_free(ctx: &Ctx, start_at: usize, scene: &Scene) -> Result<(), SceneError> {
    if let Some(c) = scene
        .nearest_contact(&scene.start)
        .filter(|c| c.distance < 0.0)
    {
        return Err(ctx.err(
            start_at,
            format!(
                "{START_IN_COLLISION}: {} penetrates {} by {:.1} mm",
                c.link_name,
                c.obstacle_name,
                -c.distance * 1e3
            ),
        ));
    }
    Ok(())
}

impl World {
    /// All obstacle parts the arm must avoid, as (obstacle name, part), targets' objects
    /// included (named `target:<name>`).
    pub fn all_parts(&self) -> impl Iterator<Item = (String, &Part)> {
        named_parts(&self.obstacles, &self.targets)
    }

    /// The TCP pose at `q` (base frame). Allocates: for setup, not for control steps.
    pub fn tool_pose(&self, q: &[f64]) -> Se3 {
        let robot = &self.robot.robot;
        let mut data = RobotData::new(robot);
        forward_kinematics(robot, &mut data, q);
        link_pose(robot, &data, self.robot.tcp)
    }

    /// The TCP pose at the start configuration (base frame).
    pub fn start_tool_pose(&self) -> Se3 {
        self.tool_pose(&self.start)
    }

    /// The closest link-sphere ↔ obstacle pair at `q` (obstacles and target objects; self
    /// collision pairs too), or `None` when the scene has nothing to collide with.
    pub fn nearest_contact(&self, q: &[f64]) -> Option<Contact> {
        nearest_contact(&self.robot, self.all_parts(), q)
    }
}

/// The nearest pair at `q` between `model`'s spheres and `parts` (named) or its self-collision
/// pairs: [`World::nearest_contact`] over any parts.
pub(crate) fn nearest_contact<'a>(
    model: &RobotModel,
    parts: impl Iterator<Item = (String, &'a Part)>,
    q: &[f64],
) -> Option<Contact> {
    let robot = &model.robot;
    let mut data = RobotData::new(robot);
    forward_kinematics(robot, &mut data, q);
    let centres = sphere_centres(robot, &data, &model.spheres);
    let mut best: Option<Contact> = None;
    let mut consider = |distance: f64, link: usize, other: String| {
        if best.as_ref().is_none_or(|b| distance < b.distance) {
            best = Some(Contact {
                distance,
                link_name: robot.links()[link].name.clone(),
                obstacle_name: other,
            });
        }
    };
    for (name, part) in parts {
        // Spheres on links fixed to the base never move: the base may stand on the table.
        for (s, c) in model
            .spheres
            .iter()
            .zip(&centres)
            .filter(|(s, _)| robot.links()[s.link].joint.is_some())
        {
            if let Some(p) = part.sphere_proximity(c, s.radius, f64::INFINITY) {
                consider(p.distance, s.link, name.clone());
            }
        }
    }
    for &(i, j) in &model.self_pairs {
        let (a, b) = (&model.spheres[i], &model.spheres[j]);
        let d = (centres[i] - centres[j]).norm() - a.radius - b.radius;
        consider(
            d,
            a.link,
            format!("link '{}' (self)", robot.links()[b.link].name),
        );
    }
    best
}

/// The obstacles' parts, as (obstacle name, part), then the targets' objects (named
/// `target:<name>`): [`World::all_parts`].
pub(crate) fn named_parts<'a>(
    obstacles: &'a [Obstacle],
    targets: &'a [GraspTarget],
) -> impl Iterator<Item = (String, &'a Part)> {
    obstacles
        .iter()
        .flat_map(|o| o.parts.iter().map(move |p| (o.name.clone(), p)))
        .chain(targets.iter().flat_map(|t| {
            t.object
                .iter()
                .map(move |p| (format!("target:{}", t.name), p))
        }))
}

/// The obstacles and targets of the scene file `text` (to be at `path`), in the base frame,
/// read as [`Scene::load`] reads them but without loading its robot: for `scene init`, which
/// places the start clear of them once the rest of the scene is drafted.
pub(crate) fn obstacles_and_targets(
    path: &Path,
    text: &str,
) -> Result<(Vec<Obstacle>, Vec<GraspTarget>), SceneError> {
    let spec: file::SceneFile = toml::from_str(text).map_err(|e| from_toml(path, text, &e))?;
    let ctx = Ctx {
        path,
        text,
        dir: path.parent().unwrap_or(Path::new(".")),
    };
    let to_base = Se3::from_xyz_rpy(v3(&spec.base.xyz), v3(&spec.base.rpy)).inverse();
    read_obstacles_and_targets(&ctx, &spec, &to_base)
}

/// The scene's obstacles and targets in the base frame (`to_base`: the base pose's inverse).
fn read_obstacles_and_targets(
    ctx: &Ctx,
    spec: &file::SceneFile,
    to_base: &Se3,
) -> Result<(Vec<Obstacle>, Vec<GraspTarget>), SceneError> {
    Ok((
        read_obstacles(ctx, &spec.obstacles, to_base)?,
        read_targets(ctx, &spec.targets, to_base)?,
    ))
}

/// How the error of a scene whose start configuration is in collision begins.
const START_IN_COLLISION: &str = "start configuration is in collision";

/// The nearest pair found by [`World::nearest_contact`].
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    /// Signed sphere distance (m).
    pub distance: f64,
    /// The robot link.
    pub link_name: String,
    /// The obstacle (or `target:<name>`, or a link for self-collision).
    pub obstacle_name: String,
}
