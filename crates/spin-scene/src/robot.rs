//! The robot as SPIN sees it: a URDF plus a tool link, a home posture, collision spheres on
//! the links, gripper links, the hand's finger joints and the sphere pairs checked for
//! self-collision. A robot file (`.toml`, see [`file::RobotFile`]) names them; a bare URDF
//! gets defaults. Loading reads the file's tables one step at a time, each step's errors
//! pointing at its line; the self-collision pairs are then chosen by
//! [`self_collision`](crate::self_collision).

use crate::error::{from_toml, SceneError};
use crate::file::{self, Finite, HandFile};
use crate::fit::FitOptions;
use crate::self_collision::self_collision_pairs;
use crate::source::{finite_vec, read, Ctx};
use crate::spheres::{self, LinkSphere};
use nalgebra::Vector3;
use spin_model::{link_pose, Robot, RobotData};
use std::path::{Path, PathBuf};
use toml::Spanned;

/// The smallest and largest `length_scale` a robot file may give: a 5 cm arm to a 25 m one,
/// against the Panda's 1.27 m reach (beyond, the scaled barriers are not a tested regime).
pub const MIN_LENGTH_SCALE: f64 = 0.04;
/// See [`MIN_LENGTH_SCALE`].
pub const MAX_LENGTH_SCALE: f64 = 20.0;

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
    /// The convex hulls of the links' collision meshes (what the rapier backend collides).
    pub hulls: Vec<spheres::CollisionHull>,
    /// Per link: is it part of the gripper?
    pub gripper: Vec<bool>,
    /// The hand's finger joints and how they grasp, if the robot file names them.
    pub hand: Option<Hand>,
    /// Sphere index pairs checked for self-collision.
    pub self_pairs: Vec<(usize, usize)>,
    /// Things worth knowing that did not stop the load (missing meshes, auto-allowed pairs).
    pub warnings: Vec<String>,
    /// Where its mesh names resolve.
    pub mesh_paths: spheres::MeshPaths,
    /// How its spheres were fitted to its meshes.
    pub fit: FitOptions,
    /// Whether an unreadable collision mesh was allowed (`allow_missing_collision`).
    pub allow_missing_collision: bool,
    /// The arm's size against the bundled Panda's (`length_scale`, default 1): the factor
    /// the policy scales its collision leaves by.
    pub length_scale: f64,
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

/// The link pairs the hand's finger joints both move (each by its own joint), and each such
/// link with the palm (the links rigid with the one the fingers are mounted on): jaws close
/// on each other by design (on the object, or on nothing), and a finger's servo keeps it off
/// its own palm within its limits, so neither is a self-collision — MoveIt's setup assistant
/// finds them "never" or "adjacent" for the same reason. (The Kinova JACO2's fingertips sat
/// 14 mm from its wrist's fitted spheres with the hand open, and that barrier closed them
/// onto the object before the grasp.)
fn finger_link_pairs(robot: &Robot, fingers: &[usize]) -> Vec<(usize, usize)> {
    let moved: Vec<usize> = (0..robot.links().len())
        .filter(|&l| fingers.iter().any(|&j| robot.supports(j, l)))
        .collect();
    let mounts: Vec<Option<usize>> = fingers
        .iter()
        .map(|&j| robot.joints()[j].parent)
        .filter(|p| p.is_none_or(|p| !fingers.contains(&p)))
        .collect();
    let palm: Vec<usize> = (0..robot.links().len())
        .filter(|&l| !moved.contains(&l) && mounts.contains(&robot.links()[l].joint))
        .collect();
    let mut pairs = Vec::new();
    for (k, &a) in moved.iter().enumerate() {
        pairs.extend(moved[k + 1..].iter().map(|&b| (a.min(b), a.max(b))));
        pairs.extend(palm.iter().map(|&b| (a.min(b), a.max(b))));
    }
    pairs
}

/// A problem in a robot file's `[hand]`: the byte offset it is at, if more precise than the
/// table, and what is wrong.
type HandError = (Option<usize>, String);

