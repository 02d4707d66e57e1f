//! A robot file drafted from a bare URDF (`spin-sa robot init`): every key a guess read off
//! the model, each guess said with its reason.
//!
//! - **TCP**: the link given; else a link whose name says it is a tool frame (`tcp`,
//!   `grasp`, `tool`, `gripper_frame`, `end_effector`, `ee_link`; the deepest if several);
//!   else the end of the longest chain, or where fingers branch off it (the hand), or the
//!   link a single jaw moves on when the chain ends in a joint named as a finger
//!   (`gripper`, `finger`, `jaw`, `claw`).
//! - **Approach axis**: the last arm joint's axis, pointing away from the arm (the wrist
//!   roll of a 6- or 7-joint arm). If the TCP's z is not that axis, `tcp_offset` turns it so:
//!   SPIN's convention is that the TCP's z is the approach axis, so "tool down" is
//!   `rpy = [π, 0, 0]` and a target's yaw turns the tool about the vertical.
//! - **Hand**: the movable joints that move with the wrist but not the TCP; closed at the
//!   limit that brings the finger's collision spheres nearest the approach axis, open 2 % of
//!   the range short of the other, a revolute jaw at most [`JAW_OPENING`] from closed; mimic
//!   followers keep their relation.
//! - **Gripper links**: the subtree of the hand (where the fingers and the TCP meet), or
//!   without fingers the links rigid with the TCP (the flange).
//! - **Home**: the IK solution with the tool pointing down in front of the base (at 30–55 %
//!   of the reach, the highest of 40, 30, 20, 10 % of it that works, three yaws) whose arm joints are farthest inside their limits
//!   and whose moving links stay above the base plane.
//!
//! - **Self-collision exclusions** (`allowed_self_collisions`): a MoveIt SRDF's
//!   `disable_collisions` (`--srdf`), and the link pairs whose collision geometry (mesh
//!   hulls) never touches in 10 000 random configurations over the full joint ranges. Loading the file leaves out adjacent links, finger pairs and pairs overlapping
//!   at home besides.

use crate::fit::FitOptions;
use crate::spheres::{self, CollisionHull, LinkSphere, MeshPaths};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use spin_model::ik::{solve_with_restarts, IkOptions, IkTask};
use spin_model::sample::{random_configuration, SplitMix64};
use spin_model::spatial::{rpy_from_rotation, Se3};
use spin_model::{forward_kinematics, joint_pose, link_pose, JointKind, Robot, RobotData};
use std::fmt::Write as _;
use std::path::Path;

/// A drafted robot file: its text and what was guessed, and why.
#[derive(Clone, Debug)]
pub struct RobotDraft {
    /// The robot file (TOML, commented).
    pub text: String,
    /// One line per guess.
    pub notes: Vec<String>,
}

/// The hand found: finger joints with their open and closed values.
struct HandGuess {
    joints: Vec<usize>,
    /// The joints among `joints` that no other of them leads (mimic).
    leaders: Vec<usize>,
    open: Vec<f64>,
    closed: Vec<f64>,
    speed: f64,
    /// The grip, set by [`grip_force`] once the TCP is placed.
    force: f64,
}

/// What a user may say to [`draft_robot_file`] beyond the URDF.
#[derive(Clone, Debug, Default)]
pub struct DraftOptions<'a> {
    /// The tool link, instead of the guess.
    pub tcp: Option<&'a str>,
    /// A MoveIt SRDF whose `disable_collisions` become `allowed_self_collisions`.
    pub srdf: Option<&'a Path>,
    /// Directories holding the ROS packages of the URDF's `package://` mesh names: searched
    /// (before `ROS_PACKAGE_PATH`) and written as the file's `package_dirs`.
    pub package_dirs: &'a [std::path::PathBuf],
    /// The [`reach`] of the arm the parameter file was tuned on (the bundled Panda's): the
    /// draft's `length_scale` is this arm's reach over it. `None`: no `length_scale` (1).
    pub reference_reach: Option<f64>,
}

/// How far a revolute jaw opens from closed at most (rad): 60°, where the tips stand as far
/// apart as the jaw is long. Wider sweeps the jaw through the neighbouring objects without
/// taking wider ones: the SO-101's jaw opened to 98° (2 % short of its limit) met the next
/// object 6 cm away in its scaled scenes under B-SPIN (rapier shelf and clutter), and at 60°
/// picks the target up on both.
pub const JAW_OPENING: f64 = std::f64::consts::FRAC_PI_3;

/// A finger joint's closed and open values between its limits `lo` and `hi`: closed at
/// `lo` if `closes_at_lo`, else at `hi`; open 2 % of the range short of the other limit, and
/// a `revolute` jaw at most [`JAW_OPENING`] from closed.
fn closed_and_open(lo: f64, hi: f64, closes_at_lo: bool, revolute: bool) -> (f64, f64) {
    let mut sweep = 0.98 * (hi - lo);
    if revolute {
        sweep = sweep.min(JAW_OPENING);
    }
    if closes_at_lo {
        (lo, lo + sweep)
    } else {
        (hi, hi - sweep)
    }
}

/// Drafts a robot file for `urdf`, to be written at `out` (the URDF and the package
/// directories are named relative to its folder).
pub fn draft_robot_file(
    urdf: &Path,
    out: &Path,
    options: &DraftOptions,
) -> Result<RobotDraft, String> {
    // The model's errors name the URDF and the place; the guesses' errors get its name here.
    let robot = Robot::from_urdf_file(urdf).map_err(|e| e.to_string())?;
    draft_for(robot, urdf, out, options).map_err(|e| format!("{}: {e}", urdf.display()))
}

/// [`draft_robot_file`] for the loaded `robot`.
fn draft_for(
    robot: Robot,
    urdf: &Path,
    out: &Path,
    options: &DraftOptions,
) -> Result<RobotDraft, String> {
    let DraftOptions {
        tcp,
        srdf,
        package_dirs,
        reference_reach,
    } = *options;
    let mut notes = Vec::new();
    let mut allowed = match srdf {
        Some(path) => srdf_allowed_pairs(&robot, path, &mut notes)?,
        None => Vec::new(),
    };
    let paths = MeshPaths::new(
        urdf.parent().unwrap_or(Path::new(".")),
        package_dirs.to_vec(),
    );
    let (spheres, hulls) = spheres::generate(
        &robot,
        &paths,
        false,
        &[],
        &FitOptions::default(),
        &mut Vec::new(),
        None,
    )?;
    never_touching_pairs(&robot, &hulls, &mut allowed, &mut notes);
    let (tcp_link, choice) = pick_tcp(&robot, tcp, &mut notes)?;
    let named = choice != TcpChoice::Found;
    let arm: Vec<usize> = (0..robot.dof())
        .filter(|&j| robot.supports(j, tcp_link))
        .collect();
    let Some(&last) = arm.last() else {
        return Err(format!(
            "no movable joint moves the TCP '{}': pick another with --tcp",
            robot.links()[tcp_link].name
        ));
    };
    let fingers: Vec<usize> = (0..robot.dof())
        .filter(|&j| !arm.contains(&j) && robot.supports(last, robot.joints()[j].child_link))
        .collect();
    let mut data = RobotData::new(&robot);
    let middle = robot.middle_configuration();
    forward_kinematics(&robot, &mut data, &middle);
    let tool = link_pose(&robot, &data, tcp_link);
    let axis = approach_axis(&robot, &data, last, &tool, &fingers, &spheres);
    let offset = tcp_offset(
        &robot, &data, tcp_link, &tool, &axis, named, &fingers, &spheres, &hulls, &mut notes,
    );
    let mut hand = guess_hand(
        &robot,
        &fingers,
        &spheres,
        tcp_link,
        offset.as_ref(),
        &mut notes,
    );
    // The TCP's place between the jaws is where the open hand leaves room: placed again with
    // the hand open (a claw's moving jaw, at the middle of its range above, stands nearer the
    // fixed one), the hand as guessed from the first place. A named TCP is checked against
    // the place an unnamed one gets on the link the fingers are mounted on, and a tool frame
    // found by its name whose approach axis passes more than TOOL_FRAME_OFF_JAWS from it is
    // moved there.
    let offset = match &hand {
        Some(h) => {
            let mut open = middle.clone();
            for (&j, &q) in h.joints.iter().zip(&h.open) {
                open[j] = q;
            }
            forward_kinematics(&robot, &mut data, &open);
            let tool = link_pose(&robot, &data, tcp_link);
            let mut placed = Vec::new();
            if choice == TcpChoice::Found {
                let on_jaws = tcp_offset(
                    &robot,
                    &data,
                    tcp_link,
                    &tool,
                    &axis,
                    false,
                    &fingers,
                    &spheres,
                    &hulls,
                    &mut placed,
                );
                if let Some(note) = notes.iter_mut().find(|n| n.starts_with("tcp_offset:")) {
                    *note = placed.pop().unwrap_or_default();
                }
                on_jaws
            } else {
                named_tcp_on_jaws(
                    &robot, &data, tcp_link, choice, offset, &tool, &axis, h, &fingers, &spheres,
                    &hulls, &mut notes,
                )
            }
        }
        None => offset,
    };
    if let Some(h) = &mut hand {
        h.force = grip_force(&robot, h, tcp_link, offset.as_ref(), &mut notes);
    }
    let gripper = gripper_links(&robot, tcp_link, &fingers);
    let frame = match &offset {
        Some(x) => robot
            .with_frame(crate::robot::TCP_FRAME, tcp_link, *x)
            .ok_or("the URDF already has a link named spin_tcp")?,
        None => robot.clone(),
    };
    let frame_link = if offset.is_some() {
        frame.links().len() - 1
    } else {
        tcp_link
    };
    let arm_reach = reach(&frame, frame_link);
    let home = find_home(
        &frame,
        frame_link,
        arm_reach,
        &arm,
        hand.as_ref(),
        &spheres,
        &mut notes,
    )?;
    let length_scale = reference_reach.map(|r| {
        let s = arm_reach / r;
        notes.push(format!(
            "length_scale: {s:.3}, the reach {arm_reach:.3} m over the Panda's {r:.3} m (the \
             lengths of params/spin.toml, tuned on the Panda, and the synthetic operators' are \
             scaled by it)"
        ));
        (s, arm_reach, r)
    });
    let light = lightest_joint(&robot, &arm, &home);
    if let Some((j, inertia)) = light {
        notes.push(format!(
            "armature: not set (a URDF cannot say it); the arm's lightest joint '{}' moves \
             {inertia:.1e} kg·m² at home (under {LIGHT_JOINT:.0e}): without its servo's \
             reflected rotor inertia, contacts and the hand's motor spin it in the dynamic and \
             rapier backends. Set `armature` to the drives' (the SO-101's STS3215: 0.028)",
            robot.joints()[j].name
        ));
    }
    let out_dir = out.parent().unwrap_or(Path::new("."));
    let urdf_name = relative(urdf, out_dir);
    let package_dirs: Vec<String> = package_dirs.iter().map(|d| relative(d, out_dir)).collect();
    let text = render(
        &robot,
        &urdf_name,
        &package_dirs,
        tcp_link,
        offset.as_ref(),
        &home,
        &gripper,
        hand.as_ref(),
        &allowed,
        length_scale,
    );
    Ok(RobotDraft { text, notes })
}

/// A link pair MoveIt's setup assistant found cannot collide, and its reason.
type AllowedPair = (String, String, String);

/// The `disable_collisions` pairs of a MoveIt SRDF whose links are both in `robot`, but not
/// the "Adjacent" ones (SPIN never checks parent and child). Errors name the file and the
/// line.
fn srdf_allowed_pairs(
    robot: &Robot,
    path: &Path,
    notes: &mut Vec<String>,
) -> Result<Vec<AllowedPair>, String> {
    let bytes = spin_model::files::read_bounded(path, spin_model::files::MESH_LIMIT, "SRDF")
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let doc = roxmltree::Document::parse(text).map_err(|e| format!("{}: {e}", path.display()))?;
    let (mut pairs, mut unknown, mut adjacent) = (Vec::new(), 0, 0);
    for node in doc
        .descendants()
        .filter(|n| n.has_tag_name("disable_collisions"))
    {
        let at = doc.text_pos_at(node.range().start);
        let (Some(a), Some(b)) = (node.attribute("link1"), node.attribute("link2")) else {
            return Err(format!(
                "{}:{}:{}: disable_collisions needs link1 and link2",
                path.display(),
                at.row,
                at.col
            ));
        };
        let reason = node.attribute("reason").unwrap_or("").to_string();
        if robot.link_index(a).is_none() || robot.link_index(b).is_none() {
            unknown += 1;
        } else if reason == "Adjacent" {
            adjacent += 1;
        } else {
            pairs.push((a.to_string(), b.to_string(), reason));
        }
    }
    notes.push(format!(
        "allowed_self_collisions: {} pairs from {} ({adjacent} adjacent ones left to the \
         loader, {unknown} naming links not in the URDF skipped)",
        pairs.len(),
        path.display()
    ));
    Ok(pairs)
}

/// Adds to `allowed` the link pairs whose collision geometry never touches in random
/// configurations ([`crate::self_collision::never_touching_link_pairs`]), as MoveIt's setup
/// assistant does. The loader's own "never" rule works on the spheres, whose overshoot
/// keeps pairs that cannot touch: on the xArm7 with its gripper this rule adds 39 pairs
/// (9327 → 6776 sphere pairs), and their false repulsion had made even ORACLE slower
/// than PT.
fn never_touching_pairs(
    robot: &Robot,
    hulls: &[CollisionHull],
    allowed: &mut Vec<AllowedPair>,
    notes: &mut Vec<String>,
) {
    use crate::self_collision::GEOMETRY_NEVER_SAMPLES;
    let links = robot.links();
    let reason = format!("never touching in {GEOMETRY_NEVER_SAMPLES} random configurations");
    let mut added = 0;
    for (a, b) in crate::self_collision::never_touching_link_pairs(robot, hulls) {
        let (a, b) = (links[a].name.clone(), links[b].name.clone());
        let listed = allowed
            .iter()
            .any(|(x, y, _)| (x == &a && y == &b) || (x == &b && y == &a));
        if !listed {
            allowed.push((a, b, reason.clone()));
            added += 1;
        }
    }
    notes.push(format!(
        "allowed_self_collisions: {added} link pairs whose collision geometry (mesh hulls and \
         primitives) was {reason}"
    ));
}

