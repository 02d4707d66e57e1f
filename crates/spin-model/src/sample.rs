//! Reproducible random configurations (Pinocchio's `randomConfiguration`), for tests,
//! benchmarks and cross-checks.

use crate::model::Robot;

/// SplitMix64 (Steele, Lea, Flood, "Fast splittable pseudorandom number generators",
/// OOPSLA 2014): a tiny, seedable generator so that every run draws the same states.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator with the given seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)` (53 random bits).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A configuration uniform within the joint limits; continuous joints uniform in [−π, π).
pub fn random_configuration(robot: &Robot, rng: &mut SplitMix64) -> Vec<f64> {
    robot
        .joints()
        .iter()
        .map(|j| {
            let lo = j.limits.lower.max(-std::f64::consts::PI);
            let hi = j.limits.upper.min(std::f64::consts::PI);
            rng.uniform(lo, hi)
        })
        .collect()
}

/// Joint velocities uniform in `[−max, max)`.
pub fn random_velocity(robot: &Robot, rng: &mut SplitMix64, max: f64) -> Vec<f64> {
    (0..robot.dof()).map(|_| rng.uniform(-max, max)).collect()
}
