//! Loading and validating robot files and scene files.

use crate::error::{from_toml, SceneError};
use crate::file::{self, v3, Finite, Shape as ShapeSpec};
use crate::geometry::{Part, Shape};
use crate::spheres::{self, LinkSphere};
use nalgebra::Vector3;
use parry3d_f64::math::Vector;
use parry3d_f64::shape::{Ball, ConvexPolyhedron, Cuboid, Cylinder, HalfSpace};
use spin_model::spatial::Se3;
use spin_model::{forward_kinematics, link_pose, Robot, RobotData};
use std::path::{Path, PathBuf};
use toml::Spanned;

/// A robot with what SPIN needs beyond its URDF: tool link, home posture, collision spheres,
/// gripper links and self-collision pairs.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// The kinematic and dynamic model.
    pub robot: Robot,
    /// The URDF it came from.
    pub urdf: PathBuf,
    /// Tool link index.
    pub tcp: usize,
    /// Nominal posture (c-space target).
    pub home: Vec<f64>,
    /// Collision spheres on the links.
    pub spheres: Vec<LinkSphere>,
    /// Per link: is it part of the gripper?
    pub gripper: Vec<bool>,
    /// The hand's finger joints and how they grasp, if the robot file names them.
    pub hand: Option<Hand>,
    /// Sphere index pairs checked for self-collision.
    pub self_pairs: Vec<(usize, usize)>,
    /// Things worth knowing that did not stop the load (missing meshes, auto-allowed pairs).
    pub warnings: Vec<String>,
}

/// A parallel hand: finger joints that the grasp command moves between `open` (their home
/// values) and `closed`, at `speed`, gripping with at most `force` — the model of a hand's own
/// servo (a Franka Hand grasps at a speed and a force).
#[derive(Clone, Debug, PartialEq)]
pub struct Hand {
    /// Joint indices of the fingers.
    pub joints: Vec<usize>,
    /// Their values with the hand open (from `home`).
    pub open: Vec<f64>,
    /// Their values with the hand closed.
    pub closed: Vec<f64>,
    /// Closing speed of each finger joint (m/s or rad/s).
    pub speed: f64,
    /// Largest force (or torque) of each finger joint's servo (N or N·m).
    pub force: f64,
}

impl Hand {
    /// Reads a robot file's `[hand]`: known movable joints, `closed` within the limits, both
    /// `open` and `closed` keeping every listed mimic relation (a follower listed with its
    /// leader), speed and force > 0.
    fn from_file(
        robot: &Robot,
        home: &[f64],
        spec: &file::HandFile,
    ) -> Result<Hand, (Option<usize>, String)> {
        let mut joints = Vec::new();
        for name in &spec.joints {
            let j = robot
                .joints()
                .iter()
                .position(|j| &j.name == name.get_ref())
                .ok_or_else(|| {
                    (
                        Some(name.span().start),
                        format!("hand: unknown movable joint '{}'", name.get_ref()),
                    )
                })?;
            joints.push(j);
        }
        let at_closed = Some(spec.closed.span().start);
        let closed = finite_vec(spec.closed.get_ref());
        if closed.len() != joints.len() {
            return Err((
                at_closed,
                format!(
                    "hand: {} closed values for {} joints",
                    closed.len(),
                    joints.len()
                ),
            ));
        }
        let open: Vec<f64> = joints.iter().map(|&j| home[j]).collect();
        for (k, &j) in joints.iter().enumerate() {
            let joint = &robot.joints()[j];
            if closed[k] < joint.limits.lower || closed[k] > joint.limits.upper {
                return Err((
                    at_closed,
                    format!(
                        "hand: closed '{}' = {} is outside its limits [{}, {}]",
                        joint.name, closed[k], joint.limits.lower, joint.limits.upper
                    ),
                ));
            }
            if let Some(m) = joint.mimic {
                let leader = joints.iter().position(|&l| l == m.leader).ok_or_else(|| {
                    (
                        None,
                        format!(
                            "hand: '{}' mimics '{}', which the hand must list too",
                            joint.name,
                            robot.joints()[m.leader].name
                        ),
                    )
                })?;
                for (what, v) in [("open", &open), ("closed", &closed)] {
                    if (v[k] - (m.multiplier * v[leader] + m.offset)).abs() > 1e-9 {
                        return Err((
                            at_closed,
                            format!(
                                "hand: {what} '{}' = {} breaks its mimic of '{}' ({} × {} + {})",
                                joint.name,
                                v[k],
                                robot.joints()[m.leader].name,
                                m.multiplier,
                                v[leader],
                                m.offset
                            ),
                        ));
                    }
                }
            }
        }
        if let Some(k) = (0..joints.len()).find(|&k| closed[k] == open[k]) {
            return Err((
                at_closed,
                format!(
                    "hand: closed '{}' = {} is its open (home) value: the grasp would not move it",
                    robot.joints()[joints[k]].name,
                    closed[k]
                ),
            ));
        }
        if spec.speed.0 <= 0.0 || spec.force.0 <= 0.0 {
            return Err((None, "hand: speed and force must be > 0".into()));
        }
        Ok(Hand {
            joints,
            open,
            closed,
            speed: spec.speed.0,
            force: spec.force.0,
        })
    }
}