/// How much a link's name says it is a tool frame (0: not at all).
fn tool_name_score(name: &str) -> u8 {
    let n = name.to_ascii_lowercase();
    if n.contains("tcp") {
        3
    } else if ["grasp", "gripper_frame", "end_effector", "ee_link", "tool"]
        .iter()
        .any(|k| n.contains(k))
    {
        2
    } else {
        0
    }
}

/// A joint's name says it moves a finger or a jaw.
fn is_finger_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    ["gripper", "finger", "jaw", "claw"]
        .iter()
        .any(|k| n.contains(k))
}

/// How the TCP link was chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum TcpChoice {
    /// By the user (`--tcp`): kept where it is.
    Given,
    /// By its name, as a tool frame: kept where it is if its approach axis passes between
    /// the open jaws (within [`TOOL_FRAME_OFF_JAWS`] of where an unnamed TCP is placed).
    ToolFrame,
    /// Found (the hand, the link a jaw moves on, the end of the chain): placed on the jaws.
    Found,
}

/// The TCP link and how it was chosen (by the user, by the URDF's link names, or found).
fn pick_tcp(
    robot: &Robot,
    given: Option<&str>,
    notes: &mut Vec<String>,
) -> Result<(usize, TcpChoice), String> {
    let links = robot.links();
    let depth = |l: usize| (0..robot.dof()).filter(|&j| robot.supports(j, l)).count();
    if let Some(name) = given {
        let l = robot
            .link_index(name)
            .ok_or_else(|| format!("--tcp: no link named '{name}'"))?;
        notes.push(format!("tcp: '{name}' (given)"));
        return Ok((l, TcpChoice::Given));
    }
    let named = (0..links.len())
        .filter(|&l| tool_name_score(&links[l].name) > 0 && depth(l) > 0)
        .max_by_key(|&l| {
            (
                tool_name_score(&links[l].name),
                depth(l),
                std::cmp::Reverse(l),
            )
        });
    if let Some(l) = named {
        notes.push(format!(
            "tcp: '{}' (its name says it is a tool frame; --tcp to choose another)",
            links[l].name
        ));
        return Ok((l, TcpChoice::ToolFrame));
    }
    let leaf = (0..links.len())
        .max_by_key(|&l| (depth(l), std::cmp::Reverse(l)))
        .unwrap_or(0);
    // Walk up the bodies (links moved by one joint) from the deepest leaf to the first that
    // carries two or more movable joints: the hand, where the fingers branch.
    let mut body = links[leaf].joint;
    loop {
        let children: Vec<usize> = (0..robot.dof())
            .filter(|&j| robot.joints()[j].parent == body)
            .collect();
        if children.len() >= 2 && body.is_some() {
            let child = robot.joints()[children[0]].child_link;
            if let Some((hand, _)) = &links[child].parent {
                notes.push(format!(
                    "tcp: '{}', where the fingers branch off the longest chain (no link is \
                     named as a tool frame; --tcp to choose one)",
                    links[*hand].name
                ));
                return Ok((*hand, TcpChoice::Found));
            }
        }
        match body {
            Some(j) => body = robot.joints()[j].parent,
            None => break,
        }
    }
    // A single jaw at the chain's end (a revolute jaw against a fixed one, as on the Unitree
    // Z1 or the SO-101) does not branch: its joint's name says it is the hand.
    if let Some(jaw) = links[leaf]
        .joint
        .filter(|&j| is_finger_name(&robot.joints()[j].name))
    {
        let child = robot.joints()[jaw].child_link;
        if let Some((hand, _)) = &links[child].parent {
            notes.push(format!(
                "tcp: '{}', the link the jaw '{}' moves on (its name says it is a finger; no \
                 link is named as a tool frame; --tcp to choose one)",
                links[*hand].name,
                robot.joints()[jaw].name
            ));
            return Ok((*hand, TcpChoice::Found));
        }
    }
    notes.push(format!(
        "tcp: '{}', the end of the longest chain (no link is named as a tool frame; --tcp to \
         choose one)",
        links[leaf].name
    ));
    Ok((leaf, TcpChoice::Found))
}

/// Link `l` is `ancestor` or below it in the tree.
fn is_below(robot: &Robot, l: usize, ancestor: usize) -> bool {
    let mut at = Some(l);
    while let Some(a) = at {
        if a == ancestor {
            return true;
        }
        at = robot.links()[a].parent.as_ref().map(|(p, _)| *p);
    }
    false
}

/// The base-frame centroid of the spheres on `links`.
fn centroid(
    robot: &Robot,
    data: &RobotData,
    spheres: &[LinkSphere],
    links: impl Fn(usize) -> bool,
) -> Option<Vector3<f64>> {
    let own: Vec<Vector3<f64>> = spheres
        .iter()
        .filter(|s| links(s.link))
        .map(|s| link_pose(robot, data, s.link).transform_point(&s.center))
        .collect();
    (!own.is_empty()).then(|| own.iter().sum::<Vector3<f64>>() / own.len() as f64)
}

/// The approach axis in the base frame: the last arm joint's axis, pointing from that
/// joint toward the fingers (or the TCP).
fn approach_axis(
    robot: &Robot,
    data: &RobotData,
    last: usize,
    tool: &Se3,
    fingers: &[usize],
    spheres: &[LinkSphere],
) -> Vector3<f64> {
    let frame = joint_pose(data, last);
    let axis = frame.rot * robot.joints()[last].axis();
    let finger_links = |l: usize| fingers.iter().any(|&f| robot.supports(f, l));
    let toward = centroid(robot, data, spheres, finger_links).unwrap_or(tool.trans) - frame.trans;
    if axis.dot(&toward) < 0.0 {
        -axis
    } else {
        axis
    }
}

/// A named TCP (`offset`: its turn onto the approach axis `axis`, if any) checked against
/// the jaws, the hand `hand` open in `data`: where an unnamed TCP would be put on the link the
/// fingers are mounted on ([`tcp_offset`]), and how far that point is from the named TCP's
/// approach axis (across it). Within [`TOOL_FRAME_OFF_JAWS`] the TCP is kept; beyond, a tool
/// frame found by its name is moved to that point (its `tcp_offset` gets the translation,
/// the TCP link stays), and one given with `--tcp` is kept with a warning.
#[allow(clippy::too_many_arguments)]
fn named_tcp_on_jaws(
    robot: &Robot,
    data: &RobotData,
    tcp: usize,
    choice: TcpChoice,
    offset: Option<Se3>,
    tool: &Se3,
    axis: &Vector3<f64>,
    hand: &HandGuess,
    fingers: &[usize],
    spheres: &[LinkSphere],
    hulls: &[CollisionHull],
    notes: &mut Vec<String>,
) -> Option<Se3> {
    // The first finger joint (joints are in topological order): its parent is rigid with the
    // wrist, where a leader of mimics could hang from a moving finger link.
    let mount = hand.joints.first().and_then(|&f| {
        robot.links()[robot.joints()[f].child_link]
            .parent
            .as_ref()
            .map(|(link, _)| *link)
    });
    let Some(mount) = mount else {
        return offset;
    };
    let mount_pose = link_pose(robot, data, mount);
    let on_mount = mount_pose.rot.transpose() * axis;
    // Without jaw geometry to place on, there is nothing to check against.
    let Some((place, why)) = place_on_jaws(
        robot,
        data,
        mount,
        &mount_pose,
        &on_mount,
        fingers,
        spheres,
        hulls,
    ) else {
        return offset;
    };
    let point = mount_pose.transform_point(&place);
    let local = tool.rot.transpose() * axis;
    let to_point = tool.rot.transpose() * (point - tool.trans);
    let off = (to_point - local * local.dot(&to_point)).norm();
    if off <= TOOL_FRAME_OFF_JAWS {
        return offset;
    }
    let name = &robot.links()[tcp].name;
    if choice == TcpChoice::Given {
        notes.push(format!(
            "tcp: warning: the approach axis of '{name}' passes {:.1} cm from where the open \
             jaws leave the object room: a grasp centred on it puts the object against a jaw \
             (without --tcp, a tool frame found by its name is moved between the jaws)",
            off * 100.0
        ));
        return offset;
    }
    let rot = offset.map_or(Matrix3::identity(), |o| o.rot);
    let moved = Se3::new(rot, to_point);
    notes.push(format!(
        "tcp: '{name}' is named as a tool frame, but its approach axis passes {:.1} cm from \
         where the open jaws leave the object room: moved there by its tcp_offset, as an \
         unnamed TCP is placed (--tcp {name} keeps it as it is)",
        off * 100.0
    ));
    if let Some(note) = notes.iter_mut().find(|n| n.starts_with("tcp_offset:")) {
        *note = format!(
            "tcp_offset: xyz {:?} rpy {:?} (SPIN's TCP z is the approach axis: the last arm \
             joint's axis, away from the arm; on the jaws of '{}'{why})",
            moved.trans.map(round6).as_slice(),
            rpy_from_rotation(&moved.rot).map(round6),
            robot.links()[mount].name,
        );
    }
    Some(moved)
}

/// Where an unnamed TCP on link `tcp` (at `tool`, approach axis `local` in its frame) is put
/// on the jaws, in that link's frame, and why (the note's words): [`FINGERTIP_DEPTH`] short
/// of the jaws' tips (the farthest point of the fingers' and the fixed jaw's collision
/// geometry), and for a claw between its jaws ([`widest_gap`], [`JAW_GAP`]); `None` without
/// fingers or jaw geometry.
#[allow(clippy::too_many_arguments)]
fn place_on_jaws(
    robot: &Robot,
    data: &RobotData,
    tcp: usize,
    tool: &Se3,
    local: &Vector3<f64>,
    fingers: &[usize],
    spheres: &[LinkSphere],
    hulls: &[CollisionHull],
) -> Option<(Vector3<f64>, String)> {
    if fingers.is_empty() {
        return None;
    }
    let local = *local;
    // The jaws' surface, in the TCP link's frame, with whether it is fixed: the links
    // below the TCP link (the fixed jaw, if any) and on the fingers, by their collision
    // meshes' hull vertices (the spheres overshoot them by up to the fit's bound), or by
    // their spheres (exact for primitives).
    let jaw = |l: usize| {
        let moving = fingers.iter().any(|&f| robot.supports(f, l));
        (moving || is_below(robot, l, tcp)).then_some(!moving)
    };
    let local_point = |l: usize, p: &Vector3<f64>| {
        tool.rot.transpose() * (link_pose(robot, data, l).transform_point(p) - tool.trans)
    };
    let meshed = |l: usize| hulls.iter().any(|h| h.link == l);
    let jaws: Vec<(Vector3<f64>, f64, bool)> = hulls
        .iter()
        .filter_map(|h| jaw(h.link).map(|fixed| (h, fixed)))
        .flat_map(|(h, fixed)| {
            h.points.iter().map(move |p| {
                (
                    local_point(h.link, &h.origin.transform_point(p)),
                    0.0,
                    fixed,
                )
            })
        })
        .chain(spheres.iter().filter(|s| !meshed(s.link)).filter_map(|s| {
            jaw(s.link).map(|fixed| (local_point(s.link, &s.center), s.radius, fixed))
        }))
        .collect();
    let tip = jaws
        .iter()
        .map(|(p, r, _)| p.dot(&local) + r)
        .reduce(f64::max)?;
    let along = tip - FINGERTIP_DEPTH;
    let mut place = local * along;
    let mut said = String::from(", 2 cm short of the jaws' tips");
    // A fixed jaw reaching past that depth (a claw: one jaw closing on a fixed one)
    // puts the TCP on the open side of its face, where an object lies against it.
    let fixed: Vec<&(Vector3<f64>, f64, bool)> = jaws
        .iter()
        .filter(|(p, _, fixed)| *fixed && p.dot(&local) >= along)
        .collect();
    let side = fixed
        .iter()
        .map(|(p, _, _)| p - local * p.dot(&local))
        .sum::<Vector3<f64>>()
        / fixed.len().max(1) as f64;
    if side.norm() > 1e-3 {
        let open = -side.normalize();
        let face = fixed
            .iter()
            .map(|(p, r, _)| p.dot(&open) + r)
            .fold(f64::MIN, f64::max);
        // The moving jaw's face at that depth: the object is centred between the two
        // (a Unitree Z1's claw round a 3.8 cm can had 0.5 mm to spare at 2 cm off the
        // fixed face, the can's radius).
        let moving_face = jaws
            .iter()
            .filter(|(p, _, fixed)| !*fixed && p.dot(&local) >= along)
            .map(|(p, r, _)| p.dot(&open) - r)
            .fold(f64::INFINITY, f64::min);
        if moving_face.is_finite() && moving_face > face {
            place += open * (0.5 * (face + moving_face));
            said += &format!(
                ", midway between the fixed jaw's face and the moving jaw's ({:.1} cm apart)",
                (moving_face - face) * 100.0
            );
        } else if let Some(gap) = widest_gap(&jaws, &local, &open, along, face) {
            // The open moving jaw swings back past that depth (the Z1's, open 60°):
            // the TCP goes where the approach axis, from FINGERTIP_DEPTH above it to
            // the tips, is farthest from both jaws.
            place += open * gap;
            said += &format!(
                ", {:.1} cm off the fixed jaw's face, where the axis is farthest from both jaws",
                (gap - face) * 100.0
            );
        } else {
            place += open * (face + JAW_GAP);
            said += &format!(
                ", {} cm off the fixed jaw's face toward the moving jaw (the moving jaw is \
                 not on that side)",
                JAW_GAP * 100.0
            );
        }
    }
    Some((place, said))
}