impl Hand {
    /// Reads a robot file's `[hand]`: known movable joints, `closed` within the limits, both
    /// `open` and `closed` keeping every listed mimic relation (a follower listed with its
    /// leader), speed and force > 0.
    fn from_file(robot: &Robot, home: &[f64], spec: &HandFile) -> Result<Hand, HandError> {
        let joints = hand_joints(robot, spec)?;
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
            check_closed_limits(robot, j, closed[k], at_closed)?;
            check_mimic(robot, &joints, k, &open, &closed, at_closed)?;
        }
        check_fingers_move(robot, &joints, &open, &closed, at_closed)?;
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

/// The joint indices of the hand's finger joints, each a known movable joint.
fn hand_joints(robot: &Robot, spec: &HandFile) -> Result<Vec<usize>, HandError> {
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
    Ok(joints)
}

/// Finger joint `j`'s closed value `closed` lies within its limits.
fn check_closed_limits(
    robot: &Robot,
    j: usize,
    closed: f64,
    at_closed: Option<usize>,
) -> Result<(), HandError> {
    let joint = &robot.joints()[j];
    if closed < joint.limits.lower || closed > joint.limits.upper {
        return Err((
            at_closed,
            format!(
                "hand: closed '{}' = {} is outside its limits [{}, {}]",
                joint.name, closed, joint.limits.lower, joint.limits.upper
            ),
        ));
    }
    Ok(())
}

/// If the `k`-th finger joint mimics another, its leader is a finger joint too and both the
/// open and the closed values keep `q = multiplier × q_leader + offset` (to 1e-9).
fn check_mimic(
    robot: &Robot,
    joints: &[usize],
    k: usize,
    open: &[f64],
    closed: &[f64],
    at_closed: Option<usize>,
) -> Result<(), HandError> {
    let joint = &robot.joints()[joints[k]];
    let Some(m) = joint.mimic else {
        return Ok(());
    };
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
    for (what, v) in [("open", open), ("closed", closed)] {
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
    Ok(())
}

/// Every finger joint's closed value differs from its open one: the grasp moves them all.
fn check_fingers_move(
    robot: &Robot,
    joints: &[usize],
    open: &[f64],
    closed: &[f64],
    at_closed: Option<usize>,
) -> Result<(), HandError> {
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
    Ok(())
}

/// A robot file being read against the URDF it names: each method reads one of its tables.
struct RobotFileReader<'a> {
    /// The robot file.
    file: Ctx<'a>,
    /// The robot of its URDF.
    robot: &'a Robot,
    /// The URDF's path.
    urdf: &'a Path,
}

impl RobotFileReader<'_> {
    /// The index of a link named in the file, which the URDF must have.
    fn link(&self, s: &Spanned<String>) -> Result<usize, SceneError> {
        self.robot.link_index(s.get_ref()).ok_or_else(|| {
            self.file.err(
                s.span().start,
                format!("unknown link '{}' in {}", s.get_ref(), self.urdf.display()),
            )
        })
    }

    /// Each joint's `armature` (0 where the file gives none), each ≥ 0 and each name a joint.
    fn armature(&self, armature: &Option<Spanned<file::Armature>>) -> Result<Vec<f64>, SceneError> {
        let n = self.robot.dof();
        let Some(a) = armature else {
            return Ok(vec![0.0; n]);
        };
        let negative = |at: usize, what: &str| {
            self.file.err(
                at,
                format!("armature{what} must be ≥ 0 (a reflected rotor inertia, kg·m² or kg)"),
            )
        };
        match a.get_ref() {
            file::Armature::All(v) if v.0 < 0.0 => Err(negative(a.span().start, "")),
            // A mimic follower is driven through its leader's drive: no rotor of its own
            // (the xArm gripper's five passive knuckles).
            file::Armature::All(v) => Ok(self
                .robot
                .joints()
                .iter()
                .map(|j| if j.mimic.is_some() { 0.0 } else { v.0 })
                .collect()),
            file::Armature::Joints(by_name) => {
                let mut out = vec![0.0; n];
                for (name, v) in by_name {
                    let j = self.robot.joint_index(name).ok_or_else(|| {
                        self.file.err(
                            v.span().start,
                            format!(
                                "armature: unknown joint '{name}' in {} (movable joints: {})",
                                self.urdf.display(),
                                joint_names(self.robot)
                            ),
                        )
                    })?;
                    if v.get_ref().0 < 0.0 {
                        return Err(negative(v.span().start, &format!(" of '{name}'")));
                    }
                    out[j] = v.get_ref().0;
                }
                Ok(out)
            }
        }
    }

