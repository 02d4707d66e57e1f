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

/// A configuration uniform within the joint limits, the whole range of each (a Kinova joint
/// limited to ±5.9 rad is sampled over ±5.9 rad); a side without a finite limit (continuous
/// joints) at ±π.
pub fn random_configuration(robot: &Robot, rng: &mut SplitMix64) -> Vec<f64> {
    use std::f64::consts::PI;
    robot
        .joints()
        .iter()
        .map(|j| {
            let lo = if j.limits.lower.is_finite() {
                j.limits.lower
            } else {
                -PI
            };
            let hi = if j.limits.upper.is_finite() {
                j.limits.upper
            } else {
                PI
            };
            rng.uniform(lo, hi)
        })
        .collect()
}

/// Joint velocities uniform in `[−max, max)`.
pub fn random_velocity(robot: &Robot, rng: &mut SplitMix64, max: f64) -> Vec<f64> {
    (0..robot.dof()).map(|_| rng.uniform(-max, max)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Joints limited beyond ±π are sampled over their whole range, not clamped to ±π (which
    /// left half of a ±5.9 rad Kinova joint unsampled and its self-collision pairs unseen).
    #[test]
    fn samples_cover_limits_wider_than_a_turn() {
        let robot = Robot::from_urdf_str(
            r#"<robot name="wide"><link name="a"/><link name="b"/><link name="c"/>
            <joint name="wide" type="revolute"><parent link="a"/><child link="b"/>
              <axis xyz="0 0 1"/><limit lower="-5.9" upper="5.9" effort="1" velocity="1"/></joint>
            <joint name="free" type="continuous"><parent link="b"/><child link="c"/>
              <axis xyz="0 0 1"/></joint></robot>"#,
        )
        .unwrap();
        let mut rng = SplitMix64::new(1);
        let samples: Vec<Vec<f64>> = (0..2000)
            .map(|_| random_configuration(&robot, &mut rng))
            .collect();
        let (lo, hi) = samples.iter().fold((f64::MAX, f64::MIN), |(lo, hi), q| {
            (lo.min(q[0]), hi.max(q[0]))
        });
        // 2000 uniform draws over 11.8 rad: the extremes within 0.05 rad of the limits
        // fail with probability 2·(1 − 0.05/11.8)^2000 ≈ 4e-4 (a fixed seed: deterministic).
        assert!(lo < -5.85 && hi > 5.85, "{lo} … {hi}");
        assert!(samples.iter().all(|q| (-5.9..=5.9).contains(&q[0])));
        let pi = std::f64::consts::PI;
        assert!(samples.iter().all(|q| (-pi..=pi).contains(&q[1])));
    }
}