/// How far (m) a named TCP's approach axis may pass from where an unnamed one is placed on
/// the jaws (its distance from that point, across the axis) and still be trusted: the
/// operators' and the grasp test's own tolerance off the axis, `GRASP_RADIUS` (1 cm). The
/// SO-101's published `gripper_frame_link` passes 4.1 cm from the middle of its open jaws'
/// gap (at a jaw's face), and its scenes failed the grasp test's check that the object fits
/// between the open fingers at the grasp pose.
const TOOL_FRAME_OFF_JAWS: f64 = 0.01;

/// How far short of the jaws' tips (m) an unnamed TCP is put: where a grasp closes, as the
/// Franka Hand's TCP sits between its fingertip pads.
const FINGERTIP_DEPTH: f64 = 0.02;

/// How far (m) a claw's TCP is put from its fixed jaw's face, on its open side, where no
/// point of the moving jaw is on that side ([`widest_gap`] has nothing to centre between).
const JAW_GAP: f64 = 0.02;

/// The `tcp_offset` that makes the TCP's z the approach axis `axis` (and, for a TCP that
/// was not named, moves it along that axis to [`FINGERTIP_DEPTH`] short of the jaws' tips:
/// the farthest point of the fingers' and the fixed jaw's spheres, and for a claw midway
/// between its fixed jaw's face and the moving jaw's at that depth, in the posture of
/// `data`, or, where the moving jaw does not reach that depth or its face there is not past the
/// fixed one's, where the axis is farthest from both jaws ([`widest_gap`]), else [`JAW_GAP`]
/// off the fixed face), or `None` if the TCP's frame already is that.
#[allow(clippy::too_many_arguments)]
fn tcp_offset(
    robot: &Robot,
    data: &RobotData,
    tcp: usize,
    tool: &Se3,
    axis: &Vector3<f64>,
    named: bool,
    fingers: &[usize],
    spheres: &[LinkSphere],
    hulls: &[CollisionHull],
    notes: &mut Vec<String>,
) -> Option<Se3> {
    let local = tool.rot.transpose() * axis;
    let z = Vector3::z();
    let rot = if local.dot(&z) > 1.0 - 1e-6 {
        Matrix3::identity()
    } else if local.dot(&z) < -1.0 + 1e-6 {
        *Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI).matrix()
    } else {
        let turn = Unit::new_normalize(z.cross(&local));
        *Rotation3::from_axis_angle(&turn, z.dot(&local).clamp(-1.0, 1.0).acos()).matrix()
    };
    // The TCP's place on the jaws, in the TCP link's frame (none for a named TCP).
    let (place, said) = if named {
        None
    } else {
        place_on_jaws(robot, data, tcp, tool, &local, fingers, spheres, hulls)
    }
    .unwrap_or((Vector3::zeros(), String::new()));
    let moved = place.norm() > 1e-3;
    if rot == Matrix3::identity() && !moved {
        notes.push("tcp_offset: none (the TCP's z is the approach axis)".into());
        return None;
    }
    let offset = Se3::new(rot, if moved { place } else { Vector3::zeros() });
    notes.push(format!(
        "tcp_offset: xyz {:?} rpy {:?} (SPIN's TCP z is the approach axis: the last arm \
         joint's axis, away from the arm{said})",
        offset.trans.map(round6).as_slice(),
        rpy_from_rotation(&offset.rot).map(round6),
    ));
    Some(offset)
}

/// Where (along `open`, stepping out from the fixed jaw's `face` by [`GAP_STEP`], at most
/// [`GAP_SEARCH`]) a TCP at depth `along` on the approach axis `local` is first farthest from
/// the jaws (points with radii, in the TCP link's frame): the clearance of the axis from
/// [`FINGERTIP_DEPTH`] above that depth to as far below, the object's place between the jaws.
/// The first local maximum, not the largest: past the moving jaw the clearance grows again.
/// `None` if no point of the moving jaw lies on the open side of the face. On the Unitree
/// Z1's claw, open 60°, that is 4.1 cm off the fixed face, and the scaled shelf's objects
/// are cleared by 12.6 mm (0.5 mm at 2 cm off it).
fn widest_gap(
    jaws: &[(Vector3<f64>, f64, bool)],
    local: &Vector3<f64>,
    open: &Vector3<f64>,
    along: f64,
    face: f64,
) -> Option<f64> {
    if !jaws
        .iter()
        .any(|(p, _, fixed)| !fixed && p.dot(open) > face)
    {
        return None;
    }
    let clearance = |x: f64| {
        jaws.iter()
            .map(|(p, r, _)| {
                let t = p
                    .dot(local)
                    .clamp(along - FINGERTIP_DEPTH, along + FINGERTIP_DEPTH);
                (p - local * t - open * x).norm() - r
            })
            .fold(f64::INFINITY, f64::min)
    };
    let steps = (GAP_SEARCH / GAP_STEP).round() as usize;
    let mut best = (face + GAP_STEP, clearance(face + GAP_STEP));
    for k in 2..=steps {
        let x = face + k as f64 * GAP_STEP;
        let c = clearance(x);
        if c <= best.1 {
            break;
        }
        best = (x, c);
    }
    Some(best.0)
}

/// The step (m) of [`widest_gap`]'s search.
const GAP_STEP: f64 = 0.001;

/// How far off the fixed jaw's face (m) [`widest_gap`] looks.
const GAP_SEARCH: f64 = 0.1;

/// The strongest grip `robot init` gives a hand (N at each fingertip): a URDF's effort
/// limit is the motor's, not a grip, and on a revolute jaw it can be far more at the tip
/// than a gripper's rating (the Franka Hand's continuous force is 70 N): the Unitree Z1's
/// jaw motor is its wrist's, 30 N·m, 348 N at its 8.6 cm lever, and that grip spun the wrist
/// past its speed limit in rapier (faults at 15 N·m, 174 N; none at 10 N·m, 116 N). Too weak
/// a grip lets go: the SO-101's claw, with its servo's armature, dropped the object lifting it
/// at 3 N·m (48 N at its 6.2 cm lever) and held it at 5 N·m (80 N). 100 N lies between.
pub const MAX_GRIP_FORCE: f64 = 100.0;

/// The hand, if the wrist moves finger joints: their closed limit is the one that brings
/// their spheres nearest the approach axis.
fn guess_hand(
    robot: &Robot,
    fingers: &[usize],
    spheres: &[LinkSphere],
    tcp: usize,
    offset: Option<&Se3>,
    notes: &mut Vec<String>,
) -> Option<HandGuess> {
    if fingers.is_empty() {
        notes.push("hand: none (no joint moves with the wrist but not the TCP)".into());
        return None;
    }
    let mut data = RobotData::new(robot);
    let mut q = robot.middle_configuration();
    let joints = robot.joints();
    let leaders: Vec<usize> = fingers
        .iter()
        .copied()
        .filter(|&j| joints[j].mimic.is_none_or(|m| !fingers.contains(&m.leader)))
        .collect();
    let (mut open, mut closed) = (vec![0.0; fingers.len()], vec![0.0; fingers.len()]);
    for &j in &leaders {
        let (lo, hi) = (joints[j].limits.lower, joints[j].limits.upper);
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            notes.push(format!(
                "hand: none (finger joint '{}' has no finite limits to open and close between)",
                joints[j].name
            ));
            return None;
        }
        let mut lateral = |v: f64| {
            q[j] = v;
            set_followers(robot, fingers, &mut q);
            forward_kinematics(robot, &mut data, &q);
            // Nearness to the approach axis through the TCP link (a claw's TCP is off it).
            let tool = offset.map_or(link_pose(robot, &data, tcp), |x| {
                let along = x.rot.transpose() * x.trans;
                link_pose(robot, &data, tcp)
                    .compose(&Se3::new(x.rot, x.rot * Vector3::new(0.0, 0.0, along.z)))
            });
            let moved = |l: usize| robot.supports(j, l);
            centroid(robot, &data, spheres, moved).map_or(0.0, |c| {
                let local = tool.rot.transpose() * (c - tool.trans);
                local.xy().norm()
            })
        };
        let (at_lo, at_hi) = (lateral(lo), lateral(hi));
        let k = fingers.iter().position(|&f| f == j).unwrap_or(0);
        let revolute = !matches!(joints[j].kind, JointKind::Prismatic { .. });
        (closed[k], open[k]) = closed_and_open(lo, hi, at_lo <= at_hi, revolute);
    }
    for (k, &j) in fingers.iter().enumerate() {
        if let Some(m) = joints[j].mimic.filter(|m| fingers.contains(&m.leader)) {
            let l = fingers.iter().position(|&f| f == m.leader).unwrap_or(0);
            open[k] = m.multiplier * open[l] + m.offset;
            closed[k] = m.multiplier * closed[l] + m.offset;
        }
    }
    let prismatic = matches!(joints[leaders[0]].kind, JointKind::Prismatic { .. });
    let velocity = joints[leaders[0]].limits.velocity;
    let speed = if velocity > 0.0 && velocity.is_finite() {
        0.5 * velocity
    } else if prismatic {
        0.05
    } else {
        1.0
    };
    notes.push(format!(
        "hand: {} ({}), closed {:?} (the limit nearest the approach axis), open {:?}, speed {} \
         ({})",
        fingers
            .iter()
            .map(|&j| format!("'{}'", joints[j].name))
            .collect::<Vec<_>>()
            .join(", "),
        if prismatic { "prismatic" } else { "revolute" },
        closed,
        open,
        speed,
        if velocity > 0.0 && velocity.is_finite() {
            "half the URDF's velocity limit"
        } else {
            "a default: the URDF gives no velocity limit"
        },
    ));
    Some(HandGuess {
        joints: fingers.to_vec(),
        leaders,
        open,
        closed,
        speed,
        force: 0.0,
    })
}

/// The hand's grip (`force`: N a finger, N·m a revolute jaw), from the TCP as finally placed
/// (`offset` on `tcp`): the leaders' effort limit, at most [`MAX_GRIP_FORCE`] at the
/// fingertips — for a revolute jaw that force times its lever, the TCP's distance from the
/// jaw's axis with the hand open (the leaders' mean, at least 1 cm); without an effort limit
/// that force. Said in a note.
fn grip_force(
    robot: &Robot,
    hand: &HandGuess,
    tcp: usize,
    offset: Option<&Se3>,
    notes: &mut Vec<String>,
) -> f64 {
    let joints = robot.joints();
    let leader = &joints[hand.leaders[0]];
    let prismatic = matches!(leader.kind, JointKind::Prismatic { .. });
    let lever = if prismatic {
        1.0
    } else {
        let mut q = robot.middle_configuration();
        for (&j, &v) in hand.joints.iter().zip(&hand.open) {
            q[j] = v;
        }
        let mut data = RobotData::new(robot);
        forward_kinematics(robot, &mut data, &q);
        let grip = offset.map_or(link_pose(robot, &data, tcp), |x| {
            link_pose(robot, &data, tcp).compose(x)
        });
        let mean = hand
            .leaders
            .iter()
            .map(|&j| {
                let frame = joint_pose(&data, j);
                let r = grip.trans - frame.trans;
                let axis = frame.rot * joints[j].axis();
                (r - axis * axis.dot(&r)).norm()
            })
            .sum::<f64>()
            / hand.leaders.len() as f64;
        mean.max(0.01) // a TCP on the jaw's axis would get no grip
    };
    let effort = leader.limits.effort;
    let force = round6((MAX_GRIP_FORCE * lever).min(effort)).max(1e-6);
    notes.push(format!(
        "grip: force {force} {} ({})",
        if prismatic { "N" } else { "N·m" },
        match (
            effort <= MAX_GRIP_FORCE * lever,
            effort.is_finite(),
            prismatic
        ) {
            (true, ..) => "the URDF's effort limit".to_string(),
            (false, false, true) => {
                format!("{MAX_GRIP_FORCE} N a finger: the URDF gives no effort limit")
            }
            (false, false, false) => format!(
                "{MAX_GRIP_FORCE} N at the fingertip times the jaw's {lever:.3} m lever to the \
                 TCP: the URDF gives no effort limit"
            ),
            (false, true, true) => format!(
                "{MAX_GRIP_FORCE} N a finger: the URDF's effort limit, {effort} N, is more \
                 than a gripper's grip"
            ),
            (false, true, false) => format!(
                "{MAX_GRIP_FORCE} N at the fingertip times the jaw's {lever:.3} m lever to the \
                 TCP: its effort limit, {effort} N·m, is the motor's, {:.0} N there",
                effort / lever
            ),
        }
    ));
    force
}

/// Mimic followers among `fingers` take their leaders' values.
fn set_followers(robot: &Robot, fingers: &[usize], q: &mut [f64]) {
    for &j in fingers {
        if let Some(m) = robot.joints()[j].mimic {
            q[j] = m.multiplier * q[m.leader] + m.offset;
        }
    }
}

/// The gripper links: the subtree of the link where the fingers and the TCP meet; without
/// fingers, the links rigid with the TCP (the flange and whatever is bolted to it: they
/// carry the tool to the grasp).
fn gripper_links(robot: &Robot, tcp: usize, fingers: &[usize]) -> Vec<usize> {
    let links = robot.links();
    if fingers.is_empty() {
        return (0..links.len())
            .filter(|&l| links[l].joint == links[tcp].joint)
            .collect();
    }
    let mut root = tcp;
    let covers = |root: usize| {
        fingers
            .iter()
            .all(|&f| is_below(robot, robot.joints()[f].child_link, root))
    };
    while !covers(root) {
        match &links[root].parent {
            Some((p, _)) => root = *p,
            None => break,
        }
    }
    (0..links.len())
        .filter(|&l| is_below(robot, l, root))
        .collect()
}