    /// `home`, checked against the joints; the middle of the limits without one.
    fn home(&self, home: &Option<Spanned<Vec<Finite>>>) -> Result<Vec<f64>, SceneError> {
        Ok(match home {
            Some(h) => {
                let q = finite_vec(h.get_ref());
                check_configuration(self.robot, &q)
                    .map_err(|m| self.file.err(h.span().start, format!("home: {m}")))?;
                q
            }
            None => self.robot.middle_configuration(),
        })
    }

    /// Per link, whether `gripper_links` lists it.
    fn gripper(&self, gripper_links: &[Spanned<String>]) -> Result<Vec<bool>, SceneError> {
        let mut gripper = vec![false; self.robot.links().len()];
        for g in gripper_links {
            gripper[self.link(g)?] = true;
        }
        Ok(gripper)
    }

    /// The `[hand]`, if there is one (see [`Hand::from_file`]); errors without a more precise
    /// place point at the table.
    fn hand(
        &self,
        home: &[f64],
        hand: &Option<Spanned<HandFile>>,
    ) -> Result<Option<Hand>, SceneError> {
        Ok(match hand {
            Some(h) => Some(
                Hand::from_file(self.robot, home, h.get_ref())
                    .map_err(|(at, why)| self.file.err_near(at.or(Some(h.span().start)), why))?,
            ),
            None => None,
        })
    }

    /// `allowed_self_collisions` as link index pairs (smaller index first).
    fn allowed(&self, pairs: &[Spanned<[String; 2]>]) -> Result<Vec<(usize, usize)>, SceneError> {
        let mut allowed = Vec::new();
        for pair in pairs {
            let [a, b] = pair.get_ref();
            let ia = self.robot.link_index(a);
            let ib = self.robot.link_index(b);
            match (ia, ib) {
                (Some(x), Some(y)) => allowed.push((x.min(y), x.max(y))),
                _ => {
                    return Err(self.file.err(
                        pair.span().start,
                        format!("unknown link in pair ['{a}', '{b}']"),
                    ))
                }
            }
        }
        Ok(allowed)
    }

