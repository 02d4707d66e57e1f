//! The immutable side of the policy, built once from the scene by [`Policy::new`]: the robot
//! and its tool, the collision spheres grouped per link (each group with a bounding sphere,
//! so one test culls a whole link against a part or another link), the self-collision pairs
//! sorted by link pair, the obstacle and target parts, the grasp goals and the parameters.

use crate::params::RmpParams;
use nalgebra::Vector3;
use spin_model::Robot;
use spin_scene::geometry::Part;
use spin_scene::spheres::LinkSphere;
use spin_scene::{Hand, World};
use std::ops::Range;

/// One grasp goal as the attractor sees it.
#[derive(Clone, Debug)]
pub(super) struct Goal {
    pub(super) position: Vector3<f64>,
    pub(super) approach: Vector3<f64>,
    pub(super) x_axis: Vector3<f64>,
    pub(super) symmetric: bool,
}

/// The immutable part: robot, collision model, obstacles, goals and parameters.
#[derive(Clone, Debug)]
pub struct Policy {
    /// Parameters.
    pub params: RmpParams,
    pub(super) robot: Robot,
    pub(super) tcp: usize,
    pub(super) home: Vec<f64>,
    /// The hand, if the robot has one; per joint, its finger slot in the hand.
    pub(super) hand: Option<Hand>,
    pub(super) hand_slot: Vec<Option<usize>>,
    /// Per joint, whether the hand moves it: a finger joint, or a mimic follower of one
    /// (listed in the hand or not). Not a coordinate of the geometry leaves.
    pub(super) finger: Vec<bool>,
    pub(super) spheres: Vec<LinkSphere>,
    /// Spheres that move (on links that are not fixed to the base).
    pub(super) moving: Vec<bool>,
    pub(super) gripper_sphere: Vec<bool>,
    /// Spheres grouped by link: (link, sphere range, bounding sphere centre in the link frame,
    /// bounding radius) — one test against a part or another link culls the whole group.
    pub(super) groups: Vec<LinkGroup>,
    /// The group of each sphere.
    pub(super) sphere_group: Vec<usize>,
    /// Self-collision pairs sorted by link pair, with each link pair's groups and range.
    pub(super) self_pairs: Vec<(usize, usize)>,
    pub(super) self_groups: Vec<(usize, usize, Range<usize>)>,
    pub(super) obstacle_parts: Vec<Part>,
    pub(super) target_parts: Vec<(usize, Part)>,
    pub(super) goals: Vec<Goal>,
}

/// The spheres of one link and a sphere bounding them all.
#[derive(Clone, Debug)]
pub(super) struct LinkGroup {
    pub(super) link: usize,
    pub(super) spheres: Range<usize>,
    pub(super) centre: Vector3<f64>,
    pub(super) radius: f64,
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

/// Per joint, whether `hand` moves it: its finger joints and, transitively, the mimic
/// followers of any of them.
fn finger_joints(robot: &Robot, hand: Option<&Hand>) -> Vec<bool> {
    let joints = robot.joints();
    let mut finger: Vec<bool> = (0..joints.len())
        .map(|j| hand.is_some_and(|h| h.joints.contains(&j)))
        .collect();
    // A follower's leader comes before it or after it: sweep until nothing changes.
    loop {
        let mut grew = false;
        for (j, joint) in joints.iter().enumerate() {
            if !finger[j] && joint.mimic.is_some_and(|m| finger[m.leader]) {
                finger[j] = true;
                grew = true;
            }
        }
        if !grew {
            return finger;
        }
    }
}

/// Sorts the self-collision `pairs` by the link groups of their spheres (`group_of`) and
/// returns them with each link pair's groups and range in the sorted list.
fn group_self_pairs(pairs: &[(usize, usize)], group_of: impl Fn(usize) -> usize) -> SelfPairs {
    let mut self_pairs = pairs.to_vec();
    self_pairs.sort_by_key(|&(i, j)| (group_of(i), group_of(j)));
    let mut self_groups: Vec<(usize, usize, Range<usize>)> = Vec::new();
    for (k, &(i, j)) in self_pairs.iter().enumerate() {
        let key = (group_of(i), group_of(j));
        match self_groups.last_mut() {
            Some((a, b, r)) if (*a, *b) == key => r.end = k + 1,
            _ => self_groups.push((key.0, key.1, k..k + 1)),
        }
    }
    (self_pairs, self_groups)
}

/// Self-collision sphere pairs and, per link pair, its two groups and range of pairs.
type SelfPairs = (Vec<(usize, usize)>, Vec<(usize, usize, Range<usize>)>);

impl Policy {
    /// The policy for `scene`'s robot among its obstacles and targets, its parameters scaled
    /// to the robot's size ([`RmpParams::scaled`] by the robot file's `length_scale`: the
    /// lengths times it, the metrics of the tasks on lengths over its square).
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
        let (self_pairs, self_groups) = group_self_pairs(&rm.self_pairs, group_of);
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
        let params = params.scaled(rm.length_scale);
        Policy {
            params,
            robot: rm.robot.clone(),
            tcp: rm.tcp,
            home: rm.home.clone(),
            hand: rm.hand.clone(),
            hand_slot: (0..rm.robot.dof())
                .map(|j| rm.hand.as_ref()?.joints.iter().position(|&h| h == j))
                .collect(),
            finger: finger_joints(&rm.robot, rm.hand.as_ref()),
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
}
