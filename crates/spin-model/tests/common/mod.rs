//! Shared helpers of the spin-model integration tests.
#![allow(dead_code)]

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
    assert!(v.len() >= 5, "expected the bundled robots and test URDFs, found {v:?}");
    v
}

pub fn load(path: &std::path::Path) -> Robot {
    Robot::from_urdf_file(path).unwrap_or_else(|e| panic!("{e}"))
}

/// SplitMix64: a small deterministic generator, so failures reproduce exactly.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    /// q uniform within the joint limits (continuous joints: ±π), q̇ in ±2.
    pub fn state(&mut self, robot: &Robot) -> (Vec<f64>, Vec<f64>) {
        let q = robot
            .joints()
            .iter()
            .map(|j| {
                let lo = j.limits.lower.max(-std::f64::consts::PI);
                let hi = j.limits.upper.min(std::f64::consts::PI);
                self.uniform(lo, hi)
            })
            .collect();
        let qd = (0..robot.dof()).map(|_| self.uniform(-2.0, 2.0)).collect();
        (q, qd)
    }
}
