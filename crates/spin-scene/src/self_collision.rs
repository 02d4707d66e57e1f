//! Which sphere pairs a robot model checks for self-collision, by MoveIt Setup Assistant's
//! rules made conservative: no pair on one link or on adjacent links (rigidly joined, or
//! parent and child), none on a link pair the robot file allows or the hand's fingers both
//! move (jaws close on each other by design), none on a link pair whose
//! spheres overlap at home (the "default" rule, with a warning), and none on a link pair
//! that never comes near touching in random configurations (the "never" rule).

use crate::robot::sphere_centres;
use crate::spheres::LinkSphere;
use nalgebra::Vector3;
use spin_model::{forward_kinematics, link_pose, Robot, RobotData};
use std::collections::BTreeSet;

/// Two sphere indices (into the model's spheres), the smaller first.
type SpherePair = (usize, usize);
/// Two link indices, the smaller first.
type LinkPair = (usize, usize);

/// The sphere index pairs to check for self-collision, with the spheres at `home` for the
/// "default" rule, and warnings in `warnings` for the link pairs that rule leaves out.
pub(crate) fn self_collision_pairs(
    robot: &Robot,
    home: &[f64],
    spheres: &[LinkSphere],
    allowed: &[LinkPair],
    warnings: &mut Vec<String>,
) -> Vec<SpherePair> {
    // Self-collision candidates: spheres on links that are not rigidly joined, not parent
    // and child, and not listed as allowed; pairs already overlapping at home are taken
    // as allowed too (MoveIt's "default" rule), and said so; then the "never" rule.
    let mut data = RobotData::new(robot);
    forward_kinematics(robot, &mut data, home);
    let world = sphere_centres(robot, &data, spheres);
    let (mut pairs, overlapping) = candidate_pairs(robot, spheres, &world, allowed);
    drop_never_colliding(robot, &mut data, spheres, &mut pairs);
    warn_overlapping(robot, &overlapping, warnings);
    pairs
}

/// A link pair as a set key: smaller index first.
fn link_pair(a: usize, b: usize) -> LinkPair {
    (a.min(b), a.max(b))
}

/// Links `a` and `b` are rigidly joined (the same joint moves them) or parent and child.
fn adjacent(robot: &Robot, a: usize, b: usize) -> bool {
    let links = robot.links();
    links[a].joint == links[b].joint
        || links[a].parent.as_ref().is_some_and(|(p, _)| *p == b)
        || links[b].parent.as_ref().is_some_and(|(p, _)| *p == a)
}

/// The sphere pairs `(i, j)`, `i < j`, on links neither the same, nor [`adjacent`], nor
/// `allowed`, whose link pair has no spheres overlapping at home (centres `world`:
/// `‖c_i − c_j‖ < r_i + r_j`); and those overlapping link pairs.
fn candidate_pairs(
    robot: &Robot,
    spheres: &[LinkSphere],
    world: &[Vector3<f64>],
    allowed: &[LinkPair],
) -> (Vec<SpherePair>, BTreeSet<LinkPair>) {
    let mut pairs = Vec::new();
    let mut overlapping = BTreeSet::new();
    for i in 0..spheres.len() {
        for j in i + 1..spheres.len() {
            let (a, b) = (spheres[i].link, spheres[j].link);
            if a == b || adjacent(robot, a, b) || allowed.contains(&link_pair(a, b)) {
                continue;
            }
            if (world[i] - world[j]).norm() < spheres[i].radius + spheres[j].radius {
                overlapping.insert(link_pair(a, b));
                continue;
            }
            pairs.push((i, j));
        }
    }
    pairs.retain(|&(i, j)| !overlapping.contains(&link_pair(spheres[i].link, spheres[j].link)));
    (pairs, overlapping)
}

/// Random configurations behind the "never in collision" rule.
const NEVER_SAMPLES: usize = 2000;
/// How close (m) a link pair must come in some sample to be kept for self-collision.
const NEVER_MARGIN: f64 = 0.03;

/// MoveIt Setup Assistant's "never in collision" rule, made conservative: a link pair is
/// dropped from `pairs` only if none of its sphere pairs came within [`NEVER_MARGIN`] of
/// touching (`‖c_i − c_j‖ − r_i − r_j < NEVER_MARGIN`) in any of [`NEVER_SAMPLES`] random
/// configurations (seeded: the model is reproducible).
fn drop_never_colliding(
    robot: &Robot,
    data: &mut RobotData,
    spheres: &[LinkSphere],
    pairs: &mut Vec<SpherePair>,
) {
    let mut reachable = BTreeSet::new();
    let mut rng = spin_model::sample::SplitMix64::new(0x5e1f);
    let mut centres = vec![Vector3::zeros(); spheres.len()];
    for _ in 0..NEVER_SAMPLES {
        let q = spin_model::sample::random_configuration(robot, &mut rng);
        forward_kinematics(robot, data, &q);
        for (c, s) in centres.iter_mut().zip(spheres) {
            *c = link_pose(robot, data, s.link).transform_point(&s.center);
        }
        for &(i, j) in pairs.iter() {
            let (a, b) = (spheres[i].link, spheres[j].link);
            if (centres[i] - centres[j]).norm() - spheres[i].radius - spheres[j].radius
                < NEVER_MARGIN
            {
                reachable.insert(link_pair(a, b));
            }
        }
    }
    pairs.retain(|&(i, j)| reachable.contains(&link_pair(spheres[i].link, spheres[j].link)));
}

/// One warning per link pair left unchecked because it overlaps at home, while they can be
/// read; beyond that, one that counts them (a long chain of touching links has thousands).
fn warn_overlapping(robot: &Robot, overlapping: &BTreeSet<LinkPair>, warnings: &mut Vec<String>) {
    const LISTED: usize = 16;
    let links = robot.links();
    let names = |&(a, b): &LinkPair| format!("'{}' and '{}'", links[a].name, links[b].name);
    if overlapping.len() <= LISTED {
        for pair in overlapping {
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
}
