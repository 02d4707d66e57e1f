//! Which sphere pairs a robot model checks for self-collision, by MoveIt Setup Assistant's
//! rules made conservative: no pair on one link or on adjacent links (rigidly joined, or
//! parent and child), none on a link pair the robot file allows or the hand's fingers both
//! move (jaws close on each other by design), none on a link pair whose
//! spheres overlap at home (the "default" rule, with a warning), and none on a link pair
//! that never comes near touching in random configurations (the "never" rule, on the
//! spheres with a 3 cm margin). `robot init` writes a second, sharper "never" rule into the
//! robot file, on the collision geometry itself ([`never_touching_link_pairs`]).

use crate::robot::sphere_centres;
use crate::spheres::LinkSphere;
use nalgebra::Vector3;
use spin_model::spatial::Se3;
use spin_model::{forward_kinematics, link_pose, Geometry, Robot, RobotData};
use std::collections::BTreeSet;
use std::f64::consts::FRAC_PI_2;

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

/// Random configurations behind [`never_touching_link_pairs`], as many as MoveIt's setup
/// assistant samples by default.
pub(crate) const GEOMETRY_NEVER_SAMPLES: usize = 10_000;

/// One piece of a link's collision geometry in its link frame, with a bounding sphere.
struct Piece {
    link: usize,
    origin: spin_model::spatial::Se3,
    shape: Box<dyn parry3d_f64::shape::Shape>,
    centre: Vector3<f64>,
    radius: f64,
}

/// A URDF primitive as a parry shape with its bounding radius, in the element frame (parry's
/// cylinder is along y, URDF's along z: the caller turns it), or `None` for a mesh.
fn primitive_shape(geometry: &Geometry) -> Option<(Box<dyn parry3d_f64::shape::Shape>, f64)> {
    use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder};
    Some(match *geometry {
        Geometry::Box { size } => (
            Box::new(Cuboid::new(crate::convert::to_parry(&(size / 2.0)))),
            size.norm() / 2.0,
        ),
        Geometry::Cylinder { radius, length } => (
            Box::new(Cylinder::new(length / 2.0, radius)),
            radius.hypot(length / 2.0),
        ),
        Geometry::Capsule { radius, length } => (
            Box::new(Capsule::new_z(length / 2.0, radius)),
            radius + length / 2.0,
        ),
        Geometry::Sphere { radius } => (Box::new(Ball::new(radius)), radius),
        Geometry::Mesh { .. } => return None,
    })
}

