//! The leaves' task maps against finite differences along q(t) = q + t q̇ (so q̈ = 0):
//! first derivative = J q̇, second derivative = J̇ q̇.
//!
//! Central differences with h = 1e-4 on O(1) quantities: truncation h²·|x⁗| ≈ 1e-8, rounding
//! ε·|x|/h² ≈ 2e-8 for the second difference; bars of 1e-6 (rates) and 1e-5 (curvatures) sit
//! above both and far below a missing term (centripetal or normal-turning terms are O(0.1–1)
//! at |q̇| ~ 1 rad/s).

use nalgebra::{Matrix3xX, Matrix6xX, Vector3};
use parry3d_f64::math::Vector;
use parry3d_f64::shape::{Ball, Cuboid, Cylinder};
use spin_model::sample::{random_configuration, random_velocity, SplitMix64};
use spin_model::spatial::Se3;
use spin_model::*;
use spin_rmp::maps;
use spin_scene::geometry::{Part, Shape};

fn panda() -> Robot {
    Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/panda.urdf"
    ))
    .unwrap()
}

const H: f64 = 1e-4;

fn along(q: &[f64], qd: &[f64], t: f64) -> Vec<f64> {
    q.iter().zip(qd).map(|(a, b)| a + t * b).collect()
}

/// A point of `link` at q, in the base frame.
fn point(
    robot: &Robot,
    data: &mut RobotData,
    q: &[f64],
    link: usize,
    p: &Vector3<f64>,
) -> Vector3<f64> {
    forward_kinematics(robot, data, q);
    link_pose(robot, data, link).transform_point(p)
}

#[test]
fn axis_map_rate_and_curvature() {
    let robot = panda();
    let tcp = robot.link_index("panda_tcp").unwrap();
    let mut data = RobotData::new(&robot);
    let mut rng = SplitMix64::new(21);
    let mut jac6 = Matrix6xX::zeros(robot.dof());
    let mut jac_ang = Matrix3xX::zeros(robot.dof());
    let mut jac = Matrix3xX::zeros(robot.dof());
    for _ in 0..20 {
        let q = random_configuration(&robot, &mut rng);
        let qd = random_velocity(&robot, &mut rng, 1.5);
        forward_kinematics_with_velocity(&robot, &mut data, &q, &qd);
        point_jacobian(&robot, &data, tcp, &Vector3::zeros(), &mut jac6);
        jac_ang.copy_from(&jac6.fixed_rows::<3>(3));
        let omega = jac6.fixed_rows::<3>(3) * nalgebra::DVector::from_column_slice(&qd);
        let alpha = jacobian_dot_qdot(&robot, &data, tcp, &Vector3::zeros())
            .fixed_rows::<3>(3)
            .into_owned();
        let rot = link_pose(&robot, &data, tcp).rot;
        for k in [0, 2] {
            let (n, n_dot, jdqd) = maps::axis(&rot, k, &jac_ang, &omega, &alpha, &mut jac);
            let n_at = |t: f64, data: &mut RobotData| -> Vector3<f64> {
                forward_kinematics(&robot, data, &along(&q, &qd, t));
                link_pose(&robot, data, tcp).rot.column(k).into()
            };
            let (np, nm) = (n_at(H, &mut data), n_at(-H, &mut data));
            let rate = (np - nm) / (2.0 * H);
            let curv = (np - n * 2.0 + nm) / (H * H);
            let jq = &jac * nalgebra::DVector::from_column_slice(&qd);
            assert!(
                (rate - n_dot).amax() < 1e-6 && (rate - jq).amax() < 1e-6,
                "axis {k}: rate"
            );
            assert!(
                (curv - jdqd).amax() < 1e-5,
                "axis {k}: {curv:?} vs {jdqd:?}"
            );
        }
    }
}

