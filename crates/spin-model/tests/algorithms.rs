//! Consistency of the algorithms with each other and with finite differences, on every
//! bundled and test URDF at random states.

mod common;

use common::{all_urdfs, load, Rng};
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};
use spin_model::lie::so3_log;
use spin_model::*;

const STATES: usize = 20;

/// Points to test on a link: its origin and two offsets.
fn points() -> [Vector3<f64>; 3] {
    [
        Vector3::zeros(),
        Vector3::new(0.1, -0.05, 0.2),
        Vector3::new(-0.3, 0.2, 0.05),
    ]
}

#[test]
fn jacobian_matches_central_differences() {
    // Central differences have truncation error h²/6·|p'''| ≈ 1e-12 at h = 1e-6 (|p'''| ~ 1
    // for metre-scale links) and rounding error ε_mach·|p|/h ≈ 2e-10; 1e-8 sits well above
    // both and far below any real mistake (an error in a column is O(0.1)).
    let h = 1e-6;
    for path in all_urdfs() {
        let robot = load(&path);
        let n = robot.dof();
        let mut data = RobotData::new(&robot);
        let mut jac = Matrix6xX::zeros(n);
        let mut rng = Rng::new(1);
        for _ in 0..STATES {
            let (q, _) = rng.state(&robot);
            for link in 0..robot.links().len() {
                for p in points() {
                    forward_kinematics(&robot, &mut data, &q);
                    point_jacobian(&robot, &data, link, &p, &mut jac);
                    for j in 0..n {
                        let mut qp = q.clone();
                        let mut qm = q.clone();
                        qp[j] += h;
                        qm[j] -= h;
                        forward_kinematics(&robot, &mut data, &qp);
                        let xp = link_pose(&robot, &data, link);
                        forward_kinematics(&robot, &mut data, &qm);
                        let xm = link_pose(&robot, &data, link);
                        let dp = (xp.transform_point(&p) - xm.transform_point(&p)) / (2.0 * h);
                        let dw = so3_log(&(xp.rot * xm.rot.transpose())) / (2.0 * h);
                        let col = jac.column(j);
                        let err = (col.fixed_rows::<3>(0) - dp).norm()
                            + (col.fixed_rows::<3>(3) - dw).norm();
                        assert!(
                            err < 1e-8,
                            "{}: link {link} joint {j}: |J − FD| = {err:e}",
                            path.display()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn joint_jacobians_agree_with_point_jacobian_at_the_origin() {
    for path in all_urdfs() {
        let robot = load(&path);
        let n = robot.dof();
        let mut data = RobotData::new(&robot);
        let mut jac = Matrix6xX::zeros(n);
        let (q, _) = Rng::new(2).state(&robot);
        compute_joint_jacobians(&robot, &mut data, &q);
        // A point at the base origin, moved with each joint's own frame: column j of the
        // joint Jacobian is the spatial velocity about the world origin, which equals the
        // point Jacobian of the world origin for every joint that supports the link.
        let world_origin = Vector3::zeros();
        for (j, joint) in robot.joints().iter().enumerate() {
            let link = joint.child_link;
            let local = data.joint_pose(j).inverse().transform_point(&world_origin);
            point_jacobian(&robot, &data, link, &local, &mut jac);
            let diff = (jac.column(j) - data.joint_jacobians.column(j)).amax();
            assert!(diff < 1e-14, "{}: joint {j}: {diff:e}", path.display());
        }
    }
}

#[test]
fn jacobian_dot_qdot_matches_the_derivative_of_j_along_qdot() {
    // J̇q̇ = d/dt (J(q + t q̇)) q̇ at t = 0; central difference in t with h = 1e-6: truncation
    // h²|d³(Jq̇)/dt³| ≲ 1e-12·|q̇|⁴ ≈ 1e-11 and rounding ε·|J q̇|/h ≈ 1e-9 for |q̇| ≤ 2√n;
    // 1e-7 is two orders above, while a missing term (e.g. ω × v) is O(1).
    let h = 1e-6;
    for path in all_urdfs() {
        let robot = load(&path);
        let n = robot.dof();
        let mut data = RobotData::new(&robot);
        let mut jp = Matrix6xX::zeros(n);
        let mut jm = Matrix6xX::zeros(n);
        let mut rng = Rng::new(3);
        for _ in 0..STATES {
            let (q, qd) = rng.state(&robot);
            let qdv = DVector::from_column_slice(&qd);
            for link in 0..robot.links().len() {
                for p in points() {
                    forward_kinematics_with_velocity(&robot, &mut data, &q, &qd);
                    let analytic = jacobian_dot_qdot(&robot, &data, link, &p);
                    let qp: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
                    let qm: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
                    forward_kinematics(&robot, &mut data, &qp);
                    point_jacobian(&robot, &data, link, &p, &mut jp);
                    forward_kinematics(&robot, &mut data, &qm);
                    point_jacobian(&robot, &data, link, &p, &mut jm);
                    let fd = (&jp - &jm) * &qdv / (2.0 * h);
                    let err = (analytic - fd).amax();
                    assert!(
                        err < 1e-7,
                        "{}: link {link}: |J̇q̇ − FD| = {err:e}",
                        path.display()
                    );
                }
            }
        }
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_matches_rnea() {
    for path in all_urdfs() {
        let robot = load(&path);
        let n = robot.dof();
        let mut data = RobotData::new(&robot);
        let mut rng = Rng::new(4);
        for _ in 0..STATES {
            let (q, _) = rng.state(&robot);
            let m = crba(&robot, &mut data, &q).clone();
            assert_eq!(m, m.transpose(), "{}: M is not symmetric", path.display());
            assert!(
                m.clone().cholesky().is_some(),
                "{}: M is not positive definite",
                path.display()
            );
            // Column i of M is RNEA(q, 0, e_i) − g(q): exact up to rounding of O(|M|)
            // quantities, ~1e-15·|M|; 1e-12 allows for |M| up to ~100.
            let g = gravity(&robot, &mut data, &q).clone();
            let zero = vec![0.0; n];
            let mut by_rnea = DMatrix::zeros(n, n);
            for i in 0..n {
                let mut e = vec![0.0; n];
                e[i] = 1.0;
                let tau = rnea(&robot, &mut data, &q, &zero, &e);
                by_rnea.set_column(i, &(tau - &g));
            }
            let err = (&m - &by_rnea).amax();
            assert!(
                err < 1e-12,
                "{}: |CRBA − RNEA columns| = {err:e}",
                path.display()
            );
        }
    }
}

#[test]
fn aba_inverts_rnea_and_bias_is_rnea_at_zero_acceleration() {
    for path in all_urdfs() {
        let robot = load(&path);
        let n = robot.dof();
        let mut data = RobotData::new(&robot);
        let mut rng = Rng::new(5);
        for _ in 0..STATES {
            let (q, qd) = rng.state(&robot);
            let tau: Vec<f64> = (0..n).map(|_| rng.uniform(-20.0, 20.0)).collect();
            let qdd = aba(&robot, &mut data, &q, &qd, &tau).unwrap().clone();
            let back = rnea(&robot, &mut data, &q, &qd, qdd.as_slice()).clone();
            // |τ| ≤ 20 N·m and |q̈| can reach 1e3 on light distal links (M⁻¹ large), so the
            // rounding of M q̈ is about ε·|M||q̈| ≈ 1e-12; 1e-9 leaves room for conditioning.
            let err = (back - DVector::from_column_slice(&tau)).amax();
            assert!(
                err < 1e-9,
                "{}: |RNEA(ABA(τ)) − τ| = {err:e}",
                path.display()
            );
            // M q̈ + h = τ, the two routes to the same equation.
            let h_vec = bias_forces(&robot, &mut data, &q, &qd).clone();
            let zero = vec![0.0; n];
            let h_rnea = rnea(&robot, &mut data, &q, &qd, &zero).clone();
            assert!((h_vec - h_rnea).amax() < 1e-13);
        }
    }
}

#[test]
fn armature_is_on_the_mass_matrix_diagonal_in_crba_rnea_and_aba_alike() {
    // A reflected rotor inertia per joint (0.01…0.1 kg·m²: hobby servos to geared arm
    // drives) adds `diag(armature)` to M and nothing else: CRBA's diagonal, RNEA's `a_i q̈_i`,
    // ABA's `D`. The three must still agree with each other to rounding (bars as above).
    for path in all_urdfs() {
        let bare = load(&path);
        let n = bare.dof();
        let mut rng = Rng::new(7);
        let armature: Vec<f64> = (0..n).map(|_| rng.uniform(0.01, 0.1)).collect();
        let robot = bare.with_armature(&armature);
        let (mut data, mut bare_data) = (RobotData::new(&robot), RobotData::new(&bare));
        for _ in 0..STATES {
            let (q, qd) = rng.state(&robot);
            let m = crba(&robot, &mut data, &q).clone();
            let m_bare = crba(&bare, &mut bare_data, &q).clone();
            let added = &m - &m_bare;
            // Off the diagonal the same operations run on the same numbers: bit for bit.
            let off = (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)));
            assert!(
                off.into_iter().all(|ij| added[ij] == 0.0),
                "{}",
                path.display()
            );
            let on = added.diagonal() - DVector::from_column_slice(&armature);
            assert!(on.amax() < 1e-13, "{}: {on}", path.display());
            let qdd: Vec<f64> = (0..n).map(|_| rng.uniform(-10.0, 10.0)).collect();
            let tau = rnea(&robot, &mut data, &q, &qd, &qdd).clone();
            let h = bias_forces(&robot, &mut data, &q, &qd).clone();
            let by_m = &m * DVector::from_column_slice(&qdd) + &h;
            assert!(
                (&tau - by_m).amax() < 1e-11,
                "{}: RNEA ≠ M q̈ + h",
                path.display()
            );
            let back = aba(&robot, &mut data, &q, &qd, tau.as_slice())
                .unwrap()
                .clone();
            let err = (back - DVector::from_column_slice(&qdd)).amax();
            assert!(
                err < 1e-9,
                "{}: |ABA(RNEA(q̈)) − q̈| = {err:e}",
                path.display()
            );
        }
    }
}

#[test]
fn planar_robots_feel_no_gravity_and_the_panda_does() {
    let repo = common::repo();
    for name in ["planar-r2.urdf", "planar-se2.urdf"] {
        let robot = load(&repo.join("robots").join(name));
        let mut data = RobotData::new(&robot);
        let (q, _) = Rng::new(6).state(&robot);
        assert!(gravity(&robot, &mut data, &q).amax() < 1e-15, "{name}");
    }
    let panda = load(&repo.join("robots/panda.urdf"));
    let mut data = RobotData::new(&panda);
    let q = vec![0.0, 0.5, 0.0, -1.5, 0.0, 1.8, 0.8, 0.02, 0.02];
    // Joint 2 holds the whole arm out in front: its gravity torque is tens of N·m.
    assert!(gravity(&panda, &mut data, &q)[1].abs() > 10.0);
}

#[test]
fn zero_mass_subtree_is_a_clear_error_not_a_nan() {
    let text = r#"<robot name="r"><link name="b"/><link name="a"/>
      <joint name="j" type="revolute"><parent link="b"/><child link="a"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    let robot = Robot::from_urdf_str(text).unwrap();
    let mut data = RobotData::new(&robot);
    let e = aba(&robot, &mut data, &[0.0], &[0.0], &[1.0]).unwrap_err();
    assert!(e.to_string().contains("joint 'j'"), "{e}");
}

#[test]
fn forward_kinematics_agrees_with_k() {
    // `k` builds its own chain from the same urdf-rs document: an independent implementation
    // of the URDF joint conventions. Both compose a handful of rotations: 1e-14 is ~50 ulps.
    for path in all_urdfs() {
        let robot = load(&path);
        let urdf = urdf_rs::read_file(&path).unwrap();
        let chain: k::Chain<f64> = k::Chain::from(&urdf);
        let mut data = RobotData::new(&robot);
        let mut rng = Rng::new(7);
        for _ in 0..5 {
            let (q, _) = rng.state(&robot);
            forward_kinematics(&robot, &mut data, &q);
            for (i, j) in robot.joints().iter().enumerate() {
                chain
                    .find(&j.name)
                    .unwrap()
                    .set_joint_position_unchecked(q[i]);
            }
            chain.update_transforms();
            for (li, link) in robot.links().iter().enumerate() {
                let ours = link_pose(&robot, &data, li);
                let Some(node) = chain.find_link(&link.name) else {
                    continue;
                };
                let theirs = node.world_transform().unwrap();
                let t = theirs.translation.vector;
                let r = theirs.rotation.to_rotation_matrix();
                let dt = (ours.trans - Vector3::new(t.x, t.y, t.z)).amax();
                let mut dr = 0.0f64;
                for a in 0..3 {
                    for b in 0..3 {
                        dr = dr.max((ours.rot[(a, b)] - r[(a, b)]).abs());
                    }
                }
                assert!(
                    dt < 1e-14 && dr < 1e-14,
                    "{}: link {}: {dt:e} {dr:e}",
                    path.display(),
                    link.name
                );
            }
        }
    }
}
