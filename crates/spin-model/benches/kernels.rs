//! `cargo bench -p spin-model`: the kinematics and dynamics kernels on the bundled Panda,
//! each over 64 random states per sample (the same kernels `spin-sa bench` reports).

use divan::{black_box, Bencher};
use nalgebra::Vector3;
use spin_model::sample::{random_configuration, random_velocity, SplitMix64};
use spin_model::{Robot, RobotData};

fn main() {
    divan::main();
}

const STATES: usize = 64;

struct Setup {
    robot: Robot,
    data: RobotData,
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
    tcp: usize,
}

fn setup() -> Setup {
    let robot = Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/panda.urdf"
    ))
    .unwrap();
    let mut rng = SplitMix64::new(42);
    let q = (0..STATES)
        .map(|_| random_configuration(&robot, &mut rng))
        .collect();
    let qd = (0..STATES)
        .map(|_| random_velocity(&robot, &mut rng, 2.0))
        .collect();
    let tau = (0..STATES)
        .map(|_| random_velocity(&robot, &mut rng, 10.0))
        .collect();
    let tcp = robot.link_index("panda_tcp").unwrap();
    Setup {
        data: RobotData::new(&robot),
        robot,
        q,
        qd,
        tau,
        tcp,
    }
}

fn each_state(bencher: Bencher, mut f: impl FnMut(&mut Setup, usize)) {
    let mut s = setup();
    bencher
        .counter(divan::counter::ItemsCount::new(STATES))
        .bench_local(|| {
            for k in 0..STATES {
                f(&mut s, k);
            }
        });
}

#[divan::bench]
fn fk(b: Bencher) {
    each_state(b, |s, k| {
        spin_model::forward_kinematics(&s.robot, &mut s.data, black_box(&s.q[k]))
    });
}

#[divan::bench]
fn jacobians(b: Bencher) {
    each_state(b, |s, k| {
        spin_model::compute_joint_jacobians(&s.robot, &mut s.data, black_box(&s.q[k]))
    });
}

#[divan::bench]
fn jacobian_dot_qdot(b: Bencher) {
    each_state(b, |s, k| {
        spin_model::forward_kinematics_with_velocity(&s.robot, &mut s.data, &s.q[k], &s.qd[k]);
        black_box(spin_model::jacobian_dot_qdot(
            &s.robot,
            &s.data,
            s.tcp,
            &Vector3::zeros(),
        ));
    });
}

#[divan::bench]
fn rnea(b: Bencher) {
    each_state(b, |s, k| {
        black_box(spin_model::rnea(
            &s.robot,
            &mut s.data,
            &s.q[k],
            &s.qd[k],
            &s.tau[k],
        ));
    });
}

#[divan::bench]
fn crba(b: Bencher) {
    each_state(b, |s, k| {
        black_box(spin_model::crba(&s.robot, &mut s.data, &s.q[k]));
    });
}

#[divan::bench]
fn aba(b: Bencher) {
    each_state(b, |s, k| {
        black_box(spin_model::aba(&s.robot, &mut s.data, &s.q[k], &s.qd[k], &s.tau[k]).unwrap());
    });
}