fn read(path: &Path) -> Result<String, SceneError> {
    use spin_model::files::{read_text, TEXT_LIMIT};
    read_text(path, TEXT_LIMIT, "scene or robot file")
        .map_err(|e| SceneError::at(path, "", None, format!("cannot read the file: {e}")))
}

fn finite_vec(v: &[Finite]) -> Vec<f64> {
    v.iter().map(|x| x.0).collect()
}

impl RobotModel {
    /// Loads a robot file (`.toml`, see [`file::RobotFile`]) or a bare `.urdf` (then the tool is
    /// the first link named `*tcp` or the last link, home is the middle of the limits, no
    /// gripper links).
    pub fn load(path: &Path) -> Result<RobotModel, SceneError> {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
        {
            return Self::from_urdf(path);
        }
        let text = read(path)?;
        let spec: file::RobotFile =
            toml::from_str(&text).map_err(|e| from_toml(path, &text, &e))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let urdf = dir.join(spec.urdf.get_ref());
        let robot = Robot::from_urdf_file(&urdf).map_err(|e| {
            SceneError::at(path, &text, Some(spec.urdf.span().start), e.to_string())
        })?;
        let at = |s: &Spanned<String>| Some(s.span().start);
        let link = |s: &Spanned<String>| {
            robot.link_index(s.get_ref()).ok_or_else(|| {
                SceneError::at(
                    path,
                    &text,
                    at(s),
                    format!("unknown link '{}' in {}", s.get_ref(), urdf.display()),
                )
            })
        };
        let tcp = link(&spec.tcp)?;
        let home = match &spec.home {
            Some(h) => {
                let q = finite_vec(h.get_ref());
                check_configuration(&robot, &q).map_err(|m| {
                    SceneError::at(path, &text, Some(h.span().start), format!("home: {m}"))
                })?;
                q
            }
            None => robot.middle_configuration(),
        };
        let mut gripper = vec![false; robot.links().len()];
        for g in &spec.gripper_links {
            gripper[link(g)?] = true;
        }
        let hand =
            match &spec.hand {
                Some(h) => Some(Hand::from_file(&robot, &home, h.get_ref()).map_err(
                    |(at, why)| SceneError::at(path, &text, at.or(Some(h.span().start)), why),
                )?),
                None => None,
            };
        let mut allowed = Vec::new();
        for pair in &spec.allowed_self_collisions {
            let [a, b] = pair.get_ref();
            let ia = robot.link_index(a);
            let ib = robot.link_index(b);
            match (ia, ib) {
                (Some(x), Some(y)) => allowed.push((x.min(y), x.max(y))),
                _ => {
                    return Err(SceneError::at(
                        path,
                        &text,
                        Some(pair.span().start),
                        format!("unknown link in pair ['{a}', '{b}']"),
                    ))
                }
            }
        }
        let mut warnings = Vec::new();
        let mut spheres = spheres::generate(
            &robot,
            urdf.parent().unwrap_or(Path::new(".")),
            &mut warnings,
        );
        for ls in &spec.link_spheres {
            let l = robot.link_index(&ls.get_ref().link).ok_or_else(|| {
                SceneError::at(
                    path,
                    &text,
                    Some(ls.span().start),
                    format!("unknown link '{}'", ls.get_ref().link),
                )
            })?;
            spheres.retain(|s| s.link != l);
            for s in &ls.get_ref().spheres {
                if s[3].0 <= 0.0 {
                    return Err(SceneError::at(
                        path,
                        &text,
                        Some(ls.span().start),
                        "sphere radius must be > 0",
                    ));
                }
                spheres.push(LinkSphere {
                    link: l,
                    center: Vector3::new(s[0].0, s[1].0, s[2].0),
                    radius: s[3].0,
                });
            }
        }
        spheres.sort_by_key(|s| s.link);
        let mut model =
            Self::assemble(robot, urdf, tcp, home, spheres, gripper, &allowed, warnings);
        model.hand = hand;
        Ok(model)
    }