/// MoveIt Setup Assistant's "never in collision" rule on the collision geometry itself
/// rather than on its overshooting spheres: the link pairs that move relative to each other,
/// are not parent and child, and whose collision geometry — each mesh's convex hull
/// (`hulls`) and the URDF's primitives — never touched in [`GEOMETRY_NEVER_SAMPLES`] random
/// configurations over the full joint ranges (seeded: the result is reproducible). A hull
/// encloses its mesh, so the rule errs toward checking a pair.
pub(crate) fn never_touching_link_pairs(
    robot: &Robot,
    hulls: &[crate::spheres::CollisionHull],
) -> Vec<LinkPair> {
    let mut pieces: Vec<Piece> = hulls
        .iter()
        .filter_map(|h| {
            let hull = h.polyhedron()?;
            let centre = h.points.iter().sum::<Vector3<f64>>() / h.points.len() as f64;
            let radius = h
                .points
                .iter()
                .map(|p| (p - centre).norm())
                .fold(0.0, f64::max);
            Some(Piece {
                link: h.link,
                origin: h.origin,
                shape: Box::new(hull),
                centre,
                radius,
            })
        })
        .collect();
    // Parry's cylinder axis y turned onto the element's z: a quarter turn about x.
    let y_to_z = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2);
    for (li, link) in robot.links().iter().enumerate() {
        for col in &link.collisions {
            let Some((shape, radius)) = primitive_shape(&col.geometry) else {
                continue;
            };
            let turn = match col.geometry {
                Geometry::Cylinder { .. } => *y_to_z.matrix(),
                _ => nalgebra::Matrix3::identity(),
            };
            pieces.push(Piece {
                link: li,
                origin: col.origin.compose(&Se3::new(turn, Vector3::zeros())),
                shape,
                centre: Vector3::zeros(),
                radius,
            });
        }
    }
    let links = robot.links().len();
    let of =
        |l: usize| -> Vec<usize> { (0..pieces.len()).filter(|&k| pieces[k].link == l).collect() };
    let by_link: Vec<Vec<usize>> = (0..links).map(of).collect();
    let moves_apart =
        |a: usize, b: usize| (0..robot.dof()).any(|j| robot.supports(j, a) != robot.supports(j, b));
    let mut open: Vec<LinkPair> = Vec::new();
    for a in 0..links {
        for b in a + 1..links {
            if !by_link[a].is_empty()
                && !by_link[b].is_empty()
                && !adjacent(robot, a, b)
                && moves_apart(a, b)
            {
                open.push((a, b));
            }
        }
    }
    let mut never = open.clone();
    let mut data = RobotData::new(robot);
    let mut rng = spin_model::sample::SplitMix64::new(0x6e76);
    let mut poses = vec![Se3::identity(); pieces.len()];
    for _ in 0..GEOMETRY_NEVER_SAMPLES {
        if never.is_empty() {
            break;
        }
        let q = spin_model::sample::random_configuration(robot, &mut rng);
        forward_kinematics(robot, &mut data, &q);
        for (pose, piece) in poses.iter_mut().zip(&pieces) {
            *pose = link_pose(robot, &data, piece.link).compose(&piece.origin);
        }
        never.retain(|&(a, b)| {
            let touch = by_link[a].iter().any(|&i| {
                by_link[b].iter().any(|&k| {
                    let (p, r) = (&pieces[i], &pieces[k]);
                    let apart = (poses[i].transform_point(&p.centre)
                        - poses[k].transform_point(&r.centre))
                    .norm();
                    apart <= p.radius + r.radius
                        && parry3d_f64::query::intersection_test(
                            &crate::convert::pose_to_parry(&poses[i]),
                            p.shape.as_ref(),
                            &crate::convert::pose_to_parry(&poses[k]),
                            r.shape.as_ref(),
                        )
                        .map_or(true, |hit| hit.intersecting)
                })
            });
            !touch
        });
    }
    never
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A post fixed to the base at x = 0.5 m; an arm turning about z over the full circle
    /// with a 10 cm box at x = 0.5 m (it hits the post in about 1/20 of the turn) and, on
    /// the same joint, one 12 cm up: it passes 2 cm above the post, never touching it.
    const SWEEP: &str = r#"<robot name="sweep">
      <link name="base"/>
      <link name="post"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
      <link name="arm"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
      <link name="high"><collision><origin xyz="0.5 0 0.12"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
      <joint name="fix" type="fixed"><parent link="base"/><child link="post"/></joint>
      <joint name="turn" type="revolute"><parent link="base"/><child link="arm"/>
        <axis xyz="0 0 1"/><limit lower="-3.14159" upper="3.14159" effort="1" velocity="1"/></joint>
      <joint name="carry" type="fixed"><parent link="arm"/><child link="high"/></joint>
    </robot>"#;

    #[test]
    fn geometry_that_never_touches_is_a_never_pair_and_geometry_that_can_is_not() {
        let robot = Robot::from_urdf_str(SWEEP).unwrap();
        let paths = crate::spheres::MeshPaths::new(std::path::Path::new("."), Vec::new());
        let (spheres, hulls) = crate::spheres::generate(
            &robot,
            &paths,
            false,
            &[],
            &crate::fit::FitOptions::default(),
            &mut Vec::new(),
            None,
        )
        .unwrap();
        let id = |name: &str| robot.link_index(name).unwrap();
        let ordered = |a: usize, b: usize| (a.min(b), a.max(b));
        let never = never_touching_link_pairs(&robot, &hulls);
        // arm–high share every joint (no relative motion) and are not candidates.
        assert_eq!(never, vec![ordered(id("post"), id("high"))]);
        // The loader's rule on the spheres keeps post–high: their 2 cm gap is inside its
        // 3 cm margin (and the box spheres overshoot), which is why `robot init` adds this one.
        let kept = self_collision_pairs(&robot, &[3.0], &spheres, &[], &mut Vec::new());
        assert!(kept.iter().any(|&(i, j)| {
            ordered(spheres[i].link, spheres[j].link) == ordered(id("post"), id("high"))
        }));
    }
}
