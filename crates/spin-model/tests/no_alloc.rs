//! Every kernel allocates nothing after setup: a counting global allocator watches them.

use nalgebra::{Matrix6xX, Vector3};
use spin_model::sample::{random_configuration, random_velocity, SplitMix64};
use spin_model::*;
#[global_allocator]
static GLOBAL: spin_testkit::CountingAllocator = spin_testkit::CountingAllocator;

#[test]
fn kernels_allocate_nothing() {
    let robot = Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/panda.urdf"
    ))
    .unwrap();
    let mut data = RobotData::new(&robot);
    let mut jac = Matrix6xX::zeros(robot.dof());
    let mut rng = SplitMix64::new(9);
    let q = random_configuration(&robot, &mut rng);
    let qd = random_velocity(&robot, &mut rng, 2.0);
    let tau = random_velocity(&robot, &mut rng, 5.0);
    let tcp = robot.link_index("panda_tcp").unwrap();
    let point = Vector3::new(0.0, 0.0, 0.05);

    let count = spin_testkit::allocations_during(|| {
        for _ in 0..10 {
            forward_kinematics(&robot, &mut data, &q);
            let _ = link_pose(&robot, &data, tcp);
            compute_joint_jacobians(&robot, &mut data, &q);
            point_jacobian(&robot, &data, tcp, &point, &mut jac);
            forward_kinematics_with_velocity(&robot, &mut data, &q, &qd);
            let _ = jacobian_dot_qdot(&robot, &data, tcp, &point);
            let _ = rnea(&robot, &mut data, &q, &qd, &tau);
            let _ = bias_forces(&robot, &mut data, &q, &qd);
            let _ = gravity(&robot, &mut data, &q);
            let _ = crba(&robot, &mut data, &q);
            let _ = aba(&robot, &mut data, &q, &qd, &tau).unwrap();
            let _ = lie::se3_log(&lie::se3_exp(&nalgebra::Vector6::new(
                0.1, 0.2, 0.3, 0.4, 0.5, 0.6,
            )));
        }
    });
    assert_eq!(count, 0, "the kernels allocated {count} times");
}