    /// Replaces the generated spheres of every link `link_spheres` lists by the listed ones
    /// (radius > 0), appended in the file's order.
    fn link_spheres(
        &self,
        link_spheres: &[Spanned<file::LinkSpheres>],
        spheres: &mut Vec<LinkSphere>,
    ) -> Result<(), SceneError> {
        for ls in link_spheres {
            let l = self.robot.link_index(&ls.get_ref().link).ok_or_else(|| {
                self.file.err(
                    ls.span().start,
                    format!("unknown link '{}'", ls.get_ref().link),
                )
            })?;
            spheres.retain(|s| s.link != l);
            for s in &ls.get_ref().spheres {
                if s[3].0 <= 0.0 {
                    return Err(self.file.err(ls.span().start, "sphere radius must be > 0"));
                }
                spheres.push(LinkSphere {
                    link: l,
                    center: Vector3::new(s[0].0, s[1].0, s[2].0),
                    radius: s[3].0,
                });
            }
        }
        Ok(())
    }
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
        let file = Ctx {
            path,
            text: &text,
            dir,
        };
        let urdf = dir.join(spec.urdf.get_ref());
        let robot = Robot::from_urdf_file(&urdf)
            .map_err(|e| file.err(spec.urdf.span().start, e.to_string()))?;
        let (robot, tcp) = with_tcp_offset(&file, robot, &urdf, &spec)?;
        let reader = RobotFileReader {
            file,
            robot: &robot,
            urdf: &urdf,
        };
        let home = reader.home(&spec.home)?;
        let armature = reader.armature(&spec.armature)?;
        let gripper = reader.gripper(&spec.gripper_links)?;
        let hand = reader.hand(&home, &spec.hand)?;
        let mut allowed = reader.allowed(&spec.allowed_self_collisions)?;
        if let Some(hand) = &hand {
            allowed.extend(finger_link_pairs(&robot, &hand.joints));
        }
        let mut warnings = Vec::new();
        let paths = spheres::MeshPaths::new(
            urdf.parent().unwrap_or(Path::new(".")),
            spec.package_dirs.iter().map(|d| dir.join(d)).collect(),
        );
        let default = FitOptions::default();
        let fit = spec.sphere_fit.as_ref().map_or(default, |f| {
            let f = f.get_ref();
            FitOptions {
                voxel: f.voxel.map(|v| v.0),
                slack: f.slack.map_or(default.slack, |s| s.0),
                max_spheres: f.max_spheres.unwrap_or(default.max_spheres),
            }
        });
        let length_scale = match &spec.length_scale {
            Some(s) if !(MIN_LENGTH_SCALE..=MAX_LENGTH_SCALE).contains(&s.get_ref().0) => {
                return Err(reader.file.err(
                    s.span().start,
                    format!(
                        "length_scale must be within {MIN_LENGTH_SCALE} … {MAX_LENGTH_SCALE} \
                         (the arm's reach over the Panda's)"
                    ),
                ))
            }
            Some(s) => s.get_ref().0,
            None => 1.0,
        };
        if fit.voxel.is_some_and(|v| v < 5e-4) || fit.slack < 0.0 || fit.max_spheres == 0 {
            let at = spec.sphere_fit.as_ref().map_or(0, |f| f.span().start);
            return Err(reader.file.err(
                at,
                "sphere_fit: voxel must be ≥ 0.5 mm, slack ≥ 0 (m) and max_spheres ≥ 1",
            ));
        }
        let (mut spheres, hulls) = spheres::generate(
            &robot,
            &paths,
            spec.allow_missing_collision,
            &gripper,
            &fit,
            &mut warnings,
            None,
        )
        .map_err(|e| reader.file.err(spec.urdf.span().start, e))?;
        reader.link_spheres(&spec.link_spheres, &mut spheres)?;
        spheres.sort_by_key(|s| s.link);
        let robot = robot.with_armature(&armature);
        let mut model =
            Self::assemble(robot, urdf, tcp, home, spheres, gripper, &allowed, warnings);
        model.hand = hand;
        model.hulls = hulls;
        model.mesh_paths = paths;
        model.fit = fit;
        model.allow_missing_collision = spec.allow_missing_collision;
        model.length_scale = length_scale;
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
        let paths = spheres::MeshPaths::new(path.parent().unwrap_or(Path::new(".")), Vec::new());
        let fit = FitOptions::default();
        let (spheres, hulls) =
            spheres::generate(&robot, &paths, false, &[], &fit, &mut warnings, None)
                .map_err(|e| SceneError::at(path, "", None, e))?;
        let gripper = vec![false; robot.links().len()];
        let mut model = Self::assemble(
            robot,
            path.to_path_buf(),
            tcp,
            home,
            spheres,
            gripper,
            &[],
            warnings,
        );
        model.hulls = hulls;
        model.mesh_paths = paths;
        Ok(model)
    }

    /// How the spheres of each collision mesh fit it, measured ([`crate::fit::FitReport`]);
    /// the meshes are read and fitted again (not from the fit cache: a report needs the fit's
    /// voxels), with the load's options. Links whose spheres the robot file
    /// replaces are reported on the generated ones.
    pub fn mesh_fits(&self) -> Result<Vec<spheres::MeshFit>, String> {
        let mut reports = Vec::new();
        spheres::generate(
            &self.robot,
            &self.mesh_paths,
            self.allow_missing_collision,
            &[],
            &self.fit,
            &mut Vec::new(),
            Some(&mut reports),
        )?;
        Ok(reports)
    }

    /// The model of its parts, with the self-collision pairs chosen (and a warning for each
    /// pair left out because it overlaps at home); no hand.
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
        let self_pairs = self_collision_pairs(&robot, &home, &spheres, allowed, &mut warnings);
        RobotModel {
            robot,
            urdf,
            tcp,
            home,
            spheres,
            gripper,
            hand: None,
            hulls: Vec::new(),
            self_pairs,
            warnings,
            mesh_paths: spheres::MeshPaths::default(),
            fit: FitOptions::default(),
            allow_missing_collision: false,
            length_scale: 1.0,
        }
    }
}