#[test]
fn obstacle_distance_rate_and_curvature() {
    let robot = panda();
    let mut data = RobotData::new(&robot);
    let mut rng = SplitMix64::new(22);
    let mut jac6 = Matrix6xX::zeros(robot.dof());
    let pose = Se3::from_xyz_rpy([0.5, 0.1, 0.4], [0.3, -0.2, 0.6]);
    let parts = [
        Part::new(
            pose,
            Shape::Cuboid(Cuboid::new(Vector::new(0.1, 0.15, 0.05))),
        ),
        Part::new(pose, Shape::Ball(Ball::new(0.08))),
        Part::new(pose, Shape::Cylinder(Cylinder::new(0.12, 0.05))),
        Part::new(
            pose,
            Shape::Capsule {
                half_length: 0.1,
                radius: 0.04,
            },
        ),
    ];
    let links: Vec<usize> = [
        "panda_link4",
        "panda_link6",
        "panda_hand",
        "panda_leftfinger",
    ]
    .iter()
    .map(|n| robot.link_index(n).unwrap())
    .collect();
    let offset = Vector3::new(0.02, -0.03, 0.04);
    let mut checked = 0;
    for _ in 0..40 {
        let q = random_configuration(&robot, &mut rng);
        let qd = random_velocity(&robot, &mut rng, 1.0);
        for &link in &links {
            forward_kinematics_with_velocity(&robot, &mut data, &q, &qd);
            let c = link_pose(&robot, &data, link).transform_point(&offset);
            point_jacobian(&robot, &data, link, &offset, &mut jac6);
            let c_dot = jac6.fixed_rows::<3>(0) * nalgebra::DVector::from_column_slice(&qd);
            let c_jdqd = jacobian_dot_qdot(&robot, &data, link, &offset)
                .fixed_rows::<3>(0)
                .into_owned();
            for part in &parts {
                let prox = part.sphere_proximity(&c, 0.0, f64::INFINITY).unwrap();
                let (rate, jdqd) = maps::obstacle_distance(&prox, &c_dot, &c_jdqd);
                let d_at = |t: f64, data: &mut RobotData| {
                    let ct = point(&robot, data, &along(&q, &qd, t), link, &offset);
                    part.sphere_proximity(&ct, 0.0, f64::INFINITY).unwrap()
                };
                let (pp, pm) = (d_at(H, &mut data), d_at(-H, &mut data));
                // Off Voronoi-region boundaries only: the same feature (Hessian) at ± h, and
                // not at the surface.
                let same = (pp.hessian - prox.hessian).amax() < 1e-2 * (1.0 + prox.hessian.amax())
                    && (pm.hessian - prox.hessian).amax() < 1e-2 * (1.0 + prox.hessian.amax());
                if !same || prox.distance.abs() < 1e-3 {
                    continue;
                }
                let fd_rate = (pp.distance - pm.distance) / (2.0 * H);
                let fd_curv = (pp.distance - 2.0 * prox.distance + pm.distance) / (H * H);
                assert!(
                    (fd_rate - rate).abs() < 1e-6,
                    "{:?}: rate {fd_rate} vs {rate}",
                    part.shape
                );
                assert!(
                    (fd_curv - jdqd).abs() < 1e-5 * (1.0 + jdqd.abs()),
                    "{:?}: curvature {fd_curv} vs {jdqd}",
                    part.shape
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 400, "only {checked} checks");
}

#[test]
fn sphere_distance_rate_and_curvature() {
    let robot = panda();
    let mut data = RobotData::new(&robot);
    let mut rng = SplitMix64::new(23);
    let (a, b) = (
        robot.link_index("panda_link2").unwrap(),
        robot.link_index("panda_hand").unwrap(),
    );
    let (pa, pb) = (
        Vector3::new(0.0, -0.05, 0.03),
        Vector3::new(0.01, 0.05, 0.04),
    );
    for _ in 0..20 {
        let q = random_configuration(&robot, &mut rng);
        let qd = random_velocity(&robot, &mut rng, 1.0);
        forward_kinematics_with_velocity(&robot, &mut data, &q, &qd);
        let mut jac = Matrix6xX::zeros(robot.dof());
        let qdv = nalgebra::DVector::from_column_slice(&qd);
        point_jacobian(&robot, &data, a, &pa, &mut jac);
        let va = jac.fixed_rows::<3>(0) * &qdv;
        point_jacobian(&robot, &data, b, &pb, &mut jac);
        let vb = jac.fixed_rows::<3>(0) * &qdv;
        let drift = jacobian_dot_qdot(&robot, &data, a, &pa).fixed_rows::<3>(0)
            - jacobian_dot_qdot(&robot, &data, b, &pb).fixed_rows::<3>(0);
        let ca = link_pose(&robot, &data, a).transform_point(&pa);
        let cb = link_pose(&robot, &data, b).transform_point(&pb);
        let (_, rate, jdqd) = maps::sphere_distance(&(ca - cb), &(va - vb), &drift.into_owned());
        let d_at = |t: f64, data: &mut RobotData| {
            let qt = along(&q, &qd, t);
            (point(&robot, data, &qt, a, &pa) - point(&robot, data, &qt, b, &pb)).norm()
        };
        let (dp, d0, dm) = (d_at(H, &mut data), (ca - cb).norm(), d_at(-H, &mut data));
        assert!(((dp - dm) / (2.0 * H) - rate).abs() < 1e-6);
        assert!(((dp - 2.0 * d0 + dm) / (H * H) - jdqd).abs() < 1e-5 * (1.0 + jdqd.abs()));
    }
}

#[test]
fn a_point_jacobian_is_the_link_origin_jacobian_moved_by_its_offset() {
    // The identity the per-link aggregation of collision RMPs rests on: J_c = [I, −[r]×] J_o,
    // r = c − o in the base frame. Both sides sum the same few products: 1e-14.
    let robot = panda();
    let mut data = RobotData::new(&robot);
    let mut rng = SplitMix64::new(24);
    let (mut jc, mut jo) = (Matrix6xX::zeros(robot.dof()), Matrix6xX::zeros(robot.dof()));
    for _ in 0..20 {
        let q = random_configuration(&robot, &mut rng);
        forward_kinematics(&robot, &mut data, &q);
        for link in 0..robot.links().len() {
            let p = Vector3::new(0.03, -0.02, 0.07);
            point_jacobian(&robot, &data, link, &p, &mut jc);
            point_jacobian(&robot, &data, link, &Vector3::zeros(), &mut jo);
            let pose = link_pose(&robot, &data, link);
            let r = pose.rot * p;
            let moved =
                jo.fixed_rows::<3>(0) - spin_model::spatial::skew(&r) * jo.fixed_rows::<3>(3);
            assert!((jc.fixed_rows::<3>(0) - moved).amax() < 1e-14);
        }
    }
}