/// The home posture: tool down in front of the base, arm joints farthest inside their
/// limits, moving links above the base plane.
fn find_home(
    robot: &Robot,
    tcp: usize,
    reach: f64,
    arm: &[usize],
    hand: Option<&HandGuess>,
    spheres: &[LinkSphere],
    notes: &mut Vec<String>,
) -> Result<Vec<f64>, String> {
    let mut data = RobotData::new(robot);
    let mut rng = SplitMix64::new(11);
    let mut seed = robot.middle_configuration();
    if let Some(h) = hand {
        for (k, &j) in h.joints.iter().enumerate() {
            seed[j] = h.open[k];
        }
    }
    let task = IkTask::for_link(robot, tcp);
    let first_arm_link = robot.joints()[arm[0]].child_link;
    // The highest of the heights where some candidate has every arm joint at least 5 % of
    // its range inside its limits; there, the candidate farthest inside.
    let mut best: Option<(f64, Vec<f64>, [f64; 3])> = None;
    for up in [0.4, 0.3, 0.2, 0.1] {
        for along in [0.45, 0.35, 0.55, 0.3] {
            for yaw in [
                0.0,
                std::f64::consts::FRAC_PI_2,
                -std::f64::consts::FRAC_PI_2,
            ] {
                let target = Se3::from_xyz_rpy(
                    [along * reach, 0.0, up * reach],
                    [std::f64::consts::PI, 0.0, yaw],
                );
                let options = IkOptions::default();
                let (Some(q), _) =
                    solve_with_restarts(robot, &task, &target, &seed, 8, &mut rng, &options)
                else {
                    continue;
                };
                forward_kinematics(robot, &mut data, &q);
                let above = spheres
                    .iter()
                    .filter(|s| s.link != first_arm_link && robot.links()[s.link].joint.is_some())
                    .filter(|s| robot.links()[s.link].joint != robot.links()[first_arm_link].joint)
                    .all(|s| {
                        link_pose(robot, &data, s.link).transform_point(&s.center).z - s.radius
                            > 0.0
                    });
                if !above {
                    continue;
                }
                let inside = arm
                    .iter()
                    .map(|&j| {
                        let l = &robot.joints()[j].limits;
                        if l.lower.is_finite() && l.upper > l.lower {
                            ((q[j] - l.lower).min(l.upper - q[j])) / (l.upper - l.lower)
                        } else {
                            0.5
                        }
                    })
                    .fold(0.5, f64::min);
                if best.as_ref().is_none_or(|(b, _, _)| inside > *b + 1e-9) {
                    best = Some((inside, q, [along * reach, 0.0, up * reach]));
                }
            }
        }
        if best.as_ref().is_some_and(|(inside, _, _)| *inside >= 0.05) {
            break;
        }
    }
    let (inside, q, at) = best.ok_or_else(|| {
        format!(
            "home: no tool-down posture in front of the base was found (reach ≈ {reach:.3} m); \
             write `home` by hand"
        )
    })?;
    notes.push(format!(
        "home: the tool pointing down at ({:.3}, {:.3}, {:.3}) m (reach ≈ {reach:.3} m), every \
         arm joint at least {:.0} % of its range inside its limits",
        at[0],
        at[1],
        at[2],
        100.0 * inside
    ));
    Ok(q)
}