/// The robot and its TCP link: the file's `tcp` link, or with a `tcp_offset` a frame
/// `spin_tcp` added at that offset from it.
fn with_tcp_offset(
    file: &Ctx,
    robot: Robot,
    urdf: &Path,
    spec: &file::RobotFile,
) -> Result<(Robot, usize), SceneError> {
    let tcp = RobotFileReader {
        file: *file,
        robot: &robot,
        urdf,
    }
    .link(&spec.tcp)?;
    let Some(offset) = &spec.tcp_offset else {
        return Ok((robot, tcp));
    };
    let pose = offset.get_ref();
    let x = spin_model::spatial::Se3::from_xyz_rpy(file::v3(&pose.xyz), file::v3(&pose.rpy));
    let with = robot.with_frame(TCP_FRAME, tcp, x).ok_or_else(|| {
        file.err(
            offset.span().start,
            format!("tcp_offset: the URDF already has a link named '{TCP_FRAME}'"),
        )
    })?;
    let index = with.links().len() - 1;
    Ok((with, index))
}

/// The name of the tool frame a robot file's `tcp_offset` adds.
pub const TCP_FRAME: &str = "spin_tcp";

/// The base-frame centres of `spheres` with `data` at a configuration.
pub(crate) fn sphere_centres(
    robot: &Robot,
    data: &RobotData,
    spheres: &[LinkSphere],
) -> Vec<Vector3<f64>> {
    spheres
        .iter()
        .map(|s| link_pose(robot, data, s.link).transform_point(&s.center))
        .collect()
}

/// The movable joints' names in dof order, comma-separated (for messages and comments).
pub(crate) fn joint_names(robot: &Robot) -> String {
    robot
        .joints()
        .iter()
        .map(|j| j.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Length and joint limits of a configuration.
pub fn check_configuration(robot: &Robot, q: &[f64]) -> Result<(), String> {
    if q.len() != robot.dof() {
        return Err(format!(
            "{} values for a robot with {} degrees of freedom ({})",
            q.len(),
            robot.dof(),
            joint_names(robot)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The xArm Gripper's linkage: its six joints' links pair with each other and with the
    /// palm (the gripper base and the links rigid with it, link7 among them), never with the
    /// arm before the wrist.
    #[test]
    fn finger_links_never_pair_with_each_other_or_their_palm() {
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/xarm7.urdf");
        let robot = Robot::from_urdf_file(&urdf).unwrap();
        let joint = |n: &str| robot.joint_index(n).unwrap();
        let link = |n: &str| robot.link_index(n).unwrap();
        let fingers: Vec<usize> = [
            "drive_joint",
            "left_finger_joint",
            "left_inner_knuckle_joint",
            "right_outer_knuckle_joint",
            "right_finger_joint",
            "right_inner_knuckle_joint",
        ]
        .map(joint)
        .to_vec();
        let pairs = finger_link_pairs(&robot, &fingers);
        let has = |a: &str, b: &str| {
            let (a, b) = (link(a), link(b));
            pairs.contains(&(a.min(b), a.max(b)))
        };
        assert!(has("left_finger", "right_finger"));
        assert!(has("left_finger", "xarm_gripper_base_link"));
        assert!(has("right_inner_knuckle", "link7"));
        assert!(!has("left_finger", "link6") && !has("link7", "xarm_gripper_base_link"));
    }
}
