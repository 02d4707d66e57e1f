//! Shared helpers of the spin-model integration tests.
#![allow(dead_code)]

use spin_model::sample::{random_configuration, random_velocity, SplitMix64};
use spin_model::Robot;
use std::path::PathBuf;

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every URDF the project ships or tests with.
pub fn all_urdfs() -> Vec<PathBuf> {
    let mut v = Vec::new();
    for dir in ["robots", "tests/urdf"] {
        for e in std::fs::read_dir(repo().join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "urdf") {
                v.push(p);
            }
        }
    }
    v.sort();
    assert!(
        v.len() >= 5,
        "expected the bundled robots and test URDFs, found {v:?}"
    );
    v
}

pub fn load(path: &std::path::Path) -> Robot {
    Robot::from_urdf_file(path).unwrap_or_else(|e| panic!("{e}"))
}

/// The tests' random states: q uniform within limits, q̇ in ±2.
pub struct Rng(SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64::new(seed))
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0.uniform(lo, hi)
    }
    pub fn state(&mut self, robot: &Robot) -> (Vec<f64>, Vec<f64>) {
        let q = random_configuration(robot, &mut self.0);
        (q, random_velocity(robot, &mut self.0, 2.0))
    }
}