/// `path` relative to `dir` where both share a prefix, else absolute (how a robot or scene
/// file names another). An empty `dir` (the parent of a bare file name) is the current
/// folder; both are resolved (symbolic links and `..`) where they exist.
pub fn relative(path: &Path, dir: &Path) -> String {
    let abs = |p: &Path| {
        let p = if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        };
        p.canonicalize()
            .or_else(|_| std::path::absolute(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    let (p, d) = (abs(path), abs(dir));
    let (pc, dc): (Vec<_>, Vec<_>) = (p.components().collect(), d.components().collect());
    let common = pc.iter().zip(&dc).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return p.display().to_string();
    }
    let mut out = std::path::PathBuf::new();
    for _ in common..dc.len() {
        out.push("..");
    }
    for c in &pc[common..] {
        out.push(c);
    }
    out.display().to_string()
}

fn list(values: &[f64]) -> String {
    values
        .iter()
        .map(|&v| format!("{}", round6(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Below this `M_ii` (kg·m² or kg) at home an arm joint is "light": its drive's rotor, which
/// the URDF does not have, is likely to outweigh its link (a hobby servo's armature is
/// ~0.03 kg·m²; at their homes the Panda's lightest arm joint moves 6.8e-3 kg·m² of link,
/// the UR5e's wrist 3 1.3e-4 and the SO-101's wrist roll 6.0e-5).
pub const LIGHT_JOINT: f64 = 1e-3;

/// The arm joint (of `arm`) with the least `M_ii` at `home`, if that is under
/// [`LIGHT_JOINT`].
fn lightest_joint(robot: &Robot, arm: &[usize], home: &[f64]) -> Option<(usize, f64)> {
    let mut data = RobotData::new(robot);
    let m = spin_model::crba(robot, &mut data, home);
    arm.iter()
        .map(|&j| (j, m[(j, j)]))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|&(_, inertia)| inertia < LIGHT_JOINT)
}

/// The robot file's text.
#[allow(clippy::too_many_arguments)]
fn render(
    robot: &Robot,
    urdf: &str,
    package_dirs: &[String],
    tcp: usize,
    offset: Option<&Se3>,
    home: &[f64],
    gripper: &[usize],
    hand: Option<&HandGuess>,
    allowed: &[AllowedPair],
    length_scale: Option<(f64, f64, f64)>,
) -> String {
    let links = robot.links();
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Robot file for SPIN, drafted by `spin-sa robot init` from {urdf}.\n\
         # Every key is a guess read off the URDF: check it (`spin-sa robot spheres` shows the\n\
         # collision spheres; `spin-sa scene init` builds a scene for this arm)."
    );
    let _ = writeln!(t, "urdf = {urdf:?}");
    if !package_dirs.is_empty() {
        let _ = writeln!(
            t,
            "# Where the URDF's package:// meshes are (folders holding its ROS packages),\n\
             # relative to this file; searched before ROS_PACKAGE_PATH.\n\
             package_dirs = {package_dirs:?}"
        );
    }
    let _ = writeln!(
        t,
        "# The tool link. SPIN's convention: the TCP's z axis is the approach axis,"
    );
    let _ = writeln!(
        t,
        "# so a target with rpy = [π, 0, yaw] is grasped with the tool pointing down."
    );
    let _ = writeln!(t, "tcp = {:?}", links[tcp].name);
    if let Some(x) = offset {
        let _ = writeln!(
            t,
            "# The tool frame in the tcp link's frame (z turned onto the approach axis).\n\
             tcp_offset = {{ xyz = [{}], rpy = [{}] }}",
            list(x.trans.as_slice()),
            list(&rpy_from_rotation(&x.rot))
        );
    }
    if let Some((s, arm_reach, reference)) = length_scale {
        let _ = writeln!(
            t,
            "# The arm's size against the bundled Panda's (reach {arm_reach:.3} m over \
             {reference:.3} m):\n\
             # the parameter file's lengths, tuned on the Panda, and the operators' scale by it.\n\
             length_scale = {s:.3}"
        );
    }
    let _ = writeln!(
        t,
        "# Home posture ({}): tool down in front of the base, joints well inside their limits.",
        crate::robot::joint_names(robot)
    );
    let _ = writeln!(t, "home = [{}]", list(home));
    let _ = writeln!(
        t,
        "# Links whose spheres may touch the active target's object (the hand and fingers)."
    );
    let _ = writeln!(
        t,
        "gripper_links = [{}]",
        gripper
            .iter()
            .map(|&l| format!("{:?}", links[l].name))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !allowed.is_empty() {
        let _ = writeln!(
            t,
            "# Link pairs never checked for self-collision, with the reason: from the MoveIt \
             SRDF, or never touching in random configurations."
        );
        let _ = writeln!(t, "allowed_self_collisions = [");
        for (a, b, reason) in allowed {
            let _ = writeln!(t, "  [{a:?}, {b:?}], # {reason}");
        }
        let _ = writeln!(t, "]");
    }
    let _ = writeln!(
        t,
        "# The drives' reflected rotor inertia (kg·m², kg for a prismatic joint; MuJoCo's\n\
         # armature), one number (mimic followers get 0) or a table by joint name; the URDF\n\
         # cannot say it. Set it for geared servos on light links:\n\
         # armature = 0.028"
    );
    let _ = writeln!(
        t,
        "# Collision spheres are fitted to the links' meshes at load (spin_scene::fit);\n\
         # tune with: sphere_fit = {{ max_spheres = 16, slack = 0.005 }}"
    );
    if let Some(h) = hand {
        let _ = writeln!(
            t,
            "\n# The hand: the grasp command moves these joints from their home (open) values to\n\
             # `closed` at `speed`, with at most `force` per joint."
        );
        let _ = writeln!(t, "[hand]");
        let _ = writeln!(
            t,
            "joints = [{}]",
            h.joints
                .iter()
                .map(|&j| format!("{:?}", robot.joints()[j].name))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(t, "closed = [{}]", list(&h.closed));
        let _ = writeln!(t, "speed = {}", h.speed);
        let _ = writeln!(t, "force = {}", h.force);
    }
    t
}

/// The largest distance of `tcp` from the base origin over 400 random configurations
/// (full joint ranges): the arm's reach, as `robot init` and `scene init` measure it.
pub fn reach(robot: &Robot, tcp: usize) -> f64 {
    let mut data = RobotData::new(robot);
    let mut rng = SplitMix64::new(11);
    (0..400)
        .map(|_| {
            forward_kinematics(robot, &mut data, &random_configuration(robot, &mut rng));
            link_pose(robot, &data, tcp).trans.norm()
        })
        .fold(0.0, f64::max)
}

/// The yaw of a tool's x axis about the vertical (`ψ` of a tool-down `Rz(ψ)·Rx(π)`).
fn tool_yaw(rot: &Matrix3<f64>) -> f64 {
    rot[(1, 0)].atan2(rot[(0, 0)])
}

/// A scene made from a template for `template_robot` (the bundled scenes are the Panda's),
/// for `robot` (loaded from the robot file named `robot_file` in the scene): obstacles,
/// targets and objects scaled about the base by the ratio of the arms' reaches (objects'
/// masses by its cube; no objects for a robot without a hand: a reach task); grasp orientations tool down with yaws turned by the difference of
/// the tools' yaws at home; the start posture put by IK where the template's tool starts,
/// scaled, clear of the arm itself and of the drafted scene's obstacles and objects (read
/// as if at `out`), and the obstacles lowered as `lowering` says. Returns the scene's text
/// and notes.
///
/// Where a target is out of the arm's reach at that scale (an arm whose tool-down reach is
/// shorter, for its whole reach, than the template robot's: the Unitree Z1's l-shelf mug),
/// the scale is made [`SCALE_STEP`] times smaller, at most [`SCALE_STEPS`] times, until
/// every target is reachable, and the notes say so.
pub fn draft_scene(
    template: &str,
    template_robot: &crate::RobotModel,
    robot: &crate::RobotModel,
    robot_file: &str,
    out: &Path,
    lowering: WallLowering,
) -> Result<(String, Vec<String>), String> {
    let ratio = reach(&robot.robot, robot.tcp) / reach(&template_robot.robot, template_robot.tcp);
    let reach_note = format!(
        "this arm's reach over the template robot's ({})",
        template_robot.robot.name()
    );
    let mut out_of_reach: Option<(f64, String)> = None;
    for k in 0..=SCALE_STEPS {
        let s = ratio * SCALE_STEP.powi(k as i32);
        let note = match &out_of_reach {
            None => format!("scale {s:.3}: {reach_note}"),
            Some((at, target)) => format!(
                "scale {s:.3}: {reach_note}, {ratio:.3}, times {SCALE_STEP}^{k}: target \
                 '{target}' is out of this arm's reach at {at:.3}"
            ),
        };
        let shrunk = out_of_reach.as_ref().map(|(at, target)| {
            format!(
                "# The scale is {SCALE_STEP}^{k} of the arms' reach ratio, {ratio:.3}: at {at:.3} \
                 target\n# '{target}' was out of this arm's reach.\n"
            )
        });
        match draft_at_scale(
            template,
            template_robot,
            robot,
            robot_file,
            out,
            &lowering,
            (s, note, shrunk),
        )? {
            Draft::Made(text, notes) => return Ok((text, notes)),
            Draft::Unreachable(target) => out_of_reach = Some((s, target)),
        }
    }
    let (at, target) = out_of_reach.expect("the loop ran");
    Err(format!(
        "target '{target}' is out of this arm's reach at {at:.3}, the smallest scale tried \
         ({reach_note}, {ratio:.3}, times {SCALE_STEP}^{SCALE_STEPS})"
    ))
}

/// How much smaller `scene init` makes the scale where a target is out of reach, and at
/// most how many times ([`draft_scene`]): down to 0.66 of the reach ratio.
pub const SCALE_STEP: f64 = 0.95;
/// See [`SCALE_STEP`].
pub const SCALE_STEPS: usize = 8;

/// What one draft at a scale gave: the scene's text and notes, or the name of the first
/// target out of reach.
enum Draft {
    Made(String, Vec<String>),
    Unreachable(String),
}

/// [`draft_scene`] at `scale`: the scale, its note, and the header's line if it is smaller
/// than the reach ratio.
fn draft_at_scale(
    template: &str,
    template_robot: &crate::RobotModel,
    robot: &crate::RobotModel,
    robot_file: &str,
    out: &Path,
    lowering: &WallLowering,
    scale: (f64, String, Option<String>),
) -> Result<Draft, String> {
    let (s, scale_note, shrunk) = scale;
    let mut doc: toml::Table = template.parse().map_err(|e| format!("template: {e}"))?;
    let mut notes = Vec::new();
    if lowering.mirrored {
        for key in ["obstacle", "target"] {
            if let Some(toml::Value::Array(items)) = doc.get_mut(key) {
                for t in items.iter_mut().filter_map(|t| t.as_table_mut()) {
                    mirror_keys(t)?;
                }
            }
        }
        notes.push(
            "mirrored left to right (y → −y): ORACLE could not do the template's task on its \
             own side"
                .into(),
        );
    }
    notes.push(scale_note);
    let home_yaw = |m: &crate::RobotModel| {
        let mut data = RobotData::new(&m.robot);
        forward_kinematics(&m.robot, &mut data, &m.home);
        tool_yaw(&link_pose(&m.robot, &data, m.tcp).rot)
    };
    let turn = home_yaw(robot) - home_yaw(template_robot);
    notes.push(format!(
        "grasp yaws turned by {turn:.4} rad: this tool's yaw at home minus the template's"
    ));
    // The start's note goes here, after the scale and the yaws, once it is placed (last).
    let start_note_at = notes.len();
    let template_start: Vec<f64> = doc
        .get("start")
        .and_then(|v| v.as_array())
        .map(|a| a.iter().filter_map(number).collect())
        .unwrap_or_else(|| template_robot.home.clone());
    let name = doc
        .get("name")
        .and_then(|v| v.as_str())
        .unwrap_or("scene")
        .to_string();
    doc.insert(
        "name".into(),
        format!("{name}-{}", robot.robot.name()).into(),
    );
    doc.insert(
        "description".into(),
        format!(
            "{name} for {}, made by `spin-sa scene init` (scaled by {s:.3}).",
            robot.robot.name()
        )
        .into(),
    );
    doc.insert("robot".into(), robot_file.into());
    let posture = |q: &[f64]| toml::Value::Array(q.iter().map(|&v| round6(v).into()).collect());
    // The start is placed last, clear of the drafted obstacles and objects: home meanwhile.
    doc.insert("start".into(), posture(&robot.home));
    let floor = mount_floor(robot, &robot.home);
    // Each lowered obstacle and how far its top came down (the template's m).
    let mut lowered = Vec::new();
    if let Some(toml::Value::Array(obstacles)) = doc.get_mut("obstacle") {
        for o in obstacles {
            let drop = lower_walls(o, lowering);
            if drop > 0.0 {
                let name = o.get("name").and_then(|v| v.as_str()).unwrap_or("obstacle");
                lowered.push((name.to_string(), drop));
            }
            scale_shape(o, s);
            lower_table(o, floor, &mut notes);
        }
        for (name, drop) in &lowered {
            notes.push(format!(
                "'{name}' lowered by {:.4} m (the template's {:.4} m, scaled; no top below the \
                 objects')",
                round6(drop * s),
                round6(*drop)
            ));
        }
    }
    let lowest = lowered.iter().map(|(_, d)| *d).fold(0.0, f64::max);
    if let Some(toml::Value::Array(targets)) = doc.get_mut("target") {
        for t in targets.iter_mut().filter_map(|t| t.as_table_mut()) {
            scale_keys(t, s);
            let yaw = entry(t, "rpy", 2).unwrap_or(0.0);
            let rpy = [std::f64::consts::PI, 0.0, round6(yaw + turn)];
            t.insert(
                "rpy".into(),
                toml::Value::Array(rpy.map(toml::Value::from).to_vec()),
            );
            if robot.hand.is_none() {
                t.remove("object");
                t.remove("object_mass");
                t.remove("object_friction");
            } else if let Some(object) = t.get_mut("object") {
                scale_shape(object, s);
            }
            if let Some(m) = t.get("object_mass").and_then(number) {
                t.insert("object_mass".into(), round6(m * s.powi(3)).into());
            }
        }
    }
    if robot.hand.is_none() {
        notes.push(
            "targets without objects: the robot has no [hand] to grasp them with, so the task \
             is to reach them (an object would block the bare flange's way to the grasp point)"
                .into(),
        );
    }
    let draft = toml::to_string(&doc).map_err(|e| format!("scene: {e}"))?;
    let (obstacles, targets) = crate::scene::obstacles_and_targets(out, &draft)
        .map_err(|e| format!("the drafted scene: {e}"))?;
    if let Some(i) = crate::scene::first_unreachable(robot, &targets) {
        return Ok(Draft::Unreachable(targets[i].name.clone()));
    }
    // Clear of the scene and of the arm itself (its self-collision pairs), as Scene::load
    // checks a start.
    let clear = |q: &[f64]| {
        crate::scene::nearest_contact(robot, crate::scene::named_parts(&obstacles, &targets), q)
            .is_none_or(|c| c.distance >= 0.0)
    };
    let goal = doc
        .get("true_target")
        .and_then(|v| v.as_str())
        .and_then(|name| targets.iter().find(|t| t.name == name))
        .map(|t| t.pose.trans);
    let mut start_notes = Vec::new();
    let start = start_posture(
        template_robot,
        &template_start,
        lowering.mirrored,
        robot,
        s,
        turn,
        goal,
        &clear,
        &mut start_notes,
    )?;
    notes.splice(start_note_at..start_note_at, start_notes);
    doc.insert("start".into(), posture(&start));
    let text = toml::to_string(&doc).map_err(|e| format!("scene: {e}"))?;
    let header = format!(
        "# {name} for {}, made by `spin-sa scene init` from the bundled template: positions\n\
         # and sizes scaled by {s:.3} about the base, grasps tool down (rpy = [π, 0, yaw]: the\n\
         # TCP's z points down, yaw turns it about the vertical), start placed by IK.\n",
        robot.robot.name()
    );
    let header = header + shrunk.as_deref().unwrap_or("");
    let header = if lowering.mirrored {
        header
            + "# Mirrored left to right (y → −y: `scene init` does so when ORACLE, told the true\n\
               # target, cannot do the template's task on its own side, however low its walls).\n"
    } else {
        header
    };
    let header = if lowest > 0.0 {
        header
            + &format!(
                "# Its obstacles' tops are up to {:.4} m lower (`scene init` lowers them while\n\
                 # ORACLE, told the true target, cannot do the task).\n",
                round6(lowest * s)
            )
    } else {
        header
    };
    Ok(Draft::Made(header + &text, notes))
}

/// The lowest point of the spheres on links that no joint can raise or lower (links moved
/// only by revolute joints about the vertical, to 1e-4 rad: the base's turntable), at `q`,
/// if below 1 mm: their height above a table the base stands on never changes, so a fit that
/// overshoots under the mount would otherwise be a collision in every posture.
fn mount_floor(robot: &crate::RobotModel, q: &[f64]) -> Option<f64> {
    let r = &robot.robot;
    let mut data = RobotData::new(r);
    forward_kinematics(r, &mut data, q);
    let vertical = |j: usize| {
        matches!(r.joints()[j].kind, JointKind::Revolute { .. })
            && (joint_pose(&data, j).rot * r.joints()[j].axis())
                .cross(&Vector3::z())
                .norm()
                < 1e-4
    };
    let level = |l: usize| (0..r.dof()).all(|j| !r.supports(j, l) || vertical(j));
    let lowest = robot
        .spheres
        .iter()
        .filter(|s| r.links()[s.link].joint.is_some() && level(s.link))
        .map(|s| link_pose(r, &data, s.link).transform_point(&s.center).z - s.radius)
        .fold(f64::INFINITY, f64::min);
    (lowest < 1e-3).then_some(lowest - 1e-3)
}

/// A horizontal half-space (the table) through the base's plane goes down to `floor` (see
/// [`mount_floor`]), said in a note.
fn lower_table(obstacle: &mut toml::Value, floor: Option<f64>, notes: &mut Vec<String>) {
    let (Some(floor), Some(t)) = (floor, obstacle.as_table_mut()) else {
        return;
    };
    let up = t
        .get("normal")
        .and_then(|n| n.as_array())
        .is_some_and(|n| n.len() == 3 && n[..2].iter().all(|v| number(v) == Some(0.0)));
    if t.get("shape").and_then(|v| v.as_str()) != Some("halfspace") || !up {
        return;
    }
    t.insert(
        "point".into(),
        toml::Value::Array(vec![0.0.into(), 0.0.into(), round6(floor).into()]),
    );
    notes.push(format!(
        "'{}' lowered to z = {:.4} m: under the spheres of the links no joint can raise or \
         lower (the fit overshoots below the mount)",
        t.get("name")
            .and_then(|v| v.as_str())
            .unwrap_or("half-space"),
        round6(floor)
    ));
}

/// How much lower than the template's `scene init` makes the obstacles: every box or
/// upright cylinder of an obstacle (or of a compound's parts) standing from below
/// `keep_above` to above it (a wall, a post) has its top lowered by `by`, but not below
/// `keep_above`; its bottom stays. Both in the template's units, before it is scaled to
/// the arm. Half-spaces, meshes, turned parts and parts wholly above `keep_above` (a board
/// overhead, which lowering would thin away) are left alone.
///
/// With `mirrored`, the template is first mirrored left to right (y → −y: positions,
/// half-space normals, orientations `R → M R M` with `M = diag(1, −1, 1)`, i.e. rpy
/// `(r, p, y) → (−r, p, −y)`, and the template's start pose the same way): the same task for an
/// arm whose forearm runs beside its tool on the side the template's walls are (the UR5e's,
/// on shelf-l's side board).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallLowering {
    /// How far the tops come down (m).
    pub by: f64,
    /// The height no top is lowered below (m): the objects' highest top.
    pub keep_above: f64,
    /// The template mirrored left to right first.
    pub mirrored: bool,
}

/// Mirrors a shape's or a target's pose keys left to right (see [`WallLowering`]): `xyz`'s
/// and a half-space's `point`'s and `normal`'s y negated, `rpy`'s roll and yaw negated, a
/// compound's parts and a target's `object` likewise. A mesh cannot be mirrored by its pose.
fn mirror_keys(t: &mut toml::Table) -> Result<(), String> {
    if t.get("shape").and_then(|v| v.as_str()) == Some("mesh") {
        return Err("a mesh obstacle cannot be mirrored".into());
    }
    let negate = |t: &mut toml::Table, key: &str, indices: &[usize]| {
        if let Some(toml::Value::Array(a)) = t.get_mut(key) {
            for &i in indices {
                if let Some(x) = a.get(i).and_then(number) {
                    a[i] = (-x + 0.0).into();
                }
            }
        }
    };
    for key in ["xyz", "point", "normal"] {
        negate(t, key, &[1]);
    }
    negate(t, "rpy", &[0, 2]);
    if let Some(toml::Value::Array(parts)) = t.get_mut("parts") {
        for p in parts.iter_mut().filter_map(|p| p.as_table_mut()) {
            mirror_keys(p)?;
        }
    }
    if let Some(object) = t.get_mut("object").and_then(|o| o.as_table_mut()) {
        mirror_keys(object)?;
    }
    Ok(())
}

/// Lowers `obstacle`'s parts as `lowering` says (a compound's parts each, offset by the
/// compound's own `xyz`); the most any part's top came down (m, 0 if none did).
fn lower_walls(obstacle: &mut toml::Value, lowering: &WallLowering) -> f64 {
    fn turned(t: &toml::Table) -> bool {
        t.get("rpy")
            .and_then(|v| v.as_array())
            .is_some_and(|a| a.iter().any(|v| number(v) != Some(0.0)))
    }
    fn lower(part: &mut toml::Table, base_z: f64, lowering: &WallLowering) -> f64 {
        if lowering.by <= 0.0 || turned(part) {
            return 0.0;
        }
        let (key, index) = match part.get("shape").and_then(|v| v.as_str()) {
            Some("box") => ("size", Some(2)),
            Some("cylinder") => ("length", None),
            _ => return 0.0,
        };
        let height = match index {
            Some(i) => entry(part, key, i),
            None => part.get(key).and_then(number),
        };
        let Some(height) = height else {
            return 0.0;
        };
        let centre = base_z + entry(part, "xyz", 2).unwrap_or(0.0);
        let (bottom, top) = (centre - height / 2.0, centre + height / 2.0);
        let new_top = (top - lowering.by).max(lowering.keep_above);
        if new_top >= top || bottom >= lowering.keep_above {
            return 0.0;
        }
        let new_height = round6(new_top - bottom);
        match (part.get_mut(key), index) {
            (Some(toml::Value::Array(a)), Some(i)) => a[i] = new_height.into(),
            (Some(v), None) => *v = new_height.into(),
            _ => return 0.0,
        }
        let mut xyz = part
            .get("xyz")
            .and_then(|v| v.as_array())
            .cloned()
            .unwrap_or_else(|| vec![0.0.into(); 3]);
        xyz[2] = round6((bottom + new_top) / 2.0 - base_z).into();
        part.insert("xyz".into(), toml::Value::Array(xyz));
        top - new_top
    }
    let Some(t) = obstacle.as_table_mut() else {
        return 0.0;
    };
    if turned(t) {
        return 0.0;
    }
    let base_z = entry(t, "xyz", 2).unwrap_or(0.0);
    if let Some(toml::Value::Array(parts)) = t.get_mut("parts") {
        return parts
            .iter_mut()
            .filter_map(|p| p.as_table_mut())
            .map(|p| lower(p, base_z, lowering))
            .fold(0.0, f64::max);
    }
    lower(t, 0.0, lowering)
}

/// `v` rounded to 1e-6 (µm, µrad), without a negative zero: how drafted files write numbers.
fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6 + 0.0
}

/// Scales a shape's lengths (`xyz`, `size`, `radius`, `length`, a half-space's `point`,
/// a compound's parts) by `s`; a mesh's `scale` too.
fn scale_shape(shape: &mut toml::Value, s: f64) {
    let Some(t) = shape.as_table_mut() else {
        return;
    };
    scale_keys(t, s);
    if let Some(toml::Value::Array(parts)) = t.get_mut("parts") {
        for p in parts {
            scale_shape(p, s);
        }
    }
}

/// A TOML number (float or integer) as f64.
fn number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// Entry `i` of the number array `key` of `t` (`xyz`'s z, `rpy`'s yaw, `size`'s height).
fn entry(t: &toml::Table, key: &str, i: usize) -> Option<f64> {
    t.get(key)?.as_array()?.get(i).and_then(number)
}

fn scale_keys(t: &mut toml::Table, s: f64) {
    let mesh = t.get("shape").and_then(|v| v.as_str()) == Some("mesh");
    for key in ["xyz", "size", "radius", "length", "point", "scale"] {
        if key == "scale" && !mesh {
            continue;
        }
        let scaled = match t.get(key) {
            Some(toml::Value::Array(a)) => toml::Value::Array(
                a.iter()
                    .map(|v| match number(v) {
                        Some(x) => round6(x * s).into(),
                        None => v.clone(),
                    })
                    .collect(),
            ),
            Some(v) => match number(v) {
                Some(x) => round6(x * s).into(),
                None => v.clone(),
            },
            None => continue,
        };
        t.insert(key.into(), scaled);
    }
}

/// A start nearer the true target than this fraction of the template's distance (scaled) is
/// warned of ([`start_posture`]).
pub const SHORT_APPROACH: f64 = 0.75;

/// How a start was moved from the template's (scaled) — `height` and `out` the factors on its
/// height and its distance out from the base, `extra_yaw` the tool's extra turn — naming only
/// what changed, in the order tried; empty if nothing did.
fn start_moves(height: f64, out: f64, extra_yaw: f64) -> String {
    let mut changes = Vec::new();
    if height != 1.0 {
        let way = if height > 1.0 { "raised" } else { "lowered" };
        changes.push(format!("{way} by {:.0} %", 100.0 * (1.0 - height).abs()));
    }
    if out != 1.0 {
        let way = if out > 1.0 { "out from" } else { "in towards" };
        changes.push(format!(
            "moved {way} the base by {:.0} %",
            100.0 * (out - 1.0).abs()
        ));
    }
    if extra_yaw != 0.0 {
        changes.push(format!(
            "the tool turned by {extra_yaw:.2} rad about the vertical"
        ));
    }
    let why = "(nearer postures are out of reach or in collision)";
    match changes.split_last() {
        None => String::new(),
        Some((last, [])) => format!(", {last} {why}"),
        Some((last, rest)) => format!(", {} and {last} {why}", rest.join(", ")),
    }
}

/// The warning for a start `now` m from the true target's grasp point where the template's,
/// scaled, is `template` m from it, if under [`SHORT_APPROACH`] of it: the operator's approach
/// is shorter, and the assistance has less of it to infer the target from.
fn short_approach(now: f64, template: f64) -> Option<String> {
    (now < SHORT_APPROACH * template).then(|| {
        format!(
            "start: warning: the tool starts {:.1} cm from the true target's grasp point, \
             {:.2} of the template's {:.1} cm (scaled): the operator's approach, and the \
             evidence the assistance infers the target from, are that much shorter than on \
             the template",
            100.0 * now,
            now / template,
            100.0 * template
        )
    })
}

/// The start posture: IK (from home) putting the tool where the template robot's tool is at
/// `template_start` (mirrored left to right with `mirrored`), scaled by `s`, pointing down,
/// its yaw turned by `turn`, and `clear` (of the scene and the arm itself); home if none is
/// (said in a note). A start placed under [`SHORT_APPROACH`] of the template's distance from
/// the true target's grasp point `goal` is warned of.
#[allow(clippy::too_many_arguments)]
fn start_posture(
    template_robot: &crate::RobotModel,
    template_start: &[f64],
    mirrored: bool,
    robot: &crate::RobotModel,
    s: f64,
    turn: f64,
    goal: Option<Vector3<f64>>,
    clear: &dyn Fn(&[f64]) -> bool,
    notes: &mut Vec<String>,
) -> Result<Vec<f64>, String> {
    let t = &template_robot.robot;
    crate::check_configuration(t, template_start).map_err(|e| format!("template start: {e}"))?;
    let mut data = RobotData::new(t);
    forward_kinematics(t, &mut data, template_start);
    let from = link_pose(t, &data, template_robot.tcp);
    let from = if mirrored {
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        Se3::new(m * from.rot * m, m * from.trans)
    } else {
        from
    };
    let scaled = from.trans * s;
    let task = IkTask::for_link(&robot.robot, robot.tcp);
    let mut rng = SplitMix64::new(3);
    let options = IkOptions::default();
    // Where the scaled start is out of this arm's tool-down reach or not `clear` (in
    // collision with the scene or itself), lower it in steps of 15 %, or move it in or out from the base by
    // 20 or 40 %, or turn the tool about the vertical (the wrist then hangs elsewhere); failing
    // all of those, raise it in steps of 15 % (a UR5e's wrist hangs 14 cm out over its tool,
    // into shelf-l's board wherever its tool starts below the board's top).
    use std::f64::consts::{FRAC_PI_2, PI};
    let mut blocked = 0;
    let heights = (0..12)
        .map(|k| 0.85f64.powi(k))
        .chain((1..=6).map(|k| 1.15f64.powi(k)));
    let candidates = heights.flat_map(|h| {
        [1.0, 0.8, 1.2, 0.6, 1.4]
            .into_iter()
            .flat_map(move |out| [0.0, PI, FRAC_PI_2, -FRAC_PI_2].map(|yaw| (h, out, yaw)))
    });
    for (height, out, extra_yaw) in candidates {
        let at = Vector3::new(scaled.x * out, scaled.y * out, scaled.z * height);
        let target =
            Se3::from_xyz_rpy(at.into(), [PI, 0.0, tool_yaw(&from.rot) + turn + extra_yaw]);
        let (q, _) = solve_with_restarts(
            &robot.robot,
            &task,
            &target,
            &robot.home,
            30,
            &mut rng,
            &options,
        );
        if let Some(q) = q {
            if !clear(&q) {
                blocked += 1;
                continue;
            }
            let moved = start_moves(height, out, extra_yaw);
            notes.push(format!(
                "start: the tool down at ({:.3}, {:.3}, {:.3}) m, where the template's starts, \
                 scaled{moved}{}",
                at.x,
                at.y,
                at.z,
                if blocked > 0 {
                    format!(" ({blocked} postures before it were in collision)")
                } else {
                    String::new()
                }
            ));
            if let Some(goal) = goal {
                notes.extend(short_approach((at - goal).norm(), (scaled - goal).norm()));
            }
            return Ok(q);
        }
    }
    notes.push(format!(
        "start: home (no IK solution puts the tool down at ({:.3}, {:.3}, {:.3}) m, or lower, \
         nearer, farther or higher, clear of the arm itself and of the scene: {blocked} were in \
         collision)",
        scaled.x, scaled.y, scaled.z
    ));
    Ok(robot.home.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moved_start_names_only_what_changed_and_a_short_approach_is_warned_of() {
        assert_eq!(start_moves(1.0, 1.0, 0.0), "");
        let why = "(nearer postures are out of reach or in collision)";
        assert_eq!(
            start_moves(0.85f64.powi(5), 1.2, 0.0),
            format!(", lowered by 56 % and moved out from the base by 20 % {why}")
        );
        assert_eq!(
            start_moves(1.0, 0.8, 0.0),
            format!(", moved in towards the base by 20 % {why}")
        );
        assert_eq!(
            start_moves(1.15, 0.6, -std::f64::consts::FRAC_PI_2),
            format!(
                ", raised by 15 %, moved in towards the base by 40 % and the tool turned by \
                 -1.57 rad about the vertical {why}"
            )
        );
        // The SO-101's shelf: 7.0 cm against the template's 18.4 (0.38); at 0.75 and over, none.
        let note = short_approach(0.070, 0.184).unwrap();
        assert!(
            note.contains("7.0 cm") && note.contains("0.38 of the template's 18.4 cm"),
            "{note}"
        );
        assert_eq!(short_approach(0.75 * 0.184, 0.184), None);
        assert_eq!(short_approach(0.2, 0.184), None);
    }

    fn panda_urdf() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda.urdf")
    }

    #[test]
    fn the_panda_draft_names_its_tcp_hand_and_a_tool_down_home_inside_the_limits() {
        let urdf = panda_urdf();
        let draft = draft_robot_file(
            &urdf,
            &urdf.with_extension("toml"),
            &DraftOptions::default(),
        )
        .unwrap();
        assert!(draft.text.contains("tcp = \"panda_tcp\""), "{}", draft.text);
        // Every draft has the commented `armature` key; the Panda's joints need no note.
        assert!(
            draft.text.contains("\n# armature = 0.028\n"),
            "{}",
            draft.text
        );
        assert!(!draft.notes.iter().any(|n| n.starts_with("armature")));
        assert!(
            !draft.text.contains("tcp_offset"),
            "panda_tcp's z is the approach axis"
        );
        assert!(draft.text.contains("closed = [0, 0]"), "{}", draft.text);
        // MoveIt's "never" rule on the URDF's primitives: the base and link2 cannot touch;
        // the hand can fold back onto the base.
        assert!(draft.text.contains(
            "[\"panda_link0\", \"panda_link2\"], # never touching in 10000 random configurations"
        ));
        assert!(!draft.text.contains("[\"panda_link0\", \"panda_hand\"]"));
        let robot = Robot::from_urdf_file(&urdf).unwrap();
        let line = draft
            .text
            .lines()
            .find(|l| l.starts_with("home = "))
            .unwrap();
        let home: Vec<f64> = line["home = [".len()..line.len() - 1]
            .split(", ")
            .map(|v| v.parse().unwrap())
            .collect();
        crate::check_configuration(&robot, &home).unwrap();
        let mut data = RobotData::new(&robot);
        forward_kinematics(&robot, &mut data, &home);
        let tool = link_pose(&robot, &data, robot.link_index("panda_tcp").unwrap());
        // Tool down to the IK's 5 mrad.
        assert!((tool.rot * Vector3::z()).dot(&-Vector3::z()) > (5e-3f64).cos());
        assert!(tool.trans.x > 0.3 && tool.trans.z > 0.2, "{:?}", tool.trans);
    }

    /// The grip is the URDF's effort limit up to 100 N at the fingertip: the Panda's
    /// prismatic fingers (effort 100 N) keep their 100 N; the xArm gripper's revolute drive
    /// joint (effort 50 N·m, the motor's: 423 N at the tip) gets 100 N times its lever, the
    /// TCP's distance from its axis: the axis (x) 0.035 m off and 0.059098 m up the gripper
    /// base, the TCP 0.172 m up its middle, so √(0.035² + 0.112902²) = 0.118203 m and
    /// 11.820 N·m (50 before).
    #[test]
    fn the_grip_is_the_effort_limit_up_to_100_n_at_the_jaws_lever() {
        let force = |urdf: &Path| {
            let package_dirs = [urdf.with_file_name("xarm7")];
            let options = DraftOptions {
                package_dirs: &package_dirs,
                ..DraftOptions::default()
            };
            let draft = draft_robot_file(urdf, &urdf.with_extension("toml"), &options).unwrap();
            let line = draft
                .text
                .lines()
                .find(|l| l.starts_with("force = "))
                .unwrap();
            line["force = ".len()..].parse::<f64>().unwrap()
        };
        assert_eq!(force(&panda_urdf()), 100.0);
        let lever = (0.035f64.powi(2) + (0.172f64 - 0.059098).powi(2)).sqrt();
        let xarm = force(&panda_urdf().with_file_name("xarm7.urdf"));
        assert!((xarm - MAX_GRIP_FORCE * lever).abs() < 1e-6, "{xarm}");
    }

    /// A claw whose open moving jaw swings back above the TCP's depth (the Z1's) gets its TCP
    /// where the approach axis is farthest from both jaws, between them: a fixed face at
    /// x = −0.01 m and the moving jaw at x = m, at `depths` (the TCP at 0.11 m), give the
    /// middle — also for a narrow claw, where the farthest point of the search lies beyond
    /// the moving jaw (the first version chose 0.09 m there), and for a jaw wholly above the
    /// axis segment; no moving point on the open side gives `None` (the caller's 2 cm). The
    /// rule before put it 2 cm off the fixed face, at 0.01 m, whatever the claw.
    #[test]
    fn a_claw_open_past_the_tcp_depth_gets_the_tcp_in_the_widest_gap() {
        let (local, open) = (Vector3::z(), Vector3::x());
        let along = 0.11;
        let claw = |m: f64, depths: std::ops::RangeInclusive<usize>| {
            let mut jaws: Vec<(Vector3<f64>, f64, bool)> = (0..=40)
                .map(|k| (Vector3::new(-0.01, 0.0, 0.09 + 0.001 * k as f64), 0.0, true))
                .collect();
            jaws.extend(depths.map(|k| (Vector3::new(m, 0.0, 0.001 * k as f64), 0.0, false)));
            widest_gap(&jaws, &local, &open, along, -0.01)
        };
        for (m, depths, middle) in [
            (0.07, 50..=105, 0.03),
            (0.03, 50..=105, 0.01),
            (0.05, 50..=105, 0.02),
        ] {
            let gap = claw(m, depths).unwrap();
            assert!((gap - middle).abs() < 1e-9, "moving jaw at {m}: {gap}");
        }
        // A jaw from 0 to 3 cm deep, 6 cm above the segment: between the jaws, not past them.
        let gap = claw(0.07, 0..=30).unwrap();
        assert!(gap > -0.01 && gap < 0.07, "{gap}");
        // Every moving point on the fixed side of the face: nothing to centre between.
        assert_eq!(claw(-0.05, 50..=105), None);
    }

    /// A joint moving less than [`LIGHT_JOINT`] at home is said to need its drive's armature
    /// (the UR5e's wrist 3, 1.3e-4 kg·m²); the Panda's lightest, joint 7 at 6.8e-3, is not.
    #[test]
    fn a_light_arm_joint_is_reported_for_its_missing_armature() {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let ur5e = Robot::from_urdf_file(repo.join("robots/ur5e.urdf")).unwrap();
        let home = [0.0, -1.2, 1.6, -1.97, -1.571, 0.0];
        let arm: Vec<usize> = (0..6).collect();
        let (j, inertia) = lightest_joint(&ur5e, &arm, &home).expect("a light wrist");
        assert_eq!(ur5e.joints()[j].name, "wrist_3_joint");
        assert!((1e-4..2e-4).contains(&inertia), "{inertia}");
        let panda = Robot::from_urdf_file(panda_urdf()).unwrap();
        let home = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.04, 0.04];
        assert_eq!(
            lightest_joint(&panda, &(0..7).collect::<Vec<_>>(), &home),
            None
        );
    }

    /// A TCP link whose z is not the approach axis gets a `tcp_offset` turning it there
    /// (here the approach axis is taken as the Panda flange's y).
    #[test]
    fn a_tcp_whose_z_is_not_the_approach_axis_gets_an_offset_onto_it() {
        let robot = Robot::from_urdf_file(panda_urdf()).unwrap();
        let hand = robot.link_index("panda_link8").unwrap();
        let mut data = RobotData::new(&robot);
        forward_kinematics(&robot, &mut data, &robot.middle_configuration());
        let tool = link_pose(&robot, &data, hand);
        // The approach axis in the base frame, turned a quarter away from the link's z.
        let axis = tool.rot * Vector3::y();
        let mut notes = Vec::new();
        let offset = tcp_offset(
            &robot,
            &data,
            hand,
            &tool,
            &axis,
            true,
            &[],
            &[],
            &[],
            &mut notes,
        )
        .unwrap();
        let z = tool.rot * offset.rot * Vector3::z();
        assert!((z - axis).norm() < 1e-12, "{z} vs {axis}");
        assert!(
            notes[0].starts_with("tcp_offset: xyz [0.0, 0.0, 0.0]"),
            "{notes:?}"
        );
        let z = tool.rot * Vector3::z();
        let aligned = tcp_offset(
            &robot,
            &data,
            hand,
            &tool,
            &z,
            true,
            &[],
            &[],
            &[],
            &mut notes,
        );
        assert!(aligned.is_none());
    }

    /// The OBJ text of the box `lo`…`hi` (8 corners, 12 triangles).
    fn box_obj(lo: [f64; 3], hi: [f64; 3]) -> String {
        let mut text = String::new();
        for i in 0..8 {
            let c = |k: usize| if i >> k & 1 == 1 { hi[k] } else { lo[k] };
            text += &format!("v {} {} {}\n", c(0), c(1), c(2));
        }
        for f in [
            [1, 3, 2],
            [2, 3, 4],
            [5, 6, 7],
            [6, 8, 7],
            [1, 2, 5],
            [2, 6, 5],
            [3, 7, 4],
            [4, 7, 8],
            [1, 5, 3],
            [3, 5, 7],
            [2, 4, 6],
            [4, 8, 6],
        ] {
            text += &format!("f {} {} {}\n", f[0], f[1], f[2]);
        }
        text
    }

    /// The Panda with its right finger made a jaw fixed to the hand (y −0.03 … −0.01 m,
    /// z 0.058 … 0.108 m) and its left finger's collision a box (y 0 … 0.02 m, z 0.002 …
    /// 0.052 m from the finger joint at z 0.0584 m), no tool frame named; `edit` changes the
    /// URDF's text before it is written to `dir`/claw.urdf (returned).
    fn claw_urdf(dir: &Path, edit: impl Fn(String) -> String) -> std::path::PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let text = std::fs::read_to_string(panda_urdf()).unwrap();
        let cut = |text: &str, from: &str, to: &str| {
            let a = text.find(from).unwrap();
            let b = a + text[a..].find(to).unwrap() + to.len();
            format!("{}{}", &text[..a], &text[b..])
        };
        let text = cut(&text, "<link name=\"panda_rightfinger\">", "</joint>");
        let text = cut(&text, "<link name=\"panda_tcp\"/>", "</joint>");
        let fixed_jaw =
            "<collision><geometry><mesh filename=\"fixed.obj\"/></geometry></collision>";
        let hand = text.find("<link name=\"panda_hand\">").unwrap();
        let end = hand + text[hand..].find("</link>").unwrap();
        let text = format!("{}{fixed_jaw}\n  {}", &text[..end], &text[end..]);
        let moving_jaw =
            "<collision><geometry><mesh filename=\"moving.obj\"/></geometry></collision>";
        let a = text.find("<link name=\"panda_leftfinger\">").unwrap();
        let b = a + text[a..].find("<collision>").unwrap();
        let c = b + text[b..].find("</collision>").unwrap() + "</collision>".len();
        let text = format!("{}{moving_jaw}{}", &text[..b], &text[c..]);
        std::fs::write(
            dir.join("fixed.obj"),
            box_obj([-0.01, -0.03, 0.058], [0.01, -0.01, 0.108]),
        )
        .unwrap();
        std::fs::write(
            dir.join("moving.obj"),
            box_obj([-0.01, 0.0, 0.002], [0.01, 0.02, 0.052]),
        )
        .unwrap();
        let urdf = dir.join("claw.urdf");
        std::fs::write(&urdf, edit(text)).unwrap();
        urdf
    }

    /// A claw — one jaw, named as a finger, closing on a jaw fixed to the hand, with no tool
    /// frame named — gets its TCP on the hand, 2 cm short of the jaws' tips and midway
    /// between the fixed jaw's face and the open moving jaw's (the Panda with its right
    /// finger made a fixed jaw: tips at 0.1104 m, the fixed face at y = −0.01 m, the moving
    /// face at y = 0.0392 m, the finger open 2 % short of its 0.04 m limit: y = 0.0146 m;
    /// before, 2 cm off the fixed face, y = 0.01 m).
    #[test]
    fn a_claw_gets_its_tcp_between_the_jaws_near_their_tips() {
        let dir = std::env::temp_dir().join(format!("spin-claw-{}", std::process::id()));
        let urdf = claw_urdf(&dir, |text| text);
        let draft =
            draft_robot_file(&urdf, &dir.join("claw.toml"), &DraftOptions::default()).unwrap();
        assert!(
            draft.text.contains("tcp = \"panda_hand\""),
            "{}",
            draft.text
        );
        assert!(
            draft
                .text
                .contains("tcp_offset = { xyz = [0, 0.0146, 0.0904], rpy = [0, 0, 0] }"),
            "{}\n{:?}",
            draft.text,
            draft.notes
        );
        assert!(
            draft.text.contains("joints = [\"panda_finger_joint1\"]"),
            "{}",
            draft.text
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A tool frame named as one is trusted only where its approach axis passes between the
    /// open jaws: the claw fixture (an unnamed TCP there is placed at (0, 0.0146, 0.0904) m
    /// on the hand) with a link `tool_frame` fixed to the hand. On the jaws' axis, 3 cm
    /// deeper, at (0, 0.0146, 0.12), it is kept as it is (0 cm across the axis); 5 cm to the
    /// fixed jaw's side, at (0, −0.05, 0.1) — as the SO-101's published `gripper_frame_link`
    /// passes 4.1 cm from the middle of its jaws' gap — its `tcp_offset` moves it to that
    /// point, (0, 0.0646, −0.0096) from it (6.5 cm across the axis), with a note, and turned
    /// 90° about its z by (0.0646, 0, −0.0096), in its own axes; on the axis but with its x as
    /// the approach axis (turned −90° about y), only turned back (rpy (0, π/2, 0)), not
    /// moved; given with `--tcp`, it stays, with a warning.
    #[test]
    fn a_tool_frame_off_the_jaws_is_moved_between_them_unless_given() {
        let dir = std::env::temp_dir().join(format!("spin-toolframe-{}", std::process::id()));
        let draft_at = |at: &str, rpy: &str, tcp: Option<&str>| {
            let frame = format!(
                "<link name=\"tool_frame\"/>\n<joint name=\"tool_frame_joint\" type=\"fixed\">\n\
                 <origin xyz=\"{at}\" rpy=\"{rpy}\"/><parent link=\"panda_hand\"/>\
                 <child link=\"tool_frame\"/></joint>\n</robot>"
            );
            let urdf = claw_urdf(&dir, |text| text.replace("</robot>", &frame));
            let options = DraftOptions {
                tcp,
                ..DraftOptions::default()
            };
            draft_robot_file(&urdf, &dir.join("claw.toml"), &options).unwrap()
        };
        let draft = |at: &str, tcp: Option<&str>| draft_at(at, "0 0 0", tcp);
        let draft_turned = |at: &str, rpy: &str| draft_at(at, rpy, None);
        let on_axis = draft("0 0.0146 0.12", None);
        assert!(
            on_axis.text.contains("tcp = \"tool_frame\""),
            "{}",
            on_axis.text
        );
        assert!(!on_axis.text.contains("tcp_offset ="), "{}", on_axis.text);
        let off = draft("0 -0.05 0.1", None);
        assert!(off.text.contains("tcp = \"tool_frame\""), "{}", off.text);
        assert!(
            off.text
                .contains("tcp_offset = { xyz = [0, 0.0646, -0.0096], rpy = [0, 0, 0] }"),
            "{}\n{:?}",
            off.text,
            off.notes
        );
        assert!(
            off.notes
                .iter()
                .any(|n| n.contains("passes 6.5 cm from where the open jaws")),
            "{:?}",
            off.notes
        );
        // The same frame turned 90° about its z: the move is in its own axes.
        let turned = draft_turned("0 -0.05 0.1", "0 0 1.5707963267948966");
        assert!(
            turned
                .text
                .contains("tcp_offset = { xyz = [0.0646, 0, -0.0096], rpy = [0, 0, 0] }"),
            "{}\n{:?}",
            turned.text,
            turned.notes
        );
        // A frame on the jaws' axis whose x, not z, is the approach axis (its z turned a
        // quarter about y, onto the hand's −x): an offset turning it, nothing moved.
        // R_y(−π/2) R_y(π/2) = I: the TCP's z is the hand's, the approach axis.
        let x_approach = draft_turned("0 0.0146 0.12", "0 -1.5707963267948966 0");
        assert!(
            x_approach.text.contains("tcp = \"tool_frame\"")
                && x_approach
                    .text
                    .contains("tcp_offset = { xyz = [0, 0, 0], rpy = [0, 1.570796, 0] }"),
            "{}\n{:?}",
            x_approach.text,
            x_approach.notes
        );
        assert!(
            !x_approach.notes.iter().any(|n| n.contains("passes")),
            "{:?}",
            x_approach.notes
        );
        let given = draft("0 -0.05 0.1", Some("tool_frame"));
        assert!(!given.text.contains("tcp_offset ="), "{}", given.text);
        assert!(
            given
                .notes
                .iter()
                .any(|n| n.starts_with("tcp: warning:") && n.contains("6.5 cm")),
            "{:?}",
            given.notes
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A revolute claw's grip is 100 N times the lever of the TCP as written, placed with the
    /// hand open: the claw above with its moving jaw turning about x through the finger
    /// joint's origin (0, 0, 0.0584) m on the hand, −0.6 … 0 rad (closed at 0, its tip
    /// nearest the fixed jaw; effort 100 N·m, over the cap). The lever is the written
    /// offset's distance from that axis, √(y² + (z − 0.0584)²); the offset is written to
    /// 0.1 mm, so the force to 100 N × 5e-5 m·√2 < 0.01 N·m. Measured from the TCP's first
    /// place, with the jaw half open, it was off by more.
    #[test]
    fn a_revolute_claws_grip_is_from_the_tcp_as_written() {
        let dir = std::env::temp_dir().join(format!("spin-claw-grip-{}", std::process::id()));
        let urdf = claw_urdf(&dir, |text| {
            let a = text.find("<joint name=\"panda_finger_joint1\"").unwrap();
            let b = a + text[a..].find("</joint>").unwrap();
            let joint = text[a..b]
                .replace("type=\"prismatic\"", "type=\"revolute\"")
                .replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"1 0 0\"/>")
                .replace("lower=\"0\" upper=\"0.04\"", "lower=\"-0.6\" upper=\"0\"");
            format!("{}{joint}{}", &text[..a], &text[b..])
        });
        let draft =
            draft_robot_file(&urdf, &dir.join("claw.toml"), &DraftOptions::default()).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let value = |key: &str| {
            let line = draft.text.lines().find(|l| l.starts_with(key)).unwrap();
            line[key.len()..].to_string()
        };
        let xyz: Vec<f64> = value("tcp_offset = { xyz = [")
            .split(']')
            .next()
            .unwrap()
            .split(", ")
            .map(|v| v.parse().unwrap())
            .collect();
        let force: f64 = value("force = ").parse().unwrap();
        let lever = xyz[1].hypot(xyz[2] - 0.0584);
        assert!(
            (force - MAX_GRIP_FORCE * lever).abs() < 0.01,
            "force {force}, lever {lever}: {}\n{:?}",
            draft.text,
            draft.notes
        );
    }

    /// A finger opens 2 % short of its far limit; a revolute jaw at most 60° from closed (the
    /// SO-101's −0.175 … 1.745 rad jaw opened to 1.707 rad, 98°, and swept into the next
    /// object; now to 0.873), whichever limit it closes at. Narrower ranges are unchanged.
    #[test]
    fn a_revolute_jaw_opens_at_most_60_degrees_and_a_finger_2_percent_short() {
        let close = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() + (a.1 - b.1).abs() < 1e-12;
        let third = std::f64::consts::FRAC_PI_3;
        assert!(close(
            closed_and_open(-0.174533, 1.74533, true, true),
            (-0.174533, -0.174533 + third)
        ));
        assert!(close(
            closed_and_open(-1.539, 0.0, false, true),
            (0.0, -third)
        ));
        // The xArm gripper's drive joint (0 … 0.85 rad): 2 % short, under 60°.
        assert!(close(
            closed_and_open(0.0, 0.85, false, true),
            (0.85, 0.017)
        ));
        // A prismatic finger is not capped.
        assert!(close(
            closed_and_open(0.0, 0.04, true, false),
            (0.0, 0.0392)
        ));
    }

    /// A robot file names the URDF and package folders relative to its own folder: a bare
    /// file name's folder is the current one, and `..` in a folder is resolved, not counted.
    #[test]
    fn names_are_relative_to_the_resolved_folder() {
        assert_eq!(
            relative(Path::new("Cargo.toml"), Path::new("")),
            "Cargo.toml"
        );
        let dir = std::env::temp_dir().join(format!("spin-relative-{}", std::process::id()));
        for d in ["a/sub", "a/x", "pkgs"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        assert_eq!(
            relative(&dir.join("pkgs"), &dir.join("a/sub/../x")),
            Path::new("..")
                .join("..")
                .join("pkgs")
                .display()
                .to_string()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `package://` meshes found in a package folder given to the draft (`--package-dir`)
    /// make the draft's `package_dirs`, relative to the robot file, and the file loads with
    /// them; without the folder (and no ROS_PACKAGE_PATH) the draft is refused, naming the mesh.
    #[test]
    fn a_package_folder_given_to_the_draft_is_written_as_package_dirs() {
        let dir = std::env::temp_dir().join(format!("spin-package-dirs-{}", std::process::id()));
        let meshes = dir.join("pkgs/demo_pkg/meshes");
        std::fs::create_dir_all(&meshes).unwrap();
        std::fs::create_dir_all(dir.join("robots")).unwrap();
        std::fs::write(
            meshes.join("block.obj"),
            box_obj([-0.02, -0.02, 0.0], [0.02, 0.02, 0.1]),
        )
        .unwrap();
        let text = std::fs::read_to_string(panda_urdf()).unwrap();
        let a = text.find("<link name=\"panda_link3\">").unwrap();
        let b = a + text[a..].find("<collision>").unwrap();
        let c = b + text[b..].find("</collision>").unwrap() + "</collision>".len();
        let mesh = "<collision><geometry><mesh filename=\"package://demo_pkg/meshes/block.obj\"/>\
                    </geometry></collision>";
        let urdf = dir.join("robots/arm.urdf");
        std::fs::write(&urdf, format!("{}{mesh}{}", &text[..b], &text[c..])).unwrap();
        let out = dir.join("robots/arm.toml");
        if std::env::var_os("ROS_PACKAGE_PATH").is_none() {
            let err = draft_robot_file(&urdf, &out, &DraftOptions::default()).unwrap_err();
            assert!(err.contains("block.obj"), "{err}");
        }
        let dirs = [dir.join("pkgs")];
        let options = DraftOptions {
            package_dirs: &dirs,
            ..DraftOptions::default()
        };
        let draft = draft_robot_file(&urdf, &out, &options).unwrap();
        assert!(
            draft.text.contains("package_dirs = [\"../pkgs\"]"),
            "{}",
            draft.text
        );
        std::fs::write(&out, &draft.text).unwrap();
        let model = crate::RobotModel::load(&out).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            model
                .hulls
                .iter()
                .any(|h| model.robot.links()[h.link].name == "panda_link3"),
            "the package's mesh is panda_link3's collision"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A robot file's `tcp_offset` adds the frame `spin_tcp` at that offset and makes it the
    /// TCP.
    #[test]
    fn a_robot_file_tcp_offset_adds_the_tool_frame() {
        let dir = std::env::temp_dir().join(format!("spin-tcp-offset-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("r.toml");
        let body = format!(
            "urdf = {:?}\ntcp = \"panda_hand\"\ntcp_offset = {{ xyz = [0, 0, 0.1034], rpy = [0, 0, 0.5] }}\n",
            panda_urdf().display().to_string()
        );
        std::fs::write(&file, body).unwrap();
        let model = crate::RobotModel::load(&file).unwrap();
        let r = &model.robot;
        assert_eq!(r.links()[model.tcp].name, crate::robot::TCP_FRAME);
        let mut data = RobotData::new(r);
        forward_kinematics(r, &mut data, &model.home);
        let hand = link_pose(r, &data, r.link_index("panda_hand").unwrap());
        let want = hand.compose(&Se3::from_xyz_rpy([0.0, 0.0, 0.1034], [0.0, 0.0, 0.5]));
        let got = link_pose(r, &data, model.tcp);
        assert!((got.trans - want.trans).norm() < 1e-15 && (got.rot - want.rot).norm() < 1e-15);
        // The bundled panda_tcp is that frame without the turn.
        let tcp = link_pose(r, &data, r.link_index("panda_tcp").unwrap());
        assert!((tcp.trans - got.trans).norm() < 1e-12);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[cfg(test)]
mod wall_tests {
    use super::*;

    /// shelf-l's L: a compound of two boxes 0.3 m tall standing on the table, objects' tops
    /// at 0.1 m; a post (an upright cylinder), a turned box and the table.
    const SCENE: &str = r#"
[[obstacle]]
name = "table"
shape = "halfspace"
normal = [0, 0, 1]

[[obstacle]]
name = "shelf"
shape = "compound"
xyz = [0, 0, 0.01]
[[obstacle.parts]]
shape = "box"
size = [0.02, 0.44, 0.3]
xyz = [0.5, 0.12, 0.14]
[[obstacle.parts]]
shape = "box"
size = [0.25, 0.02, 0.05]
xyz = [0.62, -0.1, 0.015]

[[obstacle]]
name = "post"
shape = "cylinder"
radius = 0.02
length = 0.2
xyz = [0.4, 0, 0.1]

[[obstacle]]
name = "turned"
shape = "box"
size = [0.1, 0.1, 0.3]
xyz = [0.3, 0.3, 0.15]
rpy = [0.1, 0, 0]

[[obstacle]]
name = "overhead"
shape = "box"
size = [0.3, 0.3, 0.02]
xyz = [0.5, 0, 0.4]
"#;

    /// Mirroring left to right negates the y of every position, point and normal and the roll
    /// and yaw of every rpy (`M R M` for `M = diag(1, −1, 1)`: `M Rz(ψ) M = Rz(−ψ)`,
    /// `M Ry(θ) M = Ry(θ)`, `M Rx(φ) M = Rx(−φ)`), in compounds' parts and targets' objects
    /// too, and refuses a mesh (a mesh's mirror image is not a pose of it).
    #[test]
    fn mirroring_negates_y_and_the_roll_and_yaw() {
        let mut doc: toml::Table = "[[obstacle]]\nshape = \"compound\"\nxyz = [0.1, 0.2, 0.3]\n\
             [[obstacle.parts]]\nshape = \"box\"\nsize = [1, 2, 3]\nxyz = [0.4, -0.5, 0.6]\n\
             rpy = [0.1, 0.2, 0.3]\n[[obstacle]]\nshape = \"halfspace\"\nnormal = [0, 1, 0]\n\
             point = [0, 0.25, 0]\n[[target]]\nxyz = [0.5, 0.125, 0.0625]\nrpy = [3.0, 0, 0.5]\n\
             object = { shape = \"box\", size = [0.1, 0.1, 0.1], xyz = [0, 0.01, 0.02] }\n"
            .parse()
            .unwrap();
        for key in ["obstacle", "target"] {
            let Some(toml::Value::Array(items)) = doc.get_mut(key) else {
                panic!()
            };
            for t in items.iter_mut().filter_map(|t| t.as_table_mut()) {
                mirror_keys(t).unwrap();
            }
        }
        let nums = |v: &toml::Value| -> Vec<f64> {
            v.as_array().unwrap().iter().filter_map(number).collect()
        };
        let obstacles = doc["obstacle"].as_array().unwrap();
        assert_eq!(nums(&obstacles[0]["xyz"]), [0.1, -0.2, 0.3]);
        let part = &obstacles[0]["parts"].as_array().unwrap()[0];
        assert_eq!(nums(&part["xyz"]), [0.4, 0.5, 0.6]);
        assert_eq!(nums(&part["rpy"]), [-0.1, 0.2, -0.3]);
        assert_eq!(nums(&part["size"]), [1.0, 2.0, 3.0]);
        assert_eq!(nums(&obstacles[1]["normal"]), [0.0, -1.0, 0.0]);
        assert_eq!(nums(&obstacles[1]["point"]), [0.0, -0.25, 0.0]);
        let target = &doc["target"].as_array().unwrap()[0];
        assert_eq!(nums(&target["xyz"]), [0.5, -0.125, 0.0625]);
        assert_eq!(nums(&target["rpy"]), [-3.0, 0.0, -0.5]);
        assert_eq!(nums(&target["object"]["xyz"]), [0.0, -0.01, 0.02]);
        let mut mesh: toml::Table = "shape = \"mesh\"\nfile = \"a.stl\"\n".parse().unwrap();
        assert!(mirror_keys(&mut mesh).unwrap_err().contains("mesh"));
    }

    /// The SCENE lowered by `by` (objects' tops at 0.1 m), and each obstacle's drop, rounded to µm.
    fn lowered(by: f64) -> (toml::Table, Vec<f64>) {
        let mut doc: toml::Table = SCENE.parse().unwrap();
        let lowering = WallLowering {
            by,
            keep_above: 0.1,
            mirrored: false,
        };
        let Some(toml::Value::Array(obstacles)) = doc.get_mut("obstacle") else {
            panic!()
        };
        let drops = obstacles
            .iter_mut()
            .map(|o| round6(lower_walls(o, &lowering)))
            .collect();
        (doc, drops)
    }

    /// `[obstacle, key]`'s numbers, of the `k`-th part if the obstacle is a compound.
    fn at(doc: &toml::Table, path: [&str; 2], k: usize) -> Vec<f64> {
        let obstacles = doc["obstacle"].as_array().unwrap();
        let o = obstacles
            .iter()
            .find(|o| o["name"].as_str() == Some(path[0]))
            .unwrap();
        let t = match o.get("parts") {
            Some(parts) => &parts.as_array().unwrap()[k],
            None => o,
        };
        match &t[path[1]] {
            toml::Value::Array(a) => a.iter().filter_map(number).collect(),
            v => vec![number(v).unwrap()],
        }
    }

    #[test]
    fn tops_come_down_bottoms_stay_and_nothing_goes_below_the_objects() {
        // The drops: table, shelf, post, turned, overhead (a board wholly above the objects,
        // which lowering would thin away).
        let (doc, drops) = lowered(0.06);
        assert_eq!(drops, [0.0, 0.06, 0.06, 0.0, 0.0]);
        // The shelf's board (compound at z 0.01): 0 … 0.3 → 0 … 0.24.
        assert_eq!(at(&doc, ["shelf", "size"], 0), [0.02, 0.44, 0.24]);
        assert_eq!(at(&doc, ["shelf", "xyz"], 0), [0.5, 0.12, 0.11]);
        // Its low part (top 0.05 m, under the objects' 0.1) is left.
        assert_eq!(at(&doc, ["shelf", "size"], 1), [0.25, 0.02, 0.05]);
        // The post: 0 … 0.2 → 0 … 0.14.
        assert_eq!(at(&doc, ["post", "length"], 0), [0.14]);
        assert_eq!(at(&doc, ["post", "xyz"], 0), [0.4, 0.0, 0.07]);
        // Lowered by more than is above the objects: tops at 0.1.
        let (doc, drops) = lowered(0.5);
        assert_eq!(at(&doc, ["shelf", "size"], 0), [0.02, 0.44, 0.1]);
        assert_eq!(at(&doc, ["post", "length"], 0), [0.1]);
        assert_eq!(at(&doc, ["overhead", "size"], 0), [0.3, 0.3, 0.02]);
        // The drops say how far each came (the board 0.2, the post 0.1).
        assert_eq!(drops, [0.0, 0.2, 0.1, 0.0, 0.0]);
        // Not at all.
        let (doc, drops) = lowered(0.0);
        assert_eq!(drops, [0.0; 5]);
        assert_eq!(doc, SCENE.parse::<toml::Table>().unwrap());
    }
}

#[cfg(test)]
mod srdf_tests {
    use super::*;

    /// An SRDF's "Never" pair is kept, its "Adjacent" one left to the loader, one naming a
    /// link the URDF lacks skipped; a pair without link2 is an error at its line.
    #[test]
    fn srdf_disable_collisions_become_allowed_pairs() {
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda.urdf");
        let robot = Robot::from_urdf_file(&urdf).unwrap();
        let dir = std::env::temp_dir().join(format!("spin-srdf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let srdf = dir.join("p.srdf");
        std::fs::write(
            &srdf,
            "<robot name=\"panda\">\n\
             <disable_collisions link1=\"panda_link0\" link2=\"panda_link2\" reason=\"Never\"/>\n\
             <disable_collisions link1=\"panda_link0\" link2=\"panda_link1\" reason=\"Adjacent\"/>\n\
             <disable_collisions link1=\"panda_link0\" link2=\"camera\" reason=\"Never\"/>\n\
             </robot>",
        )
        .unwrap();
        let mut notes = Vec::new();
        let pairs = srdf_allowed_pairs(&robot, &srdf, &mut notes).unwrap();
        assert_eq!(
            pairs,
            vec![("panda_link0".into(), "panda_link2".into(), "Never".into())]
        );
        assert!(
            notes[0].contains("1 pairs")
                && notes[0].contains("1 adjacent")
                && notes[0].contains("1 naming")
        );
        std::fs::write(
            &srdf,
            "<robot>\n  <disable_collisions link1=\"a\"/>\n</robot>",
        )
        .unwrap();
        let e = srdf_allowed_pairs(&robot, &srdf, &mut notes).unwrap_err();
        assert!(
            e.ends_with("p.srdf:2:3: disable_collisions needs link1 and link2"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