    /// A robot from a URDF alone, with the defaults described at [`RobotModel::load`].
    pub fn from_urdf(path: &Path) -> Result<RobotModel, SceneError> {
        let robot = Robot::from_urdf_file(path)
            .map_err(|e| SceneError::at(path, "", None, e.to_string()))?;
        let tcp = robot
            .links()
            .iter()
            .position(|l| l.name.ends_with("tcp"))
            .unwrap_or(robot.links().len() - 1);
        let home = robot.middle_configuration();
        let mut warnings = Vec::new();
        let spheres = spheres::generate(
            &robot,
            path.parent().unwrap_or(Path::new(".")),
            &mut warnings,
        );
        let gripper = vec![false; robot.links().len()];
        Ok(Self::assemble(
            robot,
            path.to_path_buf(),
            tcp,
            home,
            spheres,
            gripper,
            &[],
            warnings,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        robot: Robot,
        urdf: PathBuf,
        tcp: usize,
        home: Vec<f64>,
        spheres: Vec<LinkSphere>,
        gripper: Vec<bool>,
        allowed: &[(usize, usize)],
        mut warnings: Vec<String>,
    ) -> RobotModel {
        // Self-collision candidates: spheres on links that are not rigidly joined, not parent
        // and child, and not listed as allowed; pairs already overlapping at home are taken
        // as allowed too (MoveIt's "default" rule), and said so; then the "never" rule below.
        let mut data = RobotData::new(&robot);
        forward_kinematics(&robot, &mut data, &home);
        let world: Vec<Vector3<f64>> = spheres
            .iter()
            .map(|s| link_pose(&robot, &data, s.link).transform_point(&s.center))
            .collect();
        let links = robot.links();
        let adjacent = |a: usize, b: usize| {
            links[a].joint == links[b].joint
                || links[a].parent.as_ref().is_some_and(|(p, _)| *p == b)
                || links[b].parent.as_ref().is_some_and(|(p, _)| *p == a)
        };
        let mut pairs = Vec::new();
        let mut overlapping = std::collections::BTreeSet::new();
        for i in 0..spheres.len() {
            for j in i + 1..spheres.len() {
                let (a, b) = (spheres[i].link, spheres[j].link);
                if a == b || adjacent(a, b) || allowed.contains(&(a.min(b), a.max(b))) {
                    continue;
                }
                if (world[i] - world[j]).norm() < spheres[i].radius + spheres[j].radius {
                    overlapping.insert((a.min(b), a.max(b)));
                    continue;
                }
                pairs.push((i, j));
            }
        }
        pairs.retain(|&(i, j)| {
            let (a, b) = (spheres[i].link, spheres[j].link);
            !overlapping.contains(&(a.min(b), a.max(b)))
        });
        // MoveIt Setup Assistant's "never in collision" rule, made conservative: a link pair
        // is dropped only if none of its sphere pairs came within NEVER_MARGIN of touching in
        // any of NEVER_SAMPLES random configurations (seeded: the model is reproducible).
        let mut reachable = std::collections::BTreeSet::new();
        let mut rng = spin_model::sample::SplitMix64::new(0x5e1f);
        let mut centres = vec![Vector3::zeros(); spheres.len()];
        for _ in 0..NEVER_SAMPLES {
            let q = spin_model::sample::random_configuration(&robot, &mut rng);
            forward_kinematics(&robot, &mut data, &q);
            for (c, s) in centres.iter_mut().zip(&spheres) {
                *c = link_pose(&robot, &data, s.link).transform_point(&s.center);
            }
            for &(i, j) in &pairs {
                let (a, b) = (spheres[i].link, spheres[j].link);
                if (centres[i] - centres[j]).norm() - spheres[i].radius - spheres[j].radius
                    < NEVER_MARGIN
                {
                    reachable.insert((a.min(b), a.max(b)));
                }
            }
        }
        pairs.retain(|&(i, j)| {
            let (a, b) = (spheres[i].link, spheres[j].link);
            reachable.contains(&(a.min(b), a.max(b)))
        });
        // One warning per pair while they can be read; beyond that, one that counts them (a
        // long chain of touching links has thousands).
        const LISTED: usize = 16;
        let names =
            |&(a, b): &(usize, usize)| format!("'{}' and '{}'", links[a].name, links[b].name);
        if overlapping.len() <= LISTED {
            for pair in &overlapping {
                warnings.push(format!("self-collision between {} not checked: their spheres overlap at the home configuration", names(pair)));
            }
        } else {
            let first: Vec<String> = overlapping.iter().take(LISTED).map(names).collect();
            warnings.push(format!(
                "self-collision not checked between {} link pairs whose spheres overlap at the home configuration; the first {LISTED}: {}",
                overlapping.len(),
                first.join(", ")
            ));
        }
        RobotModel {
            robot,
            urdf,
            tcp,
            home,
            spheres,
            gripper,
            hand: None,
            self_pairs: pairs,
            warnings,
        }
    }
}

/// Random configurations behind the "never in collision" rule.
const NEVER_SAMPLES: usize = 2000;
/// How close (m) a link pair must come in some sample to be kept for self-collision.
const NEVER_MARGIN: f64 = 0.03;

/// Length and joint limits of a configuration.
pub fn check_configuration(robot: &Robot, q: &[f64]) -> Result<(), String> {
    if q.len() != robot.dof() {
        return Err(format!(
            "{} values for a robot with {} degrees of freedom ({})",
            q.len(),
            robot.dof(),
            robot
                .joints()
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    for (j, v) in robot.joints().iter().zip(q) {
        if *v < j.limits.lower || *v > j.limits.upper {
            return Err(format!(
                "joint '{}' = {v} is outside its limits [{}, {}]",
                j.name, j.limits.lower, j.limits.upper
            ));
        }
    }
    Ok(())
}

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

struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
    dir: &'a Path,
}

impl Ctx<'_> {
    fn err(&self, offset: usize, message: impl Into<String>) -> SceneError {
        SceneError::at(self.path, self.text, Some(offset), message)
    }

    /// The convex parts of a shape placed at `parent` (base frame).
    fn parts(
        &self,
        spec: &ShapeSpec,
        parent: &Se3,
        offset: usize,
        top_level: bool,
    ) -> Result<Vec<Part>, SceneError> {
        let pose = |xyz: &file::Vec3, rpy: &file::Vec3| {
            parent.compose(&Se3::from_xyz_rpy(v3(xyz), v3(rpy)))
        };
        Ok(match spec {
            ShapeSpec::Box { size, xyz, rpy, .. } => {
                vec![Part::new(
                    pose(xyz, rpy),
                    Shape::Cuboid(Cuboid::new(Vector::new(
                        size[0].0 / 2.0,
                        size[1].0 / 2.0,
                        size[2].0 / 2.0,
                    ))),
                )]
            }
            ShapeSpec::Sphere { radius, xyz, .. } => vec![Part::new(
                pose(xyz, &[Finite(0.0); 3]),
                Shape::Ball(Ball::new(radius.0)),
            )],
            ShapeSpec::Capsule {
                radius,
                length,
                xyz,
                rpy,
                ..
            } => {
                vec![Part::new(
                    pose(xyz, rpy),
                    Shape::Capsule {
                        half_length: length.0 / 2.0,
                        radius: radius.0,
                    },
                )]
            }
            ShapeSpec::Cylinder {
                radius,
                length,
                xyz,
                rpy,
                ..
            } => {
                vec![Part::new(
                    pose(xyz, rpy),
                    Shape::Cylinder(Cylinder::new(length.0 / 2.0, radius.0)),
                )]
            }
            ShapeSpec::Mesh {
                file,
                scale,
                xyz,
                rpy,
                ..
            } => {
                let path = self.dir.join(file);
                let bytes =
                    spin_model::files::read_bounded(&path, spin_model::files::MESH_LIMIT, "mesh")
                        .map_err(|e| self.err(offset, format!("mesh '{}': {e}", path.display())))?;
                let pts = crate::mesh::vertices(&bytes, &path)
                    .map_err(|e| self.err(offset, format!("mesh '{}': {e}", path.display())))?;
                let s = v3(scale);
                let pts: Vec<Vector> = pts
                    .iter()
                    .map(|p| Vector::new(p.x * s[0], p.y * s[1], p.z * s[2]))
                    .collect();
                let hull = ConvexPolyhedron::from_convex_hull(&pts).ok_or_else(|| {
                    self.err(
                        offset,
                        format!(
                            "mesh '{}': its vertices span no volume (no convex hull)",
                            path.display()
                        ),
                    )
                })?;
                vec![Part::new(pose(xyz, rpy), Shape::Convex(Box::new(hull)))]
            }
            ShapeSpec::Halfspace { normal, point, .. } => {
                if !top_level {
                    return Err(self.err(offset, "a half-space can only be an obstacle of its own"));
                }
                let n = Vector3::from(v3(normal));
                if n.norm() < 1e-12 {
                    return Err(self.err(offset, "half-space normal is zero"));
                }
                let n = parent.rot * n.normalize();
                let p = parent.transform_point(&Vector3::from(v3(point)));
                vec![Part::new(
                    Se3::new(nalgebra::Matrix3::identity(), p),
                    Shape::HalfSpace(HalfSpace::new(Vector::new(n.x, n.y, n.z))),
                )]
            }
            ShapeSpec::Compound {
                parts, xyz, rpy, ..
            } => {
                if !top_level {
                    return Err(self.err(
                        offset,
                        "compounds do not nest: list the primitives in one compound",
                    ));
                }
                if parts.is_empty() {
                    return Err(self.err(offset, "a compound needs at least one part"));
                }
                let frame = pose(xyz, rpy);
                let mut out = Vec::new();
                for p in parts {
                    if p.name().is_some() {
                        return Err(
                            self.err(offset, "parts of a compound have no names of their own")
                        );
                    }
                    out.extend(self.parts(p, &frame, offset, false)?);
                }
                out
            }
        })
    }
}

impl Scene {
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
        let robot_path = dir.join(spec.robot.get_ref());
        let mut robot = RobotModel::load(&robot_path)
            .map_err(|e| ctx.err(spec.robot.span().start, format!("robot: {e}")))?;
        let base = Se3::from_xyz_rpy(v3(&spec.base.xyz), v3(&spec.base.rpy));
        let to_base = base.inverse();
        robot.robot.gravity = to_base.rot * Vector3::new(0.0, 0.0, -9.81);

        let start = finite_vec(spec.start.get_ref());
        check_configuration(&robot.robot, &start)
            .map_err(|m| ctx.err(spec.start.span().start, format!("start: {m}")))?;

        let mut names = std::collections::HashSet::new();
        let mut obstacles = Vec::new();
        for o in &spec.obstacles {
            let at = o.span().start;
            let name = o
                .get_ref()
                .name()
                .ok_or_else(|| ctx.err(at, "every obstacle needs a name"))?;
            if !names.insert(name.to_string()) {
                return Err(ctx.err(at, format!("a second obstacle is named '{name}'")));
            }
            obstacles.push(Obstacle {
                name: name.to_string(),
                parts: ctx.parts(o.get_ref(), &to_base, at, true)?,
            });
        }
        let mut targets = Vec::new();
        let mut target_names = std::collections::HashSet::new();
        for t in &spec.targets {
            let at = t.span().start;
            let spec_t = t.get_ref();
            if !target_names.insert(spec_t.name.clone()) {
                return Err(ctx.err(at, format!("a second target is named '{}'", spec_t.name)));
            }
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
            targets.push(GraspTarget {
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
            });
        }
        let true_target = match &spec.true_target {
            Some(name) => Some(
                targets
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
                    })?,
            ),
            None => None,
        };
        let reach = crate::reach::ReachSolver::new(
            &robot.urdf,
            &robot.robot.links()[robot.tcp].name,
            robot
                .robot
                .joints()
                .iter()
                .map(|j| j.name.clone())
                .collect(),
        )
        .map_err(|e| ctx.err(spec.robot.span().start, format!("robot: {e}")))?;
        let mut rng = spin_model::sample::SplitMix64::new(1);
        for (t, spec_t) in targets.iter().zip(&spec.targets) {
            // IK ignores obstacles: a grasp point inside one was reported reachable.
            if let Some((o, depth)) = obstacle_around(&obstacles, &t.pose.trans) {
                return Err(ctx.err(
                    spec_t.span().start,
                    format!(
                        "target '{}' has its grasp point inside obstacle '{}' ({:.1} mm deep)",
                        t.name,
                        o.name,
                        depth * 1e3
                    ),
                ));
            }
            if reach_target(&reach, t, &robot, &mut rng).is_none() {
                return Err(ctx.err(
                    spec_t.span().start,
                    format!(
                        "target '{}' is not reachable: inverse kinematics failed from the home posture and {REACH_RESTARTS} random starts (is it outside the workspace?)",
                        t.name
                    ),
                ));
            }
        }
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
            },
            true_target,
        };
        if let Some(c) = scene
            .nearest_contact(&scene.start)
            .filter(|c| c.distance < 0.0)
        {
            return Err(ctx.err(
                spec.start.span().start,
                format!(
                    "start configuration is in collision: {} penetrates {} by {:.1} mm",
                    c.link_name,
                    c.obstacle_name,
                    -c.distance * 1e3
                ),
            ));
        }
        Ok(scene)
    }

    /// A random variant of the scene (`name~k`): every obstacle but half-spaces moved by up
    /// to `shift` metres in the horizontal plane, every target (with its object and route
    /// hints) likewise, the start joints perturbed by up to `joint_noise` rad (inside their
    /// limits; the hand's fingers are left open), then the arm's posture solved (IK from the perturbed one) to bring the tool
    /// back to the start's orientation where the perturbation put it. Variants whose start
    /// collides or whose targets IK cannot reach are drawn again, up to 50 times; `None` if
    /// none was valid.
    pub fn randomized(&self, k: u64, shift: f64, joint_noise: f64) -> Option<Scene> {
        let mut rng =
            spin_model::sample::SplitMix64::new(0x5eed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let rm = &self.robot;
        let solver = crate::reach::ReachSolver::new(
            &rm.urdf,
            &rm.robot.links()[rm.tcp].name,
            rm.robot.joints().iter().map(|j| j.name.clone()).collect(),
        )
        .ok()?;
        let start_tool = self.start_tool_pose();
        for _ in 0..50 {
            let mut draw =
                || Vector3::new(rng.uniform(-shift, shift), rng.uniform(-shift, shift), 0.0);
            let mut s = self.clone();
            s.name = format!("{}~{k}", self.name);
            for o in &mut s.obstacles {
                if o.parts
                    .iter()
                    .any(|p| matches!(p.shape, Shape::HalfSpace(_)))
                {
                    continue;
                }
                let d = draw();
                o.parts = o.parts.iter().map(|p| p.translated(&d)).collect();
            }
            for t in &mut s.targets {
                let d = draw();
                t.pose.trans += d;
                t.object = t.object.iter().map(|p| p.translated(&d)).collect();
            }
            let hand = rm.hand.as_ref().map_or(&[][..], |h| &h.joints[..]);
            for (i, (q, j)) in s.start.iter_mut().zip(rm.robot.joints()).enumerate() {
                let noise = rng.uniform(-joint_noise, joint_noise);
                if !hand.contains(&i) {
                    *q = (*q + noise).clamp(j.limits.lower, j.limits.upper);
                }
            }
            // The tool turned back to the start's orientation, where the perturbed posture
            // put it: an operator in `translation` cannot turn it, and a tilted hand grasps
            // nothing.
            let upright = Se3::new(start_tool.rot, s.tool_pose(&s.start).trans);
            match solver.reach(&upright, &s.start, 0, &mut rng, &rm.robot).q {
                Some(q) => s.world.start = q,
                None => continue,
            }
            if s.nearest_contact(&s.start)
                .is_some_and(|c| c.distance <= 0.0)
            {
                continue;
            }
            if s.targets.iter().all(|t| {
                obstacle_around(&s.obstacles, &t.pose.trans).is_none()
                    && reach_target(&solver, t, rm, &mut rng).is_some()
            }) {
                return Some(s);
            }
        }
        None
    }
}

impl World {
    /// All obstacle parts the arm must avoid, as (obstacle name, part), targets' objects
    /// included (named `target:<name>`).
    pub fn all_parts(&self) -> impl Iterator<Item = (String, &Part)> {
        self.obstacles
            .iter()
            .flat_map(|o| o.parts.iter().map(move |p| (o.name.clone(), p)))
            .chain(self.targets.iter().flat_map(|t| {
                t.object
                    .iter()
                    .map(move |p| (format!("target:{}", t.name), p))
            }))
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
        let model = &self.robot;
        let robot = &model.robot;
        let mut data = RobotData::new(robot);
        forward_kinematics(robot, &mut data, q);
        let centres: Vec<Vector3<f64>> = model
            .spheres
            .iter()
            .map(|s| link_pose(robot, &data, s.link).transform_point(&s.center))
            .collect();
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
        for (name, part) in self.all_parts() {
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
}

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
